"""PETSc's import must not leave SIGPIPE at its default action (it would kill the process on a write to a dead
worker's pipe instead of raising BrokenPipeError, which the sweep's process pool relies on)."""
import signal
import subprocess
import sys

import pytest

CHECK = """
import sys
def ignored():
    for line in open('/proc/self/status'):
        if line.startswith('SigIgn'):
            return bool(int(line.split()[1], 16) >> (%d - 1) & 1)
import %s
%s
print(ignored())
""" % (signal.SIGPIPE, "{module}", "{call}")


@pytest.mark.parametrize("module, call", [("macro.fem_import", ""),
                                          ("micro.pfv_flow", "micro.pfv_flow._petsc().Vec().createSeq(3)")])
def test_petsc_import_keeps_sigpipe_ignored(module, call):
    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc/self/status")
    code = CHECK.replace("{module}", module).replace("{call}", call)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"
