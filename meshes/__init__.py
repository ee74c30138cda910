"""gmsh geometry builders with named regions and boundaries, cached by their parameters."""
from meshes.cache import mesh_file
from meshes.geometry import GEOMETRY_KINDS

__all__ = ["mesh_file", "GEOMETRY_KINDS"]
