"""A spec's ``[[points]]``: parameter sets that are no product of axes, each crossed with the grid (what a
calibration's batches are planned as), checked as the grid is, and planned by the ordinary planner."""
from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.plan import plan_spec
from campaign.planning.spec import parse_spec

GRID = {"amplitude_mm": [0.39], "frequency_hz": [28.0], "section_mm2": [10.0], "seed": [0, 1]}
POINTS = [{"rolling_friction": 0.1, "tray_friction": 0.45}, {"rolling_friction": 0.2, "tray_friction": 0.3}]


def test_each_point_crosses_the_grid_and_names_its_keys_in_the_run_id():
    spec = parse_spec({"preset": "smoke", "grid": GRID, "points": POINTS})
    runs = list(spec.runs())
    assert spec.n_runs() == len(runs) == 4
    assert [(r["rolling_friction"], r["tray_friction"], r["seed"]) for r in runs] == [
        (0.1, 0.45, 0), (0.1, 0.45, 1), (0.2, 0.3, 0), (0.2, 0.3, 1)]
    assert spec.point_keys == ["tray_friction", "rolling_friction"]  # the order of the spec keys
    assert "rolling_friction" not in spec.fixed
    again = parse_spec(tomllib.loads(spec.to_toml()))
    assert again.points == spec.points and again.to_toml() == spec.to_toml()


def test_a_point_run_has_the_id_of_the_same_run_planned_from_a_grid(tmp_path: Path):
    summary = plan_spec({"preset": "smoke", "grid": GRID, "points": POINTS}, tmp_path / "points")
    grid = dict(GRID, tray_friction=[0.45], rolling_friction=[0.1])
    single = plan_spec({"preset": "smoke", "grid": grid}, tmp_path / "grid")
    ids = CampaignLayout(tmp_path / "points").run_ids()
    assert len(ids) == 4 and summary.totals.runs == 4
    for run_id in CampaignLayout(tmp_path / "grid").run_ids():
        assert run_id in ids, "a calibration reuses a run of another campaign by its id"
    assert single.totals.runs == 2


@pytest.mark.parametrize("points, match", [
    ([{"rolling_friction": 0.1}, {"tray_friction": 0.3}], r"points\[1\] names tray_friction.*every point names"),
    ([{"rolling_friction": 1.5}], r"points\[0\]\.rolling_friction = 1.5 is out of range: allowed 0 <= "
                                  r"rolling_friction <= 1"),
    ([{"rolling_fiction": 0.1}], r"unknown key points\[0\]\.rolling_fiction; did you mean 'rolling_friction'"),
    ([{"seed": 3}], r"seed is both a grid axis and a key of points"),
    ([{"rolling_friction": 0.1}, {"rolling_friction": 0.1}], r"points\[1\] repeats points\[0\]"),
    ([{"expected_mu": 0.6}], r"points\[0\]\.expected_mu is a cost-model figure"),
    ([{"precompaction_periods": 30}], r"points\.precompaction_periods varies the precompaction stage, which is off"),
    ([], r"points must be a non-empty array of tables"),
])
def test_bad_points_are_refused_naming_the_point_and_key(points, match):
    with pytest.raises(SpecError, match=match):
        parse_spec({"preset": "smoke", "grid": GRID, "points": points})


def test_a_key_both_scalar_and_in_points_is_refused():
    with pytest.raises(SpecError, match=r"rolling_friction is given both as a scalar and in \[\[points\]\]"):
        parse_spec({"preset": "smoke", "rolling_friction": 0.2, "grid": GRID, "points": POINTS})
