"""A spec's [ladder] table: one knob at a time, planned by the ordinary planner; study limits beyond the
production range, refused without beyond_limits and recorded in run.json with them."""
from __future__ import annotations

import json
import tomllib

import pytest

from cli.campaign import main
from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY
from campaign.planning.spec import parse_spec
from specs import SMOKE_GRID, write_spec

GRID = SMOKE_GRID | {"seed": [0, 1]}


def test_each_rung_repeats_the_grid_with_one_key_changed():
    spec = parse_spec({"preset": "smoke", "youngs_modulus_pa": 5e6, "grid": GRID,
                       "ladder": {"youngs_modulus_pa": [5e6, 2e7, 5e7], "frame": ["lab"]}})
    runs = list(spec.runs())
    # the base value 5e6 is the base rung (the grid itself), planned once
    assert spec.ladder == {"youngs_modulus_pa": [2e7, 5e7], "frame": ["lab"]}
    assert spec.n_runs() == len(runs) == 2 * (1 + 3)
    base = runs[:2]
    assert all(r["youngs_modulus_pa"] == 5e6 and r["frame"] == "tray" for r in base)
    for run in runs[2:]:
        changed = {k for k in run if run[k] != base[run["seed"]][k]}
        assert len(changed) == 1 and changed <= {"youngs_modulus_pa", "frame"}
    assert spec.id_keys(base[0]) == list(GRID)
    assert spec.id_keys(runs[-1]) == list(GRID) + ["frame"]


def test_ladder_round_trips_through_the_resolved_spec():
    spec = parse_spec({"preset": "smoke", "grid": GRID,
                       "ladder": {"timestep_rayleigh_fraction": [0.1, 2.0],
                                  "beyond_limits": ["timestep_rayleigh_fraction"]}})
    assert parse_spec(tomllib.loads(spec.to_toml())) == spec


@pytest.mark.parametrize("ladder, message", [
    ({"timestep_rayleigh_fraction": [0.1, 1.0]},
     r"ladder.timestep_rayleigh_fraction\[1\] = 1 is out of range: allowed 0 < timestep_rayleigh_fraction <= 0.5 .*"
     r"a stability study may go up to 3 in a \[ladder\] table with beyond_limits = \[\"timestep_rayleigh_fraction\"\]"),
    ({"youngs_modulus_pa": [1e4]}, r"ladder.youngs_modulus_pa\[0\] = 10000 Pa is out of range.*"
                                   r"a stability study may go down to 1000 Pa"),
    ({"timestep_rayleigh_fraction": [4.0], "beyond_limits": ["timestep_rayleigh_fraction"]},
     r"ladder.timestep_rayleigh_fraction\[0\] = 4 is out of range: allowed 0 < timestep_rayleigh_fraction <= 3 "
     r"\(the study limits of timestep_rayleigh_fraction"),
    ({"slice_width_d": [8], "beyond_limits": ["slice_width_d"]},
     r"beyond_limits names 'slice_width_d', which has no study limit; only youngs_modulus_pa, "
     r"timestep_rayleigh_fraction may leave"),
    ({"slice_width_d": [8], "beyond_limits": ["frame"]}, r"names 'frame', which is not a key of \[ladder\]"),
    ({"amplitude_mm": [0.5]}, r"amplitude_mm is both a grid axis and a ladder key"),
    ({"youngs_modulus": [1e7]}, r"unknown ladder key ladder.youngs_modulus; did you mean 'youngs_modulus_pa'\?"),
    ({"throughput_particle_steps_per_core_s": [1e7]}, r"cannot be a rung: it is a cost-model figure"),
    ({"size_bins": []}, r"ladder.size_bins is empty"),
    ({"size_bins": [2, 2]}, r"ladder.size_bins lists 2 twice"),
    ([1, 2], r"ladder must be a table"),
])
def test_bad_ladder_is_refused_with_field_value_and_range(ladder, message):
    with pytest.raises(SpecError, match=message):
        parse_spec({"preset": "smoke", "grid": GRID, "ladder": ladder})


def test_a_planned_ladder_names_the_rung_in_run_ids_and_records_study_overrides(tmp_path, capsys):
    spec = tmp_path / "ladder.toml"
    spec.write_text('preset = "smoke"\ntimestep_rayleigh_fraction = 0.2\nyoungs_modulus_pa = 5e6\n[grid]\n'
                    'amplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n'
                    'seed = [0]\n[ladder]\ntimestep_rayleigh_fraction = [0.2, 1.5]\nyoungs_modulus_pa = [1e4]\n'
                    'beyond_limits = ["timestep_rayleigh_fraction", "youngs_modulus_pa"]\n')
    assert main(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    err = capsys.readouterr().err
    assert "timestep_rayleigh_fraction = 1.5 is beyond its production limit 0.5 (stability study)" in err
    layout = CampaignLayout(tmp_path / "camp")
    ids = layout.run_ids()
    assert len(ids) == 3 and "timestep_rayleigh_fraction1.5" in ids[1] and "youngs_modulus_pa10000" in ids[2]
    base = layout.run(ids[0]).read_run_json()
    fast = layout.run(ids[1]).read_run_json()
    soft = layout.run(ids[2]).read_run_json()
    assert "study_overrides" not in base and not base["derived"]["soft_particles"]
    assert fast["study_overrides"] == {"timestep_rayleigh_fraction": {
        "value": 1.5, "production_limit": 0.5, "study_limit": BY_KEY["timestep_rayleigh_fraction"].study_high}}
    assert fast["derived"]["timestep_s"] / fast["derived"]["rayleigh_time_s"] == pytest.approx(1.5, rel=0.01)
    assert soft["study_overrides"]["youngs_modulus_pa"]["production_limit"] == 1e5
    # LIGGGHTS refuses a modulus below 5e6 Pa in SI units unless the deck allows soft particles
    assert soft["derived"]["soft_particles"] and "soft_particles yes" in layout.run(ids[2]).deck.read_text()
    assert "soft_particles yes" not in layout.run(ids[0]).deck.read_text()
    # planning the same ladder again changes nothing
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "camp").rglob("*") if p.is_file()}
    assert main(["plan", str(tmp_path / "camp" / "spec.toml"), "--out", str(tmp_path / "camp")]) == 0
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "camp").rglob("*") if p.is_file()} == before
    assert json.loads(layout.plan.read_text())["n_runs"] == 3


def test_a_grid_spec_plans_as_before(tmp_path):
    spec = write_spec(tmp_path, SMOKE_GRID, preset="smoke")
    assert main(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    assert "ladder" not in (tmp_path / "camp" / "spec.toml").read_text()
