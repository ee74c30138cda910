"""Macro-scale boundary-value solver (dolfinx): Darcy flow with kappa(C) and free/trapped fines transport."""
