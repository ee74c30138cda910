"""Shared test settings: meshes cached in a per-session folder, non-interactive plotting."""
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session", autouse=True)
def _mesh_cache(tmp_path_factory):
    os.environ["FINESFLOW_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
