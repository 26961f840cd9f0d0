"""beta(Gamma/mu), Eq. (8) and its inverse, against independent references."""
from __future__ import annotations

import math
import warnings
from fractions import Fraction
from math import factorial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from physics import theory

Q_B = theory.GAMMA_OVER_MU_REGIME_BOUNDARY
LD = np.longdouble
PI_LD = LD("3.14159265358979323846264338327950288")

# The demo scene: Fig. 2 of the paper.
AMPLITUDE_M = 0.39e-3
FREQUENCY_HZ = 28.0
SECTION_M2 = 90e-6


def _slip_function_ld(u: LD) -> LD:
    """g(u) = (u - sin u)/(1 - cos u) in extended precision, Taylor series below u = 1."""
    if u < 1:
        y = u * u
        num = LD(0)
        den = LD(0)
        for k in range(16, -1, -1):
            num = num * y + LD((-1) ** k) / LD(factorial(2 * k + 3))
            den = den * y + LD((-1) ** k) / LD(factorial(2 * k + 2))
        return u * num / den
    return (u - np.sin(u)) / (1 - np.cos(u))


def beta_reference(q: float) -> float:
    """beta by bisection on the divided phi equation in long double (an independent route)."""
    qq = LD(q)
    if qq <= 1:
        return 0.0
    if qq > np.sqrt(1 + PI_LD * PI_LD / 4):
        return float(PI_LD / 2 * np.sqrt(1 - PI_LD * PI_LD / (4 * qq * qq)))
    x = np.sqrt((qq - 1) * (qq + 1))
    lo, hi = LD(0), min(3 * x, PI_LD)
    for _ in range(90):
        mid = (lo + hi) / 2
        if _slip_function_ld(mid) < x:
            lo = mid
        else:
            hi = mid
    u = (lo + hi) / 2
    return float(u * u / (2 * PI_LD * qq))


def _threshold_series(n: int) -> list[Fraction]:
    """Exact reversion of X = y G(y)^2, G = (u - sin u)/(u (1 - cos u)), y = u^2: y = sum c_k X^k."""
    def mul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
        return [sum((a[i] * b[k - i] for i in range(k + 1)), Fraction(0)) for k in range(len(a))]

    def reciprocal(a: list[Fraction]) -> list[Fraction]:
        b = [1 / a[0]] + [Fraction(0)] * (len(a) - 1)
        for k in range(1, len(a)):
            b[k] = -sum((a[j] * b[k - j] for j in range(1, k + 1)), Fraction(0)) / a[0]
        return b

    num = [Fraction((-1) ** k, factorial(2 * k + 3)) for k in range(n + 1)]
    den = [Fraction((-1) ** k, factorial(2 * k + 2)) for k in range(n + 1)]
    g_over_u = mul(num, reciprocal(den))
    inv_g2 = reciprocal(mul(g_over_u, g_over_u))
    y = [Fraction(0)] * (n + 1)  # y = X / G(y)^2, solved order by order
    for order in range(1, n + 1):
        total = [Fraction(0)] * (n + 1)
        power = [Fraction(1)] + [Fraction(0)] * n
        for k in range(order):
            total = [t + inv_g2[k] * p for t, p in zip(total, power)]
            power = mul(power, y)
        y[order] = total[order - 1]
    return y[1:]


def test_threshold_series_coefficients_are_the_exact_reversion() -> None:
    exact = _threshold_series(len(theory._THRESHOLD_SERIES))
    assert exact[0] == 9 and exact[1] == Fraction(-27, 5)
    np.testing.assert_allclose(theory._THRESHOLD_SERIES, [float(c) for c in exact], rtol=1e-15)


