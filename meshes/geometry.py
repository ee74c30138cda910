"""Geometry parameter sets: the `geometry` block of a case file (DESIGN 5.3), one frozen dataclass per kind."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OedoPermeameter:
    """Tube, gravel bed, impervious bucket standing on the bed, ring of sand-gravel mixture (DESIGN 4). Lengths in m."""

    axisymmetric: bool = True
    mesh_size: float = 0.004
    tube_diameter: float = 0.279
    bucket_diameter: float = 0.209
    bed_height: float = 0.200
    ring_height: float = 0.150
    ring_refinement: float = 0.5  # element size in and around the ring = ring_refinement * mesh_size
    kind: str = "oedo_permeameter"

    def check(self) -> list[tuple[str, str]]:
        """Return (key, problem) pairs for inconsistent values."""
        issues = []
        for key in ("mesh_size", "tube_diameter", "bucket_diameter", "bed_height", "ring_height", "ring_refinement"):
            if not getattr(self, key) > 0:
                issues.append((key, "must be > 0"))
        if self.bucket_diameter >= self.tube_diameter:
            issues.append(("bucket_diameter", f"must be smaller than tube_diameter = {self.tube_diameter}"))
        if self.ring_refinement > 1:
            issues.append(("ring_refinement", "must be in (0, 1]"))
        if self.mesh_size > 0 and self.mesh_size > 0.5 * min(self.bed_height, self.ring_height,
                                                             0.5 * (self.tube_diameter - self.bucket_diameter)):
            issues.append(("mesh_size", "is larger than half the smallest part of the geometry"))
        return issues


@dataclass(frozen=True)
class Column:
    """A straight cylindrical column; inlet at the top z = length, outlet at z = 0. Lengths in m."""

    axisymmetric: bool = True
    mesh_size: float = 0.01
    length: float = 1.0
    diameter: float = 0.1
    kind: str = "column"

    def check(self) -> list[tuple[str, str]]:
        issues = []
        for key in ("mesh_size", "length", "diameter"):
            if not getattr(self, key) > 0:
                issues.append((key, "must be > 0"))
        if self.mesh_size > 0 and self.mesh_size > 0.5 * max(self.length, self.diameter):
            issues.append(("mesh_size", "is larger than half the column"))
        return issues


GEOMETRY_KINDS: dict[str, type] = {"oedo_permeameter": OedoPermeameter, "column": Column}

REGIONS = {"oedo_permeameter": ("bed", "ring"), "column": ("column",)}
BOUNDARIES = {
    "oedo_permeameter": ("inlet", "outlet", "tube_wall", "bucket_bottom", "bucket_wall", "axis"),
    "column": ("inlet", "outlet", "wall", "axis"),
}


def region_names(kind: str) -> tuple[str, ...]:
    return REGIONS[kind]


def boundary_names(kind: str, axisymmetric: bool) -> tuple[str, ...]:
    """Named boundaries; the axis exists only in the axisymmetric half plane."""
    names = BOUNDARIES[kind]
    return names if axisymmetric else tuple(n for n in names if n != "axis")
