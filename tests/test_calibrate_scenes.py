"""Which scene a calibration's runs are, and where their value is read: the spec chooses the scene (its ``scene``
key, once the tribometer is merged), calibrate never changes it, and a target the spec's scene cannot measure is
refused before anything runs; every runs.csv read goes through one table (``OBSERVABLES``), so that a tribometer
row (``scene = "tribometer"``, its mu in ``mu_eff``, its height in ``layer_height_m``) becomes a mu(H) condition and
a droplet row never does.
"""
from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from campaign.errors import SpecError
from campaign.planning import parameters
from studies.calibration_study import CalibrationWords, make_evaluator, prepare
from studies.calibration_target import FRICTION, OBSERVABLES, SPREADING, runs_target, usable

HEADER = "run_id,scene,amplitude_m,frequency_hz,layer_height_m,planned_section_m2,mu_eff,mu_eff_stderr,flag," \
         "grain_diameter_m\n"


def _campaign(folder: Path, rows: str) -> Path:
    (folder / "results").mkdir(parents=True)
    (folder / "results" / "runs.csv").write_text(HEADER + rows)
    return folder


def _spec(folder: Path, extra: str = "") -> Path:
    path = folder / "spec.toml"
    path.write_text(f'preset = "smoke"\n{extra}[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\n')
    return path


def test_a_tribometer_campaign_is_a_friction_target_in_grain_diameters_of_its_usable_rows(tmp_path: Path):
    target_dir = _campaign(tmp_path / "tribo", "".join([
        "a,tribometer,0.00039,28,0.0012,,0.50,0.01,ok,0.0003\n",        # H = 4 d
        "b,tribometer,0.00039,28,0.0012,,0.54,0.01,not_linear,0.0003\n",
        "c,tribometer,0.00039,28,0.0024,,0.60,0.01,ok,0.0003\n",        # H = 8 d
        "d,tribometer,0.00039,28,0.0024,,0.62,0.01,compacting,0.0003\n",
        "e,tribometer,0.00039,28,0.0024,,,,no_drift,0.0003\n",          # no mu: left out
        "f,tribometer,0.00039,28,0.0024,,9.0,0.01,grains_lost,0.0003\n",  # unusable flag: left out
        "g,tribometer,0.00039,28,0.0036,,0.66,0.03,ok,0.0003\n",       # H = 12 d, one seed
    ]))
    target = runs_target(target_dir)
    assert target.quantity == FRICTION and target.scene == "tribometer"
    assert [c.layer for c in target.conditions] == [4.0, 8.0, 12.0]
    assert [c.layer_key for c in target.conditions] == ["layer_height_d"] * 3
    assert target.values == pytest.approx((0.52, 0.61, 0.66))
    assert target.sds == pytest.approx((0.02, 0.01, 0.03)), \
        "the seeds' error of the mean (sd / sqrt(2), at least 0.01); one seed: its run's mu_eff_stderr"
    assert "5 runs, at least 1 seeds per condition" in target.source


def test_a_droplet_campaign_without_a_scene_column_is_a_spreading_target(tmp_path: Path):
    folder = tmp_path / "droplet"
    (folder / "results").mkdir(parents=True)
    (folder / "results" / "runs.csv").write_text(
        "run_id,amplitude_m,frequency_hz,planned_section_m2,mu_eff,flag,grain_diameter_m\n"
        "a,0.00039,28,1e-05,0.6,ok,0.0003\nb,0.00039,28,1e-05,0.64,ok,0.0003\nc,0.00039,28,1e-05,0.9,poor_fit,0.0003\n")
    target = runs_target(folder)
    assert target.quantity == SPREADING and target.scene == "droplet"
    assert [c.layer for c in target.conditions] == [10.0] and target.values == pytest.approx((0.62,))


def test_a_campaign_of_both_scenes_is_refused(tmp_path: Path):
    folder = _campaign(tmp_path / "mixed", "a,tribometer,0.00039,28,0.0012,,0.5,0.01,ok,0.0003\n"
                                           "b,droplet,0.00039,28,,1e-05,0.6,0.01,ok,0.0003\n")
    with pytest.raises(SpecError, match=r"holds runs of both the tribometer and the droplet scene.*give a campaign "
                                        r"of one scene"):
        runs_target(folder)


