"""docs/dem-vs-paper.md's section on the droplet against H (issue 19's study), recomputed from its stored tables:
docs/inner/study.csv (the points, studies.inner_study.point_table of the campaign's runs.csv) and
docs/inner/study-runs.csv (the runs: flags, the floor's friction, K, R, heights, CPU). A claim that stops being true
fails here."""
from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from studies.inner_study import STUDY_SEEDS, height_trend, markdown_study_table, point_table

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGE = DOCS / "dem-vs-paper.md"
TABLE = pd.read_csv(DOCS / "inner" / "study.csv")
RUNS = pd.read_csv(DOCS / "inner" / "study-runs.csv")


def _section() -> str:
    text = PAGE.read_text(encoding="utf-8")
    return " ".join(text[text.index("## The droplet against H"):].split())


def _by_amplitude(mm: float) -> pd.DataFrame:
    return TABLE[(TABLE["amplitude_m"] - mm * 1e-3).abs() < 1e-9].sort_values("height_over_d")


def test_the_page_shows_the_stored_table_and_the_figure():
    text = PAGE.read_text(encoding="utf-8")
    block = re.search(r"<!-- inner-study:start -->\n(?P<body>.*?)<!-- inner-study:end -->", text, re.S)["body"]
    assert block == markdown_study_table(TABLE)
    assert (DOCS / "inner" / "study.png").is_file() and "](inner/study.png)" in text
    assert len(RUNS) == 40 and (TABLE["n_runs"] == STUDY_SEEDS).all() and len(TABLE) == 10


def test_the_points_are_the_runs_means():
    """The stored points hold what the stored runs say (the floor's friction: the seeds' mean)."""
    for _, point in TABLE.iterrows():
        runs = RUNS[RUNS["run_id"].str.startswith(f"a{point['amplitude_m'] * 1e3:g}mm_f28Hz_"
                                                  f"S{point['planned_section_m2'] * 1e6:g}mm2_")]
        assert len(runs) == point["n_runs"]
        assert runs["basal_friction"].mean() == pytest.approx(point["mu_b"], rel=1e-6)
        assert runs["stress_ratio_mid"].mean() == pytest.approx(point["K_mid"], rel=1e-6)


def test_mu_eff_rises_as_the_layer_thins_where_the_papers_law_falls():
    section = _section()
    thick, thin = _by_amplitude(0.39).dropna(subset=["mu_eff"]).iloc[[-1, 0]].itertuples()
    assert (f"At a = 0.39 mm μ_eff is {thick.mu_eff:.3f} ± {thick.mu_eff_err:.3f} at {thick.height_over_d:.1f} d and "
            f"{thin.mu_eff:.3f} ± {thin.mu_eff_err:.3f} at {thin.height_over_d:.1f} d") in section
    thick, thin = _by_amplitude(0.25).dropna(subset=["mu_eff"]).iloc[[-1, 0]].itertuples()
    assert (f"at a = 0.25 mm {thick.mu_eff:.3f} ± {thick.mu_eff_err:.3f} at {thick.height_over_d:.1f} d and "
            f"{thin.mu_eff:.3f} ± {thin.mu_eff_err:.3f} at {thin.height_over_d:.1f} d") in section
    trend = height_trend(TABLE, "mu_eff").set_index("amplitude_m")
    fast, slow = trend.loc[3.9e-4], trend.loc[2.5e-4]
    assert (f"falls by {-fast.slope_per_d:.3f} ± {fast.slope_err:.3f} per d at a = 0.39 mm and by "
            f"{-slow.slope_per_d:.4f} ± {slow.slope_err:.4f} per d at a = 0.25 mm") in section
    assert (f"Eq. (9) rises over the same heights by {fast.paper_slope_per_d:.3f} and "
            f"{slow.paper_slope_per_d:.3f} per d") in section
    sigmas = [-row.slope_per_d / row.slope_err for row in (fast, slow)]
    assert f"{sigmas[0]:.1f} and {sigmas[1]:.1f} standard errors from a flat line" in section
    # the answer the page gives: the opposite sign to the paper's, beyond 3 standard errors at both amplitudes
    assert all(s > 3 for s in sigmas) and fast.paper_slope_per_d > 0 and slow.paper_slope_per_d > 0
    assert "So no: this DEM's μ does not fall toward μ₀ as the layer thins." in section


