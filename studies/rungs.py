"""A ladder's rungs measured: cost, mu_eff with its replicate spread, the error against the most faithful rung.

One row per rung in ``DIR/ladder.csv`` (:data:`LADDER_COLUMNS`):

``knob, value``
    the knob and this rung's value; every knob's rungs include the base value (the spec's).
``replicates``
    seed replicates with a mu_eff (``runs`` says how many were planned, ``flags`` how the others ended).
``core_s``
    CPU seconds per run: LIGGGHTS' own (``cpu_s`` of state.json, measured with ``wait4``; ``core_s``,
    wall x ranks, for runs made before it was recorded; the planner's estimate for runs not yet run);
    for an analysis rung, the base rung's (re-analysing a run costs about 1% of it, bench/ratios.py);
    for the continuum model, its CPU time.
``w3_slope_m3_s, mu_eff, mu_eff_sd``
    the replicates' mean W^3 slope and mu_eff and the standard deviation of mu_eff between them, from
    ``results/points.csv`` (:mod:`postprocess.points`: a rung is a driving point of its own; an
    analysis rung the base point of ``results/variants/<options>/points.csv``).
``mu_error``
    this rung's mu_eff minus that of its knob's most faithful rung (:mod:`studies.knobs`).
``significant``
    whether ``|mu_error|`` exceeds twice its standard error ``mu_error_sd``: for DEM rungs, independent
    replicates, ``sqrt(sd^2/n + sd_ref^2/n_ref)``; for analysis rungs, the same runs analysed twice, the
    standard error of the per-run differences; for the continuum model, the reference's alone. An error
    within it is not told apart from the seeds' scatter.

Beyond these, ``mu_error_sd``, ``relative_error`` and ``relative_error_sd`` (both over ``mu_eff`` of the
reference), ``faithful`` (the reference rung), ``chosen`` (the cheapest rung of the knob within the
tolerance, reached from the most faithful one without a failed or unstable run: :func:`knob_rows`), ``pareto`` (on the front of cost against ``|mu_error|``
over every rung, :func:`pareto_front`), ``runs``, ``flags`` and ``note``.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

LADDER_COLUMNS = ["knob", "value", "replicates", "core_s", "w3_slope_m3_s", "mu_eff", "mu_eff_sd", "mu_error",
                  "significant", "mu_error_sd", "relative_error", "relative_error_sd", "faithful", "chosen", "pareto",
                  "runs", "flags", "note"]
#: ``significant``: the error exceeds this many of its standard errors
SIGNIFICANCE_SIGMAS = 2.0


@dataclass
class RungResult:
    """One rung as measured (its row of ladder.csv before the errors are known)."""

    knob: str
    value: Any
    kind: str
    replicates: int
    runs: int
    core_s: float
    w3_slope_m3_s: float
    mu_eff: float
    mu_eff_sd: float
    #: per run id, mu_eff of that run (for paired differences of analysis rungs)
    mu_by_run: dict[str, float] = field(default_factory=dict)
    flags: str = ""
    note: str = ""
    #: runs of the rung that failed, or ended done with a warning of an unstable bed (not at rest)
    troubled: int = 0


def replicate_difference_stderr(sd: float, n: int, sd_ref: float, n_ref: int) -> float:
    """The standard error of the difference of two means of independent replicates, ``sqrt(sd^2/n + sd_ref^2/n_ref)``
    (an empty side counts as one)."""
    return math.sqrt(sd ** 2 / max(n, 1) + sd_ref ** 2 / max(n_ref, 1))


def error_spread(rung: RungResult, reference: RungResult) -> float:
    """The standard error of ``rung.mu_eff - reference.mu_eff`` (see the module docstring); NaN if unknown."""
    if rung is reference:
        return 0.0
    if rung.kind == "analysis" and reference.kind == "analysis":
        common = sorted(set(rung.mu_by_run) & set(reference.mu_by_run))
        diffs = np.array([rung.mu_by_run[r] - reference.mu_by_run[r] for r in common], dtype=float)
        diffs = diffs[np.isfinite(diffs)]
        return float(np.std(diffs, ddof=1) / math.sqrt(diffs.size)) if diffs.size >= 2 else math.nan
    scattered = []
    for part in (rung, reference):
        if part.kind == "model":
            scattered.append((0.0, 1))  # the continuum model has no scatter
        elif part.replicates < 2 or not math.isfinite(part.mu_eff_sd):
            return math.nan
        else:
            scattered.append((part.mu_eff_sd, part.replicates))
    (sd, n), (sd_ref, n_ref) = scattered
    return replicate_difference_stderr(sd, n, sd_ref, n_ref)


def knob_rows(rungs: list[RungResult], order: list[Any], tolerance: float) -> list[dict[str, Any]]:
    """The rows of one knob: errors against its most faithful rung (``order[0]``; ``order`` lists the values from
    the most faithful to the least), significance, and the chosen rung.

    The chosen rung is the cheapest of those reached from the most faithful one, down ``order``, before the first
    that fails: whose ``|relative_error|`` exceeds ``tolerance`` (or has none), or one of whose runs failed or
    warned of an unstable bed. A cheap rung that lands within the tolerance beyond one that does not is not
    taken. The continuum model is never chosen: it assumes the friction.
    """
    reference = next(r for r in rungs if r.value == order[0])
    rows = []
    for rung in rungs:
        error = rung.mu_eff - reference.mu_eff
        spread = error_spread(rung, reference)
        relative = error / reference.mu_eff if reference.mu_eff else math.nan
        rows.append({"knob": rung.knob, "value": rung.value, "replicates": rung.replicates, "core_s": rung.core_s,
                     "w3_slope_m3_s": rung.w3_slope_m3_s, "mu_eff": rung.mu_eff, "mu_eff_sd": rung.mu_eff_sd,
                     "mu_error": error, "significant": bool(math.isfinite(spread) and math.isfinite(error)
                                                             and abs(error) > SIGNIFICANCE_SIGMAS * spread),
                     "mu_error_sd": spread, "relative_error": relative,
                     "relative_error_sd": spread / abs(reference.mu_eff) if reference.mu_eff else math.nan,
                     "faithful": rung is reference, "chosen": False, "pareto": False, "runs": rung.runs, "flags": rung.flags, "note": rung.note})
    by_value = {row["value"]: row for row in rows}
    reached = []
    for value in order:
        row, rung = by_value[value], next(r for r in rungs if r.value == value)
        if not (math.isfinite(row["relative_error"]) and abs(row["relative_error"]) <= tolerance
                and math.isfinite(row["core_s"]) and rung.troubled == 0):
            break
        if rung.kind != "model":
            reached.append(row)
    if reached:
        min(reached, key=lambda row: row["core_s"])["chosen"] = True
    return rows


def pareto_front(costs: Iterable[float], errors: Iterable[float]) -> list[int]:
    """Indices of the points no other point beats in both cost and ``|error|`` (lower or equal in both, lower
    in one), by increasing cost; points with a NaN are left out."""
    cost = np.asarray(list(costs), dtype=float)
    err = np.abs(np.asarray(list(errors), dtype=float))
    keep = [i for i in range(cost.size) if math.isfinite(cost[i]) and math.isfinite(err[i])]
    front = []
    for i in keep:
        beaten = any((cost[j] <= cost[i] and err[j] <= err[i]) and (cost[j] < cost[i] or err[j] < err[i])
                     for j in keep if j != i)
        if not beaten:
            front.append(i)
    return sorted(front, key=lambda i: (cost[i], err[i]))


def ladder_table(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The rows as ladder.csv's table, ``pareto`` marked over every rung."""
    for i in pareto_front([r["core_s"] for r in rows], [r["mu_error"] for r in rows]):
        rows[i]["pareto"] = True
    return pd.DataFrame(rows, columns=LADDER_COLUMNS)


