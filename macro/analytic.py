"""Closed-form references for fines transport (DESIGN 6).

x is the distance from the inlet along the flow, v the particle (pore) velocity v_p, D the dispersion
coefficient, k_f = 1/tau_f, k_t = 1/tau_t.

* `ogata_banks`: semi-infinite column, concentration prescribed at the inlet (first-type).
* `flux_inlet_semi_infinite`: semi-infinite column, total flux prescribed at the inlet (third-type;
  Lindstrom et al. 1967, van Genuchten & Alves 1982) -- the boundary condition the solver uses.
  Both use erfcx so they stay finite at any Peclet number.
* `mim_column_laplace` / `mim_column`: finite column 0 <= x <= L with the solver's conditions (flux inlet,
  zero dispersive flux at the outlet), free/trapped exchange, zero initial state; Laplace-domain solution
  inverted numerically with mpmath (Talbot or de Hoog).
* `moments_semi_infinite`, `moments_column`: mean and variance of the outlet breakthrough for a Dirac input.
* `exchange_0d`: the 0-D exchange.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import erfc, erfcx


def _xi(x, t, v, D):
    x = np.asarray(x, dtype=float)
    root = 2.0 * np.sqrt(D * t)
    return (x - v * t) / root, (x + v * t) / root


def ogata_banks(x, t: float, v: float, D: float, c0: float = 1.0) -> np.ndarray:
    """C/C0 = 1/2 [erfc((x - vt)/(2 sqrt(Dt))) + exp(vx/D) erfc((x + vt)/(2 sqrt(Dt)))]."""
    if t <= 0:
        return np.zeros_like(np.asarray(x, dtype=float))
    a, b = _xi(x, t, v, D)
    # exp(vx/D) erfc(b) = exp(vx/D - b^2) erfcx(b) and vx/D - b^2 = -a^2
    return c0 * 0.5 * (erfc(a) + np.exp(-a * a) * erfcx(b))


def flux_inlet_semi_infinite(x, t: float, v: float, D: float, c0: float = 1.0) -> np.ndarray:
    """Resident concentration for a step of incoming concentration c0 with a total-flux inlet."""
    if t <= 0:
        return np.zeros_like(np.asarray(x, dtype=float))
    x = np.asarray(x, dtype=float)
    a, b = _xi(x, t, v, D)
    tail = np.sqrt(v * v * t / (math.pi * D)) - 0.5 * (1.0 + v * x / D + v * v * t / D) * erfcx(b)
    return c0 * (0.5 * erfc(a) + np.exp(-a * a) * tail)


def _column_transfer(s, x, L, v, D, k_f, k_t):
    """Laplace transform of the resident Cf at x for a unit Laplace-domain inflow concentration."""
    import mpmath as mp

    g = s * (1 + k_f / (s + k_t)) if k_f else s
    w = mp.sqrt(v * v + 4 * D * g)
    m1 = (v + w) / (2 * D)
    m2 = -2 * g / (v + w)  # = (v - w)/(2D) without cancellation
    ratio = m2 / m1
    decay = mp.exp(-w * L / D)
    B = v / ((v - D * m2) - ratio * (v - D * m1) * decay)
    return B * (mp.exp(m2 * x) - ratio * mp.exp(m2 * L + m1 * (x - L)))


def mim_column_laplace(s, x: float, L: float, v: float, D: float, k_f: float = 0.0, k_t: float = 0.0,
                       pulse: float | None = None):
    """(Cf_hat, Ct_hat)(x, s) for a step of unit inflow concentration at t = 0 (or a pulse of that duration)."""
    import mpmath as mp

    inflow = 1 / s if pulse is None else -mp.expm1(-s * pulse) / s
    cf = _column_transfer(s, x, L, v, D, k_f, k_t) * inflow
    ct = cf * k_f / (s + k_t) if k_f else 0 * cf
    return cf, ct


def mim_column(x: float, times, L: float, v: float, D: float, k_f: float = 0.0, k_t: float = 0.0,
               method: str = "talbot", dps: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Cf(x, t), Ct(x, t) for a unit step inflow into an initially clean finite column (numerical inversion)."""
    import mpmath as mp

    if method not in ("talbot", "dehoog"):
        raise ValueError("method must be 'talbot' or 'dehoog' (Stehfest is too inaccurate here)")
    cf_out, ct_out = [], []
    with mp.workdps(dps):
        for t in np.atleast_1d(times):
            if t <= 0:
                cf_out.append(0.0)
                ct_out.append(0.0)
                continue
            cf_out.append(float(mp.invertlaplace(lambda s: mim_column_laplace(s, x, L, v, D, k_f, k_t)[0],
                                                 float(t), method=method)))
            if k_f:
                ct_out.append(float(mp.invertlaplace(lambda s: mim_column_laplace(s, x, L, v, D, k_f, k_t)[1],
                                                     float(t), method=method)))
            else:
                ct_out.append(0.0)
    return np.array(cf_out), np.array(ct_out)


def moments_semi_infinite(L: float, v: float, D: float, k_f: float = 0.0, k_t: float = 1.0) -> tuple[float, float]:
    """(mean, variance) of the flux breakthrough at distance L for a Dirac input (DESIGN 6):
    mean R L / v with R = 1 + k_f/k_t = 1 + l_t/l_f; variance 2 D L R^2/v^3 + 2 L k_f/(v k_t^2)."""
    R = 1.0 + (k_f / k_t if k_f else 0.0)
    var = 2.0 * D * L * R * R / v ** 3 + (2.0 * L * k_f / (v * k_t * k_t) if k_f else 0.0)
    return R * L / v, var


def moments_column(L: float, v: float, D: float, k_f: float = 0.0, k_t: float = 1.0,
                   dps: int = 40) -> tuple[float, float]:
    """(mean, variance) of the outlet breakthrough of the finite column (solver's boundary conditions)
    from derivatives of its transfer function G(s) = Cf_hat(L, s) at s = 0."""
    import mpmath as mp

    with mp.workdps(dps):
        G = lambda s: _column_transfer(s, L, L, v, D, k_f, k_t)  # noqa: E731
        d1 = mp.diff(G, 0, 1)
        d2 = mp.diff(G, 0, 2)
        g0 = G(0)
        mean = -d1 / g0
        var = d2 / g0 - mean * mean
    return float(mean), float(var)


def exchange_0d(cf0: float, ct0: float, k_f: float, k_t: float, t) -> tuple[np.ndarray, np.ndarray]:
    """Exact 0-D exchange: Ct relaxes to k_f/(k_f + k_t) of the total with rate k_f + k_t."""
    t = np.asarray(t, dtype=float)
    total = cf0 + ct0
    k = k_f + k_t
    ct_eq = total * k_f / k
    ct = ct_eq + (ct0 - ct_eq) * np.exp(-k * t)
    return total - ct, ct
