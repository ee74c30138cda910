"""A meshed domain with named regions and boundaries, shared by the flow and transport solvers."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ufl

from macro.fem_import import dolfinx, MPI


@dataclass
class Domain:
    """Mesh plus tags. In axisymmetric mode the mesh is the r-z half plane: x[0] = r, x[1] = z."""

    mesh: "dolfinx.mesh.Mesh"
    cell_tags: "dolfinx.mesh.MeshTags"
    facet_tags: "dolfinx.mesh.MeshTags"
    regions: dict[str, int]
    boundaries: dict[str, int]
    axisymmetric: bool

    @property
    def gdim(self) -> int:
        return self.mesh.geometry.dim

    def radius_weight(self):
        """UFL weight of every integrand: r in axisymmetric runs (the 2 pi is applied to reported totals), else 1."""
        if self.axisymmetric:
            return ufl.SpatialCoordinate(self.mesh)[0]
        return ufl.as_ufl(1.0)

    @property
    def total_factor(self) -> float:
        """Factor turning an r-weighted integral into a physical total (2 pi in axisymmetric runs)."""
        return 2.0 * np.pi if self.axisymmetric else 1.0

    def dx(self, region: str | None = None):
        measure = ufl.Measure("dx", domain=self.mesh, subdomain_data=self.cell_tags)
        return measure if region is None else measure(self.regions[region])

    def ds(self, boundary: str | None = None):
        measure = ufl.Measure("ds", domain=self.mesh, subdomain_data=self.facet_tags)
        return measure if boundary is None else measure(self.boundaries[boundary])

    def region_cells(self, region: str) -> np.ndarray:
        """Local cell indices of a region."""
        return self.cell_tags.find(self.regions[region])

    def integrate(self, form) -> float:
        """Assemble a scalar form over all ranks and apply the total factor."""
        value = dolfinx.fem.assemble_scalar(dolfinx.fem.form(form))
        return self.total_factor * self.mesh.comm.allreduce(value, op=MPI.SUM)
