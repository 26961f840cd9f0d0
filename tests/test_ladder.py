"""campaign ladder: knobs and their ranges, the ladder's campaign folder, rung statistics and the chart."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cli.campaign import main
from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.spec import load_spec
from studies.ladder_chart import plot_ladder
from studies.knobs import KNOBS, parse_knob
from studies.ladder import ladder_document, make_request, read_request
from studies.rungs import RungResult, error_spread, knob_rows, ladder_table, pareto_front

BASE = 'preset = "smoke"\nshake_s = 0.25\nframes_per_period = 4\nyoungs_modulus_pa = 5e6\n[grid]\n' \
       'amplitude_mm = [0.3, 0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n'


@pytest.mark.parametrize("text, message", [
    ("youngs_modulus_pa", r"must be NAME=v1,v2,..."),
    ("rolling_friction=0.1", r"rolling_friction is a spec key but not a fidelity knob"),
    ("slice=3", r"--knob slice: not a knob of the ladder; knobs: youngs_modulus_pa, "),
    ("model=continuum", r"the continuum model is always a rung"),
    ("size_bins=2,,3", r"has an empty value"),
    ("size_bins=2.5", r"--knob size_bins = 2.5 must be a whole number"),
    ("slice_width_d=three", r"'three' is not a number"),
    ("frame=tray,moving", r"--knob frame = 'moving' is not allowed: one of 'tray', 'lab'"),
    ("bin_width_d=0.5", r"--knob bin_width_d=0.5 is out of range: allowed 1 <= bin_width_d <= 20"),
    ("transient_tolerance=0", r"allowed 0 < transient_tolerance <= 0.5"),
    ("fit_window=1.5", r"allowed 0 < fit_window <= 1"),
    ("size_bins=2,2", r"lists a value twice"),
    ("timestep_rayleigh_fraction=5", r"allowed 0 < timestep_rayleigh_fraction <= 3 \(the study limits"),
])
def test_a_bad_knob_is_refused_naming_it_its_value_and_range(text, message):
    with pytest.raises(SpecError, match=message):
        parse_knob(text)


def test_knob_values_take_the_kind_of_their_key():
    assert parse_knob("size_bins=1,3") == ("size_bins", [1, 3])
    assert parse_knob("frame=lab") == ("frame", ["lab"])
    assert parse_knob("youngs_modulus_pa=2e6, 2e7") == ("youngs_modulus_pa", [2e6, 2e7])
    assert KNOBS["youngs_modulus_pa"].most_faithful([5e6, 2e6, 2e7]) == 2e7
    assert KNOBS["youngs_modulus_pa"].fidelity_order([5e6, 2e6, 2e7]) == [2e7, 5e6, 2e6]
    assert KNOBS["frame"].fidelity_order(["tray", "lab"]) == ["lab", "tray"]
    assert KNOBS["timestep_rayleigh_fraction"].most_faithful([0.2, 0.1, 0.5]) == 0.1
    assert KNOBS["frame"].most_faithful(["tray", "lab"]) == "lab"
    assert KNOBS["fit_window"].most_faithful([1.0, 0.5]) == 1.0


@pytest.mark.parametrize("kw, message", [
    ({"point": "0.39,28"}, r"--point '0.39,28' must be three numbers A_MM,F_HZ,S_MM2"),
    ({"point": "0.39,28,x"}, r"'x' is not a number \(section_mm2\)"),
    ({"point": "-1,28,10"}, r"--point amplitude_mm = -1 mm must be positive"),
    ({"replicates": 0}, r"--replicates 0 must be a whole number from 1 to 100"),
    ({"tolerance": 1.5}, r"--tolerance 1.5 must be between 0 and 1"),
    ({"mu": 5.0}, r"--mu 5.0 must be in \[0.05, 2\]"),
    ({"knobs": ["size_bins=2", "size_bins=3"]}, r"--knob size_bins is given twice"),
])
def test_a_bad_request_is_refused(kw, message):
    args = {"point": "0.39,28,10", "knobs": []} | kw
    with pytest.raises(SpecError, match=message):
        make_request(args.pop("point"), args.pop("knobs"), **args)


def test_the_ladder_spec_is_the_base_spec_at_one_point_with_replicates_and_the_knobs_as_ladder():
    request = make_request("0.39,28,10", ["youngs_modulus_pa=2e7", "timestep_rayleigh_fraction=0.1,1.0",
                                          "bin_width_d=1"], replicates=3, beyond_limits=True)
    doc = ladder_document({"preset": "smoke", "shake_s": 0.25, "grid": {"amplitude_mm": [0.3, 0.39],
                                                                         "rolling_friction": [0.1]}}, request, "s")
    assert doc["grid"] == {"amplitude_mm": [0.39], "frequency_hz": [28.0], "section_mm2": [10.0], "seed": [0, 1, 2]}
    assert doc["rolling_friction"] == 0.1 and doc["shake_s"] == 0.25
    assert doc["ladder"] == {"youngs_modulus_pa": [2e7], "timestep_rayleigh_fraction": [0.1, 1.0],
                             "beyond_limits": ["timestep_rayleigh_fraction"]}
    with pytest.raises(SpecError, match=r"grid.rolling_friction has 2 values; a ladder is one driving point"):
        ladder_document({"grid": {"rolling_friction": [0.1, 0.2]}}, request, "s")


def test_plan_only_writes_an_ordinary_campaign_folder_and_planning_again_changes_nothing(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(BASE)
    argv = ["ladder", str(tmp_path / "base.toml"), "--point", "0.39,28,10", "--knob", "youngs_modulus_pa=2e6,2e7",
            "--knob", "frame=lab", "--knob", "bin_width_d=1.5,3", "--replicates", "2", "--out", str(tmp_path / "lad"),
            "--plan-only"]
    assert main(argv) == 0
    assert "campaign submit" in capsys.readouterr().out
    layout = CampaignLayout(tmp_path / "lad")
    ids = layout.run_ids()
    # base + 3 DEM rungs, 2 replicates each; the analysis knob plans nothing and names no run
    assert len(ids) == 8 and not any("bin" in i for i in ids)
    assert sum("frame-lab" in i for i in ids) == 2 and sum("youngs_modulus_pa2e+07" in i for i in ids) == 2
    spec = load_spec(layout.spec)
    assert spec.ladder == {"youngs_modulus_pa": [2e6, 2e7], "frame": ["lab"]}
    assert read_request(layout).analysis_knobs == {"bin_width_d": [1.5, 3.0]}
    assert json.loads(layout.ladder_record.read_text())["point"] == {"amplitude_mm": 0.39, "frequency_hz": 28.0,
                                                                       "section_mm2": 10.0}
    before = {p: p.stat().st_mtime_ns for p in layout.root.rglob("*") if p.is_file()}
    assert main(argv) == 0
    assert {p: p.stat().st_mtime_ns for p in layout.root.rglob("*") if p.is_file()} == before
    # an ordinary campaign: status and a dry-run submission see every run
    assert main(["status", str(layout.root)]) == 0
    shown = capsys.readouterr().out
    assert all(run_id in shown for run_id in ids)


def test_a_bin_width_narrower_than_the_largest_grain_is_refused_before_any_run(tmp_path, capsys):
    # the smoke scene's 3 sizes reach 1.2 d: the smoke ladder of docs/fidelity.md stopped here after its 48 runs
    (tmp_path / "base.toml").write_text(BASE)
    code = main(["ladder", str(tmp_path / "base.toml"), "--point", "0.39,28,10", "--knob", "bin_width_d=1,3",
                 "--out", str(tmp_path / "lad"), "--plan-only"])
    assert code == 2 and not (tmp_path / "lad").exists()
    assert ("--knob bin_width_d=1 is narrower than the largest grain of the ladder's base rung (1.2 d with "
            "size_bins = 3") in capsys.readouterr().err


def test_a_refused_ladder_writes_nothing(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(BASE)
    code = main(["ladder", str(tmp_path / "base.toml"), "--point", "0.39,28,10", "--knob",
                 "timestep_rayleigh_fraction=1.0", "--out", str(tmp_path / "lad"), "--plan-only"])
    assert code == 2 and not (tmp_path / "lad").exists()
    assert "campaign ladder --beyond-limits" in capsys.readouterr().err


def _rung(value, mu, sd, n, cost, kind="dem", knob="k", by_run=None):
    return RungResult(knob=knob, value=value, kind=kind, replicates=n, runs=n, core_s=cost, w3_slope_m3_s=1e-6,
                      mu_eff=mu, mu_eff_sd=sd, mu_by_run=by_run or {})


def test_errors_count_against_the_faithful_rung_and_only_beyond_twice_their_standard_error():
    faithful = _rung(4, 0.70, 0.02, 4, 100.0)
    close = _rung(2, 0.69, 0.02, 4, 40.0)      # error 0.01, se sqrt(2 * 0.02^2 / 4) = 0.0141: not significant
    far = _rung(1, 0.60, 0.02, 4, 20.0)        # error 0.10: significant, and beyond a 5% tolerance
    rows = knob_rows([far, close, faithful], [4, 2, 1], tolerance=0.05)
    by_value = {row["value"]: row for row in rows}
    assert by_value[4]["faithful"] and by_value[4]["mu_error"] == 0 and not by_value[4]["significant"]
    assert by_value[2]["mu_error_sd"] == pytest.approx(math.sqrt(2 * 0.02**2 / 4))
    assert by_value[2]["mu_error"] == pytest.approx(-0.01) and not by_value[2]["significant"]
    assert by_value[1]["significant"] and by_value[1]["relative_error"] == pytest.approx(-0.1 / 0.7)
    # the chosen rung: the cheapest within 5%
    assert [row["value"] for row in rows if row["chosen"]] == [2]
    # a cheap rung within the tolerance beyond one outside it is not taken
    lucky = _rung(0.5, 0.70, 0.02, 4, 5.0)
    rows = knob_rows([lucky, far, close, faithful], [4, 2, 1, 0.5], tolerance=0.05)
    assert [row["value"] for row in rows if row["chosen"]] == [2]
    # the continuum model is never chosen, however close the friction it was given
    model = knob_rows([_rung("continuum", 0.70, 0.0, 1, 0.05, kind="model"), _rung("dem", 0.70, 0.02, 4, 30.0)],
                      ["dem", "continuum"], 0.05)
    assert [row["value"] for row in model if row["chosen"]] == ["dem"]


def test_analysis_rungs_are_paired_by_run():
    runs = {f"r{k}": 0.70 + 0.03 * k for k in range(4)}
    shifted = {r: mu + 0.01 + 0.001 * (k % 2) for k, (r, mu) in enumerate(runs.items())}
    reference = _rung(1.0, np.mean(list(runs.values())), 0.04, 4, 10.0, kind="analysis", by_run=runs)
    rung = _rung(0.5, np.mean(list(shifted.values())), 0.04, 4, 10.0, kind="analysis", by_run=shifted)
    diffs = np.array([shifted[r] - runs[r] for r in runs])
    assert error_spread(rung, reference) == pytest.approx(diffs.std(ddof=1) / 2)
    # the seeds' scatter (sd 0.04) cancels: a shift of 0.0105 stands out
    assert knob_rows([rung, reference], [1.0, 0.5], 0.05)[0]["significant"]


def test_the_continuum_rung_has_no_scatter_of_its_own():
    dem = _rung("dem", 0.70, 0.02, 4, 30.0, knob="model")
    model = _rung("continuum", 0.60, 0.0, 1, 0.05, kind="model", knob="model")
    assert error_spread(model, dem) == pytest.approx(0.02 / 2)
    assert error_spread(_rung(1, 0.7, math.nan, 1, 1.0), dem) != error_spread(_rung(1, 0.7, math.nan, 1, 1.0), dem)


def test_pareto_front_keeps_the_points_nothing_beats_in_both_cost_and_error():
    costs = [1.0, 2.0, 3.0, 4.0, 2.5, math.nan]
    errors = [0.10, -0.05, 0.05, 0.0, 0.08, 0.0]
    assert pareto_front(costs, errors) == [0, 1, 3]


def test_the_chart_is_written_from_the_table(tmp_path):
    rows = knob_rows([_rung(1, 0.60, 0.02, 3, 20.0, knob="a"), _rung(2, 0.69, 0.02, 3, 40.0, knob="a"),
                      _rung(4, 0.70, 0.02, 3, 100.0, knob="a")], [4, 2, 1], 0.05)
    rows += knob_rows([_rung("continuum", 0.60, 0.0, 1, 0.05, kind="model", knob="model"),
                       _rung("dem", 0.70, 0.02, 3, 30.0, knob="model")], ["dem", "continuum"], 0.05)
    table = ladder_table(rows)
    assert list(table["pareto"]) == [False, False, False, True, True]  # the continuum (cheapest), the base (error 0)
    paths = plot_ladder(table, tmp_path / "ladder", title="test", defaults={"a": 2, "model": "dem"})
    assert [p.name for p in paths] == ["ladder.png", "ladder.svg"] and all(p.stat().st_size > 10_000 for p in paths)
    svg = (tmp_path / "ladder.svg").read_text()
    assert "An error counts only beyond the" in svg and "Pareto front" in svg and "tolerance 5%" in svg
    assert "the preset's default now" in svg and svg.count("ref * default") == 1  # the DEM rung of the model knob


def test_a_rung_with_a_failed_or_unstable_run_stops_the_choice():
    faithful = _rung(0.1, 0.70, 0.02, 4, 40.0)
    fine = _rung(0.5, 0.70, 0.02, 4, 10.0)
    unstable = _rung(1.1, 0.70, 0.02, 3, 5.0)
    unstable.troubled = 1  # one run lost its grains, or ended with its bed not at rest
    rows = knob_rows([faithful, fine, unstable], [0.1, 0.5, 1.1], tolerance=0.05)
    assert [row["value"] for row in rows if row["chosen"]] == [0.5]
