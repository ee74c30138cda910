"""The closed forms themselves: PDE, boundary conditions and consistency between independent forms."""
import numpy as np
import pytest

from macro import analytic


def residual(fn, x, t, v, D, h=1e-4):
    """dC/dt + v dC/dx - D d2C/dx2 by central differences (relative to O(1) values)."""
    c_t = (fn(x, t + h, v, D) - fn(x, t - h, v, D)) / (2 * h)
    c_x = (fn(x + h, t, v, D) - fn(x - h, t, v, D)) / (2 * h)
    c_xx = (fn(x + h, t, v, D) - 2 * fn(x, t, v, D) + fn(x - h, t, v, D)) / h ** 2
    return c_t + v * c_x - D * c_xx


@pytest.mark.parametrize("fn", [analytic.ogata_banks, analytic.flux_inlet_semi_infinite])
def test_closed_forms_solve_the_equation(fn):
    x = np.linspace(0.05, 1.0, 40)
    # central differences with h = 1e-4 on fronts of width ~0.1: truncation ~ (h/0.1)^2 * O(10) ~ 1e-5
    assert np.max(np.abs(residual(fn, x, 0.4, 1.0, 0.01))) < 1e-4


def test_boundary_conditions():
    v, D, t, h = 1.0, 0.01, 0.3, 1e-6
    assert analytic.ogata_banks(np.array([0.0]), t, v, D)[0] == pytest.approx(1.0, abs=1e-12)
    c0, c1 = analytic.flux_inlet_semi_infinite(np.array([0.0, h]), t, v, D)
    # total flux v C - D dC/dx = v at the inlet (first-order one-sided difference, error ~ D h C'' ~ 1e-7)
    assert v * c0 - D * (c1 - c0) / h == pytest.approx(v, abs=1e-6)


def test_finite_at_huge_peclet():
    x = np.linspace(0.0, 2.0, 101)
    for fn in (analytic.ogata_banks, analytic.flux_inlet_semi_infinite):
        c = fn(x, 1.0, 1.0, 1e-9)  # Peclet 1e9: exp(vx/D) alone would overflow
        assert np.all(np.isfinite(c)) and np.all(c >= -1e-12) and np.all(c <= 1 + 1e-12)
        assert c[x < 0.9].min() > 0.999 and c[x > 1.1].max() < 1e-12


@pytest.mark.parametrize("method", ["talbot", "dehoog"])
def test_laplace_inversion_matches_closed_form(method):
    # long column (L = 3) sampled at x = 0.5: the outlet is invisible, so the inverted finite-column
    # solution without exchange must equal the semi-infinite flux-inlet closed form
    times = [0.3, 0.5, 0.8]
    cf, ct = analytic.mim_column(0.5, times, 3.0, 1.0, 0.01, method=method)
    ref = [analytic.flux_inlet_semi_infinite(np.array([0.5]), t, 1.0, 0.01)[0] for t in times]
    assert np.allclose(cf, ref, atol=1e-10) and np.all(ct == 0)


def test_moments_finite_column_vs_semi_infinite():
    v, D, L, kf, kt = 1.0, 0.01, 1.0, 1.0, 2.0
    mean, var = analytic.moments_column(L, v, D, kf, kt)
    m_inf, v_inf = analytic.moments_semi_infinite(L, v, D, kf, kt)
    assert mean == pytest.approx(1.5, rel=1e-12) and m_inf == pytest.approx(1.5, rel=1e-15)  # R L/v, R = 1 + kf/kt
    # closed vessel vs open: the variances differ by O(D/(vL))^2 of the dispersive part (1e-4 here)
    assert var == pytest.approx(v_inf, rel=2e-3)
    # no exchange: known closed-vessel variance (L/v)^2 (2/Pe - 2/Pe^2 (1 - exp(-Pe)))
    pe = v * L / D
    assert analytic.moments_column(L, v, D)[1] == pytest.approx(2 / pe - 2 / pe ** 2 * (1 - np.exp(-pe)), rel=1e-10)


def test_exchange_0d_limits():
    cf, ct = analytic.exchange_0d(1.0, 0.0, 3.0, 1.0, np.array([0.0, 100.0]))
    assert cf[0] == 1.0 and ct[0] == 0.0 and ct[1] == pytest.approx(0.75) and cf[1] == pytest.approx(0.25)
