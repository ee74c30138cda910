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
