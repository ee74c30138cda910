"""Step inflow into a clean column (Ogata-Banks family): convergence in h and dt at the expected orders.

The solver prescribes the total flux at the inlet, so the exact reference is the third-type (flux-inlet)
semi-infinite solution of Lindstrom et al. (1967) / van Genuchten & Alves (1982), macro.analytic.
The column (L = 1 m, v = 1 m/s, D = 0.01 m^2/s) is compared at t = 0.5 s, when the front is in the middle:
the outlet condition acts upstream only as exp(-v (L - x)/D) <= exp(-50), so the semi-infinite solution is
the exact solution of the finite column to round-off.
"""
import numpy as np
import pytest

from macro import analytic
from macro.transport_setup import column_transport, depth_of_dofs

L, V, D, T = 1.0, 1.0, 0.01, 0.5
BALANCE_TOL = 1e-12  # relative to the inflow: round-off accumulated over a few hundred steps (seen ~1e-14)


def max_error(n_cells: int, scheme: str, dt: float, time_scheme: str | None = None) -> float:
    _, tr = column_transport(n_cells, L, V, D, scheme, time_scheme=time_scheme)
    n_steps = round(T / dt)
    for _ in range(n_steps):
        info = tr.step(T / n_steps)
        if scheme != "p1_galerkin":  # the robust schemes: no negative value, no overshoot
            assert info.cf_min >= 0.0 and info.cf_max <= 1.0 + 1e-13
    assert abs(tr.balance_error(0.0)) <= BALANCE_TOL * tr.cumulative_inflow
    exact = analytic.flux_inlet_semi_infinite(depth_of_dofs(tr, L), T, V, D)
    return float(np.max(np.abs(tr.Cf.x.array - exact)))


def rates(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def test_dg0_upwind_first_order_in_h():
    # dt = h (Courant 1): leading error = numerical diffusion (v h/2 + v^2 dt/2) ~ h; the first-order rate is
    # approached from below while that diffusion is not yet small against D (0.79, 0.87, 0.93 observed).
    errors = [max_error(n, "dg0_upwind", 1.0 / n) for n in (100, 200, 400, 800)]
    r = rates(errors)
    assert np.all(np.diff(r) > 0) and 0.88 < r[-1] < 1.1, r


def test_p1_fct_backward_euler_first_order_bounded():
    # backward Euler limits the FCT scheme to first order in dt; at dt = h/4 the rate is ~0.97 (observed)
    errors = []
    for n in (50, 100, 200, 400):
        _, tr = column_transport(n, L, V, D, "p1_fct", time_scheme="backward_euler")
        for _ in range(round(T * 4 * n)):
            info = tr.step(0.25 / n)
            assert info.cf_min >= 0.0 and info.cf_max <= 1.0 + 1e-13
        assert abs(tr.balance_error(0.0)) <= BALANCE_TOL * tr.cumulative_inflow
        exact = analytic.flux_inlet_semi_infinite(depth_of_dofs(tr, L), T, V, D)
        errors.append(np.max(np.abs(tr.Cf.x.array - exact)))
    r = rates(errors)
    assert np.all(np.abs(r - 1.0) < 0.1), r


def test_p1_fct_tr_bdf2_high_resolution_bounded():
    # FCT towards the TR-BDF2 Galerkin target: bounded and positive, and close to the target's accuracy.
    # The limiter clips the target at the flat top and toe of the front (the local bounds of the low-order
    # solution are tight there), so the rate falls from ~2 to ~1.6 on these meshes (2.08, 1.90, 1.61 seen).
    errors = [max_error(n, "p1_fct", 0.5 / n, "tr_bdf2") for n in (50, 100, 200, 400)]
    r = rates(errors)
    assert np.all(r > 1.4), r
    # the point of the target: far more accurate than the backward Euler FCT at the same h and dt
    assert errors[-1] < 0.1 * max_error(400, "p1_fct", 0.5 / 400, "backward_euler"), errors


@pytest.mark.parametrize("time_scheme", ["tr_bdf2", "crank_nicolson"])
def test_p1_galerkin_second_order_in_h(time_scheme):
    # cell Peclet 2 .. 0.25 and dt = h/2: both errors O(h^2)
    errors = [max_error(n, "p1_galerkin", 0.5 / n, time_scheme) for n in (50, 100, 200, 400)]
    r = rates(errors)
    assert np.all(np.abs(r - 2.0) < 0.15), r


@pytest.mark.parametrize("time_scheme, dts, order", [
    ("backward_euler", (0.01, 0.005, 0.0025), 1.0),
    ("tr_bdf2", (0.01, 0.005, 0.0025), 2.0),
    # Crank-Nicolson is left out on purpose: it is not L-stable, the step inflow excites stiff dispersive
    # modes (dt D/h^2 up to 2.6e2 here) that it barely damps, and its error at these dt is dominated by
    # them (2e-2 at dt = 0.005 vs 2e-4 for TR-BDF2); its second order shows with dt ~ h (test above).
])
def test_order_in_dt(time_scheme, dts, order):
    # fine P1 mesh (h = 1/1600, spatial error ~1e-6) so the time error dominates
    errors = [max_error(1600, "p1_galerkin", dt, time_scheme) for dt in dts]
    r = rates(errors)
    assert abs(r[-1] - order) < 0.15 * order, r
