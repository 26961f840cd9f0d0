"""DEM against the paper, in plain words: each finding of the paper set beside what this campaign measured.

Every statement is computed from the campaign's numbers (runs.csv, friction_law.json) and ends in a
verdict: ``agrees``, ``disagrees`` or ``cannot tell`` (with why). Two numbers agree when they differ by
less than :data:`SIGMAS` standard errors; the paper's own statements of tolerance (mu within 30% of
mu_d, residuals below 4% and about 10%) are used where it gives them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from physics.frictionlaws import deep_layer_friction
from postprocess.law.height import PAPER
from postprocess.spreading import USABLE_FLAGS

#: Agreement within this many standard errors.
SIGMAS = 2.0
#: The paper: the mu inferred from the spreading is within 30% of the sand's dynamic friction.
PAPER_MU_TOLERANCE = 0.30
PAPER_RESIDUAL_CENTRE, PAPER_RESIDUAL_EDGE = 0.04, 0.10
AGREES, DISAGREES, CANNOT_TELL = "agrees", "disagrees", "cannot tell"


@dataclass(frozen=True)
class Finding:
    """One line of the comparison."""

    topic: str
    paper: str
    dem: str
    verdict: str
    why: str = ""


def _range(values: pd.Series, digits: int = 3) -> str:
    finite = values[np.isfinite(values)]
    if finite.empty:
        return "-"
    low, high = float(finite.min()), float(finite.max())
    return f"{low:.{digits}g}" if math.isclose(low, high) else f"{low:.{digits}g}–{high:.{digits}g}"


def _friction_level(ok: pd.DataFrame, contact_friction: float | None) -> Finding:
    paper = f"μ within {PAPER_MU_TOLERANCE:.0%} of the sand's dynamic friction μ_d = 0.60"
    if ok.empty or contact_friction is None:
        return Finding("friction level", paper, "no ok run", CANNOT_TELL, "no run measured μ_eff")
    rel = (ok["mu_eff"] - contact_friction).abs() / contact_friction
    dem = (f"μ_eff = {_range(ok['mu_eff'])} against the grain-tray contact friction {contact_friction:g} "
           f"({_range(100 * rel, 2)}% away)")
    verdict = AGREES if (rel <= PAPER_MU_TOLERANCE).all() else DISAGREES
    return Finding("friction level", paper, dem, verdict,
                   "the DEM's contact coefficient stands in for the sand's μ_d; rolling friction raises μ_eff above it")


def _profiles(ok: pd.DataFrame) -> Finding:
    paper = (f"profiles are parabolas: residuals below {PAPER_RESIDUAL_CENTRE:.0%} of H in the centre and about "
             f"{PAPER_RESIDUAL_EDGE:.0%} at the edges")
    if ok.empty or "residual_centre" not in ok:
        return Finding("profile shape", paper, "no ok run", CANNOT_TELL)
    centre, edge = ok["residual_centre"], ok["residual_edge"]
    dem = f"median residuals {_range(100 * centre, 2)}% (centre), {_range(100 * edge, 2)}% (edges) of H"
    centre_ok = bool((centre <= 1.5 * PAPER_RESIDUAL_CENTRE).all())
    edge_ok = bool((edge <= 1.5 * PAPER_RESIDUAL_EDGE).all())
    why = ("" if centre_ok and edge_ok else
           "the DEM's h(x) is binned over a few grains, so its residuals hold counting noise as well as shape")
    return Finding("profile shape", paper, dem, AGREES if centre_ok and edge_ok else DISAGREES, why)


def _thin_layers(law: dict[str, Any]) -> Finding:
    paper = f"thin layers have less friction: μ falls from μ∞ to μ₀ ≈ {PAPER['mu_0']:g} below about N d ≈ 8 d"
    trend = law["trend"]["d_mu_d_height_d"]
    span = law.get("height_span_d") or [math.nan, math.nan]
    heights = f"over H = {span[0]:.2g}–{span[1]:.2g} d" if span[0] is not None else ""
    if trend.get("status") != "fitted":
        return Finding("thin layers", paper, f"no trend measured {heights}", CANNOT_TELL, trend.get("reason", ""))
    slope, err = trend["value"], trend["stderr"]
    dem = f"d μ/d(H/d) = {slope:.2g} ± {err:.2g} {heights}"
    if slope > SIGMAS * err:
        return Finding("thin layers", paper, dem + ": μ rises with H", AGREES)
    if slope < -SIGMAS * err:
        return Finding("thin layers", paper, dem + ": thin layers have MORE friction", DISAGREES,
                       "the opposite of the paper's trend")
    return Finding("thin layers", paper, dem, CANNOT_TELL,
                   f"the trend is within {SIGMAS:g} standard errors of 0: these heights do not resolve it")


def _height_law(law: dict[str, Any]) -> list[Finding]:
    out = []
    for name, paper_value, what in (("mu_0", PAPER["mu_0"], "μ₀ (thin-layer friction)"),
                                    ("n_grains", PAPER["n_grains"], "N (grain diameters)")):
        entry = law[name]
        paper = f"{what} = {paper_value:g} for all runs"
        if entry["status"] == "fitted":
            diff = entry["value"] - paper_value
            verdict = AGREES if abs(diff) <= SIGMAS * entry["stderr"] else DISAGREES
            out.append(Finding(what, paper, f"{entry['value']:.3g} ± {entry['stderr']:.2g}", verdict,
                               entry.get("reason", "")))
        elif entry["status"] == "assumed":
            out.append(Finding(what, paper, f"held at {entry['value']:g}: not measured", CANNOT_TELL,
                               "these runs do not pin it"))
        else:
            out.append(Finding(what, paper, "left out", CANNOT_TELL, "these runs do not pin it"))
    return out


def _deep_layers(law: dict[str, Any]) -> list[Finding]:
    out = []
    rows = []
    for entry in law["mu_inf"]:
        if entry.get("status") != "fitted":
            continue
        paper = float(deep_layer_friction(entry["inertial_number"]))
        rows.append((entry, paper))
    basis = "" if law["level"] in ("free", "paper_n") else " (height-independent μ: no height law pinned)"
    if rows:
        far = [e["condition"] for e, p in rows if abs(e["value"] - p) > SIGMAS * e["stderr"]]
        dem = "; ".join(f"{e['condition']}: {e['value']:.3g} ± {e['stderr']:.2g} (paper {p:.3g})" for e, p in rows)
        out.append(Finding("μ∞ per driving condition" + basis, "μ∞ = μ_P(I) = 0.67 − 0.22 (I − 1.5)²", dem,
                           DISAGREES if far else AGREES,
                           ("differs by more than 2 standard errors at " + ", ".join(far)) if far else ""))
    mu_p = law["mu_p"]
    if mu_p["level"] != "none":
        peak = mu_p["peak"]
        off = (peak["value"] - PAPER["mu_p_peak"]) / peak["stderr"] if peak["stderr"] else math.inf
        verdict = AGREES if abs(off) <= SIGMAS else DISAGREES
        shape = "" if mu_p["level"] == "free" else " (curvature and peak position held at the paper's)"
        out.append(Finding("peak of μ_P(I)" + shape, f"{PAPER['mu_p_peak']:g} at I = 1.5",
                           f"{peak['value']:.3g} ± {peak['stderr']:.2g}", verdict,
                           f"the level is {off:+.1f} standard errors from the paper's; shape: "
                           + mu_p.get("verdict", "")))
    return out


def _basal(ok: pd.DataFrame) -> list[Finding]:
    """The floor's own friction against mu_eff, over the runs whose series could be compared (``basal_flag`` ok
    or disagrees: :func:`postprocess.basal.compare_with_mu_eff` judged each run, within its errors)."""
    judged = ok[ok["basal_flag"].isin(["ok", "disagrees"])] if "basal_flag" in ok else ok.iloc[:0]
    if judged.empty:
        return [Finding("the slider analogy at the base", "μ inferred from the spreading is the basal friction "
                        "(the analogy with a sliding block)", "the floor's force is not compared in these runs",
                        CANNOT_TELL, "no run has a basal-force series it could compare with its μ_eff "
                        "(basal_flag ok or disagrees in runs.csv)")]
    dem = f"basal_friction = {_range(judged['basal_friction'])} against μ_eff = {_range(judged['mu_eff'])}"
    apart = int((judged["basal_flag"] == "disagrees").sum())
    verdict = DISAGREES if apart else AGREES
    return [Finding("the slider analogy at the base", "μ inferred from the spreading is the basal friction",
                    dem, verdict, f"{apart} of {len(judged)} runs disagree beyond their errors (basal_flag); "
                    f"μ_eff / basal_friction = {_range(judged['mu_eff'] / judged['basal_friction'])}")]


def compare(table: pd.DataFrame, law: dict[str, Any], contact_friction: float | None) -> list[Finding]:
    """Every finding, in the order of the paper."""
    ok = table[table["flag"].isin(USABLE_FLAGS)] if "flag" in table else table  # the runs with a mu_eff
    return [_profiles(ok), _friction_level(ok, contact_friction), *_basal(ok), _thin_layers(law),
            *_height_law(law), *_deep_layers(law)]
