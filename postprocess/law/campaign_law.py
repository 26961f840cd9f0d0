"""``results/friction_law.json``: the friction law of a whole campaign, from the runs' results.

Reads ``results/runs.csv`` and every ok run's ``spreading.csv`` (through :mod:`campaign.layout`),
cuts each run's fitted frames into independent windows, and fits Eq. (9) across runs
(:mod:`postprocess.law.height`), then ``mu_P(I)``, ``zeta`` and Eq. (10) (:mod:`postprocess.law.inertial`).
A driving condition is one (a, f) pair (and d, when the campaign varies it): its runs (sections,
replicates, any other knob) share one ``mu_inf``; its seed replicates (runs of one point: every run parameter but
the seed, from ``results/points.csv``) measure the run-to-run offset. Runs not flagged ``ok`` are left out, with
their flag. Each run is also set beside the paper's Eq. (10) at its own heights and I (:mod:`postprocess.law.paper`).

Writes, atomically: ``results/friction_law.json`` (every parameter with its error and status,
the levels tried and why each was rejected, the noise model, the trend, the paper's values) and
``results/law_windows.csv`` (the windows the fit used: one row each, with ``mu``, its error under
the fitted covariance and ``zeta``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.layout import CampaignLayout
from physics.frictionlaws import deep_layer_friction
from physics.theory import gamma, inertial_number
from postprocess.law.height import (DIRECTIONS, LEVEL_MEANING, PAPER, HeightLaw, RunWindows, fit_height_law_across,
                                     independent_windows)
from postprocess.law.inertial import DeepParabola, ZetaPoints, equation_10, fit_deep_parabola, zeta_points
from postprocess.law.paper import (DeepAgainstPaper, PaperComparison, deep_against_paper, paper_trend,
                                    runs_against_paper)
from postprocess.law.runtrend import RunTrend, run_trend
from postprocess.spreading import USABLE_FLAGS

WINDOW_COLUMNS = ["run_id", "condition", "t_s", "height_m", "height_d", "mu", "mu_stderr", "zeta", "zeta_stderr"]


@dataclass(frozen=True)
class Condition:
    """One driving condition: its key, a (m), f (Hz), d (m), Gamma, I, and its runs."""

    key: str
    amplitude_m: float
    frequency_hz: float
    grain_diameter_m: float
    gamma: float
    inertial_number: float
    runs: tuple[str, ...]


@dataclass
class CampaignLaw:
    """Everything of the campaign's friction law."""

    law: HeightLaw
    parabola: DeepParabola
    zeta: ZetaPoints
    conditions: dict[str, Condition]
    windows: pd.DataFrame
    frames_per_window: dict[str, int]
    paper: PaperComparison
    paper_trend: float
    paper_deep: DeepAgainstPaper
    run_trend: RunTrend


def condition_key(amplitude_m: float, frequency_hz: float, grain_diameter_m: float | None = None) -> str:
    """``a0.39mm_f28Hz`` (``_d300um`` appended when the campaign varies d)."""
    key = f"a{amplitude_m * 1e3:.6g}mm_f{frequency_hz:.6g}Hz"
    return key if grain_diameter_m is None else f"{key}_d{grain_diameter_m * 1e6:.6g}um"


def _conditions(table: pd.DataFrame) -> dict[str, str]:
    """run_id -> condition key."""
    several_d = table["grain_diameter_m"].nunique(dropna=True) > 1
    return {str(r.run_id): condition_key(float(r.amplitude_m), float(r.frequency_hz),
                                         float(r.grain_diameter_m) if several_d else None)
            for r in table.itertuples()}


#: Without results/points.csv, runs with these runs.csv columns equal are taken for seed replicates.
REPLICATE_COLUMNS = ("amplitude_m", "frequency_hz", "planned_section_m2", "grain_diameter_m")


