"""The campaign's results across runs on a synthetic campaign folder: friction_law.json, law_windows.csv, the figures.

The folder holds what `postprocess` writes (results/runs.csv, and per run spreading.csv and profiles.csv), drawn
from Eq. (9) through Eq. (8) (tests/lawsynth.py), so the law's numbers are known; no LIGGGHTS run is needed (the
demo end-to-end test does the real thing).
"""
from __future__ import annotations

import json
import math
import os
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from campaign.layout import CampaignLayout
from lawsynth import D, Truth, frames
from physics.linefit import fit_line
from physics.theory import gamma, inertial_number, mu_from_slope
from postprocess.figures.paper import FIGURES, draw_figures
from postprocess.law.campaign_law import campaign_law, law_rows, write_law

GOLDEN = Path(__file__).parent / "golden" / "results" / "friction_law.json"
TRUTH = Truth()


def _profiles(t: np.ndarray, width: np.ndarray, section: float, rng: np.random.Generator) -> pd.DataFrame:
    parts = []
    x = np.arange(-0.04, 0.04, 6e-4)
    for ti, w in zip(t, width):
        h = np.clip(3 * section / (2 * w) * (1 - (2 * x / w) ** 2), 0, None)
        parts.append(pd.DataFrame({"t_s": ti, "x_m": x, "h_m": h * (1 + 0.03 * rng.standard_normal(x.size))
                                   * (h > 0)}))
    return pd.concat(parts, ignore_index=True)


def write_campaign(root: Path, seed: int = 21) -> CampaignLayout:
    """Two amplitudes x two sections x two seeds, and one run flagged poor_fit; what postprocess would write."""
    layout = CampaignLayout(root)
    rng = np.random.default_rng(seed)
    rows = []
    for a_mm in (0.3, 0.5):
        a = a_mm * 1e-3
        for start in (4.0, 16.0):
            section = 24e-6 * (start / 5) ** 2
            for rep in (0, 1):
                run_id = f"a{a_mm}mm_f28Hz_S{section * 1e6:.3g}mm2_r{rep}"
                t, w, h = frames(a, 28.0, section, start, TRUTH.mu_inf(a, 28.0), TRUTH, rng,
                                 run_offset=0.01 * rng.standard_normal())
                line = fit_line(t, w**3 - w[0] ** 3, resamples=0)
                mu = float(mu_from_slope(line.slope, section, 28.0, a))
                out = layout.results_for_run(run_id)
                out.root.mkdir(parents=True)
                pd.DataFrame({"t_s": t, "width_m": w, "height_m": h, "in_fit": True}).to_csv(out.spreading,
                                                                                              index=False)
                _profiles(t, w, section, rng).to_csv(out.profiles, index=False)
                rows.append({"run_id": run_id, "amplitude_m": a, "frequency_hz": 28.0, "section_m2": section,
                             "gamma": float(gamma(a, 28.0)), "inertial_number": float(inertial_number(a, 28.0, D)),
                             "w3_slope_m3_s": line.slope, "mu_eff": mu, "mu_eff_stderr": 0.01, "flag": "ok",
                             "reason": "spreads as W^3 ~ t", "grain_diameter_m": D, "planned_section_m2": section})
    rows[-1].update(flag="poor_fit", reason="R^2 = 0.5 of W^3 against t is below 0.9")
    pd.DataFrame(rows).to_csv(layout.results_table, index=False)
    return layout


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory) -> tuple[CampaignLayout, dict]:
    layout = write_campaign(tmp_path_factory.mktemp("synthetic") / "camp")
    table = pd.read_csv(layout.results_table)
    result = campaign_law(layout, table)
    document = write_law(layout, result)
    figures = draw_figures(layout, table, result)
    return layout, {"document": document, "result": result, "figures": figures}


def _rounded(value, digits: int = 3):
    if isinstance(value, float):
        return float(f"{value:.{digits}g}")
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    return value


def test_friction_law_json_holds_the_law_with_errors_and_matches_its_golden_copy(synthetic):
    layout, made = synthetic
    document = json.loads(layout.friction_law.read_text())
    assert document == made["document"]
    assert document["level"] == "free"
    for name, truth in (("mu_0", TRUTH.mu_0), ("n_grains", TRUTH.n_grains)):
        entry = document[name]
        assert entry["status"] == "fitted" and abs(entry["value"] - truth) < 3 * entry["stderr"]
    by_condition = {e["condition"]: e for e in document["mu_inf"]}
    assert set(by_condition) == {"a0.3mm_f28Hz", "a0.5mm_f28Hz"}
    for key, entry in by_condition.items():
        truth = TRUTH.mu_inf(float(key[1:4]) * 1e-3, 28.0)
        assert abs(entry["value"] - truth) < 3 * entry["stderr"]
    assert len(by_condition["a0.5mm_f28Hz"]["runs"]) == 3  # the poor_fit run is left out, with its flag
    assert document["excluded_runs"] == {"a0.5mm_f28Hz_S246mm2_r1": "flag poor_fit: R^2 = 0.5 of W^3 against t is "
                                                                    "below 0.9"}
    assert document["windows"]["overlap"] == 0.0
    assert document["mu_p"]["level"] == "paper_shape"  # two conditions: the paper's shape held, its level fitted
    assert "fewer than 4" in document["mu_p"]["curvature"]["reason"]
    assert document["noise"]["run_scatter_estimated"] is True
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(json.dumps(_rounded(document), indent=1, sort_keys=True) + "\n")
    assert _rounded(document) == json.loads(GOLDEN.read_text()), (
        "friction_law.json changed; if on purpose: CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest "
        "tests/test_campaign_results.py")