def _hard_grid() -> np.ndarray:
    series_edge = math.sqrt(1.0 + theory._SERIES_X_MAX)
    special = [1 + 1e-15, 1 + 1e-12, 1 + 1e-9, 1 + 1e-6, Q_B - 1e-9, Q_B, Q_B + 1e-9,
               np.nextafter(Q_B, 0), np.nextafter(Q_B, 3), series_edge, np.nextafter(series_edge, 0),
               np.nextafter(series_edge, 3), 1e3, 1e8]
    return np.concatenate([special, 1 + np.logspace(-14, 1, 300), np.linspace(1.0005, 1.9, 400)])


def test_beta_matches_extended_precision_reference_to_1e_minus_11() -> None:
    q = _hard_grid()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values = theory.beta(q)
    reference = np.array([beta_reference(x) for x in q])
    np.testing.assert_allclose(values, reference, rtol=1e-11, atol=0)


def test_beta_is_zero_at_and_below_threshold_and_handles_edges() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values = theory.beta(np.array([-1.0, 0.0, 0.5, 1.0, np.nan, np.inf]))
    assert values[:4].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert np.isnan(values[4])
    assert values[5] == pytest.approx(math.pi / 2, rel=1e-15)
    assert isinstance(theory.beta(1.5), float)
    assert theory.beta(np.ones((2, 3)) * 1.5).shape == (2, 3)


def test_asymptote_near_threshold() -> None:
    # beta = (9/pi)(1 - mu/Gamma) (1 + O(1 - mu/Gamma)); the correction is linear in 1 - mu/Gamma.
    epsilon = np.logspace(-10, -3, 8)
    q = 1.0 / (1.0 - epsilon)
    ratio = theory.beta(q) / (9.0 / math.pi * epsilon)
    np.testing.assert_allclose(ratio, 1.0, rtol=3 * epsilon.max())
    correction = (ratio - 1.0) / epsilon
    np.testing.assert_allclose(correction[-4:], correction[-1], rtol=0.05)


def test_regimes_meet_continuously_at_the_boundary_with_a_kink() -> None:
    below, at, above = theory.beta(np.array([Q_B - 1e-9, Q_B, Q_B + 1e-9]))
    assert at == pytest.approx(math.pi / 2 / Q_B, rel=1e-14)
    assert below < at < above
    left = theory.beta_derivative(Q_B)
    right = theory.beta_derivative(np.nextafter(Q_B, 3))
    assert abs(left - right) > 0.1 * right


def test_beta_derivative_matches_finite_differences() -> None:
    q = np.concatenate([np.linspace(1.001, Q_B - 1e-3, 200), np.linspace(Q_B + 1e-3, 20, 200)])
    h = 1e-6
    numeric = (theory.beta(q + h) - theory.beta(q - h)) / (2 * h)
    np.testing.assert_allclose(theory.beta_derivative(q), numeric, rtol=1e-6)
    assert theory.beta_derivative(1 + 1e-12) == pytest.approx(9 / math.pi, rel=1e-9)
    assert theory.beta_derivative(0.5) == 0.0


def test_gamma_and_inertial_number_of_the_demo_scene() -> None:
    omega = 2 * math.pi * FREQUENCY_HZ
    assert theory.gamma(AMPLITUDE_M, FREQUENCY_HZ) == pytest.approx(AMPLITUDE_M * omega**2 / 9.81)
    assert theory.gamma(AMPLITUDE_M, FREQUENCY_HZ) == pytest.approx(1.2305, abs=1e-4)
    assert theory.inertial_number(AMPLITUDE_M, FREQUENCY_HZ, 300e-6) == pytest.approx(
        AMPLITUDE_M * omega / math.sqrt(9.81 * 300e-6))
    assert theory.gamma(1e-3, 10.0, g=1.0) == pytest.approx(1e-3 * (20 * math.pi) ** 2)


