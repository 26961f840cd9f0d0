"""The continuum spreading model and the friction laws."""
from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from physics import continuum, errors, frictionlaws, measures, theory
from physics.grid import cell_centres

# The demo scene: a = 0.39 mm, f = 28 Hz, S = 90 mm^2, box 40 mm.
AMPLITUDE_M = 0.39e-3
FREQUENCY_HZ = 28.0
SECTION_M2 = 90e-6
BOX_M = 0.04
MU = 0.6
U = float(theory.spreading_coefficient_m_s(MU, AMPLITUDE_M, FREQUENCY_HZ))
TAU = continuum.self_similar_time_s(SECTION_M2, BOX_M, U)


def grid(cells_across_box: int, half_length_m: float = 0.06) -> np.ndarray:
    return cell_centres(half_length_m, int(round(2 * half_length_m / BOX_M * cells_across_box)))


def run_parabola(cells_across_box: int, duration_s: float = 1.0) -> continuum.SpreadingPrediction:
    x = grid(cells_across_box)
    h = measures.parabola_profile(x, BOX_M, SECTION_M2, cell_averages=True)
    return continuum.spread(x, h, np.linspace(0, duration_s, 101), AMPLITUDE_M, FREQUENCY_HZ, MU)


def exact_width(t_s: np.ndarray) -> np.ndarray:
    return (BOX_M**3 + 72 * SECTION_M2 * U * t_s) ** (1 / 3)


# --- initial profiles and measures ----------------------------------------------------------------

def test_initial_profiles_hold_the_section_exactly() -> None:
    x = grid(37)
    dx = x[1] - x[0]
    for h in (continuum.rectangle_profile(x, BOX_M, SECTION_M2),
              continuum.roof_profile(x, BOX_M, SECTION_M2),
              continuum.roof_profile(x, BOX_M, SECTION_M2, top_width_m=0.01, centre_m=0.003),
              measures.parabola_profile(x, BOX_M, SECTION_M2, centre_m=-0.002, cell_averages=True)):
        assert h.sum() * dx == pytest.approx(SECTION_M2, rel=1e-13)
        assert h.min() >= 0
    rectangle = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    assert rectangle.max() == pytest.approx(SECTION_M2 / BOX_M, rel=1e-14)


def test_measured_profile_keeps_the_trapezoid_area() -> None:
    sample_x = np.linspace(-0.025, 0.025, 37)
    sample_h = 2e-3 * (1 - (sample_x / 0.025) ** 2) + 1e-4 * np.sin(300 * sample_x)
    h = continuum.measured_profile(grid(64), sample_x, sample_h)
    dx = grid(64)[1] - grid(64)[0]
    assert h.sum() * dx == pytest.approx(np.trapezoid(np.clip(sample_h, 0, None), sample_x), rel=1e-12)
    with pytest.raises(ValueError, match="increasing"):
        continuum.measured_profile(grid(64), sample_x[::-1], sample_h)


def test_widths_of_the_exact_parabola() -> None:
    x = grid(64)
    widths = np.array([0.03, 0.05, 0.08])
    profiles = measures.parabola_profile(x, widths, np.full(3, SECTION_M2), np.array([0.0, 0.001, -0.002]),
                                         cell_averages=True)
    np.testing.assert_allclose(measures.second_moment_width(x, profiles, cell_averages=True)[0], widths, rtol=2e-4)
    fits = [measures.fit_parabola(x, profile) for profile in profiles]
    fitted_width, apex = np.array([f.width_m for f in fits]), np.array([f.height_m for f in fits])
    np.testing.assert_allclose(fitted_width, widths, rtol=2e-3)
    np.testing.assert_allclose(apex, 1.5 * SECTION_M2 / widths, rtol=2e-3)
    assert np.all(measures.parabola_distance(x, profiles) < 0.01)


# --- the scheme ------------------------------------------------------------------------------------

