#!/usr/bin/env bash
# Print the path of a Python >= 3.12 interpreter (pyenv installs included), or fail with a clear message.
set -u
ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; }
candidates=()
[ -n "${PYTHON:-}" ] && candidates+=("$PYTHON")
if command -v pyenv >/dev/null 2>&1; then
  for v in 3.12 3.13 3.14; do
    p=$(pyenv prefix "$v" 2>/dev/null | head -1) && [ -n "$p" ] && candidates+=("$p/bin/python$v")
  done
fi
for d in "$HOME"/.pyenv/versions/3.1[2-9]* ; do
  [ -d "$d" ] && for x in "$d"/bin/python3.1[2-9]; do candidates+=("$x"); done
done
for n in python3.12 python3.13 python3.14 python3; do
  p=$(command -v "$n" 2>/dev/null) && candidates+=("$p")
done
for c in "${candidates[@]}"; do
  # pyenv shims may point at an inactive version: check that it really runs
  if [ -x "$c" ] && ok "$c"; then echo "$c"; exit 0; fi
done
echo "find_python: no Python >= 3.12 found (tried pyenv, ~/.pyenv/versions, python3.12/3.13 on PATH); set PYTHON=/path/to/python3.12" >&2
exit 1
