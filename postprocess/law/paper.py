"""The runs against the paper's own law, at the heights and inertial numbers they measured.

Eq. (10) with the paper's parameters, ``mu = mu_0 + (mu_P(I) - mu_0) (1 - exp(-H/(N d)))`` with ``mu_0 = 0.37``,
``N = 7.8`` and ``mu_P(I) = 0.67 - 0.22 (I - 1.5)^2``, says what mu a window of height ``H`` at inertial number
``I`` should have. Set beside the windows of the law's fit (:class:`postprocess.law.height.HeightLaw`), with the
same covariance (each run's window noise and the run-to-run offset of the seeds, :func:`postprocess.law.gls.run_offset`):

* **per run** (:func:`runs_against_paper`): the mean gap between the run's windows and Eq. (10) at theirs
  (generalised least squares over the run's windows) with its error, and their ratio; a chi^2 over the runs
  (each run independent: the paper's law is fixed) says whether Eq. (10) holds for them;
* **the deep layers** (:func:`deep_against_paper`): the law's ``mu_inf`` of every condition against ``mu_P(I)``,
  one chi^2 with their covariance (they share ``mu_0`` and ``N``), so that four conditions are one test;
* **the trend** (:func:`paper_trend`): the slope ``d mu / d(H/d)`` the paper's law would show at these windows,
  through the same trend fit as the runs' own (:func:`postprocess.law.gls.linear_estimate`), so that a flat
  measurement can be told from the paper's rise where the heights resolve it.

Pure: numbers in, numbers out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from physics.frictionlaws import MU_0, N_GRAINS, deep_layer_friction, height_factor
from postprocess.law import gls
from postprocess.law.height import HeightLaw, trend_model

FloatArray = NDArray[np.float64]


def paper_mu(height_d: FloatArray, inertial_number: FloatArray) -> FloatArray:
    """Eq. (10) with the paper's parameters at ``H/d`` and ``I`` (dimensionless)."""
    return MU_0 + (deep_layer_friction(inertial_number) - MU_0) * height_factor(height_d, N_GRAINS)


@dataclass(frozen=True)
class RunAgainstPaper:
    """One run as one point: the GLS means over its windows (weights from its window noise and the seeds' offset) of
    the measured mu, of the paper's at the same windows and of H/d, the gap (measured - paper) and its error (the
    error of the run's mu: the paper's is exact), the heights' range (d) and I."""

    run_id: str
    condition: str
    inertial_number: float
    height_d: tuple[float, float]
    mu: float
    mu_paper: float
    gap: float
    gap_stderr: float
    height_mean_d: float = math.nan

    @property
    def ratio(self) -> float:
        return self.mu / self.mu_paper

    @property
    def z(self) -> float:
        return self.gap / self.gap_stderr if self.gap_stderr > 0 else math.nan


@dataclass(frozen=True)
class PaperComparison:
    """Every run against Eq. (10), the chi^2 of their gaps and its probability."""

    runs: list[RunAgainstPaper]
    chi2: float
    dof: int
    p_value: float


def _window_inertial_numbers(law: HeightLaw, inertial_numbers: dict[str, float]) -> FloatArray:
    assert law.points is not None
    by_index = np.array([inertial_numbers[c] for c in law.conditions], dtype=float)
    return by_index[law.points.condition]


def runs_against_paper(law: HeightLaw, inertial_numbers: dict[str, float]) -> PaperComparison:
    """Each run of the law's fit against Eq. (10) at its own windows (module docstring).

    Parameters
    ----------
    law : HeightLaw
        The law across runs: its windows, their covariance blocks and the run-to-run offset.
    inertial_numbers : dict
        ``I = a omega / sqrt(g d)`` of each condition (dimensionless).
    """
    points, offset = law.points, law.offset
    if points is None or offset is None or not math.isfinite(offset.within_scale):
        return PaperComparison([], math.nan, 0, math.nan)
    expected = paper_mu(points.height_d, _window_inertial_numbers(law, inertial_numbers))
    out = []
    for k, (sl, block) in enumerate(zip(points.run_slices, points.run_blocks)):
        cov = offset.within_scale * block + offset.offset_variance
        weights = np.linalg.solve(cov, np.ones(block.shape[0]))
        weights /= weights.sum()  # the GLS mean's weights (they sum to 1; the variance of that mean is 1/info)
        info = float(np.linalg.solve(cov, np.ones(block.shape[0])).sum())
        heights = points.height_d[sl]
        mu, paper = float(weights @ points.mu[sl]), float(weights @ expected[sl])
        condition = law.conditions[int(points.condition[sl][0])]
        out.append(RunAgainstPaper(law.run_ids[k], condition, inertial_numbers[condition],
                                   (float(heights.min()), float(heights.max())), mu, paper, mu - paper,
                                   math.sqrt(1.0 / info), float(weights @ heights)))
    chi = float(sum(r.z**2 for r in out))
    return PaperComparison(out, chi, len(out), float(chi2.sf(chi, len(out))) if out else math.nan)


def paper_trend(law: HeightLaw, inertial_numbers: dict[str, float]) -> float:
    """The trend ``d mu / d(H/d)`` the paper's Eq. (10) would give through the runs' own trend fit, at their
    windows (NaN without a fitted trend)."""
    points, offset = law.points, law.offset
    if points is None or offset is None or not law.trend.known:
        return math.nan
    expected = paper_mu(points.height_d, _window_inertial_numbers(law, inertial_numbers))
    return float(gls.linear_estimate(points, trend_model(law.conditions), offset.lam, expected)[-1])


@dataclass(frozen=True)
class DeepAgainstPaper:
    """The law's mu_inf of every condition against mu_P(I), jointly (their covariance: they share mu_0 and N)."""

    chi2: float
    dof: int
    p_value: float


def deep_against_paper(law: HeightLaw, inertial_numbers: dict[str, float]) -> DeepAgainstPaper:
    """chi^2 of ``mu_inf - mu_P(I)`` over the conditions with the law's covariance (NaN without Eq. (9) pinned)."""
    fitted = [c for c in law.conditions if law.mu_inf.get(c) is not None and law.mu_inf[c].known]
    if law.level not in ("free", "paper_n") or not fitted:
        return DeepAgainstPaper(math.nan, 0, math.nan)
    gap = np.array([law.mu_inf[c].value - float(deep_layer_friction(inertial_numbers[c])) for c in fitted])
    cov = law.covariance_of([f"mu_inf[{c}]" for c in fitted])
    try:
        value = float(gap @ np.linalg.solve(cov, gap))
    except np.linalg.LinAlgError:
        return DeepAgainstPaper(math.nan, 0, math.nan)
    return DeepAgainstPaper(value, len(fitted), float(chi2.sf(value, len(fitted))))
