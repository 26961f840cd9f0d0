"""A postprocessed campaign's runs as one stored table: the study tables of docs/ that tests read instead of running
the study again (docs/tribometer/*.csv, as docs/fidelity/*.csv are the ladders').

One row per run of ``results/runs.csv`` (the columns of :data:`STUDY_COLUMNS` it has), with the run's planned
parameters that set the study apart (scene, grain shape, layer height in d: the tribometer's H, the droplet's S over its
box width; the droplet's section; the tribometer's tilt, box length, settling and shaking) and the CPU seconds
LIGGGHTS used (state.json ``cpu_s``). Written with
``.venv/bin/python -c "from studies.tables import write_study_table; write_study_table('DIR', 'OUT.csv')"`` after
``campaign run DIR`` and ``postprocess DIR``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.layout import CampaignLayout
from campaign.record import RunRecord
from campaign.running.recovery import read_state
from physics.frictionlaws import MU_0, N_GRAINS, deep_layer_friction, fit_height_law
from physics.theory import inertial_number
from physics.tribometer import stress_ratio_between
from postprocess.figures.tribometer import DropletPoint, plot_tribometer_heights
from postprocess.spreading import USABLE_FLAGS
from postprocess.tribometer_report import droplet_points, height_series, tribometer_points

#: runs.csv columns a study table keeps, when the table has them
STUDY_COLUMNS = ["run_id", "seed", "amplitude_m", "frequency_hz", "gamma", "mu_eff", "mu_eff_stderr", "mu_stat_stderr",
                 "flag", "reason", "drift_m_s", "drift_stderr_m_s", "transient_periods", "n_periods_kept",
                 "mu_sys_slider", "height_kept_m", "height_start_m", "height_end_m", "packing_fraction",
                 "packing_fraction_start", "section_m2", "basal_friction", "basal_friction_stderr", "basal_flag",
                 "w3_slope_m3_s", "mu_drift", "overlap_p99_d"]


def study_table(directory: Path | str) -> pd.DataFrame:
    """The study table of the postprocessed campaign in ``directory`` (module docstring)."""
    layout = CampaignLayout(Path(directory)).require()
    runs = pd.read_csv(layout.results_table)
    rows = []
    for _, row in runs.iterrows():
        record = RunRecord.read(layout.run(str(row["run_id"])))
        si, d = record.parameters, record.parameters.grain_diameter_m
        tribometer = si.scene == "tribometer"
        nan = float("nan")
        planned = {"scene": si.scene, "grain_shape": si.grain_shape,
                   # the droplet's: its mean height in the box before release, S / box width
                   "layer_height_d": si.layer_height_m / d if tribometer else si.section_m2 / si.box_width_m / d,
                   "layer_height_m": si.layer_height_m if tribometer else nan,
                   "planned_section_m2": nan if tribometer else si.section_m2, "tilt": si.tilt if tribometer else nan,
                   "tribometer_length_d": si.tribometer_length_m / d if tribometer else nan,
                   "tribometer_settle_periods": si.tribometer_settle_periods if tribometer else nan,
                   "tribometer_shake_periods": si.tribometer_shake_periods if tribometer else nan,
                   "grain_diameter_m": d,
                   "n_grains": record.derived.get("n_grains"), "n_particles": record.derived.get("n_particles"),
                   "cpu_s": read_state(layout.run(str(row["run_id"]))).cpu_s}
        rows.append({**{c: row[c] for c in STUDY_COLUMNS if c in row}, **planned})
    return pd.DataFrame(rows)


def write_study_table(directory: Path | str, path: Path | str) -> Path:
    """:func:`study_table` written to ``path`` (CSV, 6 significant digits)."""
    atomic.write_text(Path(path), study_table(directory).to_csv(index=False, float_format="%.6g"))
    return Path(path)


#: what makes a point of a study table (the seeds of one point are its rows)
POINT_KEYS = ["scene", "grain_shape", "layer_height_d", "tilt", "tribometer_length_d", "tribometer_settle_periods",
              "tribometer_shake_periods"]


def point_summary(table: pd.DataFrame) -> pd.DataFrame:
    """One row per point of a study table: its keys, the runs with a mu, mu's mean, sd and error of the mean (and
    ``mu_error``, that or a single run's own bar, which tests/test_tribometer_runs.py shows honest), the rms of
    the runs' bars and of their per-period errors (the tribometer's), the floor's friction, the measured height (the
    tribometer's over its kept periods, the droplet's mean over its fitted frames, in d) and the CPU a run."""
    rows = []
    keys = [k for k in POINT_KEYS if k in table]
    for key, part in table.groupby(keys, sort=True, dropna=False):
        usable = part[part["flag"].isin(USABLE_FLAGS) & part["mu_eff"].notna()]
        mu = usable["mu_eff"].to_numpy(dtype=float)
        sd = float(mu.std(ddof=1)) if mu.size > 1 else float("nan")
        d = part["grain_diameter_m"].astype(float)
        height = (usable["height_kept_m"] if key[0] == "tribometer" else
                  (usable["height_start_m"] + usable["height_end_m"]) / 2.0).astype(float) / d[usable.index]
        stat = usable.get("mu_stat_stderr", pd.Series(dtype=float)).astype(float)
        rows.append({**dict(zip(keys, key)), "runs": len(part), "n": int(mu.size),
                     "mu_mean": float(mu.mean()) if mu.size else float("nan"), "mu_sd": sd,
                     "mu_sem": sd / mu.size ** 0.5 if mu.size > 1 else float("nan"),
                     "bar_rms": float((usable["mu_eff_stderr"].astype(float) ** 2).mean() ** 0.5),
                     # the point's error: the seeds' error of the mean, a single run's own bar
                     "mu_error": sd / mu.size ** 0.5 if mu.size > 1 else
                     float(usable["mu_eff_stderr"].astype(float).mean()) if mu.size else float("nan"),
                     "stat_rms": float((stat ** 2).mean() ** 0.5) if stat.notna().any() else float("nan"),
                     "basal_friction": float(usable["basal_friction"].astype(float).mean()),
                     "height_d": float(height.mean()), "cpu_s": float(part["cpu_s"].astype(float).mean()),
                     "gamma": float(part["gamma"].astype(float).mean()),
                     "amplitude_m": float(part["amplitude_m"].astype(float).mean()),
                     "frequency_hz": float(part["frequency_hz"].astype(float).mean()),
                     "grain_diameter_m": float(d.mean()), "n_grains": float(part["n_grains"].astype(float).mean()),
                     "flags": " ".join(f"{f}:{c}" for f, c in part["flag"].value_counts().items())})
    return pd.DataFrame(rows)


def points_markdown(points: pd.DataFrame) -> str:
    """:func:`point_summary` as a markdown table (docs/dem-vs-paper.md, docs/scene.md)."""
    head = ("| scene | grains | H (d) | tilt | box (d) | seeds with a μ | μ ± error of the mean | sd between seeds | "
            "rms bar (per-period) | floor's μ_b | H measured (d) | CPU s a run | flags |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for p in points.itertuples():
        tribometer = p.scene == "tribometer"
        lines.append(
            f"| {p.scene} | {p.grain_shape} | {p.layer_height_d:.3g} | {f'{p.tilt:g}' if tribometer else '–'} | "
            f"{f'{p.tribometer_length_d:g}' if tribometer else '–'} | {p.n} of {p.runs} | "
            f"{p.mu_mean:.3f} ± {p.mu_error:.3f}{'' if p.n > 1 else ' (its bar)'} | "
            f"{f'{p.mu_sd:.3f}' if p.n > 1 else '–'} | {p.bar_rms:.3f} "
            f"({f'{p.stat_rms:.3f}' if tribometer else '–'}) | {p.basal_friction:.3f} | {p.height_d:.2f} | "
            f"{p.cpu_s:.3g} | {p.flags} |")
    return "\n".join(lines) + "\n"


def read_study_tables(paths: list[Path | str]) -> pd.DataFrame:
    """Stored study tables (:func:`write_study_table`) as one table."""
    return pd.concat([pd.read_csv(p) for p in paths], ignore_index=True)


#: a mu point "within 5%": two standard errors of its mean within this fraction of mu (docs/fidelity.md)
TOLERANCE = 0.05


def seeds_for_tolerance(mu: float, sd: float, tolerance: float = TOLERANCE) -> int:
    """Seeds whose mean has two standard errors within ``tolerance`` of ``mu``: ``(2 sd / (tolerance mu))^2``
    rounded up, at least one."""
    if not (math.isfinite(mu) and math.isfinite(sd) and mu > 0 and tolerance > 0):
        raise ValueError(f"seeds_for_tolerance: mu = {mu!r}, sd = {sd!r}, tolerance = {tolerance!r}: mu and tolerance "
                         "must be positive and sd finite (a point needs at least 2 seeds with a mu for its sd)")
    return max(1, math.ceil((2.0 * sd / (tolerance * mu)) ** 2))


def point_cost(point: pd.Series, tolerance: float = TOLERANCE) -> dict[str, float]:
    """What one mu point of a :func:`point_summary` row costs within ``tolerance``: the seeds it needs (from its seeds'
    scatter, :func:`seeds_for_tolerance`) and the CPU seconds a run and a point."""
    seeds = seeds_for_tolerance(float(point["mu_mean"]), float(point["mu_sd"]), tolerance)
    return {"seeds": seeds, "cpu_s_run": float(point["cpu_s"]), "cpu_s_point": seeds * float(point["cpu_s"])}


@dataclass(frozen=True)
class HeightTrend:
    """The tribometer's mu against H (d) of one grain shape: a straight line weighted by the points' errors of the
    mean (slope per d, its error, the line's chi2 per degree of freedom), Eq. (9) fitted with ``mu_inf`` free and the
    paper's ``mu_0``, ``N`` (its mu_inf and rms residual over the points' errors), and the paper's Eq. (9) at
    ``mu_inf = mu_P(I)``: its mu at the lowest and highest H of the points."""

    grain_shape: str
    heights_d: tuple[float, ...]
    slope_per_d: float
    slope_stderr: float
    line_chi2_dof: float
    eq9_mu_inf: float
    eq9_rms_pull: float
    paper_mu_inf: float
    paper_mu_low: float
    paper_mu_high: float


def _eq9(height_d: np.ndarray, mu_inf: float) -> np.ndarray:
    return mu_inf + (MU_0 - mu_inf) * np.exp(-height_d / N_GRAINS)


def height_trend(points: pd.DataFrame, grain_shape: str) -> HeightTrend:
    """:class:`HeightTrend` of the tribometer points of ``grain_shape`` (at least 2 heights with an error)."""
    part = points[(points["scene"] == "tribometer") & (points["grain_shape"] == grain_shape)
                  & np.isfinite(points["mu_mean"])].sort_values("height_d")
    h, mu = part["height_d"].to_numpy(float), part["mu_mean"].to_numpy(float)
    error = part["mu_error"].to_numpy(float)
    if h.size < 2 or not np.all(error > 0):
        raise ValueError(f"height_trend: grain_shape {grain_shape!r} has {h.size} tribometer heights with an error; "
                         "it needs at least 2 (run the spec at more layer_height_d)")
    w = 1.0 / error ** 2
    design = np.column_stack([np.ones_like(h), h])
    covariance = np.linalg.inv(design.T @ (design * w[:, None]))
    intercept, slope = covariance @ (design.T @ (w * mu))
    chi2 = float(np.sum(w * (mu - intercept - slope * h) ** 2))
    d = float(part["grain_diameter_m"].iloc[0])
    fit = fit_height_law(h * d, mu, d)
    pulls = (mu - _eq9(h, fit.mu_inf)) / error
    a, f = float(part["amplitude_m"].iloc[0]), float(part["frequency_hz"].iloc[0])
    mu_p = float(deep_layer_friction(inertial_number(a, f, d)))
    paper = _eq9(np.array([h[0], h[-1]]), mu_p)
    return HeightTrend(grain_shape, tuple(map(float, h)), float(slope), float(math.sqrt(covariance[1, 1])),
                       chi2 / max(1, h.size - 2), float(fit.mu_inf), float(np.sqrt(np.mean(pulls ** 2))), mu_p,
                       float(paper[0]), float(paper[1]))


def tribometer_at(points: pd.DataFrame, grain_shape: str, height_d: float) -> tuple[float, float]:
    """The tribometer's mu (and its error) of ``grain_shape`` at ``height_d``, linear between its two measured heights
    around it (the nearest two at an end); the error from the two points' errors of the mean."""
    part = points[(points["scene"] == "tribometer") & (points["grain_shape"] == grain_shape)
                  & np.isfinite(points["mu_mean"])].sort_values("height_d")
    h = part["height_d"].to_numpy(float)
    if h.size < 2:
        raise ValueError(f"tribometer_at: grain_shape {grain_shape!r} has {h.size} tribometer heights; it needs 2")
    upper = int(np.clip(np.searchsorted(h, height_d), 1, h.size - 1))
    lo, hi = part.iloc[upper - 1], part.iloc[upper]
    t = (height_d - lo["height_d"]) / (hi["height_d"] - lo["height_d"])
    error = [float(p["mu_error"]) for p in (lo, hi)]
    return (float((1 - t) * lo["mu_mean"] + t * hi["mu_mean"]), float(math.hypot((1 - t) * error[0], t * error[1])))


