"""Periodic power triangulation: volume, regularity (brute force), topology (Euler), invariance."""
import math

import numpy as np
import pytest

from micro.packing import insert_fines, make_skeleton
from micro.triangulation import periodic_power_triangulation, regularity_margin

D = 0.005


def _random_polydisperse(n=60, seed=0):
    """Non-overlapping spheres of radii in [0.1, 0.3] in a unit-ish periodic box (brute force)."""
    rng = np.random.default_rng(seed)
    box = np.array([1.3, 1.0, 1.1])
    c, r = [], []
    while len(c) < n:
        x = rng.random(3) * box
        rr = 0.05 + 0.1 * rng.random()
        ok = True
        for y, ry in zip(c, r):
            d = x - y
            d -= box * np.rint(d / box)
            if np.linalg.norm(d) < rr + ry:
                ok = False
                break
        if ok:
            c.append(x)
            r.append(rr)
    return np.array(c), np.array(r), box


def _cases():
    sc = make_skeleton("SC", D, 3, 0)
    fcc = make_skeleton("FCC", D, 2, 0)
    scs = make_skeleton("SC_star", D, 3, 1)
    fines = insert_fines(make_skeleton("FCC_star", D, 2, 2), 0.02, D / 8, 3)
    c, r, b = _random_polydisperse()
    return {"SC": (sc.centers, sc.radii, sc.box), "FCC": (fcc.centers, fcc.radii, fcc.box),
            "SC_star": (scs.centers, scs.radii, scs.box),
            "FCC_star+fines": (fines.centers, fines.radii, fines.box), "poly": (c, r, b)}


CASES = _cases()


def _tet_keys(tri):
    """Translation-invariant key of each tet: sorted (id, shift - shift of first) tuples."""
    keys = []
    for t in range(tri.n_cells):
        v = sorted((int(tri.tets[t, k]), tuple(tri.shifts[t, k])) for k in range(4))
        s0 = np.array(v[0][1])
        keys.append(tuple((i, tuple(np.array(s) - s0)) for i, s in v))
    return keys


def _geometric_keys(tri, b):
    """Key of each tet that survives re-wrapping: ids and rounded vertex displacements."""
    pos = tri.vertex_positions()
    keys = set()
    for t in range(tri.n_cells):
        o = np.argsort(tri.tets[t], kind="stable")
        rel = pos[t, o] - pos[t, o[0]]
        keys.add((tuple(tri.tets[t, o]), tuple(np.round(rel.ravel() / b.max(), 9))))
    return keys


@pytest.mark.parametrize("name", list(CASES))
def test_volume_sums_to_box_and_tets_positive(name):
    c, r, b = CASES[name]
    tri = periodic_power_triangulation(c, r, b)
    # fsum: the check is on the tessellation, not on the summation round-off
    assert abs(math.fsum(tri.volumes) / np.prod(b) - 1.0) < 1e-12
    # no flat tets (degenerate lattices are handled by perturbing weights, never positions)
    assert tri.volumes.min() > 1e-6 * np.prod(b) / tri.n_cells


@pytest.mark.parametrize("name", list(CASES))
def test_no_tet_missing_or_doubled(name):
    c, r, b = CASES[name]
    tri = periodic_power_triangulation(c, r, b)
    keys = _tet_keys(tri)
    assert len(set(keys)) == len(keys)  # no periodic class twice
    # neighbour links are symmetric with opposite shifts
    for t in range(tri.n_cells):
        for k in range(4):
            u = tri.neighbors[t, k]
            back = [kk for kk in range(4) if tri.neighbors[u, kk] == t
                    and np.array_equal(tri.neighbor_shift[u, kk], -tri.neighbor_shift[t, k])]
            assert back
    # Euler characteristic of a triangulated 3-torus: V - E + F - T = 0 with F = 2T, so E = V + T;
    # a missing or doubled tet breaks it
    edges = set()
    for t in range(tri.n_cells):
        for i in range(4):
            for j in range(i + 1, 4):
                a = (int(tri.tets[t, i]), tuple(tri.shifts[t, i]))
                e = (int(tri.tets[t, j]), tuple(tri.shifts[t, j]))
                a, e = sorted([a, e])
                edges.add((a[0], e[0], tuple(np.array(e[1]) - np.array(a[1]))))
    assert len(edges) == len(r) + tri.n_cells


@pytest.mark.parametrize("name", list(CASES))
def test_empty_power_sphere_brute_force(name):
    """No sphere image has negative power distance to any tet's orthosphere."""
    c, r, b = CASES[name]
    tri = periodic_power_triangulation(c, r, b)
    pos = tri.vertex_positions()
    z = tri.power_centers
    R2 = np.sum((z - pos[:, 0]) ** 2, axis=1) - r[tri.tets[:, 0]] ** 2
    sh = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]) * b
    imgs = (tri.centers[None, :, :] + sh[:, None, :]).reshape(-1, 3)
    w = np.tile(r**2, sh.shape[0])
    scale = (2 * r.max()) ** 2
    for t0 in range(0, tri.n_cells, 256):
        zz = z[t0:t0 + 256]
        pw = np.sum((imgs[None] - zz[:, None]) ** 2, axis=2) - w[None] - R2[t0:t0 + 256, None]
        # tolerance: co-spherical lattices give exact zeros; 1e-10 d^2 is round-off
        assert pw.min() > -1e-10 * scale
    # vertices lie on the orthosphere (power distance zero)
    vpw = np.sum((pos - z[:, None]) ** 2, axis=2) - r[tri.tets] ** 2 - R2[:, None]
    assert np.abs(vpw).max() < 1e-9 * scale
    assert regularity_margin(tri).min() > -1e-10 * scale


@pytest.mark.parametrize("name", ["FCC_star+fines", "poly", "SC"])
def test_invariant_under_translation_across_period(name):
    c, r, b = CASES[name]
    tri = periodic_power_triangulation(c, r, b)
    shift = np.array([0.37, 0.61, 0.13]) * b
    tri2 = periodic_power_triangulation(np.mod(c + shift, b), r, b)
    assert tri2.n_cells == tri.n_cells
    np.testing.assert_allclose(np.sort(tri2.volumes), np.sort(tri.volumes), rtol=1e-9,
                               atol=1e-12 * np.prod(b) / tri.n_cells)
    if name != "SC":  # a co-spherical lattice may be split differently; its volume set is checked
        assert _geometric_keys(tri2, b) == _geometric_keys(tri, b)
