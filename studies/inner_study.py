"""The inner-state study of issue 19 (part 4): the floor's friction, K and R against the layer's height.

Two driving points of the paper's Fig. 2 (a = 0.25 and 0.39 mm at f = 28 Hz), sections from a layer about 2 grains
deep to about 20 (the section S = H0 x box width, H0 the layer's mean height when the box is removed), at least 4 seeds
each. :func:`inner_study_spec` builds the spec (a dict that :func:`campaign.planning.plan.plan_spec` plans, with a
preset and a box given by the caller); the lead runs it (``campaign run``/``submit``, then ``postprocess``) when the
production defaults are settled. :func:`inner_study_tables` reads the postprocessed campaign and writes, per point
(amplitude and section), mu_eff(H), mu_b(H), K(H) and R(H) with their errors to ``results/inner_study.csv``, and the
figure of the four against H with the paper's law (:mod:`studies.inner_study_chart`).

H is the measured one: the parabola fit's peak height, averaged over the start and the end of each run's fitted
window, then over the seeds. A point's value is the mean over its seeds with the error sd/sqrt(n) (n >= 2 seeds with
a value), or the single run's own bar.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.errors import LayoutError, SpecError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY, PRESETS
from physics.linefit import weighted_least_squares
from studies.inner_study_chart import plot_inner_study

__all__ = ["STUDY_AMPLITUDES_MM", "STUDY_FREQUENCY_HZ", "STUDY_HEIGHTS_D", "STUDY_SEEDS", "InnerStudyTables",
           "height_trend", "inner_study_spec", "inner_study_tables", "markdown_study_table", "point_table"]

#: The paper's Fig. 2 driving: a = 0.25 and 0.39 mm at f = 28 Hz.
STUDY_AMPLITUDES_MM = (0.25, 0.39)
STUDY_FREQUENCY_HZ = 28.0
#: Mean heights of the released layer in grain diameters, about evenly spaced in log H from 2 d to 20 d.
STUDY_HEIGHTS_D = (2.0, 3.2, 5.0, 8.0, 12.6, 20.0)
#: Seeds per point, at least (the seeds' scatter is the honest error of a point).
STUDY_SEEDS = 4
#: The quantities of the table: column of runs.csv -> name in inner_study.csv (each with _err beside it).
STUDY_QUANTITIES = {"mu_eff": "mu_eff", "basal_friction": "mu_b", "stress_ratio_core": "K", "stress_ratio_mid": "K_mid",
                    "response_factor": "R"}


def _resolved(key: str, preset: str, keys: dict[str, Any]) -> Any:
    return keys.get(key, PRESETS[preset].get(key, BY_KEY[key].default))


def inner_study_spec(preset: str, box_width_mm: float, *, seeds: int = STUDY_SEEDS,
                     heights_d: tuple[float, ...] = STUDY_HEIGHTS_D,
                     amplitudes_mm: tuple[float, ...] = STUDY_AMPLITUDES_MM, **keys: Any) -> dict[str, Any]:
    """The study's spec as a dict (plan it with :func:`campaign.planning.plan.plan_spec`).

    Parameters
    ----------
    preset : str
        The preset every other key comes from (``smoke``, ``demo``, ``production``).
    box_width_mm : float
        The confining box's width Lx (mm): the section of height H0 is H0 x Lx.
    seeds : int
        Seed replicates per point (:data:`STUDY_SEEDS` by default: fewer are for tests only).
    heights_d : tuple of float
        The released layer's mean heights, in grain diameters.
    amplitudes_mm : tuple of float
        The tray's amplitudes (mm), at :data:`STUDY_FREQUENCY_HZ`.
    **keys
        Any other spec key (``tray_length_mm``, ``shake_s``, ...), set for every run.

    Raises
    ------
    SpecError
        An unknown preset, fewer than one seed, or no heights; the planner checks the rest.
    """
    if preset not in PRESETS:
        raise SpecError(f"preset {preset!r} is not one of {', '.join(PRESETS)}")
    if not (isinstance(seeds, int) and seeds >= 1):
        raise SpecError(f"seeds = {seeds!r} is not allowed: at least 1 ({STUDY_SEEDS} for the study)")
    if not heights_d or not all(h > 0 for h in heights_d):
        raise SpecError(f"heights_d = {heights_d!r}: give positive heights in grain diameters (the study: "
                        f"{STUDY_HEIGHTS_D})")
    d_mm = float(_resolved("grain_diameter_um", preset, keys)) * 1e-3
    sections = [round(h * d_mm * box_width_mm, 4) for h in heights_d]
    return {"preset": preset, "box_width_mm": box_width_mm, **keys,
            "grid": {"amplitude_mm": list(amplitudes_mm), "frequency_hz": [STUDY_FREQUENCY_HZ],
                     "section_mm2": sections, "seed": list(range(seeds))}}


def _combined(values: pd.Series, bars: pd.Series) -> tuple[float, float, int]:
    ok = np.isfinite(values.to_numpy(dtype=float))
    v, b = values.to_numpy(dtype=float)[ok], bars.to_numpy(dtype=float)[ok]
    if v.size == 0:
        return math.nan, math.nan, 0
    if v.size == 1:
        return float(v[0]), float(b[0]), 1
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)), int(v.size)


def point_table(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per point (amplitude, planned section) of a runs.csv table: H (m) and H/d, and each of
    :data:`STUDY_QUANTITIES` with its error (module docstring), sorted by amplitude and H."""
    rows = []
    for (amplitude, section), group in runs.groupby(["amplitude_m", "planned_section_m2"], sort=True):
        d = float(group["grain_diameter_m"].iloc[0])
        heights = (group["height_start_m"].astype(float) + group["height_end_m"].astype(float)) / 2
        height, height_err, _ = _combined(heights, pd.Series(np.full(len(heights), math.nan)))
        row: dict[str, Any] = {"amplitude_m": amplitude, "frequency_hz": float(group["frequency_hz"].iloc[0]),
                               "planned_section_m2": section, "inertial_number": float(group["inertial_number"].iloc[0]),
                               "grain_diameter_m": d, "n_runs": len(group), "height_m": height,
                               "height_err_m": height_err, "height_over_d": height / d}
        for column, name in STUDY_QUANTITIES.items():
            bars = group.get(f"{column}_stderr", pd.Series(np.full(len(group), math.nan)))
            value, err, n = _combined(group[column].astype(float), bars.astype(float))
            row.update({name: value, f"{name}_err": err, f"{name}_n": n})
        rows.append(row)
    return pd.DataFrame(rows).sort_values(["amplitude_m", "height_m"], ignore_index=True)


