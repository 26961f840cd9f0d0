"""The W^3 line: least squares, an error of its slope that a replicate would confirm, and its curvature. Pure.

Successive frames of one run are not independent, and the way they are not matters. In the DEM the
residuals of ``W^3(t)`` about its line are *integrated* noise: the increments ``W^3(t_{i+1}) - W^3(t_i)``
are nearly uncorrelated beyond a vibration period, so the residuals wander like a random walk (their
lag-1 autocorrelation is 0.8-0.98 in the smoke and demo scenes). A bootstrap or a least-squares error
built on those residuals treats a random walk as stationary noise and is too small whatever its block
length (the demo's bars were 2-5 times smaller than the scatter of independent windows). Measured
profiles can instead carry white measurement noise, for which errors built on increments are far too
large. The increments tell the two apart: stationary residuals make them anti-correlated (lag-1
autocorrelation -1/2 for white noise), integrated noise does not. So (``noise`` in the result; a
caller that knows its noise names it, :func:`fit_line`):

* ``stationary`` (lag-1 autocorrelation of the increments below :data:`OVERDIFFERENCED`): the
  least-squares error, inflated for AR(1) residuals by ``sqrt((1 + rho)/(1 - rho))`` (``rho`` the
  residuals' lag-1 autocorrelation, corrected for its small-sample bias): ``slope_stderr_ar1``;
* ``integrated`` (otherwise), the largest of that and two resampling errors, both consistent for
  integrated noise:

  - ``slope_stderr_bootstrap``: a moving-block bootstrap of the *increments* about the line: blocks
    of increments are drawn, summed back into a series and refitted. The block length is taken from
    the increments' lag-1 autocorrelation (the AR(1) rule, :func:`block_length_for`), never shorter
    than ``min_block`` points (one vibration period, so that the sloshing of the layer within a
    period stays inside a block) and never longer than ``n / MIN_BLOCKS``, so that there are at least
    :data:`MIN_BLOCKS` blocks;
  - ``slope_stderr_windows``: the scatter of the slopes of :data:`WINDOWS` independent
    (non-overlapping) windows, ``sd / sqrt(K)``: the batch-means error, which also sees correlations
    longer than any block.

Checked by Monte Carlo on known AR(1) series (residuals and increments) in tests/test_linefit.py and
on seed replicates of the real binary in tests/test_replicates.py.

The curvature test (:func:`slope_change`) compares the slopes of the first and last thirds of the
series. Its error comes from the same increment bootstrap, on increments about a parabola (so that
the curvature under test does not inflate the noise it is compared with).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.errors import DomainError

__all__ = ["weighted_least_squares", "BOOTSTRAP_RESAMPLES", "BOOTSTRAP_SEED", "MIN_BLOCKS", "NOISE_MODELS", "OVERDIFFERENCED", "WINDOWS",
           "LineFit", "SlopeChange",
           "block_length_for", "fit_line", "slope_change", "window_median_stderr", "window_slopes"]

FloatArray = NDArray[np.float64]

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 15485863
#: The increment bootstrap uses at least this many blocks.
MIN_BLOCKS = 8
#: Independent windows whose slope scatter gives ``slope_stderr_windows``.
WINDOWS = 4
#: Fewest points per window (fewer points give no window error).
MIN_WINDOW_POINTS = 3
#: Increments whose lag-1 autocorrelation is below this come from stationary residuals (white noise: -1/2).
OVERDIFFERENCED = -0.25
#: Resampled values held at once (resamples x points), to bound the memory of a long series.
_MAX_RESAMPLED_VALUES = 20_000_000


@dataclass(frozen=True)
class LineFit:
    """``y = slope * t + intercept`` with R^2 and three standard errors of the slope (units of y/t).

    ``block_length`` is the bootstrap's block (points), ``n_windows`` the independent windows.
    """

    slope: float
    intercept: float
    r2: float
    slope_stderr_ols: float
    slope_stderr_ar1: float
    slope_stderr_bootstrap: float
    slope_stderr_windows: float
    noise: str
    block_length: int
    n_windows: int
    n_points: int

    def _candidates(self) -> dict[str, float]:
        named = {"ols": self.slope_stderr_ols, "ar1": self.slope_stderr_ar1}
        if self.noise == "integrated":
            named.update(bootstrap=self.slope_stderr_bootstrap, windows=self.slope_stderr_windows)
        return {k: v for k, v in named.items() if math.isfinite(v)}

    @property
    def slope_stderr(self) -> float:
        """The reported error: the largest of the errors that the noise model admits (module docstring)."""
        candidates = self._candidates()
        return max(candidates.values()) if candidates else math.nan

    @property
    def stderr_source(self) -> str:
        """Which error :attr:`slope_stderr` is: ``ols``, ``ar1``, ``bootstrap`` or ``windows`` (``""`` if none)."""
        candidates = self._candidates()
        return max(candidates, key=candidates.__getitem__) if candidates else ""

    @classmethod
    def empty(cls, n_points: int = 0) -> "LineFit":
        """The fit of too few points: every number NaN."""
        nan = math.nan
        return cls(nan, nan, nan, nan, nan, nan, nan, "", 0, 0, n_points)


def _ols(t: FloatArray, y: FloatArray) -> tuple[float, float, float, float]:
    """slope, intercept, R^2 and the least-squares standard error of the slope."""
    n = t.size
    if n < 2:
        return math.nan, math.nan, math.nan, math.nan
    tm, ym = t.mean(), y.mean()
    stt = float(((t - tm) ** 2).sum())
    if stt == 0:
        return math.nan, math.nan, math.nan, math.nan
    slope = float(((t - tm) * (y - ym)).sum() / stt)
    intercept = float(ym - slope * tm)
    residual = y - (slope * t + intercept)
    syy = float(((y - ym) ** 2).sum())
    r2 = 1.0 - float((residual**2).sum()) / syy if syy > 0 else math.nan
    se = math.sqrt(float((residual**2).sum()) / (n - 2) / stt) if n > 2 else math.nan
    return slope, intercept, r2, se


def _lag1(series: FloatArray) -> float:
    """Lag-1 autocorrelation of a series about its mean (0 for a constant series)."""
    e = series - series.mean()
    denominator = float((e * e).sum())
    return float((e[1:] * e[:-1]).sum() / denominator) if denominator > 0 and e.size > 2 else 0.0


def block_length_for(series: ArrayLike, min_block: int = 1, min_blocks: int = MIN_BLOCKS) -> int:
    """Moving-block length (points) for a stationary series, e.g. increments about a line.

    From the lag-1 autocorrelation ``rho`` (clipped to [0, 0.95]), the AR(1) rule
    ``L = (3m/2)^(1/3) (2 rho / (1 - rho^2))^(2/3)`` (``m`` points), at least ``min_block`` and at
    most ``m // min_blocks`` (at least 1), so that there are ``min_blocks`` blocks.
    """
    e = np.asarray(series, dtype=float)
    m = e.size
    longest = max(1, m // max(1, min_blocks))
    if m < 3:
        return 1
    rho = min(max(_lag1(e), 0.0), 0.95)
    length = (1.5 * m) ** (1 / 3) * (2 * rho / (1 - rho * rho)) ** (2 / 3) if rho > 0 else 1.0
    return int(min(max(min_block, math.ceil(length), 1), longest))


def _resampled_increments(increments: FloatArray, block_length: int, resamples: int,
                          rng: np.random.Generator) -> FloatArray:
    """``resamples`` series of ``len(increments)`` increments drawn as moving blocks (rows)."""
    m = increments.size
    n_blocks = math.ceil(m / block_length)
    starts = rng.integers(0, m - block_length + 1, size=(resamples, n_blocks))
    index = (starts[:, :, None] + np.arange(block_length)[None, None, :]).reshape(resamples, -1)[:, :m]
    return increments[index]


def _rebuilt(t: FloatArray, trend: FloatArray, increments: FloatArray) -> FloatArray:
    """Series that follow ``trend`` (at the points ``t``) plus the cumulated ``increments`` (rows)."""
    cumulated = np.concatenate([np.zeros((increments.shape[0], 1)), np.cumsum(increments, axis=1)], axis=1)
    return trend[None, :] + cumulated


def _slopes(t: FloatArray, series: FloatArray) -> FloatArray:
    """Least-squares slope of every row of ``series`` against ``t``."""
    centred = t - t.mean()
    return (series * centred).sum(axis=1) / float((centred * centred).sum())


def window_slopes(t_s: ArrayLike, y: ArrayLike, n_windows: int) -> tuple[FloatArray, FloatArray]:
    """Least-squares slopes of ``n_windows`` consecutive, non-overlapping windows of (nearly) equal size.

    Returns the slopes (units of y/t) and the windows' mean times (units of t); NaN for a window of
    fewer than :data:`MIN_WINDOW_POINTS` points.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    slopes, centres = [], []
    for part in np.array_split(np.arange(t.size), n_windows):
        slope = _ols(t[part], v[part])[0] if part.size >= MIN_WINDOW_POINTS else math.nan
        slopes.append(slope)
        centres.append(float(t[part].mean()) if part.size else math.nan)
    return np.array(slopes, dtype=float), np.array(centres, dtype=float)


