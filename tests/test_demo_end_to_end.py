"""The built-in demo campaign end to end, as `make demo` runs it: init, plan, predict, run in LIGGGHTS, postprocess.

One demo campaign per session (``demo``): 2 amplitudes x 2 sections at f = 28 Hz, about 600 and 1200 grains,
run two at a time, postprocessed with the report (friction law, figures, ParaView series, 3D snapshots). The
tests below only read it. Measured when the demo preset was a = 0.39 mm, S = 24 mm2 alone: mu_eff = 0.684 +/- 0.020
(analysis version 4; 24 seed replicates of that point scatter by 0.018 around 0.680); rolling friction 0.2 lifts
it above tray_friction = 0.6 (with 0.05 it was 0.566).
The floor's own friction on the layer is about half of mu_eff (demo at the defaults of issue 14, E = 2e6 Pa,
0.35 t_R: 0.35-0.39 against mu_eff 0.65-0.81), and runs.csv says so; the layer slides as the paper's slider at that
floor friction. The report's verdicts are those docs/results.md gives for the stored demo (tests/test_demo_report.py).
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import meshio
import numpy as np
import pandas as pd
import polars as pl
import pytest

from browser import dump_dom, images, screenshot
from cli.campaign import main as campaign
from campaign.layout import CampaignLayout
from campaign.planning.parameters import PRESET_GRIDS
from campaign.running.recovery import read_state
from postprocess.figures.paper import FIGURES
from cli.postprocess import main as postprocess
from postprocess.paraview import read_pvd
from postprocess.spreading import USABLE_FLAGS

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[CampaignLayout, str]:
    """The demo campaign, made by the same commands as `make demo`; returns its layout and postprocess's output."""
    folder = tmp_path_factory.mktemp("demo")
    spec, out = folder / "demo.toml", folder / "demo"
    assert campaign(["init", "--preset", "demo", "--out", str(spec)]) == 0
    assert campaign(["plan", str(spec), "--out", str(out)]) == 0
    assert campaign(["predict", str(out)]) == 0
    assert campaign(["run", str(out), "--jobs", "2"]) == 0
    import contextlib
    import io
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert postprocess([str(out)]) == 0
    return CampaignLayout(out), printed.getvalue()


def test_the_demo_spans_two_amplitudes_and_two_sections():
    grid = PRESET_GRIDS["demo"]
    assert len(grid["amplitude_mm"]) >= 2 and len(grid["section_mm2"]) >= 2


def test_every_demo_run_gives_mu_eff_with_an_error_bar(demo):
    layout, _ = demo
    with layout.results_table.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4
    predictions = {r["run_id"]: r for r in csv.DictReader(layout.prediction.open())}
    for row in rows:
        assert row["flag"] in USABLE_FLAGS, row  # ok, or a caveat that keeps mu_eff (not_linear, compacting)
        mu, err, gamma = float(row["mu_eff"]), float(row["mu_eff_stderr"]), float(row["gamma"])
        assert 0 < err < 0.05 * mu, "an honest, finite error bar of a few percent"
        assert 0.45 < mu < 0.9 < gamma or 0.45 < mu < gamma, "the DEM friction of this scene: near the tray's 0.6"
        assert float(row["fit_r2"]) > 0.99
        # H at the start and end of the fitted window: the layer thins as it spreads
        d = float(row["grain_diameter_m"])
        assert 1.5 * d < float(row["height_end_m"]) < float(row["height_start_m"]) < 10 * d
        predicted = float(predictions[row["run_id"]]["w3_slope_m3_s"])
        measured = float(row["w3_slope_m3_s"])
        # the continuum model at the assumed mu = 0.7 and the DEM slope agree within a factor of 2
        assert 0.5 < measured / predicted < 1.5 and math.isfinite(measured)


