"""DEM against the paper, in plain words: each finding of the paper set beside what this campaign measured.

Every statement is computed from the campaign's numbers (runs.csv, friction_law.json) and ends in a
verdict: ``agrees``, ``disagrees`` or ``cannot tell`` (with why). The rules, the same for every finding:

* two numbers agree when they differ by at most :data:`SIGMAS` standard errors, disagree when they differ by more
  than :data:`APART_SIGMAS`, and in between their errors cannot tell (a chi^2 the same way: its probability above
  :data:`P_AGREE` agrees, below :data:`P_APART` disagrees); a sign (a trend) is resolved beyond
  :data:`APART_SIGMAS`;
* a number against a cut-off (the paper's own tolerances: mu within 30% of mu_d, residuals below 4% and
  about 10%) passes when it is :data:`SIGMAS` standard errors inside it, fails when as far outside, and a
  number within errors of its cut-off is ``cannot tell``;
* ``agrees`` needs a measurement that could have disagreed: a law fitted the other way round from the
  paper's (mu_0 above mu_inf) is the opposite trend, never an agreement of its parameters; a mu that is one
  level per condition (no height law pinned) is no deep-layer mu_inf; a flat trend is only ``disagrees``
  where the paper's own law would have shown a rise at the same windows.

The runs' mu is also set beside Eq. (10) with the paper's parameters at each run's own H and I
(:mod:`postprocess.law.paper`), and the floor's force beside the paper's slider at the floor's own friction
mu_b (runs.csv's basal columns, :mod:`postprocess.basal`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import norm

from physics.errors import DomainError
from physics.frictionlaws import deep_layer_friction
from physics.slider import sliding_fraction
from postprocess.basal import SLIDING_THRESHOLD
from postprocess.law.height import PAPER
from postprocess.spreading import USABLE_FLAGS

#: Agreement within this many standard errors; a difference beyond APART_SIGMAS; in between, cannot tell.
SIGMAS, APART_SIGMAS = 2.0, 3.0
#: The same for a chi^2's probability: the two-sided normal tails at SIGMAS and APART_SIGMAS.
P_AGREE, P_APART = float(2 * norm.sf(SIGMAS)), float(2 * norm.sf(APART_SIGMAS))
#: The paper: the mu inferred from the spreading is within 30% of the sand's dynamic friction.
PAPER_MU_TOLERANCE = 0.30
PAPER_RESIDUAL_CENTRE, PAPER_RESIDUAL_EDGE = 0.04, 0.10
#: The residuals' cut-off is this many times the paper's numbers ("below 4%", "about 10%").
PROFILE_MARGIN = 1.5
#: The error of a sliding fraction measured from basal.txt: a Coulomb block sampled as the decks sample the
#: layer gives its sliding fraction within this of the exact one (tests/test_basal.py).
SLIDING_FRACTION_ERROR = 0.015
#: Eq. (10) is compared only where the runs' gaps are known to this fraction of the paper's mu (else cannot tell).
PAPER_LAW_MAX_REL_STDERR = 0.10
AGREES, DISAGREES, CANNOT_TELL = "agrees", "disagrees", "cannot tell"
#: The findings whose verdict needs the law the right way round (the paper's direction).
LAW_DIRECTION_NEEDED = "paper"


@dataclass(frozen=True)
class Finding:
    """One line of the comparison."""

    topic: str
    paper: str
    dem: str
    verdict: str
    why: str = ""


def _range(values: pd.Series | np.ndarray, digits: int = 3) -> str:
    array = np.asarray(values, dtype=float)
    finite = array[np.isfinite(array)]
    if finite.size == 0:
        return "-"
    low, high = float(finite.min()), float(finite.max())
    return f"{low:.{digits}g}" if math.isclose(low, high) else f"{low:.{digits}g}–{high:.{digits}g}"


#: Numbers of friction_law.json that JSON holds as null when they are NaN.
NUMBER_KEYS = ("value", "stderr", "chi2", "p_value")


def _with_nan(document: Any) -> Any:
    """friction_law.json with its null numbers (:data:`NUMBER_KEYS`, NaN written as null) back to NaN, so that every
    comparison below is False and every format prints 'nan' instead of failing."""
    if isinstance(document, dict):
        return {k: (math.nan if v is None and k in NUMBER_KEYS else _with_nan(v)) for k, v in document.items()}
    if isinstance(document, list):
        return [_with_nan(v) for v in document]
    return document


def _sigmas(difference: float, stderr: float) -> float:
    """``difference / stderr``, infinite for a nonzero difference with no error, NaN for 0/0."""
    if stderr > 0:
        return difference / stderr
    return math.nan if difference == 0 or not math.isfinite(difference) else math.copysign(math.inf, difference)


def _z_verdict(z: float) -> str:
    """Equality within errors: |z| <= SIGMAS agrees, > APART_SIGMAS disagrees, else cannot tell."""
    if not math.isfinite(z):
        return CANNOT_TELL
    return AGREES if abs(z) <= SIGMAS else DISAGREES if abs(z) > APART_SIGMAS else CANNOT_TELL


def _p_verdict(p: float) -> str:
    """A chi^2 test of equality: probability at least P_AGREE agrees, below P_APART disagrees, else cannot tell."""
    if not math.isfinite(p):
        return CANNOT_TELL
    return AGREES if p >= P_AGREE else DISAGREES if p < P_APART else CANNOT_TELL


def _against_cutoff(value: float, stderr: float, cutoff: float) -> str:
    """``inside``, ``outside`` or ``near``: :data:`SIGMAS` standard errors inside or outside the cut-off, or not."""
    err = stderr if math.isfinite(stderr) else 0.0
    if value + SIGMAS * err <= cutoff:
        return "inside"
    if value - SIGMAS * err > cutoff:
        return "outside"
    return "near"


def _cutoff_verdict(labels: list[str], names: list[str], what: str) -> tuple[str, str]:
    """The campaign's verdict from its runs' :func:`_against_cutoff` and why."""
    outside = [n for n, lab in zip(names, labels) if lab == "outside"]
    near = [n for n, lab in zip(names, labels) if lab == "near"]
    if outside:
        return DISAGREES, f"{len(outside)} of {len(labels)} runs beyond {what} by more than {SIGMAS:g} standard errors"
    if near:
        return CANNOT_TELL, (f"{len(near)} of {len(labels)} runs within {SIGMAS:g} standard errors of {what} "
                             f"({', '.join(near)}): their errors do not decide")
    return AGREES, f"every run inside {what} by more than {SIGMAS:g} standard errors"


def _column(table: pd.DataFrame, name: str) -> np.ndarray:
    return table[name].to_numpy(dtype=float) if name in table else np.full(len(table), math.nan)


def _profiles(ok: pd.DataFrame) -> Finding:
    paper = (f"profiles are parabolas: residuals below {PAPER_RESIDUAL_CENTRE:.0%} of H in the centre and about "
             f"{PAPER_RESIDUAL_EDGE:.0%} at the edges")
    if ok.empty or "residual_centre" not in ok:
        return Finding("profile shape", paper, "no ok run", CANNOT_TELL, "no run measured its residuals")
    centre, edge = _column(ok, "residual_centre"), _column(ok, "residual_edge")
    centre_err, edge_err = _column(ok, "residual_centre_stderr"), _column(ok, "residual_edge_stderr")
    cut_centre, cut_edge = PROFILE_MARGIN * PAPER_RESIDUAL_CENTRE, PROFILE_MARGIN * PAPER_RESIDUAL_EDGE
    labels = []
    for c, ce, e, ee in zip(centre, centre_err, edge, edge_err):
        both = (_against_cutoff(c, ce, cut_centre), _against_cutoff(e, ee, cut_edge))
        labels.append("outside" if "outside" in both else "near" if "near" in both else "inside")
    dem = (f"median residuals {_range(100 * centre, 2)}% (centre, ± {_range(100 * centre_err, 1)}), "
           f"{_range(100 * edge, 2)}% (edges, ± {_range(100 * edge_err, 1)}) of H")
    verdict, why = _cutoff_verdict(labels, list(ok["run_id"]) if "run_id" in ok else [str(i) for i in ok.index],
                                   f"the cut-offs {cut_centre:.0%} (centre) and {cut_edge:.0%} (edges), "
                                   f"{PROFILE_MARGIN:g} x the paper's")
    return Finding("profile shape", paper, dem, verdict,
                   why + "; the residuals of a binned h(x) hold the bins' counting noise as well as the shape")


def _friction_level(ok: pd.DataFrame, contact_friction: float | None) -> Finding:
    paper = f"μ within {PAPER_MU_TOLERANCE:.0%} of the sand's dynamic friction μ_d = 0.60"
    if ok.empty or contact_friction is None:
        return Finding("friction level", paper, "no ok run", CANNOT_TELL, "no run measured μ_eff")
    mu, err = _column(ok, "mu_eff"), _column(ok, "mu_eff_stderr")
    rel, rel_err = np.abs(mu - contact_friction) / contact_friction, err / contact_friction
    dem = (f"μ_eff = {_range(mu)} against the grain-tray contact friction {contact_friction:g} "
           f"({_range(100 * rel, 2)}% away)")
    labels = [_against_cutoff(r, e, PAPER_MU_TOLERANCE) for r, e in zip(rel, rel_err)]
    verdict, why = _cutoff_verdict(labels, list(ok.get("run_id", ok.index.astype(str))),
                                   f"{PAPER_MU_TOLERANCE:.0%} of the contact friction")
    return Finding("friction level", paper, dem, verdict,
                   why + "; the DEM's contact coefficient stands in for the sand's μ_d (a bulk property, not "
                         "measured here)")


def _paper_law(law: dict[str, Any]) -> Finding:
    paper = ("Eq. (10) for every run: μ = μ₀ + (μ_P(I) − μ₀)(1 − exp(−H/(N d))), μ₀ = 0.37, N = 7.8, "
             "μ_P(I) = 0.67 − 0.22 (I − 1.5)²")
    block = law.get("paper_law") or {}
    runs = block.get("runs") or []
    if not runs:
        return Finding("μ at the runs' own H and I", paper, "no run's windows to compare", CANNOT_TELL,
                       block.get("reason", "no run has independent windows"))
    ratio = np.array([r["mu"] / r["mu_paper"] for r in runs])
    gap_err = np.array([r["gap_stderr"] / r["mu_paper"] for r in runs])
    heights = [h for r in runs for h in r["height_d"]]
    dem = (f"μ = {_range([r['mu'] for r in runs])} over H = {min(heights):.2g}–{max(heights):.2g} d against "
           f"Eq. (10)'s {_range([r['mu_paper'] for r in runs])} there: {_range(ratio)} × the paper's "
           f"(gaps ± {_range(100 * gap_err, 2)}% of it)")
    p_value = block.get("p_value")
    p = p_value if p_value is not None else math.nan
    basis = f"χ² = {block['chi2']:.3g} for {block['dof']} runs (probability {p:.2g})"
    verdict = _p_verdict(p)
    topic = "μ at the runs' own H and I"
    if verdict == DISAGREES:
        return Finding(topic, paper, dem, DISAGREES,
                       f"{basis}: the runs are not the paper's law within their errors (seeds' scatter included)")
    if float(np.sqrt(np.mean(gap_err**2))) > PAPER_LAW_MAX_REL_STDERR:
        return Finding(topic, paper, dem, CANNOT_TELL,
                       f"cannot tell: {basis}, but the runs know their μ only to {_range(100 * gap_err, 2)}% of the "
                       f"paper's, more than {PAPER_LAW_MAX_REL_STDERR:.0%}")
    if verdict == CANNOT_TELL:
        return Finding(topic, paper, dem, CANNOT_TELL,
                       f"cannot tell: {basis}, between {P_APART:.2g} and {P_AGREE:.2g} ({APART_SIGMAS:g} and "
                       f"{SIGMAS:g} standard errors)")
    return Finding(topic, paper, dem, AGREES, f"{basis}: within the runs' errors")


def _slider_fraction(gamma_: float, mu: float) -> float:
    try:
        return sliding_fraction(gamma_, mu, SLIDING_THRESHOLD)
    except DomainError:
        return math.nan


def _basal(ok: pd.DataFrame) -> list[Finding]:
    """The floor's force against the paper's slider: does the layer move as the slider at the floor's own friction
    mu_b (sliding fraction), and is the mu of the spreading that mu_b (``basal_flag`` of
    :func:`postprocess.basal.compare_with_mu_eff`, judged per run within its errors)? Over the runs whose series
    could be compared (``basal_flag`` ok or disagrees)."""
    judged = ok[ok["basal_flag"].isin(["ok", "disagrees"])] if "basal_flag" in ok else ok.iloc[:0]
    slider_paper = "the layer moves as a solid block sliding on the tray with Coulomb friction μ (Eq. (1))"
    closure_paper = "μ inferred from the spreading (Eq. (8)) is the basal friction of that slider"
    if judged.empty:
        why = ("no run has a basal-force series it could compare with its μ_eff (basal_flag ok or disagrees in "
               "runs.csv)")
        return [Finding("the layer as the paper's slider", slider_paper, "the floor's force is not compared in these "
                        "runs", CANNOT_TELL, why),
                Finding("μ of the spreading as the floor's friction", closure_paper, "not compared", CANNOT_TELL, why)]
    mu_b, mu_b_err = _column(judged, "basal_friction"), _column(judged, "basal_friction_stderr")
    gamma_, layer = _column(judged, "gamma"), _column(judged, "sliding_fraction")
    mu_eff = _column(judged, "mu_eff")
    at_mu_b = np.array([_slider_fraction(g, m) for g, m in zip(gamma_, mu_b)])
    at_mu_eff = np.array([_slider_fraction(g, m) for g, m in zip(gamma_, mu_eff)])
    spread = np.array([abs(_slider_fraction(g, max(m - SIGMAS * e, 1e-6)) - _slider_fraction(g, m + SIGMAS * e))
                       / (2 * SIGMAS) if math.isfinite(e) else 0.0 for g, m, e in zip(gamma_, mu_b, mu_b_err)])
    error = np.hypot(SLIDING_FRACTION_ERROR, spread)
    z_b = np.abs(layer - at_mu_b) / error
    apart, near = z_b > APART_SIGMAS, (z_b > SIGMAS) & (z_b <= APART_SIGMAS)
    told = np.abs(layer - at_mu_eff) / error > APART_SIGMAS
    dem = (f"the layer slides {_range(100 * layer, 3)}% of the period, the slider at Γ/μ_b (the floor's friction "
           f"μ_b = {_range(mu_b)}) {_range(100 * at_mu_b, 3)}%, the slider at Γ/μ_eff {_range(100 * at_mu_eff, 3)}%")
    if not np.isfinite(at_mu_b).all():
        slider = Finding("the layer as the paper's slider", slider_paper, dem, CANNOT_TELL,
                         "the slider at some run's μ_b is not defined")
    else:
        verdict = DISAGREES if apart.any() else CANNOT_TELL if near.any() else AGREES
        slider = Finding("the layer as the paper's slider", slider_paper, dem, verdict,
                         f"{int(apart.sum())} of {len(judged)} runs differ from the slider at μ_b by more than "
                         f"{APART_SIGMAS:g} standard errors, {int(near.sum())} by {SIGMAS:g}-{APART_SIGMAS:g} (errors: "
                         f"the fraction's {SLIDING_FRACTION_ERROR:g} and μ_b's); {int(told.sum())} of {len(judged)} "
                         f"are told from the slider at μ_eff so")
    disagree = int((judged["basal_flag"] == "disagrees").sum())
    closure_dem = (f"μ_eff = {_range(mu_eff)} = {_range(mu_eff / mu_b)} × the floor's friction μ_b = {_range(mu_b)}")
    why = f"{disagree} of {len(judged)} runs: μ_eff and μ_b differ beyond their errors (basal_flag)"
    if disagree and slider.verdict == AGREES:
        why += ("; the layer does slide as the slider at μ_b: what fails is the closure from μ_b to the spreading "
                "(Eqs. (5)-(8) take the layer's stress as isotropic and its base's response as the slider's), not "
                "the slider")
    return [slider, Finding("μ of the spreading as the floor's friction", closure_paper, closure_dem,
                            DISAGREES if disagree else AGREES, why)]


def _resolved(estimate: dict[str, Any]) -> int:
    """+1 / -1 for a slope resolved above / below 0 (beyond APART_SIGMAS), 0 for not resolved."""
    value, err = estimate["value"], estimate["stderr"]
    return 1 if value > APART_SIGMAS * err else -1 if value < -APART_SIGMAS * err else 0


def _thin_layers(law: dict[str, Any]) -> Finding:
    """The height trend from the runs' own mu(H) across runs of other heights (friction_law.json's ``run_trend``),
    within the seeds' scatter; the windows' trend (which holds each run's drift in time too) beside it."""
    paper = f"thin layers have less friction: μ falls from μ∞ to μ₀ ≈ {PAPER['mu_0']:g} below about N d ≈ 8 d"
    block = law.get("run_trend") or {}
    trend = block.get("d_mu_d_height_d") or {"status": "left_out", "reason": "no trend across runs"}
    windows = (law.get("trend") or {}).get("d_mu_d_height_d") or {}
    within = (f"; the windows' trend, within and across runs, {windows['value']:.2g} ± {windows['stderr']:.2g}"
              if windows.get("status") == "fitted" else "")
    offset = law.get("noise", {}).get("run_scatter_basis", "")
    basis = f"errors with the seeds' scatter: {offset}" if offset else ""
    if trend.get("status") != "fitted":
        return Finding("thin layers", paper, "no trend across runs" + within, CANNOT_TELL,
                       "cannot tell: " + trend.get("reason", ""))
    slope, err = trend["value"], trend["stderr"]
    by_condition = block.get("by_condition") or {}
    dem = f"d μ/d(H/d) across runs = {slope:.2g} ± {err:.2g}"
    if by_condition:
        dem += " (" + "; ".join(f"{c}: {e['value']:.2g} ± {e['stderr']:.2g}" for c, e in by_condition.items()) + ")"
    dem += within
    signs = {name: _resolved(e) for name, e in {"the slope shared by the conditions": trend, **by_condition}.items()}
    rising = [n for n, s in signs.items() if s > 0]
    falling = [n for n, s in signs.items() if s < 0]
    expected = block.get("paper")
    if falling:
        mixed = f" (while it rises at {', '.join(rising)})" if rising else ""
        return Finding("thin layers", paper, dem + ": thin layers have MORE friction", DISAGREES,
                       f"the opposite of the paper's trend at {', '.join(falling)}, more than {APART_SIGMAS:g} "
                       f"standard errors below 0{mixed}; " + basis)
    if rising:
        return Finding("thin layers", paper, dem + ": μ rises with H", AGREES,
                       f"more than {APART_SIGMAS:g} standard errors above 0 at {', '.join(rising)}; " + basis)
    if abs(slope) <= SIGMAS * err and expected is not None and expected - slope > APART_SIGMAS * err:
        return Finding("thin layers", paper, dem + ": no rise with H", DISAGREES,
                       f"the paper's Eq. (10) at the same runs would give {expected:.2g}, more than "
                       f"{APART_SIGMAS:g} standard errors above what they show; " + basis)
    shown = f", the paper's law would give {expected:.2g} here" if expected is not None else ""
    return Finding("thin layers", paper, dem, CANNOT_TELL,
                   f"cannot tell: the trend across runs is {_sigmas(slope, err):+.1f} standard errors from 0{shown}: these "
                   f"heights and the seeds' scatter do not resolve it; " + basis)


def _direction(law: dict[str, Any]) -> tuple[str, str]:
    block = law.get("direction") or {}
    contrast = block.get("mu_inf_minus_mu_0") or {}
    shown = "; ".join(f"{c}: {e['value']:+.2g} ± {e['stderr']:.2g}" for c, e in contrast.items())
    return block.get("value", "unresolved"), (f"μ∞ − μ₀ = {shown}" if shown else "")


def _height_law(law: dict[str, Any]) -> list[Finding]:
    direction, contrast = _direction(law)
    out = []
    for name, paper_value, what in (("mu_0", PAPER["mu_0"], "μ₀ (thin-layer friction)"),
                                    ("n_grains", PAPER["n_grains"], "N (grain diameters)")):
        entry = law[name]
        paper = f"{what} = {paper_value:g} for all runs, μ₀ below μ∞"
        if entry["status"] == "fitted":
            dem = f"{entry['value']:.3g} ± {entry['stderr']:.2g}" + (f" ({contrast})" if contrast else "")
            z = _sigmas(entry["value"] - paper_value, entry["stderr"])
            close = _z_verdict(z)
            if direction == "inverted":
                verdict = DISAGREES if name == "mu_0" else CANNOT_TELL
                why = ("the law is fitted the other way round from the paper's: μ₀ above μ∞, thin layers have more "
                       "friction (the opposite trend)")
            elif close == DISAGREES:
                verdict, why = DISAGREES, f"{z:+.1f} standard errors from the paper's"
            elif close == CANNOT_TELL:
                verdict, why = CANNOT_TELL, (f"cannot tell: {z:+.1f} standard errors from the paper's, between "
                                             f"{SIGMAS:g} and {APART_SIGMAS:g}")
            elif direction != LAW_DIRECTION_NEEDED:
                verdict = CANNOT_TELL
                why = (f"close to the paper's value, but the law's direction is {direction}: μ₀ is not resolved below "
                       f"μ∞ at every condition, so this is no agreement with the paper's law")
            else:
                verdict, why = AGREES, f"within {SIGMAS:g} standard errors, μ₀ below μ∞"
            reason = entry.get("reason", "")
            out.append(Finding(what, paper, dem, verdict, why + (f"; {reason}" if reason else "")))
        elif entry["status"] == "assumed":
            out.append(Finding(what, paper, f"held at {entry['value']:g}: not measured", CANNOT_TELL,
                               "cannot tell: these runs do not pin it"))
        else:
            out.append(Finding(what, paper, "left out", CANNOT_TELL, "cannot tell: these runs do not pin it"))
    return out


def _no_deep_layer_value(law: dict[str, Any]) -> str:
    """Why the law's mu_inf is not the paper's deep-layer friction ('' when it is)."""
    direction, contrast = _direction(law)
    span = [v for v in (law.get("height_span_d") or []) if v is not None]
    heights = f" over H = {span[0]:.2g}–{span[1]:.2g} d" if len(span) == 2 else ""
    if law["level"] not in ("free", "paper_n"):
        return (f"cannot tell: no height law pinned, so μ is one level per condition, the mean{heights}, not a "
                f"deep-layer μ∞; the runs' μ at their own H is set beside Eq. (10) in 'μ at the runs' own H and I'")
    if direction == "inverted":
        return (f"cannot tell: the law is fitted the other way round (μ₀ above μ∞: {contrast}), so its μ∞ is no "
                f"deep-layer limit of the paper's law; see 'thin layers'")
    if direction != LAW_DIRECTION_NEEDED:
        return (f"cannot tell: the law's direction is {direction} ({contrast}): μ∞ is not resolved above μ₀, so it "
                f"is no deep-layer value of the paper's law")
    return ""


def _deep_layers(law: dict[str, Any]) -> list[Finding]:
    out = []
    rows = [(e, float(deep_layer_friction(e["inertial_number"]))) for e in law["mu_inf"]
            if e.get("status") == "fitted"]
    held = " (given the paper's N)" if law["level"] == "paper_n" else ""
    blocked = _no_deep_layer_value(law)
    if rows:
        dem = "; ".join(f"{e['condition']}: {e['value']:.3g} ± {e['stderr']:.2g} (paper {p:.3g}, "
                        f"{_sigmas(e['value'] - p, e['stderr']):+.1f} σ)" for e, p in rows)
        joint = ((law.get("paper_law") or {}).get("mu_inf")) or {}
        p_value = joint.get("p_value")
        if blocked:
            verdict, why = CANNOT_TELL, blocked
        elif p_value is None or not math.isfinite(p_value):
            verdict, why = CANNOT_TELL, "cannot tell: no joint test of the conditions' μ∞"
        else:
            verdict = _p_verdict(p_value)
            why = (f"χ² = {joint['chi2']:.3g} for {joint['dof']} condition(s) with their covariance (probability "
                   f"{p_value:.2g})" + ("" if verdict != CANNOT_TELL else
                                        f": cannot tell, between {P_APART:.2g} and {P_AGREE:.2g}"))
        out.append(Finding("μ∞ per driving condition" + held, "μ∞ = μ_P(I) = 0.67 − 0.22 (I − 1.5)²", dem, verdict,
                           why))
    mu_p = law["mu_p"]
    if mu_p["level"] != "none":
        peak = mu_p["peak"]
        off = _sigmas(peak["value"] - PAPER["mu_p_peak"], peak["stderr"])
        shape = "" if mu_p["level"] == "free" else " (curvature and peak position held at the paper's)"
        if blocked:
            verdict, why = CANNOT_TELL, blocked
        else:
            verdict = _z_verdict(off)
            why = (("cannot tell: " if verdict == CANNOT_TELL else "") + f"the level is {off:+.1f} standard errors "
                   f"from the paper's; shape: " + mu_p.get("verdict", ""))
        out.append(Finding("peak of μ_P(I)" + shape, f"{PAPER['mu_p_peak']:g} at I = 1.5",
                           f"{peak['value']:.3g} ± {peak['stderr']:.2g}", verdict, why))
    return out


def _said(finding: Finding) -> Finding:
    """A 'cannot tell' says so first, then why."""
    if finding.verdict != CANNOT_TELL or finding.why.startswith("cannot tell"):
        return finding
    return Finding(finding.topic, finding.paper, finding.dem, CANNOT_TELL,
                   "cannot tell: " + (finding.why or "these runs do not decide"))


def compare(table: pd.DataFrame, law: dict[str, Any], contact_friction: float | None) -> list[Finding]:
    """Every finding, in the order of the paper."""
    ok = table[table["flag"].isin(USABLE_FLAGS)] if "flag" in table else table  # the runs with a mu_eff
    law = _with_nan(law)
    findings = [_profiles(ok), _friction_level(ok, contact_friction), *_basal(ok), _paper_law(law),
                _thin_layers(law), *_height_law(law), *_deep_layers(law)]
    return [_said(f) for f in findings]
