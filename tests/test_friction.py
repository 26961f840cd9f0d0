"""The assumed mu_eff of the planner's warnings and `campaign predict`: the spec, the campaign's measured runs, 0.70."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from campaign.planning import predict
from cli.campaign import main
from campaign.planning.assumed_friction import DEFAULT_EXPECTED_MU, expected_friction, measured_runs
from campaign.layout import CampaignLayout
from campaign.planning.spec import load_spec
from campaign.record import RunRecord
from physics.theory import gamma
from specs import write_spec

GRID = {"amplitude_mm": [0.3, 0.5], "frequency_hz": [24.0], "section_mm2": [90.0], "seed": [0, 1]}


def _planned(tmp_path: Path, **keys) -> CampaignLayout:
    tmp_path.mkdir(parents=True, exist_ok=True)
    spec = write_spec(tmp_path, GRID, shake_s=1.0, **keys)
    assert main(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    return CampaignLayout(tmp_path / "camp")


def _results(layout: CampaignLayout, mu_by_run: dict[str, float]) -> None:
    """A results/runs.csv as postprocess writes it: mu_eff (NaN for runs without one) and gamma."""
    layout.results_dir.mkdir(parents=True, exist_ok=True)
    with layout.results_table.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["run_id", "amplitude_m", "gamma", "mu_eff", "flag"])
        for run_id, mu in mu_by_run.items():
            si = layout.run(run_id).read_run_json()["si"]
            writer.writerow([run_id, si["amplitude_m"], float(gamma(si["amplitude_m"], si["frequency_hz"])), mu,
                             "ok" if math.isfinite(mu) else "no_spreading"])


def _by_amplitude(layout: CampaignLayout) -> dict[float, list[str]]:
    out: dict[float, list[str]] = {}
    for run_id in layout.run_ids():
        out.setdefault(round(layout.run(run_id).read_run_json()["si"]["amplitude_m"] * 1e3, 6), []).append(run_id)
    return out


def test_without_measurements_the_default_is_assumed_and_said(tmp_path, capsys):
    layout = _planned(tmp_path)
    err = capsys.readouterr().err
    # a = 0.3 mm at 24 Hz: Gamma = 0.70 > tray_friction = 0.6, yet at or below mu_eff: warned
    assert "Gamma = a w^2/g = 0.695 <= mu = 0.7 (the default; no run of this campaign has a mu_eff yet" in err
    assert err.count("predicts no spreading") == 2  # the two seeds at 0.3 mm, none at 0.5 mm (Gamma = 1.16)
    predictions = predict.predict_campaign(layout.root)
    assert {p.mu_assumed for p in predictions} == {DEFAULT_EXPECTED_MU}


def test_the_spec_sets_it_and_it_enters_no_run_id(tmp_path, capsys):
    plain = _planned(tmp_path / "a")
    capsys.readouterr()
    layout = _planned(tmp_path / "b", expected_mu=0.6)
    assert layout.run_ids() == plain.run_ids()  # changes no deck
    assert "predicts no spreading" not in capsys.readouterr().err
    assert load_spec(layout.spec).fixed["expected_mu"] == 0.6
    assert not any("expected_mu" in line for line in plain.spec.read_text().splitlines())  # unset stays unset
    rows = predict.predict_campaign(layout.root)
    assert {(p.mu_assumed, p.mu_source) for p in rows} == {(0.6, "expected_mu in the spec")}


def test_measured_runs_give_the_median_at_the_point_else_at_the_nearest(tmp_path, capsys):
    layout = _planned(tmp_path)
    runs = _by_amplitude(layout)
    low, high = runs[0.3], runs[0.5]
    _results(layout, {high[0]: 0.62, high[1]: 0.66, low[0]: math.nan})
    assert len(measured_runs(layout)) == 2  # a run without mu_eff does not count
    capsys.readouterr()
    assert main(["predict", str(layout.root)]) == 0
    out = capsys.readouterr().out
    assert f"{high[0]}: mu = 0.64 (median of 2 measured runs at this point, results/runs.csv)" in out
    assert (f"{low[0]}: mu = 0.64 (median of 2 measured runs at the nearest measured point, Gamma = 1.16, "
            f"a = 0.5 mm, f = 24 Hz, S = 90 mm2, results/runs.csv)") in out
    # the planner reads them too: at mu = 0.64 the 0.3 mm runs (Gamma = 0.70) spread
    spec = layout.spec
    assert main(["plan", str(spec), "--out", str(layout.root)]) == 0
    assert "predicts no spreading" not in capsys.readouterr().err
    record = layout.run(low[1]).read_run_json()
    assert "mu = 0.64 (median of 2 measured runs at the nearest measured point" in record["choices"]["expected_mu"]


def test_the_spec_wins_over_measurements(tmp_path):
    layout = _planned(tmp_path, expected_mu=0.9)
    runs = _by_amplitude(layout)
    _results(layout, {runs[0.5][0]: 0.62})
    si = RunRecord.read(layout.run(runs[0.5][0])).parameters
    friction = expected_friction(si, 1.16, measured_runs(layout))
    assert (friction.mu, friction.source) == (0.9, "expected_mu in the spec")


@pytest.mark.parametrize("value", [0.0, 0.04, 2.5])
def test_an_expected_mu_out_of_range_is_refused(tmp_path, value, capsys):
    spec = write_spec(tmp_path, GRID, expected_mu=value)
    assert main(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 2
    err = capsys.readouterr().err
    assert f"expected_mu = {value:g}" in err and "0.05 <= expected_mu <= 2" in err
    assert not (tmp_path / "camp").exists()


def test_expected_mu_cannot_be_a_grid_axis(tmp_path, capsys):
    spec = write_spec(tmp_path, dict(GRID, expected_mu=[0.6, 0.7]))
    assert main(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 2
    assert "grid.expected_mu cannot be a grid axis" in capsys.readouterr().err