def point_statistics(points: pd.DataFrame, run_ids: list[str]) -> dict[str, Any] | None:
    """The row of ``points.csv`` (:mod:`postprocess.points`) that holds ``run_ids`` (a rung's replicates)."""
    if points.empty or "run_ids" not in points:
        return None
    wanted = set(run_ids)
    for _, row in points.iterrows():
        held = set(str(row["run_ids"]).split())
        if wanted & held:
            return row.to_dict()
    return None


def _shown_value(value: Any) -> str:
    try:
        return f"{float(value):g}"
    except (TypeError, ValueError):
        return str(value)


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def markdown_table(table: pd.DataFrame) -> str:
    """``ladder.csv``'s rows as a Markdown table (docs/fidelity.md shows these, made from its stored copies).

    Columns: the knob and value, the replicates with a mu_eff of the runs planned, CPU seconds per run,
    mu_eff and the replicates' sd, the relative error against the knob's reference with its standard error,
    whether it is significant, the reference and chosen marks, and how runs ended when not ``ok``.
    """
    lines = ["| knob | value | replicates | CPU s per run | μ_eff ± sd | error vs reference ± its standard error | "
             "significant (beyond 2 standard errors) | flags |", "|---|---|---|---|---|---|---|---|"]
    for _, row in table.iterrows():
        value = _shown_value(row["value"])
        mark = " (reference)" if bool(row["faithful"]) else ""
        mark += " **chosen**" if bool(row["chosen"]) else ""
        mu = (f"{row['mu_eff']:.3f} ± {row['mu_eff_sd']:.3f}" if _finite(row["mu_eff_sd"]) and row["replicates"] > 1
              else f"{row['mu_eff']:.3f}" if _finite(row["mu_eff"]) else "–")
        if bool(row["faithful"]):
            error = "0"
        elif _finite(row["relative_error"]):
            error = f"{100 * row['relative_error']:+.1f}%"
            if _finite(row["relative_error_sd"]):
                error += f" ± {100 * row['relative_error_sd']:.1f}%"
        else:
            error = "–"
        flags = row["flags"] if isinstance(row["flags"], str) else ""
        counted = f"{int(row['replicates'])} of {int(row['runs'])}" if int(row["runs"]) else "model"
        lines.append(f"| {row['knob']} | {value}{mark} | {counted} | "
                     f"{row['core_s']:.3g} | {mu} | {error} | {'yes' if bool(row['significant']) else 'no'} | "
                     f"{flags} |")
    return "\n".join(lines) + "\n"


__all__ = ["LADDER_COLUMNS", "RungResult", "SIGNIFICANCE_SIGMAS", "error_spread", "knob_rows", "ladder_table",
           "markdown_table", "pareto_front", "point_statistics"]