def test_law_windows_csv_lists_the_independent_windows(synthetic):
    layout, made = synthetic
    windows = pd.read_csv(layout.law_windows)
    assert list(windows.columns) == ["run_id", "condition", "t_s", "height_m", "height_d", "mu", "mu_stderr", "zeta",
                                     "zeta_stderr"]
    assert len(windows) == made["result"].law.points.n == 7 * 6
    assert np.allclose(windows["height_d"], windows["height_m"] / D)
    assert (windows["mu_stderr"] > 0).all() and windows["zeta"].notna().all()


def test_the_law_table_says_what_is_fitted_and_what_is_held(synthetic):
    rows = {r["parameter"]: r for r in law_rows(synthetic[1]["document"])}
    assert re.fullmatch(r"0\.\d+ ± 0\.\d+", rows["mu_0"]["value"]) and rows["mu_0"]["paper"] == "0.37"
    assert rows["mu_P curvature"]["value"] == "0.22 (held)"
    assert rows["d mu / d(H/d)"]["note"].startswith("mu rises with H")


def _svg_labels(path: Path) -> dict[str, str]:
    root = ElementTree.parse(path).getroot()
    labels = {}
    for element in root.iter():
        gid = element.get("id", "")
        if re.fullmatch(r"[xy]label-\d+", gid):
            labels[gid] = "".join(element.itertext()).strip()
    return labels


def test_every_figure_is_written_as_png_and_svg_with_units_on_every_axis(synthetic):
    layout, made = synthetic
    assert set(made["figures"]) == set(FIGURES)
    for name in FIGURES:
        png, svg = layout.figures_dir / f"{name}.png", layout.figures_dir / f"{name}.svg"
        data = png.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        assert width >= 700 and height >= 500, (name, width, height)
        labels = _svg_labels(svg)
        n_axes = len({k.split("-")[1] for k in labels})
        assert n_axes >= 1 and len(labels) == 2 * n_axes, (name, labels)
        for gid, text in labels.items():
            assert re.search(r"\((–|[^()]*[A-Za-z³²][^()]*)\)$", text), (name, gid, text)
    assert _svg_labels(layout.figures_dir / "fig2c.svg")["ylabel-0"] == "W³ − W₀³ (mm³)"
    assert _svg_labels(layout.figures_dir / "fig3b.svg")["xlabel-0"] == "H (mm)"


def test_the_paper_s_laws_are_dashed_in_the_figures(synthetic):
    layout, _ = synthetic
    for name in ("fig2ab", "fig2c", "fig3b", "fig3c", "fig3d"):
        svg = (layout.figures_dir / f"{name}.svg").read_text()
        assert "stroke-dasharray" in svg, name
        assert "paper" in svg or "Eq. (6)" in svg, name


def test_a_label_without_a_unit_is_refused():
    from postprocess.figures.base import label_axes, new_figure
    fig, (ax,) = new_figure()
    with pytest.raises(ValueError, match="has no unit in parentheses"):
        label_axes(fig, ax, "H", "mu (–)")
    assert math.isfinite(1.0)


def test_the_report_combines_replicates_when_points_csv_is_not_there(tmp_path):
    from postprocess.report import points_table
    layout = CampaignLayout(tmp_path)
    pd.DataFrame({"run_id": ["a", "b", "c"], "amplitude_m": [3e-4, 3e-4, 5e-4], "section_m2": [2.4e-5] * 3,
                  "seed": [0, 1, 0], "n_particles": [891, 891, 891]}).to_csv(layout.manifest, index=False)
    runs = pd.DataFrame({"run_id": ["a", "b", "c"], "mu_eff": [0.64, 0.66, 0.75], "flag": ["ok", "ok", "ok"]})
    points, source = points_table(layout, runs)
    assert "combined here" in source
    assert list(points.columns) == ["amplitude_m", "n", "n_ok", "mu_eff_mean", "mu_eff_sd"]
    first = points.iloc[0]
    assert first["n"] == 2 and first["mu_eff_mean"] == pytest.approx(0.65)
    assert first["mu_eff_sd"] == pytest.approx(np.std([0.64, 0.66], ddof=1))
    assert math.isnan(points.iloc[1]["mu_eff_sd"])
    layout.results_dir.mkdir()
    pd.DataFrame({"amplitude_m": [3e-4], "mu_eff_mean": [0.65]}).to_csv(layout.points_table, index=False)
    assert points_table(layout, runs)[1].startswith("points.csv")
