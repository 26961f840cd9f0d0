"""The paper's figures from one campaign: reads its results (through :mod:`campaign.layout`), computes what
each figure shows with the tested functions of :mod:`physics` and :mod:`postprocess`, and draws them
into ``results/figures/`` (PNG and SVG).

=========  ==========================================================================
``fig2ab``  rescaled profiles h/H against 2x/W on the parabola, and their residuals
``fig2c``   W^3 - W0^3 against t for every run, coloured by amplitude
``fig3a``   beta(Gamma/mu) with every ok run at its Gamma/mu_eff
``fig3b``   mu against H: the law's independent windows, the fitted and the paper's Eq. (9)
``fig3c``   mu_inf against I with the parabola mu_P(I), fitted and the paper's
``fig3d``   zeta against H/d with 1 - exp(-H/(N d))
=========  ==========================================================================
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from campaign.layout import CampaignLayout
from physics.frictionlaws import deep_layer_friction, height_friction
from physics.measures import fit_parabola
from physics.theory import slope_from_mu
from postprocess.figures.base import condition_colour
from postprocess.figures.beta import RunOnBeta, plot_beta
from postprocess.law.campaign_law import CampaignLaw
from postprocess.figures.laws import (ConditionPoints, DeepPoint, ZetaSeries, plot_mu_against_height,
                                    plot_mu_inf_against_i, plot_zeta)
from postprocess.law.height import PAPER
from postprocess.figures.spreading import RescaledProfiles, SpreadingSeries, plot_rescaled_profiles, plot_spreading
from postprocess.pipeline import FAILURE_FLAGS
from postprocess.spreading import USABLE_FLAGS

FIGURES = ("fig2ab", "fig2c", "fig3a", "fig3b", "fig3c", "fig3d")
CAPTIONS = {
    "fig2ab": "Fig. 2a-b: profiles h/H against 2(x − x_c)/W over the fitted window of every ok run, on the "
              "parabola of Eq. (6) (dashed); below, the mean residual per run, with the paper's 4% (centre) and "
              "10% (edges) dashed.",
    "fig2c": "Fig. 2c: W³ − W₀³ against t for every run (colour: amplitude; marker: section), the fitted line "
             "(solid) and the slope Eq. (8) gives at the paper's μ_P(I) (dashed).",
    "fig3a": "Fig. 3a: β(Γ/μ) of the slider (Eqs. (3)-(4)), the event-accurate slider's points, and every ok run at "
             "its Γ/μ_eff (horizontal bar: the error of μ_eff).",
    "fig3b": "Fig. 3b: local μ of the independent windows against H, per driving condition; solid: Eq. (9) as "
             "fitted (where a height law is pinned); dashed: the paper's Eq. (9).",
    "fig3c": "Fig. 3c: μ∞ of each driving condition against I = aω/√(gd); solid: the parabola fitted (where "
             "pinned); dashed: the paper's μ_P(I).",
    "fig3d": "Fig. 3d: ζ = (μ − μ₀)/(μ∞ − μ₀) against H/d (Eq. (10)); solid: 1 − exp(−H/(N d)) at the N of the "
             "fit; dashed: the paper's N = 7.8.",
}
MARKERS = "osD^v<>p*h"
#: Frames per run drawn in Fig. 2a (evenly spread over the fitted window).
PROFILE_FRAMES = 8


def _ok_runs(table: pd.DataFrame) -> pd.DataFrame:
    """The runs with a mu_eff: ok, or with a caveat that keeps it (not_linear, compacting)."""
    return table[table["flag"].isin(USABLE_FLAGS)]


def _amplitude_colours(table: pd.DataFrame) -> dict[float, str]:
    return {a: condition_colour(k) for k, a in enumerate(sorted(table["amplitude_m"].dropna().unique()))}


def _section_markers(table: pd.DataFrame) -> dict[float, str]:
    sections = sorted(table["planned_section_m2"].fillna(table["section_m2"]).round(12).unique())
    return {s: MARKERS[k % len(MARKERS)] for k, s in enumerate(sections)}


def _run_label(row: pd.Series) -> str:
    section = row.get("planned_section_m2", math.nan)
    section = row["section_m2"] if not math.isfinite(float(section)) else section
    return f"a = {row['amplitude_m'] * 1e3:.3g} mm, S = {section * 1e6:.3g} mm²"


def rescaled_profiles(layout: CampaignLayout, table: pd.DataFrame) -> list[RescaledProfiles]:
    """Each ok run's profiles over its fitted window, rescaled by their own parabola fit."""
    colours = _amplitude_colours(table)
    out = []
    for _, row in _ok_runs(table).iterrows():
        paths = layout.results_for_run(str(row["run_id"]))
        if not (paths.profiles.is_file() and paths.spreading.is_file()):
            continue
        frames = pd.read_csv(paths.spreading)
        fitted_t = frames.loc[frames["in_fit"].astype(bool), "t_s"].to_numpy()
        if not fitted_t.size:
            continue
        chosen = fitted_t[np.unique(np.linspace(0, fitted_t.size - 1, PROFILE_FRAMES).round().astype(int))]
        profiles = pd.read_csv(paths.profiles)
        us, hs = [], []
        for t in chosen:
            one = profiles[np.isclose(profiles["t_s"], t, rtol=0, atol=1e-12)]
            fit = fit_parabola(one["x_m"].to_numpy(), one["h_m"].to_numpy())
            if fit.ok:
                us.append(2 * (one["x_m"].to_numpy() - fit.centre_m) / fit.width_m)
                hs.append(one["h_m"].to_numpy() / fit.height_m)
        if us:
            out.append(RescaledProfiles(_run_label(row), colours[row["amplitude_m"]], np.concatenate(us),
                                        np.concatenate(hs)))
    return out


