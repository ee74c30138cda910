"""Micro model: periodic packings, power triangulation, pore-scale finite-volume flow, DEM of fines.

Kept light on purpose: importing ``micro`` must not import numba; import the submodules explicitly.
"""