def test_the_floor_friction_of_every_demo_run_is_not_its_mu_eff_and_runs_csv_says_so(demo):
    layout, _ = demo
    with layout.results_table.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        print({k: row[k] for k in ("run_id", "mu_eff", "mu_eff_stderr", "basal_friction", "basal_friction_stderr",
                                   "sliding_fraction", "slider_sliding_fraction", "basal_fz_over_weight",
                                   "basal_balance_rms", "basal_flag")})
        mu, basal = float(row["mu_eff"]), float(row["basal_friction"])
        # the layer slides nearly all the period on a floor whose friction is about half of mu_eff: mu_eff is not the
        # floor's friction, the closure from the floor's friction to the spreading fails
        assert 0.3 < basal < 0.45 and basal < 0.7 * mu, row["basal_reason"]
        assert row["basal_flag"] == "disagrees" and "closure from the floor's friction" in row["basal_reason"]
        assert float(row["basal_fz_over_weight"]) == pytest.approx(1.0, abs=0.005)
        assert float(row["basal_balance_rms"]) < 0.05 and float(row["sliding_fraction"]) > 0.9


def test_every_demo_run_carries_its_inner_state_and_the_closure(demo):
    """Issue 19 on the demo grid (a = 0.3 and 0.5 mm, S = 16 and 32 mm2, demo scale): K, R, the slip shares and the
    friction loop in runs.csv for every run, and the closure's predicted slope and leftover with its error (the demo
    point a = 0.39 mm, S = 24 mm2 is in docs/results.md, from docs/inner/demo-point.csv: leftover 1.05-1.08)."""
    layout, _ = demo
    with layout.results_table.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        print({k: row[k] for k in ("run_id", "mu_eff", "basal_friction", "stress_ratio_core", "stress_ratio_mid",
                                   "response_factor", "response_factor_phase", "floor_friction_accelerating",
                                   "floor_friction_decelerating", "closure_mu", "closure_leftover",
                                   "closure_leftover_stderr")})
        assert row["inner_flag"] == "ok", row["inner_reason"]
        k_core, k_mid, response = (float(row[k]) for k in ("stress_ratio_core", "stress_ratio_mid", "response_factor"))
        assert 0.3 < k_core < 0.8 and 0.3 < k_mid < 0.8 and 0.3 < response < 1.2
        assert float(row["floor_friction_accelerating"]) > float(row["floor_friction_decelerating"])  # a loop
        shares = sum(float(row[f"slip_share_{k}"]) for k in ("contact", "rolling", "shear"))
        assert shares == pytest.approx(1.0, abs=1e-6)
        left, err = float(row["closure_leftover"]), float(row["closure_leftover_stderr"])
        assert math.isfinite(left) and 0 < err < 0.5 * left and 0.5 < left < 2.0
        assert (layout.results_for_run(row["run_id"]).inner_figure.with_suffix(".png")).stat().st_size > 20_000


def test_the_demo_prints_where_its_report_is(demo):
    layout, printed = demo
    assert f"report: {layout.report.resolve()}" in printed
    assert layout.report.is_file() and layout.friction_law.is_file()


def test_the_demo_friction_law_says_what_it_pins(demo):
    layout, _ = demo
    law = json.loads(layout.friction_law.read_text())
    assert len(law["mu_inf"]) == 2 and all(len(e["runs"]) == 2 for e in law["mu_inf"])
    # one seed a point: the run-to-run offset is the seeds' documented scatter, not fitted to the sections
    assert law["noise"]["run_scatter_estimated"] is False and law["noise"]["run_scatter_source"] == "seed_scatter_given"
    assert law["noise"]["frame_correlation"] > 0.8, "docs/results.md: the DEM's widths wobble slowly"
    for name in ("mu_0", "n_grains"):
        entry = law[name]
        assert entry["status"] == "fitted" or entry.get("reason"), entry
    for entry in law["mu_inf"]:
        assert entry["status"] != "fitted" or 0.3 < entry["value"] < 1.2
    assert law["trend"]["d_mu_d_height_d"]["status"] == "fitted" and law["trend"]["verdict"]


def test_a_fresh_demo_reports_the_verdicts_docs_give_for_the_stored_one(demo):
    """docs/results.md, 'What `make demo` reports now' (checked on the stored demo by tests/test_demo_report.py): the
    same verdicts from a demo made again; no 'agrees' the runs cannot support."""
    from test_demo_report import demo_findings, documented_verdicts
    layout, _ = demo
    _, findings = demo_findings(layout)
    assert {topic: findings[topic].verdict for topic, _, _ in documented_verdicts()} == {
        topic: verdict for topic, verdict, _ in documented_verdicts()}
    report = layout.report.read_text()
    for finding in findings.values():
        assert finding.verdict in report


