"""The W^3 line's error bars and curvature test against Monte Carlo on series with known noise.

Each test draws many series ``y = b t + noise`` of 45 points (the demo's fitted frames, 4 per
period) and compares the scatter of the fitted slopes with the root-mean-square of the reported
errors. The sample standard deviation of ``M`` slopes is uncertain by about ``1/sqrt(2 M)`` (8% for
M = 80), so the tolerances are ratios with that margin, not coin flips.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics.errors import DomainError
from physics.linefit import (MIN_BLOCKS, LineFit, block_length_for, fit_line, slope_change,
                             window_slopes)

N_POINTS = 45
T = np.arange(N_POINTS) * (1.0 / 112.0)  # 4 frames per period at 28 Hz
TRIALS = 80
RESAMPLES = 300


def _ar1(rng: np.random.Generator, n: int, rho: float) -> np.ndarray:
    e = np.empty(n)
    e[0] = rng.standard_normal()
    for i in range(1, n):
        e[i] = rho * e[i - 1] + math.sqrt(1 - rho * rho) * rng.standard_normal()
    return e


def _integrated(rng: np.random.Generator, n: int, rho: float) -> np.ndarray:
    """A random walk whose steps are AR(1): what W^3 - line looks like in the DEM."""
    return np.concatenate([[0.0], np.cumsum(_ar1(rng, n - 1, rho))])


def _monte_carlo(make_noise, seed: int, **fit) -> tuple[float, float, list[LineFit]]:
    rng = np.random.default_rng(seed)
    fits = [fit_line(T, 2.0 * T + make_noise(rng), resamples=RESAMPLES, seed=k, min_block=4, **fit)
            for k in range(TRIALS)]
    slopes = np.array([f.slope for f in fits])
    bars = np.array([f.slope_stderr for f in fits])
    return float(np.std(slopes, ddof=1)), float(np.sqrt(np.mean(bars**2))), fits


def test_an_exact_line_has_its_slope_and_no_error() -> None:
    line = fit_line(T, 3.0 * T + 1.0)
    assert line.slope == pytest.approx(3.0)
    assert line.intercept == pytest.approx(1.0)
    assert line.r2 == pytest.approx(1.0)
    assert line.slope_stderr < 1e-9


@pytest.mark.parametrize("rho", [0.0, 0.3, 0.6])
def test_integrated_noise_is_covered_where_least_squares_is_5_to_10_times_too_small(rho: float) -> None:
    """The DEM case: residuals that wander like a random walk (increments AR(1) with rho)."""
    sd, bar, fits = _monte_carlo(lambda rng: 0.01 * _integrated(rng, N_POINTS, rho), seed=7, noise="integrated")
    assert 0.8 < bar / sd < 1.35
    ols = float(np.sqrt(np.mean([f.slope_stderr_ols**2 for f in fits])))
    assert ols / sd < 0.2  # what a least-squares (or residual) error would have claimed
    assert all(f.stderr_source in ("bootstrap", "windows", "ar1") for f in fits)


def test_white_noise_gives_the_least_squares_error() -> None:
    sd, bar, fits = _monte_carlo(lambda rng: 0.01 * rng.standard_normal(N_POINTS), seed=8)
    assert [f.noise for f in fits].count("stationary") >= 0.85 * TRIALS
    median = float(np.median([f.slope_stderr for f in fits]))
    assert 0.85 < median / sd < 1.25


@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_stationary_ar1_residuals_are_covered(rho: float) -> None:
    """Measurement-like noise with memory: never too small (conservative where the two models look alike)."""
    sd, bar, _ = _monte_carlo(lambda rng: 0.01 * _ar1(rng, N_POINTS, rho), seed=9)
    assert bar / sd > 0.85


def test_the_blocks_follow_the_autocorrelation_and_leave_enough_blocks() -> None:
    rng = np.random.default_rng(1)
    assert block_length_for(rng.standard_normal(200)) <= 2
    assert block_length_for(_ar1(rng, 200, 0.9)) > 5
    assert block_length_for(_ar1(rng, 200, 0.9)) <= 200 // MIN_BLOCKS
    assert block_length_for(rng.standard_normal(200), min_block=4) == 4  # one vibration period at least


def test_window_slopes_of_a_line_are_its_slope() -> None:
    slopes, centres = window_slopes(T, 5.0 * T, 4)
    np.testing.assert_allclose(slopes, 5.0)
    assert np.all(np.diff(centres) > 0)


def test_an_unknown_noise_model_is_refused() -> None:
    with pytest.raises(DomainError, match="noise = 'pink' is not allowed"):
        fit_line(T, T, noise="pink")


def _curved(change: float, scale: float, seed: int) -> np.ndarray:
    """A W^3 series whose slope changes by ``change`` (relative) across the series, plus DEM-like noise."""
    rng = np.random.default_rng(seed)
    span = T[-1] - T[0]
    slope = 1.0 + change * ((T - T[0]) / span - 0.5)  # d y/dt, linear in t
    y = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(T))])
    return y + scale * _integrated(rng, N_POINTS, 0.2)


def test_a_straight_line_is_rarely_called_curved() -> None:
    flagged = sum(abs(slope_change(T, _curved(0.0, 0.002, k), resamples=RESAMPLES, seed=k, min_block=4).sigmas)
                  > 2 for k in range(TRIALS))
    assert flagged <= 0.12 * TRIALS


def test_a_slope_that_changes_by_17_percent_is_seen_though_r2_passes() -> None:
    """The case the old R^2 >= 0.9 check let through."""
    flagged = 0
    for k in range(40):
        # the thirds' centres are 2/3 of the span apart: (1 + c/3)/(1 - c/3) = 0.83 for a 17% drop
        y = _curved(-3 * 0.17 / 1.83, 0.0005, k)
        line = fit_line(T, y, resamples=RESAMPLES, seed=k, min_block=4, noise="integrated")
        assert line.r2 > 0.99
        assert 0.02 < line.slope_stderr / line.slope < 0.07  # bars like the demo's (3-6% of the slope)
        change = slope_change(T, y, resamples=RESAMPLES, seed=k, min_block=4)
        assert change.difference / change.slope_first == pytest.approx(-0.17, abs=0.04)
        flagged += change.sigmas < -2
    assert flagged >= 36


def test_the_slope_change_is_exact_without_noise() -> None:
    y = _curved(0.3, 0.0, 0)
    change = slope_change(T, y)
    span = T[-1] - T[0]
    third = N_POINTS // 3
    expected_first = 1.0 + 0.3 * ((T[:third].mean() - T[0]) / span - 0.5)
    expected_last = 1.0 + 0.3 * ((T[-third:].mean() - T[0]) / span - 0.5)
    assert change.slope_first == pytest.approx(expected_first, rel=1e-6)
    assert change.slope_last == pytest.approx(expected_last, rel=1e-6)


def test_the_error_of_a_median_over_frames_is_the_scatter_of_its_windows_medians():
    """window_median_stderr: for independent frames it is about the median's own error, sqrt(pi/2) sd/sqrt(n)
    (checked over 400 series of 40 frames, within 15%); with too few frames per window it is NaN."""
    from physics.linefit import window_median_stderr
    rng = np.random.default_rng(7)
    series = rng.standard_normal((400, 40))
    errors = np.array([window_median_stderr(s) for s in series])
    medians = np.median(series, axis=1)
    assert np.sqrt(np.mean(errors**2)) == pytest.approx(np.std(medians), rel=0.15)
    assert math.isnan(window_median_stderr(np.arange(8.0))) and window_median_stderr(np.ones(20)) == 0.0