def spreading_series(layout: CampaignLayout, table: pd.DataFrame) -> list[SpreadingSeries]:
    """Each run's W^3 - W0^3 with its fitted line and the slope of Eq. (8) at the paper's mu_P(I)."""
    colours, markers = _amplitude_colours(table), _section_markers(table)
    out = []
    for _, row in table.iterrows():
        path = layout.results_for_run(str(row["run_id"])).spreading
        if row["flag"] in FAILURE_FLAGS:  # its files could not be read or measured: spreading.csv is older
            continue
        if not path.is_file() or not math.isfinite(float(row["amplitude_m"])):
            continue
        frames = pd.read_csv(path)
        if frames.empty:
            continue
        t = frames["t_s"].to_numpy()
        w3 = (frames["width_m"].to_numpy() ** 3 - frames["width_m"].iloc[0] ** 3) * 1e9
        in_fit = frames["in_fit"].astype(bool).to_numpy()
        slope = float(row["w3_slope_m3_s"]) * 1e9
        intercept = float(np.mean(w3[in_fit]) - slope * np.mean(t[in_fit])) if in_fit.any() else math.nan
        mu_p = float(deep_layer_friction(row["inertial_number"]))
        paper = float(slope_from_mu(mu_p, row["section_m2"], row["frequency_hz"], row["amplitude_m"])) * 1e9
        section = row.get("planned_section_m2", math.nan)
        section = row["section_m2"] if not math.isfinite(float(section)) else section
        out.append(SpreadingSeries(_run_label(row), colours[row["amplitude_m"]], markers[round(section, 12)], t, w3,
                                   in_fit, slope, intercept, paper))
    return out


def _law_note(result: CampaignLaw) -> str:
    law = result.law
    if law.level == "free":
        return ""
    if law.level == "paper_n":
        return f"N not pinned by these runs: held at the paper's {PAPER['n_grains']:g}"
    return f"no height law pinned ({law.level}); {law.trend_verdict}"