@dataclass(frozen=True)
class InnerStudyTables:
    """What :func:`inner_study_tables` wrote: the table (and its path) and the figure's paths."""

    table: pd.DataFrame
    table_path: Path
    figure: list[Path]


def inner_study_tables(directory: Path) -> InnerStudyTables:
    """From a postprocessed campaign folder: results/inner_study.csv and the figure (module docstring)."""
    layout = CampaignLayout(Path(directory))
    if not layout.results_table.is_file():
        raise LayoutError(f"{layout.results_table} is missing: postprocess the campaign first (postprocess "
                          f"{layout.root})")
    runs = pd.read_csv(layout.results_table)
    missing = [c for c in ("height_start_m", "height_end_m", *STUDY_QUANTITIES) if c not in runs.columns]
    if missing:
        raise LayoutError(f"{layout.results_table} has no {', '.join(missing)}: postprocess it again with this "
                          f"version (postprocess {layout.root} --force)")
    table = point_table(runs)
    path = layout.inner_study_table
    atomic.write_text(path, table.to_csv(index=False, float_format="%.10g"))
    figure = plot_inner_study(table, layout.figure("inner_study"))
    return InnerStudyTables(table, path, figure)


def height_trend(table: pd.DataFrame, quantity: str, below_d: float = 8.0) -> pd.DataFrame:
    """Per amplitude, the weighted straight line of ``quantity`` against H/d over the points at or below ``below_d``
    (the paper's thin-layer range, Eq. (9)'s N = 7.8): its slope per grain diameter and the slope's standard error
    (weights 1/err^2; the error scaled by the fit's reduced chi^2 when that exceeds 1), the points used, and the
    paper's own slope of Eq. (9) over the same heights (mu_inf = mu_P(I), mu_0 = 0.37) for a friction."""
    from studies.inner_study_chart import paper_law

    rows = []
    for amplitude, group in table.groupby("amplitude_m", sort=True):
        used = group[(group["height_over_d"] <= below_d) & np.isfinite(group[quantity]) &
                     np.isfinite(group[f"{quantity}_err"]) & (group[f"{quantity}_err"] > 0)]
        slope = slope_err = paper = math.nan
        if len(used) >= 2:
            x = used["height_over_d"].to_numpy(float)
            y = used[quantity].to_numpy(float)
            coef, cov, chi2 = weighted_least_squares(np.column_stack([np.ones_like(x), x]), y,
                                                     used[f"{quantity}_err"].to_numpy(float) ** 2)
            dof = len(x) - 2
            scale = max(chi2 / dof, 1.0) if dof > 0 else 1.0
            slope, slope_err = float(coef[1]), float(math.sqrt(cov[1, 1] * scale))
            if quantity in ("mu_eff", "mu_b"):
                law = paper_law(x, float(group["inertial_number"].iloc[0]))
                paper = float(np.polyfit(x, law, 1)[0])
        rows.append({"amplitude_m": amplitude, "quantity": quantity, "points": int(len(used)),
                     "slope_per_d": slope, "slope_err": slope_err, "paper_slope_per_d": paper})
    return pd.DataFrame(rows)


def markdown_study_table(table: pd.DataFrame) -> str:
    """The study's points as docs/dem-vs-paper.md shows them (from its stored copy, docs/inner/study.csv)."""
    lines = ["| a (mm) | S (mm²) | H/d | runs | μ_eff | μ_b | K_mid | R |", "|---|---|---|---|---|---|---|---|"]

    def cell(row: pd.Series, name: str) -> str:
        return "–" if not np.isfinite(row[name]) else f"{row[name]:.3f} ± {row[f'{name}_err']:.3f}"

    for _, row in table.iterrows():
        lines.append(f"| {row['amplitude_m'] * 1e3:g} | {row['planned_section_m2'] * 1e6:g} | "
                     f"{row['height_over_d']:.2f} | {int(row['n_runs'])} | {cell(row, 'mu_eff')} | "
                     f"{cell(row, 'mu_b')} | "
                     f"{cell(row, 'K_mid')} | {cell(row, 'R')} |")
    return "\n".join(lines) + "\n"