def test_the_floors_friction_is_flat_and_k_falls():
    section = _section()
    fast, slow = _by_amplitude(0.39), _by_amplitude(0.25)
    assert (f"μ_b is {fast['mu_b'].min():.3f}–{fast['mu_b'].max():.3f} at a = 0.39 mm and "
            f"{slow['mu_b'].min():.3f}–{slow['mu_b'].max():.3f} at a = 0.25 mm") in section
    trend = height_trend(TABLE, "mu_b").set_index("amplitude_m")
    f, s = trend.loc[3.9e-4], trend.loc[2.5e-4]
    assert (f"(slopes {f.slope_per_d:.4f} ± {f.slope_err:.4f} and {s.slope_per_d:.4f} ± {s.slope_err:.4f} per d, "
            f"where Eq. (9) would rise by {f.paper_slope_per_d:.3f} and {s.paper_slope_per_d:.3f})") in section
    assert abs(fast["mu_b"].mean() - 0.37) < 0.01  # "sits at the paper's mu_0 = 0.37"
    thick_k = [g.iloc[-1]["K_mid"] for g in (fast, slow)]
    thin_k = sorted(g.iloc[0]["K_mid"] for g in (fast, slow))
    assert all(f"{k:.2f}" == "0.58" for k in thick_k) and "from 0.58 at 8–9 d" in section
    assert f"to {thin_k[0]:.2f}–{thin_k[1]:.2f} at 1.6–1.7 d" in section
    assert (f"R, the base's response against a Coulomb slider at μ_b, is {slow['R'].min():.2f}–{slow['R'].max():.2f} "
            f"at a = 0.25 mm and {fast['R'].min():.2f}–{fast['R'].max():.2f} at a = 0.39 mm") in section
    for g in (fast, slow):  # "higher in the thinner layers"; "K falls"
        assert height_trend(g, "R").iloc[0]["slope_per_d"] < 0 < height_trend(g, "K_mid").iloc[0]["slope_per_d"]


def test_the_flags_and_the_cost_are_the_runs():
    section = _section()
    flags = RUNS["flag"].value_counts()
    assert (f"{flags['not_linear']} of the {len(RUNS)} runs are flagged `not_linear`, {flags['compacting']} "
            f"`compacting`, {flags['transient_only']} `transient_only` and the {flags['thin_layer']} thinnest "
            f"`thin_layer`, {flags['ok']} `ok`") in section
    assert f"The study cost {RUNS['cpu_s'].sum() / 3600:.2f} CPU-hours" in section
    # the points' H and the runs': the thinnest sections have no mu_eff
    assert TABLE[TABLE["planned_section_m2"] < 1e-5]["mu_eff"].isna().all()


def test_point_table_of_the_stored_runs_gives_the_stored_means():
    """point_table on a runs.csv built from the stored runs reproduces the stored points' mu_b (the same code)."""
    runs = RUNS.copy()
    runs["amplitude_m"] = [float(r.split("mm_")[0][1:]) * 1e-3 for r in runs["run_id"]]
    runs["planned_section_m2"] = [float(r.split("_S")[1].split("mm2")[0]) * 1e-6 for r in runs["run_id"]]
    runs["frequency_hz"], runs["grain_diameter_m"] = 28.0, 3e-4
    runs["inertial_number"] = 0.0
    runs = runs.rename(columns={"stress_ratio_mid": "stress_ratio_mid"})
    runs["stress_ratio_core"] = runs["stress_ratio_mid"]
    remade = point_table(runs)
    assert remade["mu_b"].to_numpy() == pytest.approx(TABLE.sort_values(["amplitude_m", "height_m"])["mu_b"]
                                                     .to_numpy(), rel=1e-6)