def replicate_points(layout: CampaignLayout, table: pd.DataFrame) -> dict[str, str]:
    """run_id -> its point (seed replicates share one): from results/points.csv's ``run_ids`` where it lists the run,
    else the runs.csv columns of :data:`REPLICATE_COLUMNS`."""
    points: dict[str, str] = {}
    if layout.points_table.is_file():
        listed = pd.read_csv(layout.points_table)
        if {"point_id", "run_ids"} <= set(listed.columns):
            for row in listed.itertuples():
                for run_id in str(row.run_ids).split():
                    points[run_id] = f"point:{row.point_id}"
    columns = [c for c in REPLICATE_COLUMNS if c in table.columns]
    for row in table.itertuples():
        run_id = str(row.run_id)
        if run_id not in points and columns:
            points[run_id] = "columns:" + "_".join(f"{getattr(row, c)!r}" for c in columns)
    return points


def law_inputs(layout: CampaignLayout, table: pd.DataFrame) -> tuple[list[RunWindows], dict[str, Condition],
                                                                     dict[str, str], dict[str, int]]:
    """The windows of every ok run, the conditions, the runs left out (and why), frames per window."""
    keys = _conditions(table)
    replicates = replicate_points(layout, table)
    runs: list[RunWindows] = []
    excluded: dict[str, str] = {}
    frames_per_window: dict[str, int] = {}
    members: dict[str, list[str]] = {}
    for row in table.itertuples():
        run_id = str(row.run_id)
        if row.flag not in USABLE_FLAGS:  # not_linear runs stay: a mu drifting with H is what the law fits
            excluded[run_id] = f"flag {row.flag}: {row.reason}"
            continue
        path = layout.results_for_run(run_id).spreading
        if not path.is_file():
            excluded[run_id] = f"{path} is missing: run postprocess again"
            continue
        frames = pd.read_csv(path)
        fitted = frames[frames["in_fit"].astype(bool)]
        windows = independent_windows(fitted["t_s"], fitted["width_m"], fitted["height_m"], float(row.section_m2),
                                      float(row.amplitude_m), float(row.frequency_hz))
        frames_per_window[run_id] = windows.frames_per_window
        runs.append(RunWindows(run_id, keys[run_id], float(row.grain_diameter_m), windows, replicates.get(run_id, "")))
        members.setdefault(keys[run_id], []).append(run_id)
    conditions = {}
    for row in table.itertuples():
        key = keys[str(row.run_id)]
        if key in members and key not in conditions:
            a, f, d = float(row.amplitude_m), float(row.frequency_hz), float(row.grain_diameter_m)
            conditions[key] = Condition(key, a, f, d, float(gamma(a, f)), float(inertial_number(a, f, d)),
                                        tuple(members[key]))
    return runs, conditions, excluded, frames_per_window


def campaign_law(layout: CampaignLayout, table: pd.DataFrame) -> CampaignLaw:
    """Fit the law of the campaign whose runs.csv is ``table`` (nothing written)."""
    return law_of_runs(*law_inputs(layout, table))


def law_of_runs(runs: list[RunWindows], conditions: dict[str, Condition], excluded: dict[str, str],
                frames_per_window: dict[str, int]) -> CampaignLaw:
    """The law of these runs' windows (:func:`law_inputs` gives them from a campaign folder; tests make them)."""
    law = fit_height_law_across(runs)
    law.excluded = {**excluded, **law.excluded}
    inertial_numbers = {k: c.inertial_number for k, c in conditions.items()}
    parabola = fit_deep_parabola(law, inertial_numbers)
    zeta = zeta_points(law)
    windows = _window_table(runs, law, zeta)
    paper = runs_against_paper(law, inertial_numbers)
    return CampaignLaw(law, parabola, zeta, conditions, windows, frames_per_window, paper,
                       paper_trend(law, inertial_numbers), deep_against_paper(law, inertial_numbers),
                       run_trend(paper.runs))


def _window_table(runs: list[RunWindows], law: HeightLaw, zeta: ZetaPoints) -> pd.DataFrame:
    used = [r for r in runs if r.run_id in law.run_ids]
    if not used:
        return pd.DataFrame(columns=WINDOW_COLUMNS)
    table = pd.DataFrame({
        "run_id": np.concatenate([[r.run_id] * r.windows.mu.size for r in used]),
        "condition": np.concatenate([[r.condition] * r.windows.mu.size for r in used]),
        "t_s": np.concatenate([r.windows.t_s for r in used]),
        "height_m": np.concatenate([r.windows.height_m for r in used]),
        "height_d": np.concatenate([r.windows.height_m / r.grain_diameter_m for r in used]),
        "mu": np.concatenate([r.windows.mu for r in used])})
    variance = law.fit.point_variance if law.fit is not None else np.full(len(table), math.nan)
    table["mu_stderr"] = np.sqrt(variance)
    table["zeta"] = zeta.zeta if zeta.zeta.size == len(table) else math.nan
    table["zeta_stderr"] = zeta.stderr if zeta.stderr.size == len(table) else math.nan
    return table


