"""Hard cases for the transport schemes: cell Peclet up to 1e4, stiff exchange (tau/dt down to 1e-6),
sharp initial fronts, 1e4 steps. The robust schemes (dg0_upwind: M-matrix; p1_fct: M-matrix low-order
step plus limited antidiffusion) must stay positive and bounded by the data; every run closes its mass
balance. p1_galerkin is only required to stay finite and conservative there.
"""
import math

import numpy as np
import pytest

from macro.transport import FinesTransport
from macro.transport_setup import column_transport, depth_of_dofs, strip_rz, uniform_flux

EPS = np.finfo(float).eps


def assert_balance(tr, m0, scale=1.0):
    """Mass balance closes to round-off relative to the largest mass moved (x scale for stiff cases)."""
    ref = max(m0, tr.cumulative_inflow, tr.cumulative_outflow, sum(tr.mass()))
    assert abs(tr.balance_error(m0)) <= 1e3 * EPS * ref * scale * math.sqrt(max(tr.counts["steps"], 1))


@pytest.mark.parametrize("cell_peclet", [1e2, 1e3, 1e4])
@pytest.mark.parametrize("courant", [0.5, 5.0])
@pytest.mark.parametrize("scheme, time_scheme", [("dg0_upwind", None), ("p1_fct", None), ("p1_fct", "tr_bdf2")])
def test_robust_schemes_positive_and_bounded_at_high_cell_peclet(scheme, time_scheme, cell_peclet, courant):
    n, length, v, kf, kt = 100, 1.0, 1.0, 0.5, 2.0
    h = length / n
    _, tr = column_transport(n, length, v, v * h / cell_peclet, scheme, time_scheme=time_scheme, k_f=kf, k_t=kt)
    # sharp initial front: upper half full of free fines at equilibrium with trapped ones
    upper = lambda x: (x[0] > 0.5 * length).astype(float)  # noqa: E731
    tr.set_state(cf=upper, ct=lambda x: kf / kt * upper(x))
    m0 = sum(tr.mass())
    dt = courant * h / v
    for _ in range(round(0.6 / dt)):
        info = tr.step(dt)
        assert info.cf_min >= 0.0 and info.ct_min >= 0.0  # exact zero floor: no negative value at all
        assert info.cf_max <= 1.0 + 1e-13 and info.ct_max <= kf / kt * (1.0 + 1e-13)
    cf = tr.Cf.x.array[np.argsort(tr.V.tabulate_dof_coordinates()[:, 0])]
    assert np.all(np.diff(cf) >= -1e-13)  # monotone front stays monotone (no oscillation)
    assert_balance(tr, m0)


@pytest.mark.parametrize("scheme, time_scheme", [("dg0_upwind", None), ("p1_fct", None), ("p1_fct", "tr_bdf2")])
def test_axisymmetric_rt1_flux_high_peclet_with_tensor_dispersion(scheme, time_scheme):
    # r-z strip on triangles, RT1 flux: the discrete flux is divergence free, so no new extrema appear
    domain = strip_rz(8, 32, 0.25, 1.0, axisymmetric=True, quadrilateral=False)
    tr = FinesTransport(domain, scheme, trapping=True, dispersion=True, transverse_dispersion=True,
                        time_scheme=time_scheme)
    tr.set_coefficients(uniform_flux(domain, 0.4), 0.4, 1.0, delta_L=3e-6, delta_T=1e-6, l_f=2.0, l_t=0.5)
    tr.set_inlet({"inlet": 1.0})
    tr.set_state(cf=lambda x: ((x[1] > 0.4) & (x[1] < 0.6) & (x[0] < 0.1)).astype(float))  # sharp block
    m0 = sum(tr.mass())
    for _ in range(40):
        info = tr.step(0.02)  # Courant ~0.6 on the smallest triangle side
        assert info.cf_min >= 0.0 and info.ct_min >= 0.0 and info.cf_max <= 1.0 + 1e-12
    assert tr.max_cell_peclet() > 1e3
    assert_balance(tr, m0)