def test_w3_slope_is_72_s_u_to_1e_minus_3() -> None:
    prediction = run_parabola(64)
    assert prediction.w3_slope_m3_s() == pytest.approx(72 * SECTION_M2 * U, rel=1e-3)
    assert prediction.w3_slope_m3_s() == pytest.approx(
        float(theory.slope_from_mu(MU, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)), rel=1e-3)
    np.testing.assert_allclose(prediction.width_m, exact_width(prediction.t_s), rtol=1e-3)
    np.testing.assert_allclose(prediction.parabola_width_m, exact_width(prediction.t_s), rtol=1e-3)
    np.testing.assert_allclose(prediction.max_height_m, 1.5 * SECTION_M2 / exact_width(prediction.t_s),
                               rtol=5e-3)
    assert not prediction.reached_edge


def test_grid_convergence_is_second_order() -> None:
    errors = []
    for cells in (32, 64, 128):
        prediction = run_parabola(cells, duration_s=0.5)
        errors.append(abs(prediction.width_m[-1] / exact_width(prediction.t_s[-1]) - 1))
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0


def test_mass_is_conserved_to_round_off() -> None:
    x = grid(48)
    h = continuum.roof_profile(x, BOX_M, SECTION_M2, top_width_m=0.01)
    cases: list[tuple[float | frictionlaws.FrictionLaw, continuum.HeightArgument]] = [
        (MU, "max"), (frictionlaws.ExponentialHeightFriction(0.6), "local"),
        (frictionlaws.ExponentialHeightFriction(0.6), "max")]
    for friction, height in cases:
        prediction = continuum.spread(x, h, np.linspace(0, 0.5, 11), AMPLITUDE_M, FREQUENCY_HZ, friction,
                                      height=height)
        np.testing.assert_allclose(prediction.section_m2, SECTION_M2, rtol=1e-13)
        assert prediction.height_m.min() >= 0


def test_a_rectangle_converges_to_the_self_similar_parabola() -> None:
    x = grid(64)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    prediction = continuum.spread(x, h, np.linspace(0, 5 * TAU, 51), AMPLITUDE_M, FREQUENCY_HZ, MU)
    distance = measures.parabola_distance(x, prediction.height_m)
    assert distance[0] > 0.3 and distance[-1] < 0.015
    # rescaled profile h W / S against 2x/W collapses on 3/2 (1 - s^2)
    w = prediction.width_m[-1]
    s = 2 * x / w
    inside = np.abs(s) < 0.8
    np.testing.assert_allclose(prediction.height_m[-1][inside] * w / SECTION_M2, 1.5 * (1 - s[inside] ** 2),
                               atol=0.02)
    # the late-time W^3 line has the slope 72 S U but does not pass through the box's L^3 at t = 0
    # (the second-moment width of the rectangle is sqrt(20/12) L; its own W^3 line misses W(0)^3
    # by only 0.6%: in this width the transient hardly shows)
    late = prediction.t_s >= 2 * TAU
    assert prediction.w3_slope_m3_s(start_s=2 * TAU) == pytest.approx(72 * SECTION_M2 * U, rel=1e-3)
    intercept = np.polyfit(prediction.t_s[late], prediction.width_m[late] ** 3, 1)[1]
    assert intercept / BOX_M**3 > 2.0
    assert prediction.width_m[0] == pytest.approx(math.sqrt(20 / 12) * BOX_M, rel=1e-3)
    assert intercept / prediction.width_m[0] ** 3 == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize(("make", "expected"), [(continuum.rectangle_profile, continuum.RECTANGLE_TRANSIENT_TAU),
                                                (continuum.roof_profile, continuum.ROOF_TRANSIENT_TAU)])
def test_transient_lasts_1_4_tau_for_a_rectangle_and_0_4_tau_for_a_roof(make: Callable[..., np.ndarray],
                                                                         expected: float) -> None:
    # Dimensionless: S = L = 1 and U = 1/72 give tau = 1 (a, f are then unused).
    x = cell_centres(1.0, 512)
    h = make(x, 1.0, 1.0)
    prediction = continuum.spread(x, h, np.linspace(0, 2.5, 501), 1e-3, 10.0,
                                  _ConstantU(1 / 72, 1e-3, 10.0))
    assert continuum.transient_time_s(prediction) == pytest.approx(expected, rel=0.04)


