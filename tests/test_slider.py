"""The event-accurate slider against beta(Gamma/mu) of the theory."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics import slider, theory

GRID = np.concatenate([np.linspace(1.01, 1.85, 12), [theory.GAMMA_OVER_MU_REGIME_BOUNDARY + 1e-3],
                       np.linspace(1.9, 10.0, 12)])


@pytest.mark.parametrize("gamma_over_mu", GRID)
def test_slider_agrees_with_beta_to_1e_minus_6(gamma_over_mu: float) -> None:
    measured = slider.measure_beta(gamma_over_mu)
    assert measured == pytest.approx(theory.beta(gamma_over_mu), rel=1e-6)


@pytest.mark.parametrize("gamma_over_mu", [1.3, 1.7, 2.5, 6.0])
def test_response_is_linear_error_scales_with_force_squared(gamma_over_mu: float) -> None:
    # The mean velocity is odd in F/N (F -> -F, v -> -v, t -> t + pi), so beta measured at a
    # finite F/N departs from beta as (F/N)^2: doubling F/N multiplies the error by 4.
    exact = theory.beta(gamma_over_mu)
    forces = np.array([0.5e-2, 1e-2, 2e-2]) * (gamma_over_mu - 1.0)
    errors = np.array([slider.measure_beta(gamma_over_mu, f) - exact for f in forces])
    assert np.all(np.abs(errors) > 1e-9)
    np.testing.assert_allclose(errors[1:] / errors[:-1], 4.0, rtol=0.05)


def test_no_motion_at_and_below_threshold() -> None:
    assert slider.measure_beta(0.8) == 0.0
    assert slider.measure_beta(1.0) == 0.0
    assert slider.mean_sliding_velocity(0.9, 1.0, 1e-3) == 0.0


def test_stop_start_below_and_continuous_sliding_above_the_regime_boundary() -> None:
    q_b = theory.GAMMA_OVER_MU_REGIME_BOUNDARY

    def periodic_phases(q: float) -> list[slider.SliderPhase]:
        phases = slider.slider_phases(q, 1.0, 1e-6, 12 * math.pi)
        return [p for p in phases if p.start > 6 * math.pi]

    below = periodic_phases(q_b - 0.01)
    above = periodic_phases(q_b + 0.01)
    assert any(p.direction == 0 for p in below)
    assert all(p.direction != 0 for p in above)
    # In the stop/start regime a slip lasts the slip duration u of the theory.
    slip = next(p for p in below if p.direction > 0)
    assert slip.end - slip.start == pytest.approx(theory.slip_duration(q_b - 0.01), rel=1e-5)


def test_motion_starts_where_gamma_sin_t_reaches_mu() -> None:
    gamma_, mu = 1.2, 0.6
    phases = slider.slider_phases(gamma_, mu, 0.0, 2 * math.pi)
    assert phases[0].direction == 0
    assert phases[0].end == pytest.approx(math.asin(mu / gamma_), rel=1e-14)


def test_phases_are_contiguous_and_velocity_returns_to_zero() -> None:
    phases = slider.slider_phases(3.0, 1.0, 0.1, 10 * math.pi)
    for before, after in zip(phases, phases[1:]):
        assert after.start == before.end
    slips = [p for p in phases if p.direction != 0]
    assert all(np.sign(p.displacement) == p.direction for p in slips)


def test_only_gamma_over_mu_matters_in_the_consistent_form_unlike_the_printed_eq_1() -> None:
    # Consistent form: v_bar mu/(F/N) is a function of Gamma/mu alone.
    ratio = 0.01
    for gamma_, mu in [(1.2, 0.6), (2.4, 1.2)]:
        v_bar = slider.mean_sliding_velocity(gamma_, mu, ratio * mu)
        assert v_bar / ratio == pytest.approx(theory.beta(2.0), rel=1e-3)
    # The printed Eq. (1), Gamma v' = sin t - mu sgn v + F/N, is the consistent form with Gamma = 1
    # and v scaled by 1/Gamma: its "beta" depends on mu and Gamma separately and its onset is at
    # |sin t| = mu, whatever Gamma.
    printed = [slider.mean_sliding_velocity(1.0, mu, ratio * mu) / gamma_ * mu / (ratio * mu)
               for gamma_, mu in [(1.2, 0.6), (2.4, 1.2)]]
    assert printed[0] > 0 and printed[1] == 0.0


def test_force_must_be_below_friction() -> None:
    with pytest.raises(ValueError, match="force_ratio"):
        slider.slider_phases(2.0, 0.5, 0.6, 1.0)