def test_the_demo_report_opens_in_chromium_with_every_figure_loaded(demo, tmp_path):
    layout, _ = demo
    dom = dump_dom(layout.report)
    shown = images(dom)
    sources = {img["src"] for img in shown}
    assert {f"figures/{name}.png" for name in FIGURES} <= sources
    assert {f"{run_id}/inner.png" for run_id in layout.run_ids()} <= sources, "every run's inner-state figure"
    snapshots = [s for s in sources if "/snapshots/" in s]
    assert len(snapshots) == 4 * 3, "start, middle and end of every run"
    assert shown and all(img.get("data-loaded") == "yes" for img in shown), [i for i in shown
                                                                            if i.get("data-loaded") != "yes"]
    assert f'data-images-checked="{len(shown)}"' in dom
    for section in ("Summary", "Friction law", "DEM against the paper", "Runs", "Inner state of the layer",
                    "Points (replicates combined)",
                    "Figures", "3D snapshots and ParaView", "Core-hours", "Provenance"):
        assert f"<h2>{section}</h2>" in dom
    picture = screenshot(layout.report, tmp_path / "report.png")
    assert picture.stat().st_size > 100_000


def test_the_demo_paraview_series_has_every_frame_at_its_real_time(demo):
    layout, _ = demo
    for run_id in layout.run_ids():
        run = layout.run(run_id)
        derived = run.read_run_json()["derived"]
        series = read_pvd(layout.results_for_run(run_id).pvd(run_id))
        dumps = run.dump_files()
        assert len(series) == len(dumps)
        steps = sorted(int(p.name.split(".")[1]) for p in dumps)
        times = [(s - derived["shake_start_step"]) * derived["timestep_s"] for s in steps]
        assert [t for t, _ in series] == pytest.approx(times, rel=1e-6, abs=1e-9)
        mesh = meshio.read(series[-1][1])
        assert len(mesh.points) == derived["n_particles"] or len(mesh.points) > 0.95 * derived["n_particles"]
        speed = np.linalg.norm(mesh.point_data["velocity"], axis=1)
        assert np.allclose(mesh.point_data["speed"], speed) and {"radius", "type", "id"} <= set(mesh.point_data)


def test_the_demo_profiles_are_in_parquet_as_in_csv(demo):
    layout, _ = demo
    for run_id in layout.run_ids():
        results = layout.results_for_run(run_id)
        parquet = pl.read_parquet(results.profiles_parquet)
        csv_table = pd.read_csv(results.profiles)
        assert parquet.columns == ["t_s", "x_m", "h_m"] and all(t == pl.Float64 for t in parquet.dtypes)
        assert np.allclose(parquet.to_numpy(), csv_table.to_numpy(), rtol=1e-12, atol=0)


def test_the_demo_snapshots_are_pictures(demo):
    layout, _ = demo
    for run_id in layout.run_ids():
        for name in ("start", "middle", "end"):
            data = (layout.results_for_run(run_id).snapshots / f"{name}.png").read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_postprocess_no_3d_skips_the_snapshots_and_says_so(demo, tmp_path, capsys):
    layout, _ = demo
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(layout.root, copy, ignore=shutil.ignore_patterns("snapshots"))
    assert postprocess([str(copy), "--no-3d"]) == 0
    assert "report:" in capsys.readouterr().out
    page = (copy / "results" / "report.html").read_text()
    assert "3D snapshots skipped (--no-3d)" in page and "/snapshots/" not in page
    assert not list(Path(copy, "results").glob("*/snapshots/*.png"))


def test_the_demo_report_counts_core_hours_and_cpu_hours_from_the_runs_states(demo):
    layout, _ = demo
    states = [read_state(layout.run(r)) for r in layout.run_ids()]
    assert all(s.core_s and s.cpu_s for s in states)
    core, cpu = sum(s.core_s for s in states) / 3600, sum(s.cpu_s for s in states) / 3600
    assert 0 < cpu <= core * 1.05  # LIGGGHTS on one rank uses at most its wall time (start-up aside)
    text = layout.report.read_text()
    assert (f"{core:.4g} core-hours (wall time x MPI ranks, what a cluster bills), {cpu:.4g} CPU-hours used "
            f"(user + system)") in text
    assert f"over {len(states)} runs" in text
