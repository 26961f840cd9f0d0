"""physics.tribometer (mu from a drift, the slider's linear range, per-period statistics, the transient) and
physics.clumps (clump geometry, union volumes, r/D): pure functions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics import clumps, slider, theory
from physics.errors import DomainError
from physics.tribometer import (blocked_mean, dmu_ddrift, drift_change, drift_from_mu, mu_from_drift, period_means,
                                slider_nonlinearity, transient_end_period)

A, F = 0.39e-3, 28.0
GAMMA = float(theory.gamma(A, F))


@pytest.mark.parametrize("mu", [0.2, 0.42, 0.57, 0.8, 1.0, 1.2])
@pytest.mark.parametrize("tilt", [0.01, 0.05, 0.1])
def test_mu_from_drift_inverts_the_linear_drift(mu, tilt):
    v = float(drift_from_mu(mu, A, F, tilt))
    assert v > 0
    assert float(mu_from_drift(v, A, F, tilt)) == pytest.approx(mu, rel=1e-9)
    h = 1e-7 * v
    numeric = (float(mu_from_drift(v + h, A, F, tilt)) - float(mu_from_drift(v - h, A, F, tilt))) / (2 * h)
    assert float(dmu_ddrift(v, A, F, tilt)) == pytest.approx(numeric, rel=1e-5)


def test_the_drift_is_the_paper_s_slider_at_linear_order():
    """v = a w beta(Gamma/mu) s/mu, the drift the exact slider approaches as s -> 0."""
    mu, tilt = 0.57, 0.002
    exact = slider.mean_sliding_velocity(GAMMA, mu, tilt) * A * 2 * math.pi * F
    assert float(drift_from_mu(mu, A, F, tilt)) == pytest.approx(exact, rel=2e-3)
    assert float(drift_from_mu(GAMMA * 1.01, A, F, 0.05)) == 0.0  # Gamma <= mu: no drift
    assert math.isnan(float(mu_from_drift(0.0, A, F, 0.05))) and math.isnan(float(mu_from_drift(-1e-3, A, F, 0.05)))
    with pytest.raises(DomainError, match="tilt"):
        mu_from_drift(1e-3, A, F, 0.0)


@pytest.mark.parametrize("ratio, low, high", [(0.07, -0.005, -0.001), (0.14, -0.016, -0.008), (0.24, -0.045, -0.025),
                                              (0.45, -0.11, -0.07)])
def test_the_slider_falls_below_its_linear_drift_as_the_tilt_grows(ratio, low, high):
    """notes/tribometer.md: 0.3% at s/mu = 0.07, 0.5-1% at 0.1-0.14, 2-3% at 0.18-0.24, 9% at 0.45."""
    assert low < slider_nonlinearity(GAMMA, 0.55, 0.55 * ratio) < high
    with pytest.raises(DomainError):
        slider_nonlinearity(GAMMA, 0.55, 0.6)


def test_period_means_cover_whole_periods_only():
    t = (np.arange(32 * 5 + 7) + 0.5) / 32  # 5 whole periods and a part, period 1
    v = np.where(t % 1 < 0.5, 1.0, 3.0)
    means = period_means(t, v, 1.0)
    assert means.tolist() == [2.0] * 5


def test_blocked_mean_of_independent_periods_matches_the_naive_error():
    rng = np.random.default_rng(1)
    errors = [blocked_mean(rng.normal(5.0, 1.0, 40)) for _ in range(400)]
    means = np.array([e.mean for e in errors])
    assert float(np.std(means)) == pytest.approx(1 / math.sqrt(40), rel=0.1)
    assert float(np.sqrt(np.mean([e.stderr_naive ** 2 for e in errors]))) == pytest.approx(1 / math.sqrt(40), rel=0.05)
    assert float(np.sqrt(np.mean([e.stderr ** 2 for e in errors]))) == pytest.approx(1 / math.sqrt(40), rel=0.15)
    assert blocked_mean([1.0]).n == 1 and math.isnan(blocked_mean([1.0]).stderr)


def test_the_transient_ends_where_the_height_settles_within_the_tolerance():
    periods = np.arange(40)
    height = 0.90e-3 * (1 + 0.07 * np.exp(-periods / 4.0))  # compacts 7% with a 4-period time
    start = transient_end_period(height)
    assert start == int(math.ceil(4.0 * math.log(0.07 / 0.02)))  # where 7% e^(-k/4) falls to 2%
    assert transient_end_period(np.full(40, 1e-3)) == 2  # the release periods are always cut
    assert transient_end_period(1e-3 * (1 + 0.1 * np.linspace(1, 0, 40))) is None or \
        transient_end_period(1e-3 * (1 + 0.1 * np.linspace(1, 0, 40))) > 25  # still compacting: late or never


def test_drift_change_tells_a_constant_drift_from_a_slowing_one():
    rng = np.random.default_rng(2)
    steady = drift_change(rng.normal(6.0, 1.0, 36))
    assert steady.sigmas < 3
    slowing = drift_change(np.linspace(8.0, 4.0, 36) + rng.normal(0.0, 0.3, 36))
    assert slowing.difference == pytest.approx(-2.7, abs=0.2) and slowing.sigmas > 5  # thirds: 7.3 and 4.7


def test_clump_geometry_centres_one_radius_apart_on_their_centroid():
    for n in (2, 3, 4):
        centres = clumps.clump_centres(n)
        assert np.allclose(centres.mean(axis=0), 0.0)
        gaps = [np.linalg.norm(a - b) for i, a in enumerate(centres) for b in centres[i + 1:]]
        assert np.allclose(gaps, clumps.CENTRE_DISTANCE_RADII)
    with pytest.raises(DomainError):
        clumps.clump_centres(5)


def test_union_volumes_exact_for_two_and_integrated_for_three_and_four():
    assert clumps.union_volume(2) == pytest.approx(9 * math.pi / 4)  # two balls less their lens at d = r
    assert clumps._grid_union_volume(clumps.clump_centres(2)) == pytest.approx(9 * math.pi / 4, rel=2e-5)
    rng = np.random.default_rng(3)
    for n in (3, 4):
        centres = clumps.clump_centres(n)
        low, high = centres.min(axis=0) - 1, centres.max(axis=0) + 1
        points = low + (high - low) * rng.random((400_000, 3))
        inside = (((points[:, None, :] - centres[None]) ** 2).sum(axis=2) <= 1).any(axis=1)
        monte_carlo = float(np.prod(high - low) * inside.mean())
        assert clumps.union_volume(n) == pytest.approx(monte_carlo, rel=0.005)
        assert 4 * math.pi / 3 < clumps.union_volume(n) < n * 4 * math.pi / 3


def test_a_clump_has_the_volume_of_its_grain():
    """r/D = 0.4200 (2), 0.3831 (3), 0.3606 (4): the union's volume is pi D^3/6 (notes/tribometer.md)."""
    for n, expected in ((1, 0.5), (2, 0.4200), (3, 0.3831), (4, 0.3606)):
        ratio = clumps.sphere_radius_over_diameter(n)
        assert ratio == pytest.approx(expected, abs=2e-4)
        assert clumps.union_volume(n) * ratio ** 3 == pytest.approx(math.pi / 6)
    assert float(clumps.volume_equivalent_radius(4 / 3 * math.pi * 2.0 ** 3)) == pytest.approx(2.0)


def test_a_stress_ratio_below_one_reads_a_larger_mu_eff():
    """Eq. (8) assumes sigma_xx = sigma_zz: K times the push spreads as P(Gamma/mu_eff) = K P(Gamma/mu)."""
    from physics.tribometer import droplet_mu_with_stress_ratio, stress_ratio_between
    assert droplet_mu_with_stress_ratio(0.57, GAMMA, 1.0) == pytest.approx(0.57, rel=1e-9)
    for k in (0.4, 0.5, 0.8):
        mu_eff = droplet_mu_with_stress_ratio(0.57, GAMMA, k)
        assert 0.57 < mu_eff < GAMMA
        slope_ratio = float(theory.slope_from_mu(mu_eff, 1e-5, F, A) / theory.slope_from_mu(0.57, 1e-5, F, A))
        assert slope_ratio == pytest.approx(k, rel=1e-9)  # the spreading rate is K times the isotropic layer's
        assert stress_ratio_between(mu_eff, 0.57, GAMMA) == pytest.approx(k, rel=1e-9)
    assert math.isnan(stress_ratio_between(0.67, GAMMA * 1.1, GAMMA))