def locality(points: pd.DataFrame) -> pd.DataFrame:
    """Per droplet point of :func:`point_summary`: its mu_eff at its measured mean height against the tribometer's
    mu of the same grains there (:func:`tribometer_at`), the difference, its size in errors, and the stress ratio K
    that would turn the tribometer's mu into the droplet's mu_eff (:func:`physics.tribometer.stress_ratio_between`)."""
    rows = []
    for p in points[(points["scene"] == "droplet") & np.isfinite(points["mu_mean"])].itertuples():
        mu_t, error_t = tribometer_at(points, p.grain_shape, p.height_d)
        error_d = p.mu_error
        error = math.hypot(error_d, error_t)
        rows.append({"grain_shape": p.grain_shape, "height_d": p.height_d, "droplet_mu": p.mu_mean,
                     "droplet_error": error_d, "tribometer_mu": mu_t, "tribometer_error": error_t,
                     "difference": p.mu_mean - mu_t, "difference_error": error,
                     "sigmas": (p.mu_mean - mu_t) / error, "stress_ratio": stress_ratio_between(p.mu_mean, mu_t,
                                                                                               p.gamma)})
    return pd.DataFrame(rows)


def locality_markdown(table: pd.DataFrame) -> str:
    """:func:`locality` as a markdown table (docs/dem-vs-paper.md)."""
    lines = ["| grains | droplet's mean H (d) | droplet's μ_eff | tribometer's μ at that H | droplet − tribometer | "
             "in errors | K that would make the difference |", "|---|---|---|---|---|---|---|"]
    for r in table.itertuples():
        lines.append(f"| {r.grain_shape} | {r.height_d:.2f} | {r.droplet_mu:.3f} ± {r.droplet_error:.3f} | "
                     f"{r.tribometer_mu:.3f} ± {r.tribometer_error:.3f} | {r.difference:+.3f} ± "
                     f"{r.difference_error:.3f} | {r.sigmas:+.1f} | {r.stress_ratio:.2f} |")
    return "\n".join(lines) + "\n"


