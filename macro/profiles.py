"""Values of cell fields along vertical lines (the seed's Fig. 2 profiles), by point location in the mesh."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from macro.domain import Domain
from macro.fem_import import dolfinx


@dataclass
class VerticalProbe:
    """Cells crossed by the vertical at radius r, sampled at n heights (points outside the mesh are dropped)."""

    name: str
    r: float
    z: np.ndarray
    cells: np.ndarray  # local cell index per kept point, -1 where another rank owns it

    @classmethod
    def build(cls, domain: Domain, name: str, r: float, z_top: float, n: int = 120) -> "VerticalProbe":
        mesh = domain.mesh
        z = np.linspace(0.0, z_top, n)
        # stay a hair inside the domain at the axis and outer wall so the point location is unambiguous
        rr = np.clip(r, 1e-9 * z_top, None)
        pts = np.zeros((n, 3))
        pts[:, 0] = rr
        if domain.axisymmetric:
            pts[:, 1] = z
        else:
            pts[:, 2] = z
        tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
        candidates = dolfinx.geometry.compute_collisions_points(tree, pts)
        colliding = dolfinx.geometry.compute_colliding_cells(mesh, candidates, pts)
        n_owned = mesh.topology.index_map(mesh.topology.dim).size_local
        cells = np.full(n, -1, dtype=np.int32)
        for i in range(n):
            links = colliding.links(i)
            owned = links[links < n_owned]
            if len(owned):
                cells[i] = owned[0]
        found = mesh.comm.allreduce((cells >= 0).astype(np.int32))
        keep = found > 0
        return cls(name, float(r), z[keep], cells[keep])

    def sample(self, domain: Domain, values: np.ndarray) -> np.ndarray:
        """Cell values along the line, gathered to every rank (each point is owned by exactly one rank)."""
        local = np.where(self.cells >= 0, values[np.maximum(self.cells, 0)], 0.0)
        owners = np.where(self.cells >= 0, 1.0, 0.0)
        total = domain.mesh.comm.allreduce(local)
        count = domain.mesh.comm.allreduce(owners)
        return total / np.maximum(count, 1.0)


def sand_content(C: np.ndarray, porosity0: np.ndarray) -> np.ndarray:
    """Dry mass of fines / dry mass of sample for equal grain densities: s = C / (C + 1 - Phi0)."""
    return C / (C + 1.0 - porosity0)