def window_median_stderr(values: ArrayLike, n_windows: int = WINDOWS) -> float:
    """The error of the median of a per-frame measure over correlated frames: the scatter of the medians of
    ``n_windows`` consecutive, non-overlapping windows over ``sqrt(n_windows)`` (batch means, as
    ``slope_stderr_windows``). NaN values are left out; NaN when a window has fewer than
    :data:`MIN_WINDOW_POINTS` finite values.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    parts = np.array_split(v, n_windows)
    if n_windows < 2 or any(part.size < MIN_WINDOW_POINTS for part in parts):
        return math.nan
    medians = np.array([np.median(part) for part in parts])
    return float(medians.std(ddof=1) / math.sqrt(n_windows))


NOISE_MODELS = ("auto", "integrated", "stationary")


def fit_line(t_s: ArrayLike, y: ArrayLike, block_length: int | None = None, resamples: int = BOOTSTRAP_RESAMPLES,
             seed: int = BOOTSTRAP_SEED, min_block: int = 1, windows: int = WINDOWS, noise: str = "auto") -> LineFit:
    """Least-squares line with honest errors of its slope (see the module docstring).

    Parameters
    ----------
    t_s, y : array_like
        Times (s) and values (any unit), in time order.
    block_length : int, optional
        Increments per bootstrap block; from :func:`block_length_for` by default.
    resamples : int
        Bootstrap resamples; 0 for the least-squares line alone (the two resampling errors are then NaN).
    seed : int
        Seed of the resampling (results are reproducible).
    min_block : int
        Shortest block (points), e.g. the frames of one vibration period.
    windows : int
        Independent windows for ``slope_stderr_windows`` (NaN with fewer than
        ``windows * MIN_WINDOW_POINTS`` points).
    noise : {"auto", "integrated", "stationary"}
        The noise model; ``auto`` decides from the increments' lag-1 autocorrelation. A caller who
        knows its noise says so: the DEM's W^3 is integrated (a short series can show
        anti-correlated increments by chance, and ``auto`` would then drop the resampling errors).
    """
    if noise not in NOISE_MODELS:
        raise DomainError(f"noise = {noise!r} is not allowed; it must be one of {', '.join(NOISE_MODELS)}")
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    slope, intercept, r2, se_ols = _ols(t, v)
    n = t.size
    if not math.isfinite(slope) or n < 4:
        return LineFit(slope, intercept, r2, se_ols, math.nan, math.nan, math.nan, "", 0, 0, n)
    residual = v - (slope * t + intercept)
    lag1 = _lag1(residual)
    rho_residual = min(max(lag1 + (1 + 3 * max(lag1, 0.0)) / n, 0.0), 0.95)
    se_ar1 = se_ols * math.sqrt((1 + rho_residual) / (1 - rho_residual))
    increments = np.diff(v) - slope * np.diff(t)
    increments = increments - increments.mean()
    if noise == "auto":
        noise = "stationary" if _lag1(increments) < OVERDIFFERENCED else "integrated"
    if resamples < 1:
        return LineFit(slope, intercept, r2, se_ols, se_ar1, math.nan, math.nan, noise, 0, 0, n)
    length = block_length or block_length_for(increments, min_block)
    length = max(1, min(length, increments.size))
    rng = np.random.default_rng(seed)
    resamples = max(20, min(resamples, _MAX_RESAMPLED_VALUES // n))
    drawn = _resampled_increments(increments, length, resamples, rng)
    line = slope * (t - t[0]) + v[0]
    se_boot = float(np.std(_slopes(t, _rebuilt(t, line, drawn)), ddof=1))
    se_windows, n_windows = math.nan, 0
    if windows >= 2 and n >= windows * MIN_WINDOW_POINTS:
        parts, _ = window_slopes(t, v, windows)
        if np.all(np.isfinite(parts)):
            se_windows, n_windows = float(np.std(parts, ddof=1) / math.sqrt(windows)), windows
    return LineFit(slope, intercept, r2, se_ols, se_ar1, se_boot, se_windows, noise, length, n_windows, n)


@dataclass(frozen=True)
class SlopeChange:
    """Slopes of the first and last thirds of a series and the error of their difference (units of y/t)."""

    slope_first: float
    slope_last: float
    stderr_difference: float
    points_per_third: int

    @property
    def difference(self) -> float:
        """``slope_last - slope_first``."""
        return self.slope_last - self.slope_first

    @property
    def sigmas(self) -> float:
        """The difference in units of its standard error (NaN if it has none)."""
        if not (math.isfinite(self.stderr_difference) and self.stderr_difference > 0):
            return math.nan
        return self.difference / self.stderr_difference


def slope_change(t_s: ArrayLike, y: ArrayLike, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                 min_block: int = 1) -> SlopeChange:
    """Does the slope change across the series? First third against last third, with its error.

    The error is that of ``slope_last - slope_first`` when the series is a straight line plus noise
    like the observed one, the larger of two estimates on the series with its best parabola
    removed: the increments block-resampled as in :func:`fit_line`, summed back onto the line and
    the two thirds refitted; and the scatter of the slopes of six independent windows (a third is two
    of them; for integrated noise a slope's variance goes as the inverse of the window's length).

    Parameters
    ----------
    t_s, y : array_like
        Times (s) and values, in time order; at least ``3 * MIN_WINDOW_POINTS`` points.
    resamples, seed, min_block :
        As in :func:`fit_line`.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    n = t.size
    third = n // 3
    if third < MIN_WINDOW_POINTS:
        return SlopeChange(math.nan, math.nan, math.nan, third)
    first, last = slice(0, third), slice(n - third, n)
    slope_first, slope_last = _ols(t[first], v[first])[0], _ols(t[last], v[last])[0]
    slope, _, _, _ = _ols(t, v)
    curve = np.polyval(np.polyfit(t - t.mean(), v, 2), t - t.mean())
    increments = np.diff(v - curve)
    increments = increments - increments.mean()
    length = max(1, min(block_length_for(increments, min_block), increments.size))
    rng = np.random.default_rng(seed)
    resamples = max(20, min(resamples, _MAX_RESAMPLED_VALUES // n))
    series = _rebuilt(t, slope * (t - t[0]), _resampled_increments(increments, length, resamples, rng))
    differences = _slopes(t[last], series[:, last]) - _slopes(t[first], series[:, first])
    stderr = float(np.std(differences, ddof=1))
    if n >= 2 * 3 * MIN_WINDOW_POINTS:
        # Six windows of the curvature-free series: a third is two of them, and for integrated noise a
        # slope's variance goes as 1/length, so the difference of two thirds has the windows' variance.
        sixths, _ = window_slopes(t, v - curve + slope * (t - t[0]), 6)
        if np.all(np.isfinite(sixths)):
            stderr = max(stderr, float(np.std(sixths, ddof=1)))
    return SlopeChange(float(slope_first), float(slope_last), stderr, third)


def weighted_least_squares(design: ArrayLike, y: ArrayLike, variance: ArrayLike) -> tuple[NDArray[np.float64],
                                                                                         NDArray[np.float64], float]:
    """Generalised least squares with independent errors: the coefficients of ``y ~ design @ beta`` weighted by
    ``1 / variance``, their covariance ``(X^T W X)^-1``, and the chi^2 of the residuals."""
    design, y, weight = np.asarray(design, float), np.asarray(y, float), 1.0 / np.asarray(variance, float)
    cov = np.linalg.inv(design.T @ (design * weight[:, None]))
    beta = cov @ design.T @ (weight * y)
    residual = y - design @ beta
    return beta, cov, float(residual @ (weight * residual))
