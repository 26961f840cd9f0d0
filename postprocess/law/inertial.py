"""What the paper builds on Eq. (9): mu_inf against I with the parabola mu_P(I) (Fig. 3c), zeta(H/d)
(Fig. 3d) and the law of Eq. (10), each from :class:`postprocess.law.height.HeightLaw` and only as far as
the runs pin it.

* :func:`fit_deep_parabola`: ``mu_inf(I) = P - K (I - I_p)^2`` by generalised least squares on the
  ``mu_inf`` of every driving condition with their full covariance (they share ``mu_0`` and ``N``).
  Free (``P``, ``K``, ``I_p``) with four conditions or more when every parameter is pinned; else
  the paper's shape (``K = 0.22``, ``I_p = 1.5`` held) with its level ``P`` fitted, and a chi^2 that
  says whether the runs follow that shape; else left out.
* :func:`zeta_points`: ``zeta = (mu - mu_0)/(mu_inf - mu_0)`` per window (Eq. (10) followed, not
  the caption of Fig. 3d), where ``mu_inf - mu_0`` is at least twice its error.
* :func:`equation_10`: the parameters of Eq. (10), ``mu = mu_0 + (mu_P(I) - mu_0) zeta(h/d)``,
  ``zeta = 1 - exp(-h/(N d))``, each fitted, held at the paper's value (said so) or left out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from physics.frictionlaws import deep_layer_friction
from postprocess.law.height import PAPER, Estimate, HeightLaw, left_out, mu_pinned

FloatArray = NDArray[np.float64]

#: The parabola's curvature is pinned when its error is at most this fraction of it, its peak
#: position when its error is at most this (in I).
MAX_CURVATURE_REL_STDERR = 0.5
MAX_PEAK_POSITION_STDERR = 0.5
#: Conditions needed for a free parabola (three parameters and one degree of freedom).
MIN_CONDITIONS_FREE = 4
#: A chi^2 probability below this says the runs do not follow the paper's shape.
SHAPE_P_VALUE = 0.01


@dataclass
class DeepParabola:
    """``mu_P(I) = peak - curvature (I - peak_inertial_number)^2`` fitted to the conditions' mu_inf."""

    level: str  # "free", "paper_shape" or "none"
    peak: Estimate
    curvature: Estimate
    peak_inertial_number: Estimate
    chi2: float = math.nan
    dof: int = 0
    p_value: float = math.nan
    verdict: str = ""
    attempts: list[dict[str, Any]] = field(default_factory=list)
    basis: str = ""

    def __call__(self, inertial_number: FloatArray) -> FloatArray:
        return deep_layer_friction(inertial_number, self.peak.value, self.curvature.value,
                                   self.peak_inertial_number.value)

    @property
    def known(self) -> bool:
        return self.level != "none"


