"""Structured rectangle/box domains with named sides, for verification problems (no gmsh needed)."""
from __future__ import annotations

import numpy as np

from macro.domain import Domain
from macro.fem_import import MPI, dolfinx

SIDES_2D = ("left", "right", "bottom", "top")


def rectangle_domain(x0: float, x1: float, y0: float, y1: float, nx: int, ny: int, axisymmetric: bool,
                     names: dict[str, str] | None = None, regions: dict[str, tuple[float, float]] | None = None,
                     comm=MPI.COMM_WORLD, diagonal: str = "right") -> Domain:
    """Triangulated rectangle. `names` renames sides (e.g. {'left': 'axis', 'top': 'inlet'}); `regions` maps a
    region name to a y-interval [ya, yb) (default: one region 'domain'). Axisymmetric: x = r, y = z."""
    mesh = dolfinx.mesh.create_rectangle(comm, [np.array([x0, y0]), np.array([x1, y1])], [nx, ny],
                                         dolfinx.mesh.CellType.triangle,
                                         diagonal=getattr(dolfinx.mesh.DiagonalType, diagonal))
    tdim, fdim = 2, 1
    names = {s: s for s in SIDES_2D} | (names or {})
    tol = 1e-12 * max(abs(x1 - x0), abs(y1 - y0))
    tests = {"left": lambda x: np.isclose(x[0], x0, atol=tol), "right": lambda x: np.isclose(x[0], x1, atol=tol),
             "bottom": lambda x: np.isclose(x[1], y0, atol=tol), "top": lambda x: np.isclose(x[1], y1, atol=tol)}
    boundaries, facet_list, value_list = {}, [], []
    for i, side in enumerate(SIDES_2D):
        facets = dolfinx.mesh.locate_entities_boundary(mesh, fdim, tests[side])
        boundaries[names[side]] = i + 1
        facet_list.append(facets)
        value_list.append(np.full(len(facets), i + 1, np.int32))
    facets = np.concatenate(facet_list)
    values = np.concatenate(value_list)
    # corner facets cannot belong to two sides (a facet lies on one side only), so no duplicates arise
    order = np.argsort(facets)
    facet_tags = dolfinx.mesh.meshtags(mesh, fdim, facets[order], values[order])
    regions = regions or {"domain": (y0, y1 + 1.0)}
    n = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    mid = dolfinx.mesh.compute_midpoints(mesh, tdim, np.arange(n, dtype=np.int32))
    cell_values = np.zeros(n, np.int32)
    region_ids = {}
    for i, (name, (ya, yb)) in enumerate(regions.items()):
        region_ids[name] = i + 1
        cell_values[(mid[:, 1] >= ya) & (mid[:, 1] < yb)] = i + 1
    if (cell_values == 0).any():
        raise ValueError("regions do not cover the rectangle")
    cell_tags = dolfinx.mesh.meshtags(mesh, tdim, np.arange(n, dtype=np.int32), cell_values)
    mesh.topology.create_connectivity(fdim, tdim)
    return Domain(mesh, cell_tags, facet_tags, region_ids, boundaries, axisymmetric)
