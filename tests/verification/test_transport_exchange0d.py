"""0-D exchange inside the transport solver: a column kept spatially uniform.

With a uniform state, uniform flow and the inlet fed with the exact 0-D free concentration Cf(t), the exact
solution of the PDE system is the 0-D relaxation Ct -> k_f/(k_f + k_t) (Cf + Ct) at rate k_f + k_t
(macro.analytic.exchange_0d): the test isolates the time integration of the exchange, for dt far below
and far above tau = 1/(k_f + k_t).
"""
import numpy as np
import pytest

from macro import analytic
from macro.transport_setup import column_transport

CF0, CT0 = 1.0, 0.0


def run(scheme, time_scheme, kf, kt, t_end, n_steps, inlet=None):
    if inlet is None:
        inlet = lambda t: float(analytic.exchange_0d(CF0, CT0, kf, kt, t)[0])  # noqa: E731
    _, tr = column_transport(10, 1.0, 1.0, 0.01, scheme, time_scheme=time_scheme, k_f=kf, k_t=kt, inlet=inlet)
    tr.set_state(cf=CF0, ct=CT0)
    m0 = sum(tr.mass())
    for _ in range(n_steps):
        info = tr.step(t_end / n_steps)
    # mass closes to round-off: per step, eps-level relative to the larger of the mass and the amount the
    # explicit stage rates move (k dt times the mass; they cancel between Cf and Ct in exact arithmetic)
    stiffness = 1.0 + (kf + kt) * t_end / n_steps
    assert abs(tr.balance_error(m0)) <= 1e-14 * m0 * n_steps * stiffness
    ref_cf, ref_ct = analytic.exchange_0d(CF0, CT0, kf, kt, t_end)
    err = max(np.max(np.abs(tr.Cf.x.array - ref_cf)), np.max(np.abs(tr.Ct.x.array - ref_ct)))
    return err, info


@pytest.mark.parametrize("scheme, time_scheme, order", [
    ("dg0_upwind", "backward_euler", 1.0),
    ("p1_galerkin", "tr_bdf2", 2.0),
    ("dg0_upwind", "tr_bdf2", 2.0),
])
def test_dt_below_tau_converges_at_scheme_order(scheme, time_scheme, order):
    kf, kt = 3.0, 1.0  # tau = 0.25 s; dt = 0.05 .. 0.0125 s
    errors = [run(scheme, time_scheme, kf, kt, 1.0, n)[0] for n in (20, 40, 80)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - order) < 0.15 * order), (errors, rates)


@pytest.mark.parametrize("scheme, time_scheme", [("dg0_upwind", "backward_euler"), ("p1_galerkin", "tr_bdf2"),
                                                 ("p1_galerkin", "backward_euler")])
def test_dt_far_above_tau_lands_on_equilibrium(scheme, time_scheme):
    kf, kt = 2.0e6, 1.0e6  # tau = 3.3e-7 s, dt = 0.1 s: tau/dt = 3e-6
    # The exact inlet Cf(t) falls to its equilibrium within a few tau; sampling it at the explicit stage
    # (t = 0) would inject a spurious O(1) inflow, so the inlet is fed the equilibrium value, which differs
    # from the exact one only during ~tau: an inflow error of ~ v tau / h ~ 3e-6 of a cell's content.
    equilibrium_cf = (CF0 + CT0) * kt / (kf + kt)
    err, info = run(scheme, time_scheme, kf, kt, 0.2, 2, inlet=equilibrium_cf)
    # an L-stable step leaves O(tau/dt) of the initial O(1) departure from equilibrium
    assert err < 1e-5
    assert info.cf_min >= 0.0 and info.ct_min >= 0.0
