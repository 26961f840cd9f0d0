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
fit of :mod:`postprocess.lawfit` on independent windows of this one series, which frees ``mu_0`` and
``N`` only where the profiles pin them and says why not otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from campaign.errors import ReadError
from physics.frictionlaws import HeightLawFit, fit_height_law
from physics.measures import (ParabolaFit, fit_parabola, parabola_deviation, profile_moments, shape_deviation,
                              width_from_variance)
from postprocess.lawfit import HeightLaw, RunWindows, fit_height_law_across, independent_windows
from postprocess.spreading import SpreadingResult, analyse_spreading

COLUMNS = ("t_s", "x_m", "h_m")
#: Fewest samples of one profile.
MIN_SAMPLES = 8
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
    counts = table.groupby("t_s").size()
    if len(counts) == 0 or counts.min() < MIN_SAMPLES:
        few = float(counts.idxmin()) if len(counts) else math.nan
        samples = int(counts.min()) if len(counts) else 0
        raise ReadError(f"profiles file {path}: the profile at t_s = {few} s has {samples} samples; "
                        f"each profile needs at least {MIN_SAMPLES} x_m values")
    return table.sort_values(["t_s", "x_m"], kind="stable").reset_index(drop=True)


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
    fitted = series.t_s >= result.transient_end_s if math.isfinite(result.transient_end_s) else series.t_s < 0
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
