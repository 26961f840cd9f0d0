"""The spreading law W^3 - W0^3 = 72 S U t of a series of profiles, and the friction it gives. Pure functions.

Steps, for widths ``W(t)`` (m) at times ``t`` (s):

1. The initial transient: the frames before the profile has become the parabola are left out. Per
   frame the profile's deviation from the parabola of its own section, centre and width is
   :func:`physics.measures.parabola_deviation` (an rms over the central part, relative to ``H``,
   with the binning noise taken off). The transient ends at the first frame where its running
   median over :data:`TRANSIENT_WINDOW` frames is within :data:`TRANSIENT_TOLERANCE` (2%); for the
   continuum model's box release that is where the largest gap anywhere falls to 5%, at 1.38 tau
   (tau = L^3/(72 S U)). Later excursions of a DEM profile are fluctuations of the spreading layer,
   not the start's memory, so the first entry counts.
2. A straight line through ``W^3 - W0^3`` against ``t`` on the remaining frames (free intercept),
   with R^2 and a standard error a replicate would confirm (:func:`physics.linefit.fit_line`: the
   DEM's noise is integrated, so the error resamples increments and independent windows; blocks
   span at least one vibration period).
3. ``S`` of the fitted frames (the median of ``S(t)`` over them), so that a layer that compacts
   while it shakes is inverted with the section it has while the slope is measured.
4. ``mu_eff`` from :func:`physics.theory.mu_from_slope` (the inverse of Eq. (8)) and its error from
   :func:`physics.theory.dmu_dslope`.
5. Is it a line? The slopes of the first and last thirds of the fitted frames, with the error of
   their difference (:func:`physics.linefit.slope_change`); ``mu_drift`` is the friction of the last
   third minus that of the first.
6. Systematic shifts of ``mu_eff`` under other defensible choices, each its own number: the section
   of the first frame (``mu_sys_section``), the polynomial fit's width (``mu_sys_width``), the fit
   starting where the deviation is within half the tolerance (``mu_sys_start``).
7. Local slopes over sliding windows give a local ``mu(t)`` against the height ``H(t)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.linefit import LineFit, SlopeChange, fit_line, slope_change
from physics.theory import dmu_dslope, gamma, mu_from_slope

FloatArray = NDArray[np.float64]

#: The transient ends where the running median of the profile deviation is within this (rms, of H).
TRANSIENT_TOLERANCE = 0.02
TRANSIENT_WINDOW = 3
#: Fewer frames than this in the line fit: ``too_few_frames`` (or ``transient_only``).
MIN_FRAMES = 6
#: A line fit with R^2 below this: ``poor_fit``.
MIN_R2 = 0.9
#: A slope within this many standard errors of zero: ``no_spreading``.
SPREADING_SIGMAS = 2.0
#: First and last thirds whose slopes differ by more than this many standard errors, and by more than
#: MIN_SLOPE_CHANGE of the slope (a noise-free model's 0.1% is no curvature anyone needs to hear about;
#: a DEM run's slope error is 3-6%, so the floor never hides a significant change there): ``not_linear``.
CURVATURE_SIGMAS = 2.0
MIN_SLOPE_CHANGE = 0.05
#: Over the fitted frames, a grain volume (or, without grains, a section) whose median over the last
#: third differs from that over the first third by more than this (relative): ``section_not_constant``;
#: a core packing that does: ``compacting``. Medians, so that frame noise does not count as drift.
MAX_SECTION_DRIFT = 0.02
#: Frames per window of the local slopes (at least), and the share of the fitted frames per window.
LOCAL_MIN_FRAMES = 5
LOCAL_WINDOW_SHARE = 0.15

FLAGS = ("ok", "not_linear", "compacting", "no_spreading", "poor_fit", "transient_only", "too_few_frames",
         "section_not_constant", "thin_layer")
#: A layer thinner than this many grain diameters where the fit starts is one or two grains deep: the parabola
#: of Eq. (6) and its W^3 law do not describe it (``thin_layer``; docs/fidelity.md: in the smoke scene mu_eff
#: read 0.91-0.94 at H = 1.1 d and 0.81-0.89 at 1.7-1.8 d, against 0.71-0.74 at 4 d, flagged ok before).
THIN_LAYER_DIAMETERS = 2.0
#: Flags that keep mu_eff: the line was measured, with a caveat the reason states.
USABLE_FLAGS = ("ok", "not_linear", "compacting")


def transient_end_index(profile_deviation: ArrayLike, tolerance: float = TRANSIENT_TOLERANCE,
                        window: int = TRANSIENT_WINDOW) -> int | None:
    """Index of the first frame where the profile is within ``tolerance`` of the parabola; None if never.

    Parameters
    ----------
    profile_deviation : array_like
        Per frame, the deviation of the profile from the parabola (dimensionless), e.g.
        :func:`physics.measures.parabola_deviation`; NaN counts as not a parabola.
    tolerance : float
        Largest accepted deviation of the running median.
    window : int
        Frames of the running median (odd).
    """
    dev = np.abs(np.asarray(profile_deviation, dtype=float))
    n = dev.size
    if n == 0:
        return None
    half = window // 2
    padded = np.pad(np.where(np.isfinite(dev), dev, np.inf), half, mode="edge")
    smooth = np.array([np.median(padded[i: i + window]) for i in range(n)])
    within = np.flatnonzero(smooth <= tolerance)
    return int(within[0]) if within.size else None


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
class Systematics:
    """Shifts of ``mu_eff`` under other analysis choices (dimensionless; NaN where not defined).

    ``section``: with ``S`` of the first frame (the loose pour) instead of the fitted frames';
    ``width``: with the polynomial fit's width instead of the second-moment width;
    ``start``: with the fit starting where the deviation is within half the transient tolerance.
    """

    section: float = math.nan
    width: float = math.nan
    start: float = math.nan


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
    section_m2: float = math.nan
    section_start_m2: float = math.nan
    section_drift: float = math.nan
    volume_drift: float = math.nan
    packing_drift: float = math.nan
    profile_deviation: float = math.nan
    change: SlopeChange = field(default_factory=lambda: SlopeChange(math.nan, math.nan, math.nan, 0))
    mu_drift: float = math.nan
    mu_drift_stderr: float = math.nan
    systematics: Systematics = field(default_factory=Systematics)
    #: which of the frames given the line was fitted to (after the transient, within the fit window, finite)
    in_fit: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def w3_slope_m3_s(self) -> float:
        return self.line.slope

    @property
    def w3_slope_stderr(self) -> float:
        return self.line.slope_stderr


def relative_drift(series: ArrayLike) -> float:
    """Signed relative change of a series: median of its last third against its first third (NaN if < 3 values)."""
    values = np.asarray(series, dtype=float)
    values = values[np.isfinite(values)]
    if values.size < 3:
        return math.nan
    third = max(1, values.size // 3)
    first, last = float(np.median(values[:third])), float(np.median(values[-third:]))
    return (last - first) / abs(first) if first else math.nan


def classify(n_frames: int, n_fitted: int, line: LineFit, volume_drift: float = math.nan,
             packing_drift: float = math.nan, change: SlopeChange | None = None, section_drift: float = math.nan,
             min_frames: int = MIN_FRAMES) -> tuple[str, str]:
    """The run's flag and why, in words. Checked in this order; the first that applies wins:

    ``too_few_frames`` (fewer than ``min_frames`` frames in all), ``transient_only`` (the shape
    never came within the tolerance of the parabola with ``min_frames`` frames left),
    ``section_not_constant`` (over the fitted frames the grains' volume moved by more than
    :data:`MAX_SECTION_DRIFT`: grains were lost; without grains, ``S(t)`` did), ``no_spreading``
    (slope not above :data:`SPREADING_SIGMAS` standard errors), ``poor_fit`` (R^2 below
    :data:`MIN_R2`). These give no ``mu_eff``. Then the caveats, which keep it (:data:`USABLE_FLAGS`;
    the reason names every one that applies): ``not_linear`` (the slopes of the first and last
    thirds differ by more than :data:`CURVATURE_SIGMAS` standard errors and by more than
    :data:`MIN_SLOPE_CHANGE` of the slope), ``compacting`` (the core
    packing moved by more than :data:`MAX_SECTION_DRIFT`: ``S`` is that of the fitted frames, the
    change is in ``packing_drift``); else ``ok``.
    """
    if n_frames < min_frames:
        return "too_few_frames", f"{n_frames} frames; at least {min_frames} are needed"
    if n_fitted < min_frames:
        return "transient_only", (f"only {n_fitted} frames after the profile came within "
                                  f"{100 * TRANSIENT_TOLERANCE:g}% of the parabola; at least {min_frames} are "
                                  f"needed: shake longer")
    if math.isfinite(volume_drift) and abs(volume_drift) > MAX_SECTION_DRIFT:
        return "section_not_constant", (f"the grains' volume changed by {100 * volume_drift:+.1f}% over the fitted "
                                        f"frames (more than {100 * MAX_SECTION_DRIFT:.0f}%): grains were lost")
    if not math.isfinite(volume_drift) and math.isfinite(section_drift) and abs(section_drift) > MAX_SECTION_DRIFT:
        return "section_not_constant", (f"S(t) changed by {100 * section_drift:+.1f}% over the fitted frames "
                                        f"(more than {100 * MAX_SECTION_DRIFT:.0f}%)")
    if not (line.slope > SPREADING_SIGMAS * line.slope_stderr):
        return "no_spreading", (f"dW^3/dt = {line.slope:.3g} +/- {line.slope_stderr:.2g} m^3/s is not above "
                                f"{SPREADING_SIGMAS:g} standard errors: mu >= Gamma is all it says")
    if not (line.r2 >= MIN_R2):
        return "poor_fit", f"R^2 = {line.r2:.3f} of W^3 against t is below {MIN_R2}"
    caveats = []
    if (change is not None and math.isfinite(change.sigmas) and abs(change.sigmas) > CURVATURE_SIGMAS
            and abs(change.difference) > MIN_SLOPE_CHANGE * abs(line.slope)):
        caveats.append(("not_linear", f"the W^3 slope of the last third differs from the first third's by "
                                      f"{100 * change.difference / line.slope:+.0f}% ({change.sigmas:+.1f} "
                                      f"standard errors): mu_eff is an average, see mu_drift"))
    if math.isfinite(packing_drift) and abs(packing_drift) > MAX_SECTION_DRIFT:
        caveats.append(("compacting", f"the core packing changed by {100 * packing_drift:+.1f}% over the fitted "
                                      f"frames: S is that of the fitted frames"))
    if caveats:
        return caveats[0][0], "; ".join(reason for _, reason in caveats)
    return "ok", "spreads as W^3 ~ t"


def _threshold_words(line: LineFit, section_m2: float, frequency_hz: float, amplitude_m: float) -> str:
    """Why a slope within :data:`SPREADING_SIGMAS` standard errors of zero pins no mu_eff, and what it still says.

    Near the threshold Gamma/mu -> 1 the slope falls to zero while its noise does not: mu_eff is then only
    bounded, between the friction of the slope :data:`SPREADING_SIGMAS` standard errors up and Gamma itself
    (docs/fidelity.md, "The inversion near the threshold").
    """
    words = (f"dW^3/dt = {line.slope:.3g} +/- {line.slope_stderr:.2g} m^3/s is not above {SPREADING_SIGMAS:g} "
             f"standard errors")
    gamma_value = float(gamma(amplitude_m, frequency_hz))
    upper_slope = line.slope + SPREADING_SIGMAS * line.slope_stderr
    low = _mu(upper_slope, section_m2, frequency_hz, amplitude_m) if math.isfinite(upper_slope) else math.nan
    if math.isfinite(low):
        return (f"{words}: mu_eff >= {low:.3f} (the friction of the slope {SPREADING_SIGMAS:g} standard errors up), "
                f"up to Gamma = {gamma_value:.3f} where spreading stops: near the threshold Gamma/mu = 1 the slope "
                f"no longer pins it")
    return f"{words}: mu >= Gamma = {gamma_value:.3f} is all it says"


def _mu(slope: float, section_m2: float, frequency_hz: float, amplitude_m: float) -> float:
    if not (math.isfinite(slope) and slope > 0 and math.isfinite(section_m2)):
        return math.nan
    return float(mu_from_slope(slope, section_m2, frequency_hz, amplitude_m))


def _series(values: ArrayLike | float | None, n: int) -> FloatArray:
    if values is None:
        return np.full(n, math.nan)
    array = np.asarray(values, dtype=float)
    return np.full(n, float(array)) if array.ndim == 0 else array


def analyse_spreading(t_s: ArrayLike, width_m: ArrayLike, height_m: ArrayLike, profile_deviation: ArrayLike,
                      section_m2: ArrayLike | float, amplitude_m: float, frequency_hz: float, *,
                      width_fit_m: ArrayLike | None = None, grain_volume_m3: ArrayLike | None = None,
                      packing_fraction: ArrayLike | None = None, frames_per_period: int = 1, noise: str = "auto",
                      min_frames: int = MIN_FRAMES, tolerance: float = TRANSIENT_TOLERANCE,
                      fit_window: float = 1.0, grain_diameter_m: float | None = None) -> SpreadingResult:
    """The W^3 law of one run: transient, slope with an honest error, R^2, mu_eff, its drift and systematics, flag.

    Parameters
    ----------
    t_s : array_like
        Time since shaking began of each frame (s), increasing.
    width_m, height_m : array_like
        Width ``W`` (m) and maximum height ``H`` (m) per frame.
    profile_deviation : array_like
        Per frame, the deviation from the parabola (dimensionless, see :func:`transient_end_index`).
    section_m2 : array_like or float
        ``S(t)`` per frame (m^2), or one value; Eq. (8) uses its median over the fitted frames.
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    width_fit_m : array_like, optional
        The polynomial fit's width per frame (m), for ``mu_sys_width``.
    grain_volume_m3, packing_fraction : array_like, optional
        Per frame the grains' volume (m^3 per slice) and the core packing fraction (NaN where the
        layer is too thin for a core): what moves ``S(t)``, told apart in the flag.
    frames_per_period : int
        Frames per vibration period: the shortest bootstrap block.
    noise : {"auto", "integrated", "stationary"}
        The noise model of ``W^3(t)`` (:func:`physics.linefit.fit_line`): ``integrated`` for DEM runs.
    min_frames : int
        Fewest frames for a slope.
    tolerance : float
        Profile-deviation tolerance of the transient (dimensionless).
    fit_window : float
        Share of the frames after the transient that the line is fitted to, from the transient on, in
        ``(0, 1]`` (a ladder's analysis knob: how much of the shaking the fit needs).
    grain_diameter_m : float, optional
        The grain diameter ``d`` (m): a layer thinner than :data:`THIN_LAYER_DIAMETERS` ``d`` where the
        fit starts is flagged ``thin_layer`` and gets no ``mu_eff``.

    Returns
    -------
    SpreadingResult
        ``mu_eff`` and its error are NaN unless the flag is one of :data:`USABLE_FLAGS`; the W^3
        slope, its error and R^2 are NaN unless at least ``min_frames`` frames were fitted.
    """
    t = np.asarray(t_s, dtype=float)
    w = np.asarray(width_m, dtype=float)
    h = np.asarray(height_m, dtype=float)
    n = t.size
    sections = _series(section_m2, n)
    finite = np.isfinite(t) & np.isfinite(w)
    n_frames = int(finite.sum())
    w0 = float(w[finite][0]) if n_frames else math.nan
    start = transient_end_index(np.where(finite, profile_deviation, np.nan), tolerance) if n_frames else None
    used = finite & (np.arange(n) >= start) if start is not None else np.zeros(n, dtype=bool)
    if fit_window < 1.0:
        after = np.flatnonzero(used)
        used[after[max(1, math.ceil(fit_window * after.size)):]] = False
    transient_end = float(t[start]) if start is not None else math.nan
    tu, wu, hu = t[used], w[used], h[used]
    block = max(1, int(frames_per_period))
    # Fewer fitted frames than min_frames give no slope, error or R^2 (two frames would show R^2 = 1).
    enough = tu.size >= max(min_frames, 2)
    line = fit_line(tu, wu**3 - w0**3, min_block=block, noise=noise) if enough else LineFit.empty(int(tu.size))
    change = slope_change(tu, wu**3 - w0**3, min_block=block) if enough else SlopeChange(math.nan, math.nan,
                                                                                          math.nan, 0)
    section = float(np.nanmedian(sections[used])) if np.isfinite(sections[used]).any() else math.nan
    start_section = float(sections[finite][0]) if n_frames else math.nan
    volume_drift = relative_drift(_series(grain_volume_m3, n)[used])
    packing_drift = relative_drift(_series(packing_fraction, n)[used])
    section_drift = relative_drift(sections[used])
    flag, reason = classify(n_frames, int(tu.size), line, volume_drift, packing_drift, change, section_drift,
                            min_frames)
    if flag == "no_spreading":
        reason = _threshold_words(line, section, frequency_hz, amplitude_m)
    if flag in USABLE_FLAGS and grain_diameter_m and hu.size and hu[0] < THIN_LAYER_DIAMETERS * grain_diameter_m:
        flag, reason = "thin_layer", (f"the layer is {hu[0] / grain_diameter_m:.2f} d thick where the fit starts "
                                      f"(below {THIN_LAYER_DIAMETERS:g} d): one or two grains deep, the parabola of "
                                      f"Eq. (6) and its W^3 law do not describe it; mu_eff is withheld: raise "
                                      f"section_mm2 or narrow the box")
    mu = mu_err = math.nan
    drift = drift_err = math.nan
    systematics = Systematics()
    if flag in USABLE_FLAGS:
        mu = _mu(line.slope, section, frequency_hz, amplitude_m)
        mu_err = float(abs(dmu_dslope(line.slope, section, frequency_hz, amplitude_m)) * line.slope_stderr)
        if not math.isfinite(mu):
            flag, reason = "no_spreading", "the slope gives no friction coefficient below Gamma"
            mu = mu_err = math.nan
        else:
            drift, drift_err = _mu_drift(change, sections[used], frequency_hz, amplitude_m)
            systematics = _systematics(mu, t, w, width_fit_m, used, finite, start_section, section, line,
                                       profile_deviation, amplitude_m, frequency_hz, tolerance, min_frames)
    local = local_friction(tu, wu, hu, section, amplitude_m, frequency_hz)
    deviation = np.asarray(profile_deviation, dtype=float)[used]
    return SpreadingResult(flag=flag, reason=reason, w0_m=w0, transient_end_s=transient_end, n_frames=n_frames,
                           n_frames_fitted=int(tu.size), line=line, mu_eff=mu, mu_eff_stderr=mu_err, local=local,
                           section_m2=section, section_start_m2=start_section, section_drift=section_drift,
                           volume_drift=volume_drift, packing_drift=packing_drift,
                           profile_deviation=float(np.nanmedian(deviation)) if np.isfinite(deviation).any()
                           else math.nan, change=change, mu_drift=drift, mu_drift_stderr=drift_err,
                           systematics=systematics, in_fit=used)


def _mu_drift(change: SlopeChange, sections: FloatArray, frequency_hz: float,
              amplitude_m: float) -> tuple[float, float]:
    """mu of the last third minus mu of the first (each with its third's S) and its standard error."""
    k = change.points_per_third
    if k < 1 or not math.isfinite(change.difference):
        return math.nan, math.nan
    s_first, s_last = float(np.nanmedian(sections[:k])), float(np.nanmedian(sections[-k:]))
    mu_first = _mu(change.slope_first, s_first, frequency_hz, amplitude_m)
    mu_last = _mu(change.slope_last, s_last, frequency_hz, amplitude_m)
    per_third = change.stderr_difference / math.sqrt(2.0)
    errors = [abs(float(dmu_dslope(s, sec, frequency_hz, amplitude_m))) * per_third
              for s, sec in ((change.slope_first, s_first), (change.slope_last, s_last)) if s > 0]
    return mu_last - mu_first, math.hypot(*errors) if len(errors) == 2 else math.nan


def _systematics(mu: float, t: FloatArray, w: FloatArray, width_fit_m: ArrayLike | None, used: NDArray[np.bool_],
                 finite: NDArray[np.bool_], start_section: float, section: float, line: LineFit,
                 profile_deviation: ArrayLike, amplitude_m: float, frequency_hz: float, tolerance: float,
                 min_frames: int) -> Systematics:
    by_section = _mu(line.slope, start_section, frequency_hz, amplitude_m) - mu
    by_width = math.nan
    if width_fit_m is not None:
        wf = np.asarray(width_fit_m, dtype=float)
        ok = used & np.isfinite(wf)
        first = np.flatnonzero(finite & np.isfinite(wf))
        if ok.sum() >= min_frames and first.size:
            slope = fit_line(t[ok], wf[ok] ** 3 - wf[first[0]] ** 3, resamples=0).slope
            by_width = _mu(slope, section, frequency_hz, amplitude_m) - mu
    by_start = math.nan
    later = transient_end_index(np.where(finite, profile_deviation, np.nan), tolerance / 2.0)
    if later is not None:
        keep = finite & (np.arange(t.size) >= later)
        if keep.sum() >= min_frames:
            w0 = float(w[finite][0])
            slope = fit_line(t[keep], w[keep] ** 3 - w0**3, resamples=0).slope
            by_start = _mu(slope, section, frequency_hz, amplitude_m) - mu
    return Systematics(section=by_section, width=by_width, start=by_start)
