"""The tribometer's analysis: a tilted layer's drift over the shaken floor, and the friction it gives.

For a run with ``scene = "tribometer"`` (docs/scene.md), from its ``drift.txt`` (the layer's centre of mass and
velocity at the end of every period) and ``basal.txt`` (the floor's force and the layer's velocity, 32 samples a
period), in order:

1. **Per period** ``k``: the drift ``d_k``, the displacement of the layer's centre of mass over the period divided
   by the period (stroboscopic: the tray is at rest in the tray frame, so this is the displacement relative to the
   tray). For clumps the centre of mass LIGGGHTS reports does not follow the periodic boundary (fix multisphere
   keeps the spheres' image flags relative to their body's), so ``d_k`` is the mean of the layer's velocity over the
   period instead, the same quantity (its integral over the period); for spheres both are computed and must agree.
2. **The transient** (:func:`physics.tribometer.transient_end_period`): the release kicks the layer in the first
   period and the poured layer compacts for several more, drifting faster; the drift is measured from the first
   period where the layer's height (twice its centre of mass's) is within 2% of its late value, at least
   :data:`~physics.tribometer.RELEASE_PERIODS` in: the same kind of test as the droplet's, whose fit starts where the
   profile is within 2% of the parabola.
3. **The drift** ``v`` = the mean of ``d_k`` over the kept periods, its error from the per-period displacements
   (:func:`physics.tribometer.blocked_mean`: the larger of 4 blocks' batch means and the periods taken as
   independent) and, added in quadrature, the seed-to-seed scatter that no single run sees (:data:`SEED_SCATTER`,
   measured with replicates: docs/results.md).
4. **mu** from ``v = a omega beta(Gamma/mu) s / mu`` (:func:`physics.tribometer.mu_from_drift`, the closed-form
   inverse that inverts Eq. (8)), its error ``|d mu / d v|`` times the drift's; ``mu_sys_slider``, the exact
   slider's mu (no linearisation in ``s``) minus it.
5. **Flags**: ``grains_lost`` (the layer's mass changed), ``transient_only``, ``no_tilt``, ``no_drift`` (the drift
   is not 2 standard errors above 0: mu is only bounded, up to Gamma), ``not_linear`` (the first and last thirds
   drift at rates that differ by more than 2 standard errors and 10%: the displacement is not linear in time; mu
   kept), ``compacting`` (the kept periods' height changes by more than 2%; mu kept), ``ok``.

Beside mu, the floor's friction ``basal_friction`` from the same ``basal.txt`` as the droplet's
(:func:`postprocess.basal.basal_row`, over the kept periods): the drift's mu is the layer's response, the floor's
friction the force the floor exerts, and in this DEM they differ (docs/scene.md).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from campaign.errors import ReadError
from campaign.layout import RunPaths
from campaign.record import RunParameters
from physics import slider
from physics.errors import ConvergenceError, DomainError
from physics.theory import gamma
from physics.tribometer import (MIN_PERIODS, BlockedMean, blocked_mean, dmu_ddrift, drift_change, mu_from_drift,
                                period_means, transient_end_period)
from postprocess.basal import basal_row, read_basal_series, sample_times_s

FloatArray = NDArray[np.float64]

#: The columns of ``fix drift`` in the tribometer deck (templates/decks/tribometer.liggghts.j2).
DRIFT_COLUMNS = ("TimeStep", "v_layer_xc", "v_layer_zc", "v_layer_vx")
#: A drift within this many standard errors of zero: ``no_drift``.
DRIFT_SIGMAS = 2.0
#: The first and last thirds' drifts differ by more than this many standard errors and this share: ``not_linear``.
CHANGE_SIGMAS = 2.0
MIN_CHANGE = 0.10
#: The kept periods' height, last third against first (medians), changing by more than this: ``compacting``.
MAX_HEIGHT_DRIFT = 0.02
#: A layer whose mass changed by more than this (relative) lost grains: ``grains_lost``.
MASS_TOLERANCE = 1e-6
#: The seed-to-seed scatter of mu that a run's own periods do not see, relative to mu: added in quadrature to each
#: run's error (docs/results.md: the per-period error alone is 2-5 times smaller than the scatter of replicates).
SEED_SCATTER = 0.0
#: The flags of a tribometer run; ``ok``, ``not_linear`` and ``compacting`` keep mu
#: (postprocess.spreading.USABLE_FLAGS).
FLAGS = ("ok", "not_linear", "compacting", "no_drift", "no_tilt", "transient_only", "grains_lost")
#: The columns runs.csv gains for tribometer runs (docs/results.md); the droplet's columns it has no use for stay
#: empty.
TRIBOMETER_COLUMNS = ["scene", "layer_height_m", "tilt", "grain_shape", "drift_m_s", "drift_stderr_m_s",
                      "drift_stat_stderr_m_s", "drift_naive_stderr_m_s", "drift_source", "drift_velocity_m_s",
                      "drift_strobe_m_s", "n_periods", "n_periods_kept", "transient_periods", "drift_change",
                      "drift_change_sigmas", "mu_stat_stderr", "mu_sys_slider", "height_kept_m", "height_start_m",
                      "height_end_m", "packing_fraction", "packing_fraction_start", "layer_mass_kg"]


@dataclass(frozen=True)
class DriftSeries:
    """One run's ``drift.txt``: per sample (the end of each period, and the start of the shaking) the time step, the
    layer's centre of mass along x and z (m) and its velocity along x (m/s)."""

    step: NDArray[np.int64]
    xcm_m: FloatArray
    zcm_m: FloatArray
    vx_m_s: FloatArray