def draw_figures(layout: CampaignLayout, table: pd.DataFrame, result: CampaignLaw) -> dict[str, list[Path]]:
    """Draw every figure of :data:`FIGURES` into ``results/figures``; return name -> [png, svg]."""
    figures: dict[str, list[Path]] = {}
    figures["fig2ab"] = plot_rescaled_profiles(layout.figure("fig2ab"), rescaled_profiles(layout, table))
    figures["fig2c"] = plot_spreading(layout.figure("fig2c"), spreading_series(layout, table))
    colours = _amplitude_colours(table)
    runs = [RunOnBeta(_run_label(r), r["gamma"] / r["mu_eff"], r["gamma"] * r["mu_eff_stderr"] / r["mu_eff"] ** 2,
                      colours[r["amplitude_m"]]) for _, r in _ok_runs(table).iterrows()]
    png = plot_beta(layout.figure("fig3a").with_suffix(".png"), runs=runs)
    figures["fig3a"] = [png, png.with_suffix(".svg")]
    figures.update(_law_figures(layout, result))
    return figures


def _law_figures(layout: CampaignLayout, result: CampaignLaw) -> dict[str, list[Path]]:
    law, windows = result.law, result.windows
    keys = list(result.conditions)
    colour = {k: condition_colour(i) for i, k in enumerate(keys)}
    note = _law_note(result)
    points = []
    for key in keys:
        cond = result.conditions[key]
        rows = windows[windows["condition"] == key] if len(windows) else windows
        d = cond.grain_diameter_m
        top = max(1.4 * float(rows["height_m"].max()) if len(rows) else 0.0, 1.5 * PAPER["n_grains"] * d)
        curve = np.linspace(0.0, top, 200)
        fitted = None
        if law.level in ("free", "paper_n") and law.mu_inf.get(key) is not None:
            fitted = height_friction(curve, law.mu_inf[key].value, law.mu_0.value, law.n_grains.value, d)
        elif law.level == "height_independent" and law.mu_inf.get(key) is not None:
            fitted = np.full(curve.size, law.mu_inf[key].value)  # no height law: the level of each condition
        paper = height_friction(curve, deep_layer_friction(cond.inertial_number), PAPER["mu_0"], PAPER["n_grains"], d)
        points.append(ConditionPoints(f"{key} (I = {cond.inertial_number:.2f})", colour[key],
                                      rows["height_m"].to_numpy() * 1e3, rows["mu"].to_numpy(),
                                      rows["mu_stderr"].to_numpy(), fitted, paper, curve * 1e3))
    out = {"fig3b": plot_mu_against_height(layout.figure("fig3b"), points, note)}
    deep = [DeepPoint(key, colour[key], result.conditions[key].inertial_number, law.mu_inf[key].value,
                      law.mu_inf[key].stderr) for key in keys if law.mu_inf.get(key) is not None
            and law.mu_inf[key].known]
    i_values = [c.inertial_number for c in result.conditions.values()]
    curve_i = np.linspace(min([0.5, *i_values]) - 0.1, max([2.5, *i_values]) + 0.1, 200)
    parabola = result.parabola
    fitted_i = parabola(curve_i) if parabola.known else None
    note_i = "" if parabola.level == "free" else (
        "curvature and peak held at the paper's values" if parabola.level == "paper_shape" else
        "no parabola pinned")
    if law.level == "height_independent":
        note_i = (note_i + "; " if note_i else "") + "points: height-independent μ, not μ∞ proper"
    out["fig3c"] = plot_mu_inf_against_i(layout.figure("fig3c"), deep, curve_i, fitted_i,
                                         deep_layer_friction(curve_i), note_i)
    zeta = result.zeta
    series = []
    if zeta.zeta.size:
        cond_of = np.array(zeta.condition)
        for key in keys:
            pick = (cond_of == key) & np.isfinite(zeta.zeta)
            if pick.any():
                series.append(ZetaSeries(key, colour[key], zeta.height_d[pick], zeta.zeta[pick], zeta.stderr[pick]))
    n_value = law.n_grains.value if law.n_grains.known else None
    n_label = f"N = {law.n_grains.value:.3g}" + (" (held)" if law.n_grains.status == "assumed" else " (fitted)")
    zeta_note = zeta.reason or "; ".join(f"{k}: {v}" for k, v in zeta.left_out.items())
    top_d = float(np.nanmax(zeta.height_d)) if zeta.height_d.size else 0.0
    out["fig3d"] = plot_zeta(layout.figure("fig3d"), series, n_value, n_label, PAPER["n_grains"], top_d, zeta_note)
    return out
