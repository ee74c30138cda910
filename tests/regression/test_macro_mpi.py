"""The case driver under MPI (2 ranks) gives the serial result (mpi marker: make test-slow)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
MPIEXEC = Path(sys.executable).parent / "mpiexec"


@pytest.mark.mpi
@pytest.mark.skipif(not MPIEXEC.exists(), reason="mpiexec of the venv's MPICH not found")
def test_transient_case_two_ranks_matches_serial(tmp_path):
    data = yaml.safe_load((ROOT / "cases" / "column_transport.yaml").read_text())
    data["geometry"]["mesh_size"] = 0.01
    data["time"] = {"end": 40.0, "output_every": 20.0, "dt_initial": 0.5}
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    env = dict(os.environ, UCX_TLS=os.environ.get("UCX_TLS", "self,sm,tcp"))
    results = {}
    for n in (1, 2):
        out = tmp_path / f"np{n}"
        cmd = [str(MPIEXEC), "-n", str(n), sys.executable, "-m", "macro.run", str(path), "--output-dir", str(out),
               "--quiet"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        results[n] = json.loads((out / "summary.json").read_text())
    s1, s2 = results[1], results[2]
    # same discrete problem, different partition: equal up to the round-off of the direct solves
    assert s2["flow"]["Q_inlet"] == pytest.approx(s1["flow"]["Q_inlet"], rel=1e-10)
    assert s2["mass"]["final"] == pytest.approx(s1["mass"]["final"], rel=1e-8)
    assert s2["counts"]["time_steps"] == s1["counts"]["time_steps"]
    assert s2["mass"]["relative_balance_error"] < 1e-12