def _plain(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return _plain(value.item())
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def law_document(result: CampaignLaw) -> dict[str, Any]:
    """The content of friction_law.json."""
    law, parabola = result.law, result.parabola
    mu_inf = []
    for key, condition in result.conditions.items():
        estimate = law.mu_inf.get(key)
        entry = {"condition": key, "amplitude_m": condition.amplitude_m, "frequency_hz": condition.frequency_hz,
                 "grain_diameter_m": condition.grain_diameter_m, "gamma": condition.gamma,
                 "inertial_number": condition.inertial_number, "runs": list(condition.runs),
                 "n_windows": int(np.sum(result.windows["condition"] == key)) if len(result.windows) else 0}
        entry.update(estimate.as_dict() if estimate is not None else
                     {"status": "left_out", "reason": law.excluded.get(condition.runs[0], "not in the fit")})
        mu_inf.append(entry)
    document = {
        "law": "Eq. (9): mu = mu_inf + (mu_0 - mu_inf) exp(-H/(N d)), mu_0 and N shared, mu_inf per driving "
               "condition",
        "level": law.level, "level_meaning": LEVEL_MEANING.get(law.level, "no level of the law is pinned"),
        "mu_0": law.mu_0.as_dict(), "n_grains": law.n_grains.as_dict(), "mu_inf": mu_inf,
        "trend": {"d_mu_d_height_d": law.trend.as_dict(), "verdict": law.trend_verdict,
                  "by_condition": {c: e.as_dict() for c, e in law.trend_by_condition.items()},
                  "paper": result.paper_trend},
        "direction": {"value": law.direction, "meaning": DIRECTIONS[law.direction],
                      "mu_inf_minus_mu_0": {c: e.as_dict() for c, e in law.contrast.items()}},
        "run_trend": {"d_mu_d_height_d": result.run_trend.slope.as_dict(),
                      "by_condition": {c: e.as_dict() for c, e in result.run_trend.by_condition.items()},
                      "paper": result.run_trend.paper, "paper_by_condition": result.run_trend.paper_by_condition,
                      "chi2": result.run_trend.chi2, "dof": result.run_trend.dof,
                      "widened_by": result.run_trend.widened_by,
                      "note": "each run one point (paper_law.runs: mu and height_mean_d), errors with the seeds' "
                              "scatter; the trend across runs of other heights, not a run's drift within itself"},
        "paper_law": _paper_block(result.paper, result.paper_deep),
        "attempts": [{"level": a.level, "accepted": a.accepted, "reason": a.reason,
                      "values": {k: {"value": v, "stderr": e} for k, (v, e) in a.values.items()}}
                     for a in law.attempts],
        "noise": law.noise, "height_span_d": list(law.height_span_d),
        "windows": {"overlap": 0.0, "frames_per_window": result.frames_per_window, "file": "law_windows.csv",
                    "note": "independent windows: consecutive, sharing no frame (local_friction.csv of each run "
                            "overlaps by half and is for display)"},
        "mu_p": {"law": "mu_inf(I) = peak - curvature (I - I_p)^2, I = a omega / sqrt(g d)",
                 "level": parabola.level, "basis": parabola.basis, "peak": parabola.peak.as_dict(),
                 "curvature": parabola.curvature.as_dict(),
                 "peak_inertial_number": parabola.peak_inertial_number.as_dict(), "chi2": parabola.chi2,
                 "dof": parabola.dof, "p_value": parabola.p_value, "verdict": parabola.verdict,
                 "attempts": parabola.attempts},
        "zeta": {"definition": "zeta = (mu - mu_0)/(mu_inf - mu_0), per window; Eq. (10): zeta = 1 - exp(-h/(N d))",
                 "available": bool(np.isfinite(result.zeta.zeta).any()) if result.zeta.zeta.size else False,
                 "reason": result.zeta.reason, "left_out": result.zeta.left_out},
        "equation_10": equation_10(law, parabola),
        "excluded_runs": law.excluded,
        "paper": PAPER,
    }
    return _plain(document)


def _paper_block(comparison: PaperComparison, deep: DeepAgainstPaper) -> dict[str, Any]:
    return {"law": "Eq. (10) with the paper's parameters: mu = 0.37 + (mu_P(I) - 0.37)(1 - exp(-H/(7.8 d))), "
                   "mu_P(I) = 0.67 - 0.22 (I - 1.5)^2, at each window's H and its condition's I",
            "runs": [{"run_id": r.run_id, "condition": r.condition, "inertial_number": r.inertial_number,
                      "height_d": list(r.height_d), "height_mean_d": r.height_mean_d, "mu": r.mu,
                      "mu_paper": r.mu_paper, "gap": r.gap,
                      "gap_stderr": r.gap_stderr, "ratio": r.ratio} for r in comparison.runs],
            "chi2": comparison.chi2, "dof": comparison.dof, "p_value": comparison.p_value,
            "mu_inf": {"chi2": deep.chi2, "dof": deep.dof, "p_value": deep.p_value,
                       "note": "mu_inf - mu_P(I) over the conditions, with the law's covariance"}}


def write_law(layout: CampaignLayout, result: CampaignLaw) -> dict[str, Any]:
    """Write friction_law.json and law_windows.csv; return the document."""
    document = law_document(result)
    atomic.write_json(layout.friction_law, document)
    atomic.write_text(layout.law_windows, result.windows.to_csv(index=False, float_format="%.10g"))
    return document


def law_rows(document: dict[str, Any]) -> list[dict[str, str]]:
    """The law as table rows (parameter, value, status or reason, the paper's value), for text and HTML."""
    def shown(entry: dict[str, Any], digits: int = 3) -> str:
        if entry.get("status") == "left_out":
            return "left out"
        value, err = entry.get("value"), entry.get("stderr")
        text = f"{value:.{digits}g}" if value is not None else "-"
        return text + (f" ± {err:.2g}" if err else "") + (" (held)" if entry.get("status") == "assumed" else "")

    paper_inf = {}
    for entry in document["mu_inf"]:
        i = entry["inertial_number"]
        paper_inf[entry["condition"]] = float(deep_layer_friction(i))
    rows = [{"parameter": "mu_0", "value": shown(document["mu_0"]), "note": document["mu_0"].get("reason", ""),
             "paper": f"{PAPER['mu_0']:g}"},
            {"parameter": "N (grain diameters)", "value": shown(document["n_grains"]),
             "note": document["n_grains"].get("reason", ""), "paper": f"{PAPER['n_grains']:g}"}]
    for entry in document["mu_inf"]:
        rows.append({"parameter": f"mu_inf {entry['condition']} (I = {entry['inertial_number']:.3g})",
                     "value": shown(entry), "note": entry.get("reason", ""),
                     "paper": f"{paper_inf[entry['condition']]:.3g} (mu_P(I))"})
    trend = document["trend"]
    paper_trend = trend.get("paper")
    rows.append({"parameter": "d mu / d(H/d)", "value": shown(trend["d_mu_d_height_d"], 2),
                 "note": trend["verdict"], "paper": "> 0 (mu rises to mu_inf)" + (
                     f"; {paper_trend:.2g} at these windows" if paper_trend is not None else "")})
    direction = document.get("direction", {})
    if direction:
        rows.append({"parameter": "direction of Eq. (9)", "value": direction["value"],
                     "note": direction["meaning"], "paper": "paper (mu_0 below mu_inf)"})
    for name in ("peak", "curvature", "peak_inertial_number"):
        entry = document["mu_p"][name]
        paper_key = {"peak": "mu_p_peak", "curvature": "mu_p_curvature",
                     "peak_inertial_number": "mu_p_peak_inertial_number"}[name]
        rows.append({"parameter": f"mu_P {name}", "value": shown(entry), "note": entry.get("reason", ""),
                     "paper": f"{PAPER[paper_key]:g}"})
    return rows
