"""Packings: lattice porosities (closed forms), quasi-crystals and RND without overlaps, fines insertion."""
import math
import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from micro.packing import FinesInsertionError, Packing, insert_fines, make_skeleton

D = 0.005


def _min_gap(p: Packing) -> float:
    """Smallest surface gap (distance - r_i - r_j) over all pairs, periodic."""
    tree = cKDTree(p.centers, boxsize=p.box)
    pairs = tree.query_pairs(2.2 * p.radii.max(), output_type="ndarray")
    if pairs.size == 0:
        return np.inf
    d = p.centers[pairs[:, 0]] - p.centers[pairs[:, 1]]
    d -= p.box * np.rint(d / p.box)
    return float((np.linalg.norm(d, axis=1) - p.radii[pairs[:, 0]] - p.radii[pairs[:, 1]]).min())


@pytest.mark.parametrize("name,cells,phi", [
    ("SC", 3, 1.0 - math.pi / 6.0),
    ("FCC", 2, 1.0 - math.pi / (3.0 * math.sqrt(2.0))),
])
def test_lattice_porosity_closed_form(name, cells, phi):
    p = make_skeleton(name, D, cells, 0)
    assert p.n == cells**3 * (1 if name == "SC" else 4)
    assert p.porosity_clean == pytest.approx(phi, rel=1e-12)
    assert np.all((p.centers >= 0) & (p.centers < p.box))
    # touching lattice: the smallest gap is zero to round-off
    assert abs(_min_gap(p)) < 1e-12 * D


@pytest.mark.parametrize("name", ["SC_star", "FCC_star"])
def test_quasicrystal_enlarged_displaced_no_overlap(name):
    e = 0.03
    p = make_skeleton(name, D, 3, 7, enlargement=e, displacement=1.0)
    base = make_skeleton(name[:-5], D, 3, 0)
    # enlarged cells: solid fraction divided by (1+e)^3 exactly
    assert 1.0 - p.porosity_clean == pytest.approx((1.0 - base.porosity_clean) / (1 + e) ** 3, rel=1e-12)
    assert _min_gap(p) >= -1e-12 * D  # the displacement bound e d/2 guarantees no overlap
    assert _min_gap(p) < e * D  # but the particles did move off the lattice
    q = make_skeleton(name, D, 3, 7, enlargement=e, displacement=1.0)
    np.testing.assert_array_equal(p.centers, q.centers)


def test_rnd_dense_random_packing():
    p = make_skeleton("RND", D, 5, 3)
    assert _min_gap(p) >= -1e-12 * D
    # jammed frictionless monodisperse spheres: porosity ~0.36; 0.355-0.39 allows for the small box
    assert 0.355 <= p.porosity_clean <= 0.39
    assert p.box[0] == pytest.approx(5 * D, rel=0.02)


def test_bad_skeleton_inputs():
    with pytest.raises(ValueError, match="allowed"):
        make_skeleton("HCP", D, 2, 0)
    with pytest.raises(ValueError, match="unknown parameter"):
        make_skeleton("SC_star", D, 2, 0, wobble=1)
    with pytest.raises(ValueError):
        make_skeleton("FCC", D, 2.5, 0)


def test_fines_reproducible_no_overlap_target_reached():
    base = make_skeleton("FCC_star", D, 2, 1)
    d_f = D / 8
    a = insert_fines(base, 0.03, d_f, 11)
    b = insert_fines(base, 0.03, d_f, 11)
    c = insert_fines(base, 0.03, d_f, 12)
    np.testing.assert_array_equal(a.centers, b.centers)
    assert not np.array_equal(a.centers, c.centers)
    assert a.n_coarse == base.n
    np.testing.assert_array_equal(a.centers[: a.n_coarse], base.centers)
    assert _min_gap(a) >= 0.0
    # C within half a fine volume of the target (number of fines is rounded)
    v1 = math.pi * d_f**3 / 6.0
    assert abs(a.concentration - 0.03) <= 0.5 * v1 / a.volume + 1e-15
    assert a.porosity == pytest.approx(a.porosity_clean - a.concentration)


def test_fines_too_high_concentration_clear_error():
    base = make_skeleton("FCC", D, 2, 0)  # porosity 0.26: random insertion saturates far below
    with pytest.raises(FinesInsertionError) as ei:
        insert_fines(base, 0.2, D / 8, 0, max_attempts=300_000)
    assert isinstance(ei.value, ValueError)
    msg = str(ei.value)
    m = re.search(r"largest C reached ([0-9.eE+-]+)", msg)
    assert m is not None, msg
    assert 0.0 < float(m.group(1)) < 0.2