def read_ave_time(path: Path, columns: tuple[str, ...]) -> FloatArray:
    """A ``fix ave/time`` file whose last header line is ``columns``: its rows (a last line cut short is left out);
    :class:`~campaign.errors.ReadError` naming the file and the line otherwise."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ReadError(f"{path}: cannot be read ({exc}); run the run again (campaign run DIR --rerun RUN_ID)") from exc
    header = [line[1:].split() for line in lines if line.startswith("#")]
    if not header or tuple(header[-1]) != columns:
        raise ReadError(f"{path}: the header {' '.join(header[-1]) if header else '(none)'!r} is not "
                        f"{' '.join(columns)!r}: not the file of a tribometer deck")
    data = [(n, line) for n, line in enumerate(lines, start=1) if line.strip() and not line.startswith("#")]
    rows: list[list[float]] = []
    for position, (number, line) in enumerate(data):
        try:
            values = [float(w) for w in line.split()]
        except ValueError:
            values = []
        if len(values) != len(columns) or not all(math.isfinite(v) for v in values):
            if position == len(data) - 1 and len(values) < len(columns):
                break
            raise ReadError(f"{path} line {number}: {line[:80]!r} is not {len(columns)} finite numbers; the file is "
                            f"damaged: run the run again (campaign run DIR --rerun RUN_ID)")
        rows.append(values)
    return np.array(rows, dtype=float).reshape(-1, len(columns))


def read_drift_series(path: Path) -> DriftSeries:
    """The run's ``drift.txt`` (:data:`DRIFT_COLUMNS`)."""
    table = read_ave_time(path, DRIFT_COLUMNS)
    return DriftSeries(table[:, 0].astype(np.int64), table[:, 1], table[:, 2], table[:, 3])


@dataclass(frozen=True)
class TribometerResult:
    """What :func:`analyse_drift` measures (SI; see the module docstring)."""

    mu: float
    mu_stderr: float
    mu_stat_stderr: float
    mu_sys_slider: float
    drift: BlockedMean
    drift_stderr_m_s: float
    drift_source: str
    drift_velocity_m_s: float
    drift_strobe_m_s: float
    n_periods: int
    transient_periods: int | None
    change: float
    change_sigmas: float
    heights_m: FloatArray
    flag: str
    reason: str


def exact_slider_mu(drift_m_s: float, amplitude_m: float, frequency_hz: float, tilt: float) -> float:
    """The friction of the exact slider (:func:`physics.slider.mean_sliding_velocity`, all orders in the tilt) that
    drifts at ``drift_m_s``; NaN when none in ``(2 tilt, Gamma)`` does (the slider drifts faster the lower its mu,
    so the root is bracketed there)."""
    gam = float(gamma(amplitude_m, frequency_hz))
    target = drift_m_s / (amplitude_m * 2.0 * math.pi * frequency_hz)
    if not (math.isfinite(target) and target > 0 and 2.0 * tilt < gam):
        return math.nan

    def gap(mu: float) -> float:
        return slider.mean_sliding_velocity(gam, mu, tilt) - target

    low, high = 2.0 * tilt + 1e-3, gam * (1.0 - 1e-6)
    try:
        if gap(low) * gap(high) > 0:
            return math.nan
        return float(brentq(gap, low, high, xtol=1e-6))
    except (ConvergenceError, DomainError, ValueError):
        return math.nan