@pytest.mark.parametrize("scheme", ["dg0_upwind", "p1_galerkin", "p1_fct"])
def test_stiff_exchange_tau_over_dt_1e_minus_6(scheme):
    # (p1_fct with the tr_bdf2 target is not in this list: it stays positive and conservative, but where the
    # limiter cuts the flux correction the local equilibrium Ct = (k_f/k_t) Cf is off by the cut part)
    # tau_f = tau_t = 1e-8 s, dt = 1e-2 s: local equilibrium Ct = (k_f/k_t) Cf must hold after each step
    n, v, kf, kt, dt = 100, 1.0, 1e8, 1e8, 1e-2
    _, tr = column_transport(n, 1.0, v, 0.01, scheme, k_f=kf, k_t=kt)
    m0 = 0.0
    for _ in range(60):
        info = tr.step(dt)
        assert np.all(np.isfinite(tr.Cf.x.array)) and np.all(np.isfinite(tr.Ct.x.array))
        if scheme != "p1_galerkin":
            assert info.cf_min >= 0.0 and info.ct_min >= 0.0
            assert info.cf_max <= 1 + 1e-12 and info.ct_max <= 1 + 1e-12
    # local equilibrium to O(tau/dt) relative to the O(1) values
    assert np.max(np.abs(tr.Ct.x.array - kf / kt * tr.Cf.x.array)) < 1e-5
    # the front moves at v/R with R = 1 + kf/kt = 2: after 0.6 s the half-concentration point is at 0.3 m
    depth = depth_of_dofs(tr, 1.0)
    order = np.argsort(depth)
    half = np.interp(-0.5, -tr.Cf.x.array[order], depth[order])  # -Cf increases with depth
    assert half == pytest.approx(0.3, abs=0.02)  # 2 cells: dispersion and scheme smear the front symmetrically
    assert_balance(tr, m0, scale=kf * dt)  # TR-BDF2 explicit stages move k dt times the mass


def test_irreversible_stiff_trapping_stays_positive():
    # l_t = inf (k_t = 0), tau_f/dt = 1e-6: every free fine is caught in the first cell, nothing negative
    _, tr = column_transport(50, 1.0, 1.0, 0.0, "dg0_upwind", k_f=1e6, k_t=0.0)
    for _ in range(20):
        info = tr.step(0.05)
        assert info.cf_min >= 0.0 and info.ct_min >= 0.0
    # each cell passes on 1/(1 + k_f h/v) ~ 5e-5 of what enters it: nothing measurable leaves 50 cells
    assert tr.cumulative_outflow <= 1e-100 * tr.cumulative_inflow
    assert_balance(tr, 0.0, scale=1e6 * 0.05)


@pytest.mark.parametrize("scheme, time_scheme", [("dg0_upwind", None), ("p1_galerkin", None), ("p1_fct", None),
                                                 ("p1_fct", "tr_bdf2")])
def test_ten_thousand_steps_no_error_growth(scheme, time_scheme):
    # inflow of concentration 1 for 1e4 steps (100 column volumes): the exact long-time state is uniform
    # Cf = 1, Ct = k_f/k_t, which both schemes reproduce exactly; the error must decay and stay at round-off
    kf, kt = 1.0, 2.0
    _, tr = column_transport(50, 1.0, 1.0, 0.01, scheme, time_scheme=time_scheme, k_f=kf, k_t=kt)
    errors = np.empty(10_000)
    for i in range(errors.size):
        info = tr.step(0.01)
        if scheme != "p1_galerkin":
            assert info.cf_min >= 0.0 and info.ct_min >= 0.0
        errors[i] = max(np.max(np.abs(tr.Cf.x.array - 1.0)), np.max(np.abs(tr.Ct.x.array - kf / kt)))
    assert errors[-1] < 1e-12
    assert errors[-1000:].max() <= errors[5000] + 1e-14  # no growth over the second half
    assert_balance(tr, 0.0)


def test_p1_galerkin_at_high_cell_peclet_oscillates_but_stays_bounded():
    # Galerkin P1 is not monotone at cell Peclet 1e4, but TR-BDF2 is L-stable and the discrete advection
    # operator does not create energy: the wiggles stay O(1) (bounded by the Gibbs-type overshoot) and decay
    _, tr = column_transport(100, 1.0, 1.0, 1e-6, "p1_galerkin", k_f=0.5, k_t=2.0)
    worst = 0.0
    for _ in range(120):
        info = tr.step(0.005)
        worst = max(worst, abs(info.cf_min), info.cf_max)
        assert np.all(np.isfinite(tr.Cf.x.array))
    assert worst < 2.0  # 1.33 seen: the overshoot of the start-up, not a growing mode
    assert max(info.cf_max - 1.0, -info.cf_min) < 0.1 * (worst - 1.0)  # and it decays (7e-4 at the end)
    assert_balance(tr, 0.0)
