"""Free/trapped exchange  dCt/dt = Cf/tau_f - Ct/tau_t  (and the opposite sink in the Cf equation).

Rates k_f = 1/tau_f = |v_p|/l_f and k_t = 1/tau_t = |v_p|/l_t; l = inf gives a zero rate (no trapping or
irreversible trapping).  All functions work on numpy arrays of dof values (cells for DG0, vertices for P1)
and never form a difference of nearly equal numbers, so results are non-negative for non-negative input
whatever tau and dt, and Cf + Ct is conserved to round-off.

Two uses:
* `implicit_stage_coefficients` / `trapped_from_stage`: local elimination of Ct inside an implicit stage
  Y - a f(Y) = rhs of the coupled transport system (backward Euler stage when a = dt); the Cf system gets an
  extra diagonal sink k_f/(1 + a k_t) and a non-negative source, so an M-matrix stays an M-matrix.
* `exchange_exact` / `exchange_backward_euler`: the 0-D problem, exact and backward Euler.
"""
from __future__ import annotations

import numpy as np


def exchange_rates(speed: np.ndarray, l_f: np.ndarray, l_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k_f = |v_p|/l_f, k_t = |v_p|/l_t [1/s]; infinite lengths give zero rates."""
    speed = np.abs(np.asarray(speed, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        k_f = np.where(np.isinf(l_f), 0.0, speed / np.asarray(l_f, dtype=float))
        k_t = np.where(np.isinf(l_t), 0.0, speed / np.asarray(l_t, dtype=float))
    if np.any(~np.isfinite(k_f)) or np.any(~np.isfinite(k_t)) or np.any(k_f < 0) or np.any(k_t < 0):
        raise ValueError("exchange lengths l_f, l_t must be positive (inf allowed)")
    return k_f, k_t


def implicit_stage_coefficients(a: float, k_f: np.ndarray, k_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For a stage Ct = rhs_t + a (k_f Cf - k_t Ct): Ct = (rhs_t + a k_f Cf)/(1 + a k_t).

    Substituted in the Cf stage, the exchange becomes  -sink * Cf + carry * rhs_t  with
    sink = k_f/(1 + a k_t) and carry = k_t/(1 + a k_t) (both >= 0).
    """
    denom = 1.0 + a * k_t
    return k_f / denom, k_t / denom


def trapped_from_stage(a: float, rhs_t: np.ndarray, cf: np.ndarray, k_f: np.ndarray, k_t: np.ndarray) -> np.ndarray:
    """Ct of an implicit stage once Cf is known: (rhs_t + a k_f Cf)/(1 + a k_t)."""
    return (rhs_t + a * k_f * cf) / (1.0 + a * k_t)


def exchange_exact(cf: np.ndarray, ct: np.ndarray, k_f, k_t, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact solution of the 0-D exchange over dt: Ct relaxes to k_f/(k_f+k_t) of the total at rate k_f+k_t."""
    cf = np.asarray(cf, dtype=float)
    ct = np.asarray(ct, dtype=float)
    k = np.asarray(k_f + k_t, dtype=float)
    decay = np.exp(-k * dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        growth = np.where(k > 0, -np.expm1(-k * dt) / np.where(k > 0, k, 1.0), dt)  # (1 - e^{-k dt})/k
    total = cf + ct
    return cf * decay + total * k_t * growth, ct * decay + total * k_f * growth


def exchange_backward_euler(cf: np.ndarray, ct: np.ndarray, k_f, k_t, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Backward Euler step of the 0-D exchange (L-stable, positive, conserves Cf + Ct)."""
    total = np.asarray(cf, dtype=float) + np.asarray(ct, dtype=float)
    denom = 1.0 + dt * (k_f + k_t)
    return (cf + dt * k_t * total) / denom, (ct + dt * k_f * total) / denom
