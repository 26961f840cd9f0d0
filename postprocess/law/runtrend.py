"""The height trend from the runs' own mu(H): each run one point, compared across runs of other sections.

Each run is one point (:class:`postprocess.law.paper.RunAgainstPaper`): the GLS mean of its windows' mu at the
matching mean H, with an error that holds its window noise and the seeds' scatter (the run-to-run offset of
:func:`postprocess.law.gls.run_offset`, measured on seed replicates or given, never fitted here). The trend is
weighted least squares of those points on ``mu = c_condition + slope (H/d - mean)``: one slope shared by the
conditions, and one per condition that has runs at two heights or more. Its errors come from the points' errors
(known), widened by the residuals' chi^2 per degree of freedom when it exceeds 1 with at least
:data:`postprocess.law.gls.MIN_RUN_DOF` degrees of freedom (the law then does not hold between the runs).

So a difference between sections is judged against the seeds' scatter, not absorbed by an offset fitted to it; and a
run's drift within itself (which a drift in time, compaction or the transient's tail would also give) is not
counted: with one height per condition the trend is left out, and says so. The same fit of the paper's Eq. (10) at
the same points says what the paper's law would show there. Pure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from physics.linefit import weighted_least_squares
from postprocess.law.gls import MIN_RUN_DOF
from postprocess.law.height import Estimate, left_out
from postprocess.law.paper import RunAgainstPaper

FloatArray = NDArray[np.float64]

#: Runs of one condition count as two heights when their mean heights differ by at least this (grain diameters).
MIN_HEIGHT_SPREAD_D = 0.25


@dataclass
class RunTrend:
    """``d mu / d(H/d)`` across runs: shared and per condition, the paper's at the same points, the fit's chi^2."""

    slope: Estimate
    by_condition: dict[str, Estimate] = field(default_factory=dict)
    paper: float = math.nan
    paper_by_condition: dict[str, float] = field(default_factory=dict)
    chi2: float = math.nan
    dof: int = 0
    widened_by: float = 1.0


def _heights_per_condition(points: list[RunAgainstPaper]) -> dict[str, list[RunAgainstPaper]]:
    out: dict[str, list[RunAgainstPaper]] = {}
    for p in points:
        out.setdefault(p.condition, []).append(p)
    return out


def _spread(members: list[RunAgainstPaper]) -> float:
    heights = [m.height_mean_d for m in members]
    return float(np.ptp(heights)) if heights else 0.0


def run_trend(points: list[RunAgainstPaper]) -> RunTrend:
    """The trend across runs (module docstring); the slope is left out, with why, without two heights in a
    condition."""
    usable = [p for p in points if math.isfinite(p.mu) and p.gap_stderr > 0 and math.isfinite(p.height_mean_d)]
    groups = _heights_per_condition(usable)
    spread = {c: _spread(m) for c, m in groups.items()}
    if not any(s >= MIN_HEIGHT_SPREAD_D and len(groups[c]) > 1 for c, s in spread.items()):
        return RunTrend(left_out(f"{len(usable)} run(s), none of them at another height of its condition (by "
                                 f"{MIN_HEIGHT_SPREAD_D:g} d or more): across runs the heights do not vary; within a "
                                 f"run mu(H) is also a drift in time"))
    conditions = list(groups)
    index = np.array([conditions.index(p.condition) for p in usable])
    height = np.array([p.height_mean_d for p in usable])
    mu = np.array([p.mu for p in usable])
    paper = np.array([p.mu_paper for p in usable])
    variance = np.array([p.gap_stderr for p in usable]) ** 2
    design = np.column_stack([np.eye(len(conditions))[index], height - height.mean()])
    beta, cov, chi = weighted_least_squares(design, mu, variance)
    dof = len(usable) - design.shape[1]
    widened = chi / dof if dof >= MIN_RUN_DOF and chi > dof else 1.0
    slope = Estimate(float(beta[-1]), float(math.sqrt(cov[-1, -1] * widened)), "fitted")
    paper_slope = float(weighted_least_squares(design, paper, variance)[0][-1])
    by_condition, paper_by_condition = {}, {}
    for c, members in groups.items():
        if len(members) < 2 or spread[c] < MIN_HEIGHT_SPREAD_D:
            continue
        h = np.array([m.height_mean_d for m in members])
        line = np.column_stack([np.ones(h.size), h - h.mean()])
        var = np.array([m.gap_stderr for m in members]) ** 2
        b, cv, chi_c = weighted_least_squares(line, np.array([m.mu for m in members]), var)
        dof_c = h.size - 2
        wide = chi_c / dof_c if dof_c >= MIN_RUN_DOF and chi_c > dof_c else 1.0
        by_condition[c] = Estimate(float(b[1]), float(math.sqrt(cv[1, 1] * wide)), "fitted")
        paper_by_condition[c] = float(weighted_least_squares(line, np.array([m.mu_paper for m in members]), var)[0][1])
    return RunTrend(slope, by_condition, paper_slope, paper_by_condition, chi, dof, widened)