def test_slope_is_72_s_u() -> None:
    mu = np.array([0.3, 0.6, 1.0])
    u = theory.spreading_coefficient_m_s(mu, AMPLITUDE_M, FREQUENCY_HZ)
    slope = theory.slope_from_mu(mu, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
    np.testing.assert_allclose(slope, 72 * SECTION_M2 * u, rtol=1e-14)
    assert slope[2] > 0
    assert theory.slope_from_mu(1.3, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M) == 0.0


def test_round_trip_from_1e_minus_3_gamma_to_threshold() -> None:
    gam = theory.gamma(AMPLITUDE_M, FREQUENCY_HZ)
    fraction = np.concatenate([np.logspace(-3, 0, 3000)[:-1], 1 - np.logspace(-9, -1, 300),
                               [1 - 1e-9, Q_B**-1, np.nextafter(Q_B**-1, 0), np.nextafter(Q_B**-1, 1)]])
    mu = gam * fraction
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        slope = theory.slope_from_mu(mu, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
        back = theory.mu_from_slope(slope, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
    np.testing.assert_allclose(back, mu, rtol=1e-9)
    assert np.all(slope > 0)


def test_mu_from_slope_is_nan_without_spreading() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bad = np.array([0.0, -1e-5, np.inf, -np.inf, np.nan])
        assert np.all(np.isnan(theory.mu_from_slope(bad, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)))
        assert np.all(np.isnan(theory.dmu_dslope(bad, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)))
    # vectorized over every argument
    mu = theory.mu_from_slope(np.array([[1e-4], [2e-4]]), np.array([90e-6, 80e-6]), FREQUENCY_HZ,
                              np.array([0.39e-3, 0.35e-3]))
    assert mu.shape == (2, 2)


def test_dmu_dslope_matches_finite_differences_and_the_threshold_limit() -> None:
    gam = theory.gamma(AMPLITUDE_M, FREQUENCY_HZ)
    mu = gam * np.concatenate([np.logspace(-3, -0.01, 300)])
    slope = theory.slope_from_mu(mu, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
    h = slope * 1e-6
    numeric = (theory.mu_from_slope(slope + h, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
               - theory.mu_from_slope(slope - h, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)) / (2 * h)
    sens = theory.dmu_dslope(slope, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
    np.testing.assert_allclose(sens, numeric, rtol=1e-5)
    assert np.all(sens < 0)
    # At threshold d(q beta)/dq = 9/pi, so dmu/dslope -> -Gamma / (9/pi * 18 g S/(pi f)).
    scale = 18 * 9.81 * SECTION_M2 / (math.pi * FREQUENCY_HZ)
    tiny = theory.dmu_dslope(1e-12 * scale, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
    assert tiny == pytest.approx(-gam / (9 / math.pi * scale), rel=1e-9)


@settings(max_examples=300, deadline=None)
@given(fraction=st.floats(min_value=1e-3, max_value=1 - 1e-9),
       amplitude_m=st.floats(min_value=1e-5, max_value=2e-3),
       frequency_hz=st.floats(min_value=5.0, max_value=100.0),
       section_m2=st.floats(min_value=1e-6, max_value=1e-3))
def test_property_round_trip(fraction: float, amplitude_m: float, frequency_hz: float,
                             section_m2: float) -> None:
    mu = fraction * theory.gamma(amplitude_m, frequency_hz)
    slope = theory.slope_from_mu(mu, section_m2, frequency_hz, amplitude_m)
    assert slope > 0
    assert theory.mu_from_slope(slope, section_m2, frequency_hz, amplitude_m) == pytest.approx(mu, rel=1e-9)


@settings(max_examples=300, deadline=None)
@given(q=st.floats(min_value=1.0, max_value=1e6, exclude_min=True),
       factor=st.floats(min_value=1e-12, max_value=1.0))
def test_property_gamma_over_mu_times_beta_increases_strictly(q: float, factor: float) -> None:
    q2 = q * (1.0 + factor)
    if q2 == q:
        return
    p1, p2 = q * theory.beta(q), q2 * theory.beta(q2)
    assert p2 > p1
    assert theory.beta(q2) >= theory.beta(q)


def test_plot_beta_writes_a_png(tmp_path) -> None:
    from postprocess.figures.beta import plot_beta
    path = plot_beta(tmp_path / "fig" / "beta.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