class _ConstantU:
    """A friction law whose U is a given constant (inverting U = a omega beta/(2 mu))."""

    def __init__(self, u_m_s: float, amplitude_m: float, frequency_hz: float) -> None:
        omega = 2 * math.pi * frequency_hz
        gam = float(theory.gamma(amplitude_m, frequency_hz))
        lo, hi = 1e-6, gam * (1 - 1e-12)
        for _ in range(200):  # U(mu) decreases with mu
            mid = 0.5 * (lo + hi)
            if amplitude_m * omega * theory.beta(gam / mid) / (2 * mid) > u_m_s:
                lo = mid
            else:
                hi = mid
        self.mu = 0.5 * (lo + hi)

    def __call__(self, height_m: ArrayLike) -> NDArray[np.float64]:
        return np.full(np.shape(height_m), self.mu)


def test_explicit_limit_blows_up_just_above_and_is_stable_just_below() -> None:
    # A flat layer with 1e-10 noise: the checkerboard mode is multiplied by |1 - 2 dt/dt_max| per step.
    x = cell_centres(0.02, 64)
    rng = np.random.default_rng(7)
    h0 = 2e-3
    h = h0 * (1 + 1e-10 * rng.standard_normal(x.size))
    limit = continuum.stable_time_step_s(x[1] - x[0], U, h.max())
    amplitude = {}
    for factor in (0.98, 1.02):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            prediction = continuum.spread(x, h, [0.0, 1000 * factor * limit * (1 - 1e-12)], AMPLITUDE_M,
                                          FREQUENCY_HZ, MU, stability_control=False,
                                          time_step_s=factor * limit)
        last = prediction.height_m[-1]
        amplitude[factor] = np.inf if not np.all(np.isfinite(last)) else np.abs(last - h0).max() / h0
        assert prediction.blew_up == (factor > 1)
    assert amplitude[0.98] < 1e-9
    assert amplitude[1.02] > 1e-3  # grown from 1e-10 by at least 1e7 (here: to overflow)
    # The rectangle released from the box: 5% above the limit the maximum principle breaks.
    x = grid(64)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    limit = continuum.stable_time_step_s(x[1] - x[0], U, h.max())
    for factor, broken in ((0.95, False), (1.05, True)):
        prediction = continuum.spread(x, h, np.arange(0, 301, 10) * factor * limit * (1 - 1e-12),
                                      AMPLITUDE_M, FREQUENCY_HZ, MU, stability_control=False,
                                      time_step_s=factor * limit)
        assert prediction.blew_up == broken
        assert (prediction.height_m.max() > 1.05 * h.max()) == broken


def test_stability_control_sub_steps_a_time_step_above_the_limit() -> None:
    x = grid(48)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    times = np.linspace(0, 0.3, 4)
    reference = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, MU)
    big_step = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, MU, time_step_s=0.1)
    assert big_step.steps == reference.steps > 3
    np.testing.assert_array_equal(big_step.height_m, reference.height_m)
    assert not reference.blew_up and reference.height_m.max() <= h.max()


def test_no_spreading_when_mu_exceeds_gamma() -> None:
    x = grid(32)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    prediction = continuum.spread(x, h, [0.0, 1.0], AMPLITUDE_M, FREQUENCY_HZ, 1.5)
    np.testing.assert_array_equal(prediction.height_m[-1], h)
    assert prediction.steps == 0


def test_bad_inputs_are_refused() -> None:
    x = grid(32)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    with pytest.raises(ValueError, match="increasing"):
        continuum.spread(x, h, [1.0, 0.5], AMPLITUDE_M, FREQUENCY_HZ, MU)
    with pytest.raises(ValueError, match="time_step_s"):
        continuum.spread(x, h, [0.0, 1.0], AMPLITUDE_M, FREQUENCY_HZ, MU, stability_control=False)
    with pytest.raises(ValueError, match="uniformly"):
        continuum.spread(np.array([0.0, 1.0, 3.0]), np.ones(3), [0.0], AMPLITUDE_M, FREQUENCY_HZ, MU)
    with pytest.raises(ValueError, match="height"):
        continuum.spread(x, h, [0.0], AMPLITUDE_M, FREQUENCY_HZ, MU, height="mean")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="initial_height_m"):
        continuum.spread(x, -h, [0.0], AMPLITUDE_M, FREQUENCY_HZ, MU)