def _gls(design: FloatArray, y: FloatArray, covariance: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    inverse = np.linalg.inv(covariance)
    info = design.T @ inverse @ design
    cov = np.linalg.inv(info)
    beta = cov @ design.T @ inverse @ y
    r = y - design @ beta
    return beta, cov, float(r @ inverse @ r)


def fit_deep_parabola(law: HeightLaw, inertial_numbers: dict[str, float]) -> DeepParabola:
    """The parabola through the conditions' ``mu_inf`` (see the module docstring).

    Parameters
    ----------
    law : HeightLaw
        The law across runs; its fitted ``mu_inf`` and their covariance are used.
    inertial_numbers : dict
        ``I = a omega / sqrt(g d)`` of each condition (dimensionless).
    """
    conditions = [c for c in law.conditions if law.mu_inf.get(c) is not None and law.mu_inf[c].known]
    basis = ("mu_inf of Eq. (9)" if law.level in ("free", "paper_n")
             else "the height-independent mu of each condition (no height law pinned): not mu_inf proper")
    none = left_out("no mu_inf of any condition is pinned")
    if not conditions:
        return DeepParabola("none", none, none, none, basis=basis)
    i = np.array([inertial_numbers[c] for c in conditions])
    y = np.array([law.mu_inf[c].value for c in conditions])
    cov = law.covariance_of([f"mu_inf[{c}]" for c in conditions])
    attempts: list[dict[str, Any]] = []
    if len(conditions) >= MIN_CONDITIONS_FREE:
        beta, bcov, chi = _gls(np.column_stack([np.ones_like(i), i, i**2]), y, cov)
        a0, a1, a2 = beta
        curvature, position = -a2, -a1 / (2 * a2)
        peak = a0 - a1**2 / (4 * a2)
        jac = np.array([[1.0, -a1 / (2 * a2), a1**2 / (4 * a2**2)],  # d peak / d(a0, a1, a2)
                        [0.0, 0.0, -1.0],                           # d curvature
                        [0.0, -1 / (2 * a2), a1 / (2 * a2**2)]])     # d position
        pcov = jac @ bcov @ jac.T
        se = np.sqrt(np.diag(pcov))
        reasons = []
        if not se[1] <= MAX_CURVATURE_REL_STDERR * abs(curvature):
            reasons.append(f"curvature = {curvature:.3g} +/- {se[1]:.2g}: not pinned (error above "
                           f"{MAX_CURVATURE_REL_STDERR:.0%} of it: too narrow a range of I)")
        if not se[2] <= MAX_PEAK_POSITION_STDERR:
            reasons.append(f"peak position I_p = {position:.3g} +/- {se[2]:.2g}: not pinned")
        if not mu_pinned(peak, se[0]):
            reasons.append(f"peak = {peak:.3g} +/- {se[0]:.2g}: not pinned")
        attempts.append({"level": "free", "accepted": not reasons, "reason": "; ".join(reasons) or
                         "every parameter pinned", "values": {"peak": [peak, se[0]], "curvature": [curvature, se[1]],
                                                              "peak_inertial_number": [position, se[2]]}})
        if not reasons:
            dof = len(conditions) - 3
            p = float(chi2.sf(chi, dof))
            return DeepParabola("free", Estimate(peak, se[0], "fitted"), Estimate(curvature, se[1], "fitted"),
                                Estimate(position, se[2], "fitted"), chi, dof, p,
                                _shape_verdict(p, "a parabola"), attempts, basis)
    else:
        attempts.append({"level": "free", "accepted": False, "values": {},
                         "reason": f"{len(conditions)} driving condition(s), fewer than {MIN_CONDITIONS_FREE}: "
                                   f"too few to fit three parameters and judge the fit"})
    k, ip = PAPER["mu_p_curvature"], PAPER["mu_p_peak_inertial_number"]
    beta, bcov, chi = _gls(np.ones((len(conditions), 1)), y + k * (i - ip) ** 2, cov)
    peak, se_peak = float(beta[0]), float(math.sqrt(bcov[0, 0]))
    rejected = "; ".join(a["reason"] for a in attempts)
    if not mu_pinned(peak, se_peak):
        attempts.append({"level": "paper_shape", "accepted": False, "values": {"peak": [peak, se_peak]},
                         "reason": f"peak = {peak:.3g} +/- {se_peak:.2g}: not pinned"})
        reason = "; ".join(a["reason"] for a in attempts)
        return DeepParabola("none", left_out(reason), left_out(reason), left_out(reason), attempts=attempts,
                            basis=basis)
    attempts.append({"level": "paper_shape", "accepted": True, "values": {"peak": [peak, se_peak]},
                     "reason": "the level pinned, the paper's shape held"})
    dof = len(conditions) - 1
    p = float(chi2.sf(chi, dof)) if dof else math.nan
    held = f"the paper's value, held ({rejected})"
    return DeepParabola("paper_shape", Estimate(peak, se_peak, "fitted"), Estimate(k, 0.0, "assumed", held),
                        Estimate(ip, 0.0, "assumed", held), chi, dof, p,
                        _shape_verdict(p, "the paper's parabola (its curvature and peak position)"), attempts, basis)


def _shape_verdict(p_value: float, shape: str) -> str:
    if not math.isfinite(p_value):
        return f"one condition: whether mu_inf(I) follows {shape} cannot be judged"
    if p_value < SHAPE_P_VALUE:
        return f"mu_inf(I) does not follow {shape} within its errors (chi^2 probability {p_value:.2g})"
    return f"mu_inf(I) is consistent with {shape} within its errors (chi^2 probability {p_value:.2g})"


@dataclass(frozen=True)
class ZetaPoints:
    """zeta per window (NaN where left out), its error, and why conditions are left out."""

    zeta: FloatArray
    stderr: FloatArray
    height_d: FloatArray
    condition: list[str]
    left_out: dict[str, str]
    reason: str = ""


def zeta_points(law: HeightLaw) -> ZetaPoints:
    """``zeta = (mu - mu_0)/(mu_inf - mu_0)`` for every window of the law's fit (see the module docstring)."""
    empty = np.empty(0)
    if law.points is None or law.fit is None or not law.mu_0.known or law.level not in ("free", "paper_n"):
        why = "zeta needs mu_0 and mu_inf of Eq. (9), which these runs do not pin"
        return ZetaPoints(empty, empty, empty, [], {c: why for c in law.conditions}, why)
    points, fit = law.points, law.fit
    mu_0 = law.mu_0.value
    names = {c: f"mu_inf[{c}]" for c in law.conditions}
    skipped: dict[str, str] = {}
    span = np.full(len(law.conditions), math.nan)
    for k, c in enumerate(law.conditions):
        cov = law.covariance_of(["mu_0", names[c]])
        diff = law.mu_inf[c].value - mu_0
        se = math.sqrt(max(cov[0, 0] + cov[1, 1] - 2 * cov[0, 1], 0.0))
        if abs(diff) >= 2 * se:
            span[k] = diff
        else:
            skipped[c] = f"mu_inf - mu_0 = {diff:.3g} +/- {se:.2g}: too close to 0 for zeta"
    denominator = span[points.condition]
    with np.errstate(invalid="ignore"):
        zeta = (points.mu - mu_0) / denominator
        stderr = np.sqrt(fit.point_variance) / np.abs(denominator)
    return ZetaPoints(zeta, stderr, points.height_d.copy(), [law.conditions[c] for c in points.condition], skipped)


def equation_10(law: HeightLaw, parabola: DeepParabola) -> dict[str, Any]:
    """The parameters of Eq. (10) with their errors and status (fitted, assumed, left_out)."""
    return {"law": "mu = mu_0 + (mu_P(I) - mu_0) zeta(h/d), zeta = 1 - exp(-h/(N d)), "
                   "mu_P(I) = peak - curvature (I - I_p)^2",
            "parameters": {"mu_0": law.mu_0.as_dict(), "n_grains": law.n_grains.as_dict(),
                           "peak": parabola.peak.as_dict(), "curvature": parabola.curvature.as_dict(),
                           "peak_inertial_number": parabola.peak_inertial_number.as_dict()},
            "complete": all(e.status == "fitted" for e in (law.mu_0, law.n_grains, parabola.peak, parabola.curvature,
                                              parabola.peak_inertial_number)),
            "paper": {"mu_0": PAPER["mu_0"], "n_grains": PAPER["n_grains"], "peak": PAPER["mu_p_peak"],
                      "curvature": PAPER["mu_p_curvature"],
                      "peak_inertial_number": PAPER["mu_p_peak_inertial_number"]}}