def analyse_drift(period_drift_m_s: FloatArray, heights_m: FloatArray, amplitude_m: float, frequency_hz: float,
                  tilt: float, *, source: str, other_drift_m_s: FloatArray | None = None,
                  mass_change: float = 0.0, seed_scatter: float = SEED_SCATTER) -> TribometerResult:
    """mu of one run from its per-period drifts (m/s) and the layer's height at the end of each period (m).

    ``source`` says where the drifts came from (``strobe``: the centre of mass's displacement; ``velocity``: the
    period's mean velocity); ``other_drift_m_s`` holds the drifts the other way, where there are both (spheres), for
    the record; ``mass_change`` is the layer's relative change of mass over the run.
    """
    d = np.asarray(period_drift_m_s, dtype=float)
    h = np.asarray(heights_m, dtype=float)
    gam = float(gamma(amplitude_m, frequency_hz))
    start = transient_end_period(h)
    kept = d[start:] if start is not None else d[:0]
    drift = blocked_mean(kept)
    other = (float(np.mean(np.asarray(other_drift_m_s, dtype=float)[start:]))
             if other_drift_m_s is not None and start is not None else math.nan)
    velocity, strobe = (drift.mean, other) if source == "velocity" else (other, drift.mean)
    change = drift_change(kept)
    flag, reason, mu, stat, sys_slider = "ok", "", math.nan, math.nan, math.nan
    stat_error = drift.error
    if mass_change > MASS_TOLERANCE:
        flag, reason = "grains_lost", (f"the layer's mass changed by {mass_change:.2g} over the run: grains were lost "
                                       f"(or added); mu withheld")
    elif start is None or drift.n < MIN_PERIODS:
        flag = "transient_only"
        reason = (f"the layer's height never came within 2% of its late value with {MIN_PERIODS} periods left "
                  f"({d.size} periods): the layer still compacts; shake longer (tribometer_shake_periods)")
    elif tilt == 0.0:
        flag, reason = "no_tilt", (f"tilt = 0: no drift to measure (drift {drift.mean * 1e3:.3g} +/- "
                                   f"{stat_error * 1e3:.2g} mm/s); the run measures the floor's friction only")
    elif not drift.mean > DRIFT_SIGMAS * stat_error:
        bound = float(mu_from_drift(drift.mean + DRIFT_SIGMAS * stat_error, amplitude_m, frequency_hz, tilt))
        flag = "no_drift"
        reason = (f"the drift {drift.mean * 1e3:.3g} +/- {stat_error * 1e3:.2g} mm/s is not {DRIFT_SIGMAS:g} standard "
                  f"errors above 0: mu >= {bound:.3g} (the friction of the drift {DRIFT_SIGMAS:g} standard errors up), "
                  f"up to Gamma = {gam:.3g}, where the slider stops (Gamma <= mu: no drift)")
    if flag in ("ok",):
        mu = float(mu_from_drift(drift.mean, amplitude_m, frequency_hz, tilt))
        stat = abs(float(dmu_ddrift(drift.mean, amplitude_m, frequency_hz, tilt))) * stat_error
        sys_slider = exact_slider_mu(drift.mean, amplitude_m, frequency_hz, tilt) - mu
        settled = h[start:]
        third = max(1, settled.size // 3)
        height_drift = float(np.median(settled[-third:]) / np.median(settled[:third]) - 1.0)
        if change.sigmas > CHANGE_SIGMAS and abs(change.difference) > MIN_CHANGE * drift.mean:
            flag = "not_linear"
            reason = (f"the last third of the kept periods drifts at {change.last * 1e3:.3g} mm/s, the first at "
                      f"{change.first * 1e3:.3g} ({change.sigmas:.1f} standard errors apart): the displacement is not "
                      f"linear in time; mu is that of the mean drift")
        elif abs(height_drift) > MAX_HEIGHT_DRIFT:
            flag = "compacting"
            reason = (f"the layer's height changes by {height_drift:+.1%} over the kept periods (last third against "
                      f"first): it still compacts while it drifts; mu is that of the mean drift")
        else:
            reason = (f"drift {drift.mean * 1e3:.4g} +/- {stat_error * 1e3:.2g} mm/s over {drift.n} periods after "
                      f"{start} of transient")
    total = math.hypot(stat, seed_scatter * mu) if math.isfinite(mu) else math.nan
    total_drift = (stat_error if not math.isfinite(mu) or stat == 0 else stat_error * total / stat)
    return TribometerResult(mu, total, stat, sys_slider, drift, total_drift, source, velocity, strobe, int(d.size),
                            start, change.difference, change.sigmas, h, flag, reason)


def _relative_change(values: FloatArray) -> float:
    return float(abs(values.max() - values.min()) / abs(values.mean())) if values.size else 0.0


def tribometer_row(paths: RunPaths, si: RunParameters, derived: Mapping[str, Any]) -> dict[str, Any]:
    """The runs.csv row of one tribometer run (the droplet's columns it has no value for left out), its basal
    columns from :func:`postprocess.basal.basal_row` over the kept periods.

    Raises :class:`~campaign.errors.ReadError` when ``drift.txt`` or ``basal.txt`` is missing or damaged.
    """
    if not paths.drift.is_file():
        raise ReadError(f"{paths.drift}: missing: the run's deck writes it while it shakes; run it again "
                        f"(campaign run DIR --rerun {paths.run_id})")
    if not paths.basal.is_file():
        raise ReadError(f"{paths.basal}: missing; run it again (campaign run DIR --rerun {paths.run_id})")
    a, f, s = si.amplitude_m, si.frequency_hz, si.tilt
    start, period = int(derived["shake_start_step"]), 1.0 / f
    dt = float(derived["timestep_s"])
    series = read_drift_series(paths.drift)
    after = series.step >= start
    steps, x, z = series.step[after], series.xcm_m[after], series.zcm_m[after]
    per = int(derived["steps_per_period"])
    whole = (steps - start) % per == 0
    steps, x, z = steps[whole], x[whole], z[whole]
    basal = read_basal_series(paths.basal)
    t = sample_times_s(basal.step, start, int(derived["basal_every_steps"]), int(derived["basal_sample_steps"]), dt)
    velocity = period_means(t, basal.layer_vx_m_s, period)
    strobe = np.diff(x) / period
    n = min(velocity.size, strobe.size)
    clumps = int(derived.get("spheres_per_grain", 1)) > 1
    primary, other, source = ((velocity[:n], None, "velocity") if clumps else (strobe[:n], velocity[:n], "strobe"))
    heights = 2.0 * z[1:n + 1]
    mass = basal.mass_kg
    result = analyse_drift(primary, heights, a, f, s, source=source, other_drift_m_s=other,
                           mass_change=_relative_change(mass))
    kept = slice(result.transient_periods or 0, None)
    layer_mass = float(np.median(mass)) if mass.size else math.nan
    packing = layer_mass / (si.grain_density_kg_m3 * si.tribometer_length_m * si.slice_width_m * heights)
    row: dict[str, Any] = {
        "scene": "tribometer", "layer_height_m": si.layer_height_m, "tilt": s, "grain_shape": si.grain_shape,
        "mu_eff": result.mu, "mu_eff_stderr": result.mu_stderr, "flag": result.flag, "reason": result.reason,
        "drift_m_s": result.drift.mean, "drift_stderr_m_s": result.drift_stderr_m_s,
        "drift_stat_stderr_m_s": result.drift.stderr, "drift_naive_stderr_m_s": result.drift.stderr_naive,
        "drift_source": result.drift_source, "drift_velocity_m_s": result.drift_velocity_m_s,
        "drift_strobe_m_s": result.drift_strobe_m_s if not clumps else math.nan, "n_periods": result.n_periods,
        "n_periods_kept": result.drift.n, "transient_periods": result.transient_periods,
        "transient_end_s": (result.transient_periods * period if result.transient_periods is not None else math.nan),
        "drift_change": result.change, "drift_change_sigmas": result.change_sigmas,
        "mu_stat_stderr": result.mu_stat_stderr, "mu_sys_slider": result.mu_sys_slider,
        "height_kept_m": float(np.median(heights[kept])) if heights[kept].size else math.nan,
        "height_start_m": float(heights[kept][0]) if heights[kept].size else math.nan,
        "height_end_m": float(heights[-1]) if heights.size else math.nan,
        "packing_fraction": float(np.median(packing[kept])) if packing[kept].size else math.nan,
        "packing_fraction_start": float(packing[0]) if packing.size else math.nan, "layer_mass_kg": layer_mass,
        "n_frames": int(n)}
    row.update(basal_row(paths, si, derived, row, measured="mu from the drift"))
    return row


__all__ = ["DRIFT_COLUMNS", "FLAGS", "SEED_SCATTER", "TRIBOMETER_COLUMNS", "DriftSeries", "TribometerResult",
           "analyse_drift", "exact_slider_mu", "read_drift_series", "tribometer_row"]