def test_the_step_limit_is_a_physics_error_saying_how_many_steps_and_what_to_change() -> None:
    x = grid(32)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    with pytest.raises(errors.StepLimitError, match=r"needs about [\d,]+ time steps to reach t = 1 s \(it reached "
                       r"[\d.e-]+ s in max_steps = 10\); coarsen the grid .* or raise max_steps") as caught:
        continuum.spread(x, h, [0.0, 1.0], AMPLITUDE_M, FREQUENCY_HZ, MU, max_steps=10)
    assert isinstance(caught.value, errors.PhysicsError) and isinstance(caught.value, ArithmeticError)
    assert caught.value.steps_needed > 10 and caught.value.max_steps == 10


# --- friction laws --------------------------------------------------------------------------------

def test_friction_laws_of_eqs_10_and_11() -> None:
    d = 300e-6
    law = frictionlaws.ExponentialHeightFriction(mu_inf=0.6, grain_diameter_m=d)
    assert law(0.0) == pytest.approx(frictionlaws.MU_0)
    assert law(1.0) == pytest.approx(0.6)
    assert law(7.8 * d) == pytest.approx(0.6 + (0.37 - 0.6) / math.e)
    i = float(theory.inertial_number(AMPLITUDE_M, FREQUENCY_HZ, d))
    eq10 = frictionlaws.InertialHeightFriction.from_driving(AMPLITUDE_M, FREQUENCY_HZ, d)
    assert eq10.inertial_number == pytest.approx(i)
    assert eq10.mu_inf == pytest.approx(0.67 - 0.22 * (i - 1.5) ** 2)
    heights = np.linspace(0, 5e-3, 7)
    zeta = frictionlaws.height_factor(heights / d)
    np.testing.assert_allclose(eq10(heights), 0.37 + (eq10.mu_inf - 0.37) * zeta)  # Eq. (10)
    np.testing.assert_allclose(eq10(heights), frictionlaws.height_friction(heights, eq10.mu_inf,
                                                                           grain_diameter_m=d))  # Eq. (9)
    assert frictionlaws.deep_layer_friction(1.5) == pytest.approx(0.67)
    assert isinstance(law, frictionlaws.FrictionLaw)
    assert frictionlaws.ConstantFriction(0.5)(heights).tolist() == [0.5] * 7


def test_a_flat_friction_law_gives_the_constant_mu_result() -> None:
    x = grid(32)
    h = continuum.rectangle_profile(x, BOX_M, SECTION_M2)
    times = np.linspace(0, 0.5, 6)
    constant = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, MU)
    flat = frictionlaws.ExponentialHeightFriction(mu_inf=MU, mu_0=MU)
    for height in ("max", "local"):
        same = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, flat, height=height)
        np.testing.assert_allclose(same.width_m, constant.width_m, rtol=1e-12)


def test_thin_layers_slip_more_with_eq_9() -> None:
    # mu(H) < mu_inf, so the layer spreads faster; with mu(H) the local W^3 slope follows
    # 72 S U(mu(H(t))) adiabatically once the shape is parabolic.
    x = grid(48, half_length_m=0.08)
    h = measures.parabola_profile(x, BOX_M, SECTION_M2, cell_averages=True)
    law = frictionlaws.ExponentialHeightFriction(mu_inf=MU)
    times = np.linspace(0, 1.0, 201)
    with_law = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, law, height="max")
    local = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, law, height="local")
    constant = continuum.spread(x, h, times, AMPLITUDE_M, FREQUENCY_HZ, MU)
    assert with_law.width_m[-1] > constant.width_m[-1]
    assert local.width_m[-1] > with_law.width_m[-1]  # the thin edges slip even more
    rate = np.gradient(with_law.width_m**3, times)
    mu_h = law(with_law.max_height_m)
    adiabatic = theory.slope_from_mu(mu_h, SECTION_M2, FREQUENCY_HZ, AMPLITUDE_M)
    np.testing.assert_allclose(rate[20:-20], adiabatic[20:-20], rtol=0.03)