def cost_markdown(points: pd.DataFrame, reference: pd.Series, tolerance: float = TOLERANCE) -> str:
    """Each point's CPU for a mu within ``tolerance`` (:func:`point_cost`) against ``reference``'s (the droplet's),
    as a markdown table (docs/fidelity.md)."""
    base = point_cost(reference, tolerance)["cpu_s_point"]
    lines = ["| scene | grains | H (d) | bodies | CPU s a run | μ ± sd between seeds (seeds) | seeds for 5% | "
             "CPU s a μ point | against the droplet's |", "|---|---|---|---|---|---|---|---|---|"]
    for _, p in points.iterrows():
        cost = point_cost(p, tolerance)
        lines.append(f"| {p['scene']} | {p['grain_shape']} | {p['layer_height_d']:.3g} | {p['n_grains']:.0f} | "
                     f"{cost['cpu_s_run']:.3g} | {p['mu_mean']:.3f} ± {p['mu_sd']:.3f} ({p['n']}) | {cost['seeds']} | "
                     f"{cost['cpu_s_point']:.3g} | {cost['cpu_s_point'] / base:.2f} |")
    return "\n".join(lines) + "\n"


def draw_study_figure(tables: list[Path | str], stem: Path | str, note: str = "",
                      windows: list[Path | str] = ()) -> list[Path]:
    """The tribometer's mu(H) with Eq. (9) and the droplet's mu_eff beside it
    (:func:`postprocess.tribometer_report.height_series`) from stored study tables, and the droplet's local mu of
    the stored ``windows`` (copies of a droplet campaign's results/law_windows.csv: H in d, mu and its error per
    window); PNG and SVG at ``stem``."""
    table = read_study_tables(tables)
    series, marks = height_series(tribometer_points(table), droplet_points(table))
    colour = marks[0].colour if marks else "0.4"
    local = [DropletPoint("droplet, local μ of its windows", colour, float(w.height_d), float(w.mu),
                          float(w.mu_stderr)) for path in windows for w in pd.read_csv(path).itertuples()]
    return plot_tribometer_heights(stem, series, marks, note, local)


__all__ = ["POINT_KEYS", "STUDY_COLUMNS", "TOLERANCE", "HeightTrend", "cost_markdown", "draw_study_figure", "height_trend", "locality",
           "locality_markdown", "point_cost", "point_summary", "points_markdown", "read_study_tables",
           "seeds_for_tolerance", "study_table", "tribometer_at", "write_study_table"]
