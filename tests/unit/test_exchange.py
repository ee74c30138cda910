"""0-D free/trapped exchange integrators (macro.exchange) against the exact relaxation (macro.analytic)."""
import numpy as np
import pytest

from macro import analytic, exchange


def test_exact_matches_closed_form_and_handles_zero_rates():
    rng = np.random.default_rng(1)
    cf, ct = rng.random(50), rng.random(50)
    kf, kt = 10.0 ** rng.uniform(-3, 3, 50), 10.0 ** rng.uniform(-3, 3, 50)
    for dt in (1e-4, 0.3, 50.0):
        num = exchange.exchange_exact(cf, ct, kf, kt, dt)
        ref = [np.array(v) for v in zip(*(analytic.exchange_0d(a, b, f, t, dt) for a, b, f, t in zip(cf, ct, kf, kt)))]
        # both are closed forms written differently: agreement to a few ulps of O(1) values
        assert np.allclose(num[0], ref[0], rtol=1e-12, atol=1e-14)
        assert np.allclose(num[1], ref[1], rtol=1e-12, atol=1e-14)
    # l_f = inf and l_t = inf give zero rates: nothing moves
    kf0, kt0 = exchange.exchange_rates(np.ones(3), np.full(3, np.inf), np.full(3, np.inf))
    assert np.all(kf0 == 0) and np.all(kt0 == 0)
    same = exchange.exchange_exact(cf[:3], ct[:3], kf0, kt0, 7.0)
    assert np.array_equal(same[0], cf[:3]) and np.array_equal(same[1], ct[:3])


def test_rates_from_lengths_and_bad_lengths():
    kf, kt = exchange.exchange_rates(np.array([2.0, 2.0]), np.array([4.0, np.inf]), np.array([0.5, 0.5]))
    assert np.allclose(kf, [0.5, 0.0]) and np.allclose(kt, [4.0, 4.0])
    with pytest.raises(ValueError):
        exchange.exchange_rates(np.ones(1), np.array([-1.0]), np.array([1.0]))
    with pytest.raises(ValueError):
        exchange.exchange_rates(np.ones(1), np.array([1.0]), np.array([0.0]))


@pytest.mark.parametrize("integrator", [exchange.exchange_backward_euler, exchange.exchange_exact])
def test_positive_and_conservative_for_any_tau_and_dt(integrator):
    rng = np.random.default_rng(2)
    n = 2000
    cf, ct = rng.random(n) * 10.0 ** rng.uniform(-12, 0, n), rng.random(n)
    kf, kt = 10.0 ** rng.uniform(-8, 8, n), 10.0 ** rng.uniform(-8, 8, n)
    for dt in (1e-8, 1e-2, 1e6):
        a, b = integrator(cf, ct, kf, kt, dt)
        assert np.all(a >= 0) and np.all(b >= 0)
        # conservation to round-off of the summed value
        assert np.all(np.abs((a + b) - (cf + ct)) <= 4 * np.finfo(float).eps * (cf + ct))


def test_backward_euler_first_order_for_dt_below_tau():
    cf0, ct0, kf, kt, T = 1.0, 0.2, 3.0, 1.0, 1.0
    ref = analytic.exchange_0d(cf0, ct0, kf, kt, T)
    errors = []
    for n in (20, 40, 80, 160):  # dt << tau = 1/(kf+kt) = 0.25
        cf, ct = cf0, ct0
        for _ in range(n):
            cf, ct = exchange.exchange_backward_euler(cf, ct, kf, kt, T / n)
        errors.append(abs(ct - ref[1]))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - 1.0) < 0.1), rates  # first order (BE), asymptotic regime


def test_backward_euler_reaches_equilibrium_for_dt_far_above_tau():
    cf0, ct0, kf, kt = 1.0, 0.0, 2.0e6, 1.0e6  # tau ~ 3e-7
    dt = 1.0  # dt/tau ~ 3e6
    cf, ct = exchange.exchange_backward_euler(cf0, ct0, kf, kt, dt)
    ref_cf, ref_ct = analytic.exchange_0d(cf0, ct0, kf, kt, dt)
    # BE equilibrium error is (1/(1 + dt k)) * initial departure: 1/(3e6) of the O(1) departure
    assert abs(ct - ref_ct) < 1e-6 and abs(cf - ref_cf) < 1e-6


def test_stage_elimination_equals_coupled_backward_euler():
    rng = np.random.default_rng(3)
    cf0, ct0 = rng.random(10), rng.random(10)
    kf, kt = 10.0 ** rng.uniform(-3, 3, 10), 10.0 ** rng.uniform(-3, 3, 10)
    dt = 0.7
    sink, carry = exchange.implicit_stage_coefficients(dt, kf, kt)
    cf = (cf0 + dt * carry * ct0) / (1.0 + dt * sink)  # the Cf stage without transport
    ct = exchange.trapped_from_stage(dt, ct0, cf, kf, kt)
    ref = exchange.exchange_backward_euler(cf0, ct0, kf, kt, dt)
    assert np.allclose(cf, ref[0], rtol=1e-13) and np.allclose(ct, ref[1], rtol=1e-13)
