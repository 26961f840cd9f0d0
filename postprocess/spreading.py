"""The spreading law W^3 - W0^3 = 72 S U t of a series of profiles, and the friction it gives. Pure functions.

Steps, for widths ``W(t)`` (m) at times ``t`` (s):

1. The initial transient: the frames before the profile's shape has become the parabola are left
   out. The shape deviation per frame is :func:`physics.measures.shape_deviation`; the transient
   ends at the first frame from which its running median over :data:`TRANSIENT_WINDOW` frames stays
   within :data:`TRANSIENT_TOLERANCE` (5%, the notes' criterion for "within 5% of the parabola").
2. A straight line through ``W^3 - W0^3`` against ``t`` on the remaining frames (free intercept: the
   late-time line does not pass through ``W0^3`` at ``t = 0``), with R^2
   (:func:`physics.measures.fit_line`).
3. Its standard error, honest about correlated frames: successive frames of one run are not
   independent, so the error is a moving-block bootstrap of (t, W^3) pairs, block length from the
   lag-1 autocorrelation of the residuals; the reported error is the larger of that and the
   ordinary least-squares one (the bootstrap underestimates with few blocks).
4. ``mu_eff`` from :func:`physics.theory.mu_from_slope` (the inverse of Eq. (8)) and its error from
   :func:`physics.theory.dmu_dslope`, given only when the run earns it (see :func:`classify`).
5. Local slopes over sliding windows give a local ``mu(t)`` against the height ``H(t)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.measures import LineFit, fit_line
from physics.theory import dmu_dslope, mu_from_slope

FloatArray = NDArray[np.float64]

TRANSIENT_TOLERANCE = 0.05
TRANSIENT_WINDOW = 3
#: Fewer frames than this in the line fit: ``too_few_frames`` (or ``transient_only``).
MIN_FRAMES = 6
#: A line fit with R^2 below this: ``poor_fit``.
MIN_R2 = 0.9
#: A slope within this many standard errors of zero: ``no_spreading``.
SPREADING_SIGMAS = 2.0
#: A cross-section whose median over the last third of the frames differs from that over the first
#: third by more than this (relative): ``section_not_constant``. Medians, so that noise of measured
#: profiles does not count as drift.
MAX_SECTION_DRIFT = 0.02
#: Frames per window of the local slopes (at least), and the share of the fitted frames per window.
LOCAL_MIN_FRAMES = 5
LOCAL_WINDOW_SHARE = 0.15

FLAGS = ("ok", "no_spreading", "poor_fit", "transient_only", "too_few_frames", "section_not_constant")


def transient_end_index(shape_deviation: ArrayLike, tolerance: float = TRANSIENT_TOLERANCE,
                        window: int = TRANSIENT_WINDOW) -> int | None:
    """Index of the first frame from which the profile stays a parabola; None if it never does.

    Parameters
    ----------
    shape_deviation : array_like
        Per frame, the relative deviation of the shape from the parabola (dimensionless), e.g.
        :func:`physics.measures.shape_deviation`; NaN counts as not a parabola.
    tolerance : float
        Largest accepted ``|deviation|`` of the running median.
    window : int
        Frames of the running median (odd).
    """
    dev = np.abs(np.asarray(shape_deviation, dtype=float))
    n = dev.size
    if n == 0:
        return None
    half = window // 2
    padded = np.pad(np.where(np.isfinite(dev), dev, np.inf), half, mode="edge")
    smooth = np.array([np.median(padded[i: i + window]) for i in range(n)])
    bad = np.flatnonzero(~(smooth <= tolerance))
    if bad.size == 0:
        return 0
    end = int(bad[-1]) + 1
    return end if end < n else None


@dataclass(frozen=True)
class LocalFriction:
    """Local slopes of ``W^3`` over sliding windows: window centre time (s), mean H (m), slope, mu."""

    t_s: FloatArray
    height_m: FloatArray
    slope_m3_s: FloatArray
    mu: FloatArray


def local_friction(t_s: ArrayLike, width_m: ArrayLike, height_m: ArrayLike, section_m2: float,
                   amplitude_m: float, frequency_hz: float, window_frames: int | None = None) -> LocalFriction:
    """Local ``mu(t)`` from the slope of ``W^3`` over sliding windows, against the mean height ``H``.

    Parameters
    ----------
    t_s, width_m, height_m : array_like
        Times (s), widths (m) and maximum heights (m) of the frames past the transient.
    section_m2, amplitude_m, frequency_hz : float
        ``S`` (m^2), ``a`` (m), ``f`` (Hz).
    window_frames : int, optional
        Frames per window; ``max(LOCAL_MIN_FRAMES, LOCAL_WINDOW_SHARE * n)`` by default. Windows
        advance by half a window.
    """
    t = np.asarray(t_s, dtype=float)
    w3 = np.asarray(width_m, dtype=float) ** 3
    h = np.asarray(height_m, dtype=float)
    n = t.size
    size = window_frames or max(LOCAL_MIN_FRAMES, int(round(LOCAL_WINDOW_SHARE * n)))
    if n < size or size < 3:
        empty = np.empty(0)
        return LocalFriction(empty, empty, empty, empty)
    step = max(1, size // 2)
    rows = []
    for start in range(0, n - size + 1, step):
        sl = slice(start, start + size)
        slope = fit_line(t[sl], w3[sl], resamples=0).slope
        rows.append((float(t[sl].mean()), float(np.nanmean(h[sl])), slope))
    tt, hh, ss = (np.array(c, dtype=float) for c in zip(*rows))
    mu = np.asarray(mu_from_slope(ss, section_m2, frequency_hz, amplitude_m), dtype=float).reshape(ss.shape)
    return LocalFriction(tt, hh, ss, mu)


@dataclass(frozen=True)
class SpreadingResult:
    """Everything the spreading analysis of one run gives (SI units)."""

    flag: str
    reason: str
    w0_m: float
    transient_end_s: float
    n_frames: int
    n_frames_fitted: int
    line: LineFit
    mu_eff: float
    mu_eff_stderr: float
    local: LocalFriction
    section_drift: float = math.nan
    extra: dict = field(default_factory=dict)

    @property
    def w3_slope_m3_s(self) -> float:
        return self.line.slope

    @property
    def w3_slope_stderr(self) -> float:
        return self.line.slope_stderr


def section_drift(section_series_m2: ArrayLike) -> float:
    """Relative change of ``S(t)``: median of the last third of the frames against the first third."""
    s_series = np.asarray(section_series_m2, dtype=float)
    s_series = s_series[np.isfinite(s_series)]
    if s_series.size < 3:
        return math.nan
    third = max(1, s_series.size // 3)
    first, last = float(np.median(s_series[:third])), float(np.median(s_series[-third:]))
    return abs(last - first) / abs(first) if first else math.nan


def classify(n_frames: int, n_fitted: int, line: LineFit, section_drift: float,
             min_frames: int = MIN_FRAMES) -> tuple[str, str]:
    """The run's flag and why, in words. Checked in this order; the first that applies wins:

    ``too_few_frames`` (fewer than ``min_frames`` frames in all), ``section_not_constant`` (S(t)
    moved by more than :data:`MAX_SECTION_DRIFT`: grains lost or left the tray),
    ``transient_only`` (the shape never settled into the parabola for ``min_frames`` frames),
    ``no_spreading`` (slope not above :data:`SPREADING_SIGMAS` standard errors),
    ``poor_fit`` (R^2 below :data:`MIN_R2`), else ``ok``.
    """
    if n_frames < min_frames:
        return "too_few_frames", f"{n_frames} frames; at least {min_frames} are needed"
    if math.isfinite(section_drift) and section_drift > MAX_SECTION_DRIFT:
        return "section_not_constant", (f"S(t) changed by {100 * section_drift:.1f}% "
                                        f"(more than {100 * MAX_SECTION_DRIFT:.0f}%): grains were lost")
    if n_fitted < min_frames:
        return "transient_only", (f"only {n_fitted} frames after the initial transient; at least {min_frames} "
                                  f"are needed: shake longer")
    if not (line.slope > SPREADING_SIGMAS * line.slope_stderr):
        return "no_spreading", (f"dW^3/dt = {line.slope:.3g} +/- {line.slope_stderr:.2g} m^3/s is not above "
                                f"{SPREADING_SIGMAS:g} standard errors: mu >= Gamma is all it says")
    if not (line.r2 >= MIN_R2):
        return "poor_fit", f"R^2 = {line.r2:.3f} of W^3 against t is below {MIN_R2}"
    return "ok", "spreads as W^3 ~ t"


def analyse_spreading(t_s: ArrayLike, width_m: ArrayLike, height_m: ArrayLike, shape_deviation: ArrayLike,
                      section_m2: float, amplitude_m: float, frequency_hz: float,
                      section_series_m2: ArrayLike | None = None, min_frames: int = MIN_FRAMES,
                      tolerance: float = TRANSIENT_TOLERANCE) -> SpreadingResult:
    """The W^3 law of one run: transient, slope with an honest error, R^2, mu_eff, local mu(H), flag.

    Parameters
    ----------
    t_s : array_like
        Time since shaking began of each frame (s), increasing.
    width_m, height_m : array_like
        Width ``W`` (m) and maximum height ``H`` (m) per frame.
    shape_deviation : array_like
        Per frame, the deviation from the parabola (dimensionless, see :func:`transient_end_index`).
    section_m2 : float
        Cross-section ``S`` used in Eq. (8) (m^2).
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    section_series_m2 : array_like, optional
        ``S(t)`` per frame (m^2), to check that it stays constant.
    min_frames : int
        Fewest frames for a slope.
    tolerance : float
        Shape tolerance of the transient (dimensionless).

    Returns
    -------
    SpreadingResult
        ``mu_eff`` and its error are NaN unless the flag is ``ok``; the W^3 slope, its error and R^2
        are NaN unless at least ``min_frames`` frames were fitted.
    """
    t = np.asarray(t_s, dtype=float)
    w = np.asarray(width_m, dtype=float)
    h = np.asarray(height_m, dtype=float)
    finite = np.isfinite(t) & np.isfinite(w)
    n_frames = int(finite.sum())
    drift = math.nan
    if section_series_m2 is not None:
        drift = section_drift(section_series_m2)
    w0 = float(w[finite][0]) if n_frames else math.nan
    start = transient_end_index(np.where(finite, shape_deviation, np.nan), tolerance) if n_frames else None
    if start is None:
        used = np.zeros_like(finite)
        transient_end = math.nan
    else:
        used = finite & (np.arange(t.size) >= start)
        transient_end = float(t[start])
    tu, wu, hu = t[used], w[used], h[used]
    # Fewer fitted frames than min_frames give no slope, error or R^2 (two frames would show R^2 = 1).
    line = fit_line(tu, wu**3 - w0**3) if tu.size >= max(min_frames, 2) else LineFit(
        math.nan, math.nan, math.nan, math.nan, math.nan, 0, int(tu.size))
    flag, reason = classify(n_frames, int(tu.size), line, drift, min_frames)
    mu = mu_err = math.nan
    if flag == "ok":
        mu = float(mu_from_slope(line.slope, section_m2, frequency_hz, amplitude_m))
        mu_err = float(abs(dmu_dslope(line.slope, section_m2, frequency_hz, amplitude_m)) * line.slope_stderr)
        if not math.isfinite(mu):
            flag, reason = "no_spreading", "the slope gives no friction coefficient below Gamma"
    local = local_friction(tu, wu, hu, section_m2, amplitude_m, frequency_hz)
    return SpreadingResult(flag=flag, reason=reason, w0_m=w0, transient_end_s=transient_end, n_frames=n_frames,
                           n_frames_fitted=int(tu.size), line=line, mu_eff=mu, mu_eff_stderr=mu_err, local=local,
                           section_drift=drift)