def test_a_row_counts_only_in_its_own_scene_with_a_usable_flag():
    tribometer, droplet = OBSERVABLES[FRICTION], OBSERVABLES[SPREADING]
    row = {"scene": "tribometer", "mu_eff": 0.5, "flag": "ok"}
    assert usable(row, tribometer) and not usable(row, droplet)
    assert usable({"mu_eff": 0.6, "flag": "ok"}, droplet), "a runs.csv before the tribometer is the droplet's"
    assert not usable({"scene": "tribometer", "mu_eff": 0.5, "flag": "no_drift"}, tribometer)
    assert not usable({"scene": "tribometer", "mu_eff": math.nan, "flag": "ok"}, tribometer)
    assert tribometer.layer(0.0012, 300e-6) == 4.0 and droplet.layer(1e-5, 300e-6) == 10.0


def test_before_the_tribometer_is_merged_a_friction_target_or_a_scene_key_is_refused(tmp_path: Path):
    assert "scene" not in parameters.BY_KEY, "this test is of the version without the tribometer scene"
    spec = _spec(tmp_path)
    words = dict(spec=spec, params=("rolling_friction=0:0.3",), budget_core_hours=1.0, out=tmp_path / "out")
    with pytest.raises(SpecError, match=r"--target paper: a friction law mu\(H, I\) is measured in the tribometer "
                                        r"scene, which this version of campaign does not have.*--model continuum"):
        prepare(CalibrationWords(target="paper", **words), say=lambda m: None)
    tribo = _campaign(tmp_path / "tribo", "a,tribometer,0.00039,28,0.0012,,0.5,0.01,ok,0.0003\n")
    with pytest.raises(SpecError, match=r"the tribometer scene, which this version of campaign does not have"):
        prepare(CalibrationWords(target=f"runs:{tribo}", **words), say=lambda m: None)
    (tmp_path / "scened").mkdir()
    scened = _spec(tmp_path / "scened", 'scene = "tribometer"\n')
    with pytest.raises(SpecError, match=r"scene = 'tribometer', but this version of campaign has no scene key.*"
                                        r"remove the scene line"):
        prepare(CalibrationWords(target="paper", **{**words, "spec": scened}), say=lambda m: None)
    assert not (tmp_path / "out").exists(), "nothing is written before the input is checked"


def test_once_a_scene_key_exists_the_specs_scene_must_measure_the_target(tmp_path: Path, monkeypatch):
    # the tribometer's merge adds the key; here only its presence is stood in for, to reach the check
    monkeypatch.setitem(parameters.BY_KEY, "scene", parameters.BY_KEY["frame"])
    words = CalibrationWords(spec=_spec(tmp_path), target="paper", params=("rolling_friction=0:0.3",),
                             budget_core_hours=1.0, out=tmp_path / "out")
    with pytest.raises(SpecError, match=r"spec.toml: scene = 'droplet', but --target paper is a friction law "
                                        r"mu\(H, I\), measured in the tribometer scene; set scene = \"tribometer\" "
                                        r"in .*spec.toml \(allowed: droplet, tribometer\)"):
        prepare(words, say=lambda m: None)


def test_a_droplet_batch_is_the_specs_own_runs_never_rescened(tmp_path: Path):
    target_dir = tmp_path / "target"
    (target_dir / "results").mkdir(parents=True)
    (target_dir / "results" / "runs.csv").write_text(
        "run_id,amplitude_m,frequency_hz,planned_section_m2,mu_eff,flag,grain_diameter_m\n"
        "a,0.00039,28,1e-05,0.6,ok,0.0003\nb,0.00039,28,1e-05,0.62,ok,0.0003\n")
    request, evaluator = prepare(CalibrationWords(spec=_spec(tmp_path), target=f"runs:{target_dir}",
                                                  params=("rolling_friction=0:0.3",), budget_core_hours=1.0,
                                                  out=tmp_path / "out"), say=lambda m: None)
    document = evaluator.document([{"rolling_friction": 0.1}])
    assert "scene" not in document, "calibrate adds no scene: the spec's is the batch's"
    assert document["points"] == [{"rolling_friction": 0.1, "amplitude_mm": 0.39, "frequency_hz": 28.0,
                                   "section_mm2": 10.0}]
    again = make_evaluator(request, evaluator.target, tmp_path / "out")
    assert again.document([{"rolling_friction": 0.1}]) == document
