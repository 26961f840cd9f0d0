"""The phase-resolved Coulomb slider (physics.periodic_slider): exact interpolants, and the same mean velocity as the
constant-force slider of physics.slider where both apply."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics.errors import DomainError
from physics.periodic_slider import PeriodicForce, periodic_mean_velocity
from physics.slider import mean_sliding_velocity
from physics.theory import beta


def test_the_interpolant_and_its_antiderivatives_are_exact_for_a_trigonometric_polynomial():
    phases = 2 * math.pi * np.arange(24) / 24
    offset = 0.2
    f = lambda p: 0.3 + 0.5 * np.cos(p - offset) - 0.2 * np.sin(3 * (p - offset))  # noqa: E731
    force = PeriodicForce(f(phases + offset), offset=offset)
    grid = np.linspace(-1.0, 9.0, 101)
    assert np.allclose(force(grid), f(grid), atol=1e-13)
    # derivatives of the antiderivatives give the function back
    h = 1e-5
    assert np.allclose((force.integral(grid + h) - force.integral(grid - h)) / (2 * h), f(grid), atol=1e-8)
    assert np.allclose((force.double_integral(grid + h) - force.double_integral(grid - h)) / (2 * h),
                       force.integral(grid), atol=1e-8)
    assert PeriodicForce(f(phases + offset), harmonics=1, offset=offset)(0.7) == pytest.approx(
        0.3 + 0.5 * math.cos(0.7 - offset), abs=1e-12)


@pytest.mark.parametrize("gamma_, mu, force", [(1.23, 0.373, 0.03), (1.23, 0.373, -0.05), (1.23, 0.67, 0.03),
                                               (1.23, 0.9, 0.05), (2.5, 0.4, 0.02), (1.05, 0.9, 0.01)])
def test_a_constant_force_gives_physics_sliders_mean_velocity(gamma_, mu, force):
    """Continuous sliding (Gamma/mu > 1.86) and stop-start motion (below) alike."""
    assert periodic_mean_velocity(gamma_, mu, force) == pytest.approx(mean_sliding_velocity(gamma_, mu, force),
                                                                       abs=2e-7)


def test_a_phase_independent_sampled_force_is_the_constant_one_and_the_response_is_odd():
    gamma_, mu = 1.23, 0.37
    sampled = periodic_mean_velocity(gamma_, mu, np.full(24, 0.025), np.ones(24))
    assert sampled == pytest.approx(periodic_mean_velocity(gamma_, mu, 0.025), abs=1e-9)
    assert periodic_mean_velocity(gamma_, mu, -0.025) == pytest.approx(-sampled, abs=2e-7)
    # linear response: v = beta(Gamma/mu)/mu F/N at small F/N
    assert sampled == pytest.approx(float(beta(gamma_ / mu)) / mu * 0.025, rel=0.01)


def test_a_force_that_changes_sign_every_half_period_moves_the_block_nowhere():
    """Mirror symmetry: with f(phi + pi) = -f(phi) (odd harmonics only) the motion mirrored (v -> -v) half a period
    later is the same motion, so the mean velocity is 0, though the force is never zero on average over a slip."""
    gamma_, mu = 1.23, 0.37
    phases = 2 * math.pi * np.arange(24) / 24
    assert periodic_mean_velocity(gamma_, mu, 0.05 * np.cos(phases - 0.3)) == pytest.approx(0.0, abs=1e-7)
    assert periodic_mean_velocity(gamma_, mu, 0.05 * np.cos(phases - 0.3) + 0.02 * np.sin(3 * phases)) == \
        pytest.approx(0.0, abs=1e-7)
    # an even harmonic breaks the symmetry
    assert abs(periodic_mean_velocity(gamma_, mu, 0.05 * np.cos(2 * phases - 0.3))) > 1e-4


def test_a_block_that_friction_holds_never_moves():
    assert periodic_mean_velocity(0.5, 0.6, 0.05) == 0.0


@pytest.mark.parametrize("bad", [dict(gamma_=0.0, mu=0.3, force=0.0), dict(gamma_=1.0, mu=math.nan, force=0.0),
                                 dict(gamma_=1.0, mu=0.3, force=0.0, normal=[1.0, -0.5, 1.0, 1.0])])
def test_bad_inputs_are_refused(bad):
    with pytest.raises(DomainError):
        periodic_mean_velocity(**bad)
