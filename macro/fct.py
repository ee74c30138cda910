"""Zalesak limiter of flux-corrected transport on a sparse coupling pattern (numba kernel for p1_fct)."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def limited_correction(cl, c0, dt, m, rows, cols, starts, fm, fd, out):
    """out_i = dt/m_i sum_j alpha_ij f_ij with f_ij = fm_ij (rate_i - rate_j) + fd_ij (cl_i - cl_j),
    rate = (cl - c0)/dt, prelimited (no flux down the gradient) and limited so that cl + out stays within
    the local extrema of cl over each dof and its neighbours. rows sorted; starts[i] = first entry of row i."""
    n = cl.size
    nnz = rows.size
    f = np.empty(nnz)
    p_plus = np.zeros(n)
    p_minus = np.zeros(n)
    q_plus = np.zeros(n)
    q_minus = np.zeros(n)
    for i in range(n):
        end = starts[i + 1] if i + 1 < n else nnz
        hi = cl[i]
        lo = cl[i]
        for k in range(starts[i], end):
            j = cols[k]
            fk = fm[k] * ((cl[i] - c0[i]) - (cl[j] - c0[j])) / dt + fd[k] * (cl[i] - cl[j])
            if fk * (cl[j] - cl[i]) > 0.0:
                fk = 0.0
            f[k] = fk
            if fk > 0.0:
                p_plus[i] += fk
            else:
                p_minus[i] += fk
            if cl[j] > hi:
                hi = cl[j]
            if cl[j] < lo:
                lo = cl[j]
        q_plus[i] = m[i] * (hi - cl[i]) / dt
        q_minus[i] = m[i] * (lo - cl[i]) / dt
    r_plus = np.ones(n)
    r_minus = np.ones(n)
    for i in range(n):
        if p_plus[i] > 0.0:
            r_plus[i] = min(1.0, q_plus[i] / p_plus[i])
        if p_minus[i] < 0.0:
            r_minus[i] = min(1.0, q_minus[i] / p_minus[i])
    for i in range(n):
        out[i] = 0.0
    for k in range(nnz):
        i = rows[k]
        j = cols[k]
        if f[k] > 0.0:
            alpha = min(r_plus[i], r_minus[j])
        else:
            alpha = min(r_minus[i], r_plus[j])
        out[i] += alpha * f[k]
    for i in range(n):
        out[i] *= dt / m[i]


@njit(cache=True)
def limited_fluxes(u_low, u_old, delta_high, w, dt, m, local, exch, ct_low, ct_old, rows, cols, starts, fm, fd,
                   fa, fat, corrected, gamma):
    """Flux correction towards a high-order target (p1_fct with TR-BDF2).

    M_L (u_high - u_low) = sum_j f_ij + local_i with the antisymmetric fluxes
    f_ij = m_ij (dH_i - dH_j) + dt d_ij (uL_i - uL_j) + dt (a_ij w_j - a_ji w_i), dH = u_high - u_n,
    w = u_low - (stage-averaged high-order state). The local terms are accepted with a factor gamma_i in
    [0, 1] that keeps u within the local bounds of u_low (and Ct = ct_low - gamma exch/m >= 0), then the
    fluxes are limited with Zalesak's limiter against the remaining room. Writes corrected and gamma.
    Bounds: extrema of the low-order solution over each dof and its neighbours (Cf: no new extrema, so no
    ripples), the low-order and old Ct at the dof (Ct); both are non-negative, so is the result. u_old is
    kept in the signature for bounds that include it (they allow ripples; not used)."""
    n = u_low.size
    nnz = rows.size
    hi = u_low.copy()
    lo = u_low.copy()
    for i in range(n):
        end = starts[i + 1] if i + 1 < n else nnz
        for k in range(starts[i], end):
            j = cols[k]
            hi[i] = max(hi[i], u_low[j])
            lo[i] = min(lo[i], u_low[j])
    u1 = np.empty(n)
    for i in range(n):
        s = local[i] / m[i]
        g = 1.0
        if s > 0.0:
            g = min(g, (hi[i] - u_low[i]) / s)
        elif s < 0.0:
            g = min(g, (lo[i] - u_low[i]) / s)
        if exch[i] > 0.0:  # Ct decreases by g exch/m: not below min(ct_low, ct_old)
            g = min(g, (ct_low[i] - min(ct_low[i], ct_old[i])) * m[i] / exch[i])
        elif exch[i] < 0.0:  # Ct increases: not above max(ct_low, ct_old)
            g = min(g, (max(ct_low[i], ct_old[i]) - ct_low[i]) * m[i] / (-exch[i]))
        g = max(g, 0.0)
        gamma[i] = g
        u1[i] = u_low[i] + g * s
    f = np.empty(nnz)
    p_plus = np.zeros(n)
    p_minus = np.zeros(n)
    for k in range(nnz):
        i = rows[k]
        j = cols[k]
        fk = fm[k] * (delta_high[i] - delta_high[j]) + dt * fd[k] * (u_low[i] - u_low[j]) \
            + dt * (fa[k] * w[j] - fat[k] * w[i])
        if fk * (u_low[j] - u_low[i]) > 0.0:  # prelimiting: no flux down the gradient of u_low
            fk = 0.0
        f[k] = fk
        if fk > 0.0:
            p_plus[i] += fk
        else:
            p_minus[i] += fk
    r_plus = np.ones(n)
    r_minus = np.ones(n)
    for i in range(n):
        if p_plus[i] > 0.0:
            r_plus[i] = max(0.0, min(1.0, m[i] * (hi[i] - u1[i]) / p_plus[i]))
        if p_minus[i] < 0.0:
            r_minus[i] = max(0.0, min(1.0, m[i] * (lo[i] - u1[i]) / p_minus[i]))
    for i in range(n):
        corrected[i] = 0.0
    for k in range(nnz):
        i = rows[k]
        j = cols[k]
        if f[k] > 0.0:
            alpha = min(r_plus[i], r_minus[j])
        else:
            alpha = min(r_minus[i], r_plus[j])
        corrected[i] += alpha * f[k]
    for i in range(n):
        corrected[i] = u1[i] + corrected[i] / m[i]
