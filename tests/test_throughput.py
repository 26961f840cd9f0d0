"""The throughput the planner estimates with: the measured curve against the grain count, scaled to a campaign's own
runs, and the size-keyed throughput.json (campaign.planning.throughput)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from campaign.layout import CampaignLayout
from campaign.planning.throughput import (MEASURED_CURVE, ThroughputCurve, measured_throughput, planning_curve,
                                          throughput_record)
from campaign.running.state import DONE, RunState, write_state


def test_the_curve_interpolates_in_log_log_and_is_flat_beyond_its_ends():
    curve = ThroughputCurve(((100, 8e6), (10_000, 2e6)), "test")
    assert curve.at(100) == 8e6 and curve.at(10_000) == 2e6
    assert curve.at(1_000) == pytest.approx(4e6)  # halfway in log(n): the geometric mean of the rates
    assert curve.at(10) == 8e6 and curve.at(1e6) == 2e6  # never extrapolated from a slope
    with pytest.raises(ValueError):
        ThroughputCurve(((100, -1.0),), "test")


def test_a_curve_scaled_to_one_measured_size_keeps_its_shape():
    curve = ThroughputCurve(((100, 8e6), (1_000, 4e6), (10_000, 2e6)), "test")
    scaled = curve.scaled_to({1_000: 2e6}, "this machine")  # this machine is half as fast at 1000 grains
    assert scaled.at(1_000) == pytest.approx(2e6)
    assert scaled.at(100) == pytest.approx(4e6) and scaled.at(10_000) == pytest.approx(1e6)
    both = curve.scaled_to({100: 8e6, 10_000: 1e6}, "two sizes")  # each end scaled by its nearest measurement
    assert both.at(100) == pytest.approx(8e6) and both.at(10_000) == pytest.approx(1e6)


def fake_campaign(tmp_path, runs: dict[str, tuple[int, float | None, float]]) -> CampaignLayout:
    """A planned folder whose runs are done: run id -> (grains, CPU seconds or None, wall seconds); every run made
    1e6 steps."""
    layout = CampaignLayout(tmp_path / "camp")
    layout.root.mkdir()
    rows = ["run_id,n_particles,n_steps,est_core_seconds"] + [f"{r},{n},1000000,1.0" for r, (n, _c, _w) in runs.items()]
    layout.manifest.write_text("\n".join(rows) + "\n")
    for run_id, (n, cpu, wall) in runs.items():
        paths = layout.run(run_id)
        paths.root.mkdir(parents=True)
        paths.run_json.write_text(json.dumps({"run_id": run_id, "derived": {"n_steps": 1000000, "n_particles": n}}))
        paths.deck.write_text("run 1\n")
        write_state(paths, RunState(run_id=run_id, state=DONE, steps=1000000, grains_end=n, wall_s=wall,
                                    core_s=wall, cpu_s=cpu, particle_steps_per_core_s=n * 1e6 / wall))
    return layout


def test_throughput_json_is_keyed_by_size_in_particle_steps_per_cpu_second(tmp_path):
    layout = fake_campaign(tmp_path, {"a": (400, 100.0, 200.0), "b": (400, 80.0, 90.0), "c": (4000, 1000.0, 1200.0)})
    record = throughput_record(layout)
    assert record["schema"] == 2
    assert [(s["n_particles"], s["count"]) for s in record["by_size"]] == [(400, 2), (4000, 1)]
    assert record["by_size"][0]["median"] == pytest.approx((4e8 / 100 + 4e8 / 80) / 2)  # per CPU second
    assert record["by_size"][1]["median"] == pytest.approx(4e9 / 1000)
    assert measured_throughput(layout) == {400: pytest.approx(4.5e6), 4000: pytest.approx(4e6)}
    # the wall-clock figure of the state files is kept beside, not mixed in
    assert record["particle_steps_per_core_s"] == pytest.approx(4e9 / 1200)  # the median of 2e6, 4.4e6, 3.3e6


def test_the_planner_uses_the_spec_rate_else_the_curve_scaled_to_the_campaign(tmp_path):
    assert planning_curve(None, 1e6).at(123) == 1e6  # a rate in the spec is a constant, whatever the size
    assert planning_curve(None, None) is MEASURED_CURVE
    layout = fake_campaign(tmp_path, {"a": (891, 891.0 / 2, 500.0)})  # 2e6 particle-steps per CPU s at 891 grains
    curve = planning_curve(layout, None)
    assert curve.at(891) == pytest.approx(2e6)
    ratio = 2e6 / MEASURED_CURVE.at(891)
    assert curve.at(10_035) == pytest.approx(MEASURED_CURVE.at(10_035) * ratio)
    assert "scaled to this campaign's runs of 891 grains" in curve.source


def test_a_run_without_a_cpu_time_counts_with_its_wall_clock_figure(tmp_path):
    layout = fake_campaign(tmp_path, {"old": (372, None, 100.0)})
    assert measured_throughput(layout) == {372: pytest.approx(372e6 / 100.0)}
    assert not math.isnan(throughput_record(layout)["particle_steps_per_cpu_s"])


def test_the_measured_curve_is_the_stored_table_two_runs_at_once():
    """MEASURED_CURVE is docs/fidelity/tables/throughput-curve.csv's rows at two runs at once, to its 3 digits, and
    that table is curve_table of the per-run table beside it (studies.throughput made both)."""
    import pandas as pd

    from studies.throughput import curve_table

    tables = Path(__file__).resolve().parents[1] / "docs" / "fidelity" / "tables"
    stored = pd.read_csv(tables / "throughput-curve.csv")
    remade = curve_table(pd.read_csv(tables / "throughput.csv"))
    pd.testing.assert_frame_equal(remade.reset_index(drop=True), stored, check_dtype=False, rtol=1e-9)
    two = stored[stored["at_once"] == 2]
    assert [n for n, _ in MEASURED_CURVE.points] == list(two["n_particles"].astype(float))
    for (_n, rate), measured in zip(MEASURED_CURVE.points, two["particle_steps_per_cpu_s"]):
        assert rate == pytest.approx(measured, rel=0.005)
    # the cost per particle-step grows with the grain count: a constant rate would misjudge the sizes by this much
    rates = [rate for _n, rate in MEASURED_CURVE.points]
    assert rates == sorted(rates, reverse=True) and rates[0] / rates[-1] > 2
