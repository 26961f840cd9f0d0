"""Measured (laser-style) profiles: a CSV of ``t_s, x_m, h_m`` through the same fits as the DEM runs.

Each time ``t_s`` holds one profile sampled on evenly spaced ``x_m`` (any number of samples,
noise allowed). Per profile: the section ``S = sum h dx``, the paper's polynomial fit (``W``,
``H``, residuals), the flatness, and the profile's deviation from the parabola
(:func:`physics.measures.parabola_deviation`, which decides the transient) with the section, centre
and second-moment width of the profile inside ``FLATNESS_WINDOW`` times the fitted support, so that
noise far from the droplet does not count.
The width used in the W^3 law is the polynomial's: a laser profile carries noise far from the
droplet, which the second moment would weigh with ``x^2``.

Then the spreading law (:mod:`postprocess.spreading`) and two fits of the local ``mu(H)`` to the
paper's Eq. (9), ``mu = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))``: ``height_law`` with the paper's
``mu_0`` and ``N`` held (:func:`physics.frictionlaws.fit_height_law`), and ``law``, the campaign
fit of :mod:`postprocess.law.height` on independent windows of this one series, which frees ``mu_0`` and
``N`` only where the profiles pin them and says why not otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.errors import ReadError
from campaign.layout import ResultPaths
from physics.frictionlaws import HeightLawFit, fit_height_law
from physics.measures import (ParabolaFit, fit_parabola, parabola_deviation, profile_moments, shape_deviation,
                              width_from_variance)
from postprocess.law.height import HeightLaw, RunWindows, fit_height_law_across, independent_windows
from physics.theory import gamma, inertial_number
from postprocess.pipeline import (ANALYSIS_VERSION, jsonable, finite_median, check_profile_options, line_details,
                                  result_columns, write_spreading_outputs)
from postprocess.spreading import SpreadingResult, analyse_spreading

COLUMNS = ("t_s", "x_m", "h_m")
#: Fewest samples of one profile.
MIN_SAMPLES = 8
#: The longest x span a profile may cover (m): the longest tray a spec allows (tray_length_mm <= 5000 mm).
MAX_X_SPAN_M = 5.0
#: The highest layer, in grain diameters: the depth-averaged law holds for layers a few to a few tens of grains
#: deep (the paper's H/d reaches about 30); a hundred times that is a unit slip, not a layer.
MAX_HEIGHT_D = 3000.0
#: The thinnest layer's peak height, in grain diameters: below half a grain there is no layer to profile.
MIN_HEIGHT_D = 0.5
#: The largest section S = sum h dx (m^2): the largest a spec allows (section_mm2 <= 10000 mm2).
MAX_SECTION_M2 = 0.01
#: The flatness and the deviation are measured where |x - x_c| < this fraction of the fitted W/2.
FLATNESS_WINDOW = 1.1


def read_profiles_csv(path: Path) -> pd.DataFrame:
    """The profiles of a CSV with columns ``t_s`` (s), ``x_m`` (m), ``h_m`` (m), sorted by t then x."""
    path = Path(path)
    try:
        table = pd.read_csv(path)
    except FileNotFoundError:
        raise ReadError(f"profiles file {path} does not exist; give a CSV with columns t_s, x_m, h_m") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ReadError(f"profiles file {path} is not a readable CSV ({exc}); "
                        f"give a CSV with a header line t_s,x_m,h_m") from None
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ReadError(f"profiles file {path} has no column {', '.join(repr(c) for c in missing)} "
                        f"(it has {', '.join(map(str, table.columns))}); the columns must be t_s (s), x_m (m), "
                        f"h_m (m): rename them, converting mm to m")
    for column in COLUMNS:
        values = pd.to_numeric(table[column], errors="coerce")
        bad = values.isna() | ~np.isfinite(values)
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise ReadError(f"profiles file {path}: column {column!r} holds {table[column].iloc[row]!r} on data row "
                            f"{row + 1}, which is not a finite number; fix or delete that row")
        table[column] = values.astype(float)
    if (table["t_s"] < 0).any():
        raise ReadError(f"profiles file {path}: t_s = {float(table['t_s'].min())!r} s is negative; times are counted "
                        f"from the start of shaking, >= 0 s")
    times = table["t_s"].to_numpy()
    back = np.flatnonzero(np.diff(times) < 0)
    if back.size:
        row = int(back[0]) + 1
        raise ReadError(f"profiles file {path}: data row {row + 1} has t_s = {float(times[row]):g} s after "
                        f"{float(times[row - 1]):g} s: profiles must follow each other in time (each profile's rows together, in increasing "
                        f"t_s); is this two files pasted together? keep one measurement per file")
    twice = table.duplicated(subset=["t_s", "x_m"], keep="first").to_numpy()
    if twice.any():
        row = int(np.flatnonzero(twice)[0])
        first = int(np.flatnonzero((table["t_s"] == table["t_s"].iloc[row]).to_numpy()
                                   & (table["x_m"] == table["x_m"].iloc[row]).to_numpy())[0])
        raise ReadError(f"profiles file {path}: data rows {first + 1} and {row + 1} both hold t_s = "
                        f"{float(table['t_s'].iloc[row]):g} s, x_m = {float(table['x_m'].iloc[row]):g} m "
                        f"({int(twice.sum())} such rows): each profile holds one h_m per x_m; remove the duplicated "
                        f"rows")
    counts = table.groupby("t_s").size()
    if len(counts) == 0 or counts.min() < MIN_SAMPLES:
        few = float(counts.idxmin()) if len(counts) else math.nan
        samples = int(counts.min()) if len(counts) else 0
        raise ReadError(f"profiles file {path}: the profile at t_s = {few} s has {samples} samples; "
                        f"each profile needs at least {MIN_SAMPLES} x_m values")
    return table.sort_values(["t_s", "x_m"], kind="stable").reset_index(drop=True)


def _unit_hint(value_m: float, expected_m: float) -> str:
    """What to check when ``value_m`` is far above ``expected_m``: a unit (mm, um) taken for metres."""
    if expected_m > 0 and value_m / expected_m > 30:
        return "are these mm (or um)? give metres"
    return "check the units (metres) and --grain-diameter-um"


def check_magnitudes(table: pd.DataFrame, grain_diameter_m: float, path: Path) -> None:
    """Refuse profiles whose sizes cannot be a granular layer on a tray: a ``ReadError`` naming the quantity,
    its value, the allowed range and what to do (``x spans 40,000 m: are these mm?``).

    The x span is at most :data:`MAX_X_SPAN_M` (the longest tray), the highest point between
    :data:`MIN_HEIGHT_D` and :data:`MAX_HEIGHT_D` grain diameters, and the section ``S = sum h dx`` at most
    :data:`MAX_SECTION_M2` (the largest a spec allows) and at least a grain's cross-section ``d^2``.
    """
    span = float(table["x_m"].max() - table["x_m"].min())
    if span > MAX_X_SPAN_M:
        raise ReadError(f"profiles file {path}: x_m spans {span:,.6g} m (from {table['x_m'].min():,.6g} to "
                        f"{table['x_m'].max():,.6g}), more than the longest tray of {MAX_X_SPAN_M:g} m: "
                        f"{_unit_hint(span, 0.2)}")
    peak = float(table["h_m"].max())
    d = grain_diameter_m
    if not MIN_HEIGHT_D * d <= peak <= MAX_HEIGHT_D * d:
        hint = _unit_hint(peak, 30 * d) if peak > MAX_HEIGHT_D * d else (
            "are these in m? (or is --grain-diameter-um right?)")
        ratio = f"{peak / d:,.0f}" if peak / d >= 100 else f"{peak / d:.3g}"
        raise ReadError(f"profiles file {path}: h_m reaches {peak:,.6g} m = {ratio} grain diameters "
                        f"(--grain-diameter-um {d * 1e6:g}); a layer's peak must lie between {MIN_HEIGHT_D:g} and "
                        f"{MAX_HEIGHT_D:g} d ({MIN_HEIGHT_D * d:.3g} to {MAX_HEIGHT_D * d:.3g} m): {hint}")
    sections = [float(g["h_m"].sum() * np.median(np.diff(g["x_m"].to_numpy()))) for _, g in table.groupby("t_s")]
    section = float(np.median(sections))
    if not d * d <= section <= MAX_SECTION_M2:
        hint = _unit_hint(section, 1e-4) if section > MAX_SECTION_M2 else "check the units (metres)"
        raise ReadError(f"profiles file {path}: the section S = sum h dx is {section:.4g} m^2 (median over the "
                        f"profiles), outside {d * d:.3g} (one grain, d^2) to {MAX_SECTION_M2:g} m^2 (section_mm2 <= "
                        f"{MAX_SECTION_M2 * 1e6:g} mm2): {hint}")


@dataclass(frozen=True)
class ProfileSeries:
    """Per-time results of the profile fits (arrays over time, SI units)."""

    t_s: np.ndarray
    section_m2: np.ndarray
    fits: list[ParabolaFit]
    shape_deviation: np.ndarray
    profile_deviation: np.ndarray

    @property
    def width_fit_m(self) -> np.ndarray:
        return np.array([f.width_m for f in self.fits])

    @property
    def height_m(self) -> np.ndarray:
        return np.array([f.height_m for f in self.fits])

    @property
    def residual_rms(self) -> np.ndarray:
        return np.array([f.residual_rms for f in self.fits])


def fit_profiles(table: pd.DataFrame) -> ProfileSeries:
    """Section, polynomial fit and shape deviation of each profile of a ``t_s, x_m, h_m`` table."""
    times, sections, fits, deviations, gaps = [], [], [], [], []
    for t, group in table.groupby("t_s", sort=True):
        x = group["x_m"].to_numpy()
        h = group["h_m"].to_numpy()
        dx = float(np.median(np.diff(x))) if x.size > 1 else math.nan
        fit = fit_parabola(x, h)
        deviation = gap = math.nan
        if fit.ok:
            window = np.abs(x - fit.centre_m) < FLATNESS_WINDOW * fit.width_m / 2
            centre, variance, fourth = profile_moments(x[window], h[window])
            deviation = shape_deviation(variance, fourth)
            gap = parabola_deviation(x, h, float(width_from_variance(variance)), float(h[window].sum() * dx),
                                     float(centre))
        times.append(float(t))
        sections.append(float(h.sum() * dx))
        fits.append(fit)
        deviations.append(deviation)
        gaps.append(gap)
    return ProfileSeries(np.array(times), np.array(sections), fits, np.array(deviations), np.array(gaps))


@dataclass(frozen=True)
class MeasuredResult:
    series: ProfileSeries
    spreading: SpreadingResult
    height_law: HeightLawFit
    law: HeightLaw
    section_m2: float


def analyse_measured(table: pd.DataFrame, amplitude_m: float, frequency_hz: float,
                     grain_diameter_m: float) -> MeasuredResult:
    """Steps 3-5 on measured profiles: fits, W^3 law, mu_eff, local mu(H) and the Eq. (9) fit.

    Parameters
    ----------
    table : pandas.DataFrame
        Columns ``t_s`` (s), ``x_m`` (m), ``h_m`` (m) (see :func:`read_profiles_csv`).
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    grain_diameter_m : float
        ``d`` (m), for the height law.
    """
    series = fit_profiles(table)
    result = analyse_spreading(series.t_s, series.width_fit_m, series.height_m, series.profile_deviation,
                               series.section_m2, amplitude_m, frequency_hz, width_fit_m=series.width_fit_m)
    section = result.section_m2
    held = fit_height_law(result.local.height_m, result.local.mu, grain_diameter_m)
    fitted = result.in_fit
    windows = independent_windows(series.t_s[fitted], series.width_fit_m[fitted], series.height_m[fitted], section,
                                  amplitude_m, frequency_hz)
    law = fit_height_law_across([RunWindows("profiles", "profiles", grain_diameter_m, windows)])
    return MeasuredResult(series, result, held, law, section)


def law_summary(law: HeightLaw) -> dict:
    """The Eq. (9) fit of one measured series, for its summary.json: what is pinned, and why the rest is not."""
    return {"level": law.level, "mu_0": law.mu_0.as_dict(), "n_grains": law.n_grains.as_dict(),
            "mu_inf": {k: v.as_dict() for k, v in law.mu_inf.items()},
            "trend": {"d_mu_d_height_d": law.trend.as_dict(), "verdict": law.trend_verdict},
            "attempts": [{"level": a.level, "accepted": a.accepted, "reason": a.reason} for a in law.attempts],
            "height_span_d": list(law.height_span_d)}


def process_profiles(csv_path: Path, amplitude_m: float, frequency_hz: float, out: Path,
                     grain_diameter_m: float = 300e-6) -> dict[str, Any]:
    """``postprocess profiles``: measured profiles to spreading.csv, local_friction.csv and summary.json."""
    check_profile_options(amplitude_m, frequency_hz, grain_diameter_m)
    table = read_profiles_csv(csv_path)
    check_magnitudes(table, grain_diameter_m, Path(csv_path))
    measured = analyse_measured(table, amplitude_m, frequency_hz, grain_diameter_m)
    series, result = measured.series, measured.spreading
    frames = pd.DataFrame({
        "t_s": series.t_s, "width_m": series.width_fit_m, "width_fit_m": series.width_fit_m,
        "height_m": series.height_m, "section_m2": series.section_m2, "residual_rms": series.residual_rms,
        "residual_centre": [f.residual_centre for f in series.fits],
        "residual_edge": [f.residual_edge for f in series.fits], "shape_deviation": series.shape_deviation,
        "profile_deviation": series.profile_deviation,
        "in_fit": result.in_fit})
    out = Path(out)
    write_spreading_outputs(out, frames, result)
    fitted = frames[frames["in_fit"]]
    summary = {"source": str(csv_path), "amplitude_m": amplitude_m, "frequency_hz": frequency_hz,
               "grain_diameter_m": grain_diameter_m, "gamma": float(gamma(amplitude_m, frequency_hz)),
               "inertial_number": float(inertial_number(amplitude_m, frequency_hz, grain_diameter_m))}
    summary.update(result_columns(result))
    summary.update(line_details(result))
    summary.update({"residual_centre": finite_median(fitted["residual_centre"]) if len(fitted) else math.nan,
                    "residual_edge": finite_median(fitted["residual_edge"]) if len(fitted) else math.nan,
                    "height_law": measured.height_law.as_dict(), "law": law_summary(measured.law),
                    "analysis_version": ANALYSIS_VERSION})
    summary = jsonable(summary)
    atomic.write_json(ResultPaths(out).summary, summary)
    return summary
