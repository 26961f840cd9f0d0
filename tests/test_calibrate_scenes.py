"""Which scene a calibration's runs are, and where their value is read: the spec chooses the scene (its ``scene``
key), calibrate never changes it, and a target the spec's scene cannot measure is
refused before anything runs; every runs.csv read goes through one table (``OBSERVABLES``), so that a tribometer
row (``scene = "tribometer"``, its mu in ``mu_eff``, its height in ``layer_height_m``) becomes a mu(H) condition and
a droplet row never does.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from campaign.errors import SpecError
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


def _tribometer_spec(folder: Path, extra: str = "") -> Path:
    return _spec(folder, f'scene = "tribometer"\ntribometer_shake_periods = 24\n{extra}')


def test_a_friction_target_plans_the_tribometer_scene_of_the_spec(tmp_path: Path):
    words = CalibrationWords(spec=_tribometer_spec(tmp_path), target="paper", heights="3,5,8",
                             params=("rolling_friction=0.02:0.4", "tray_friction=0.2:0.9"), budget_core_hours=1.0,
                             out=tmp_path / "out", seeds=2)
    request, evaluator = prepare(words, say=lambda m: None)
    assert request.spec_document["scene"] == "tribometer"
    theta = {"rolling_friction": 0.1, "tray_friction": 0.45}
    document = evaluator.document([theta])
    assert document["scene"] == "tribometer" and document["tribometer_shake_periods"] == 24
    assert document["points"] == [{**theta, "amplitude_mm": 0.39, "frequency_hz": 28.0, "layer_height_d": h}
                                  for h in (3.0, 5.0, 8.0)]
    runs = list(evaluator.spec([theta]).runs())
    assert len(runs) == 6 and {r["scene"] for r in runs} == {"tribometer"}
    assert sorted({r["layer_height_d"] for r in runs}) == [3.0, 5.0, 8.0]
    ids = evaluator.run_ids([theta])
    assert len(set(ids.values())) == 6
    assert ids[(0, 0, 0)].startswith("a0.39mm_f28Hz_H3d_") and ids[(0, 2, 1)].startswith("a0.39mm_f28Hz_H8d_")
    assert all("rolling_friction" in i and "tray_friction" in i for i in ids.values())
    assert evaluator.estimate_core_hours([theta]) > 0, "the planner's cost of the tribometer's runs"


def test_a_runs_target_of_a_tribometer_campaign_plans_its_heights(tmp_path: Path):
    target_dir = _campaign(tmp_path / "tribo", "a,tribometer,0.00039,28,0.0009,,0.50,0.01,ok,0.0003\n"
                                               "b,tribometer,0.00039,28,0.0015,,0.56,0.01,ok,0.0003\n")
    _, evaluator = prepare(CalibrationWords(spec=_tribometer_spec(tmp_path), target=f"runs:{target_dir}",
                                            params=("rolling_friction=0.02:0.4",), budget_core_hours=1.0,
                                            out=tmp_path / "out"), say=lambda m: None)
    points = evaluator.document([{"rolling_friction": 0.1}])["points"]
    assert [p["layer_height_d"] for p in points] == [3.0, 5.0], "H = layer_height_m / the grain diameter"


def test_a_friction_target_on_a_droplet_spec_is_refused_before_anything_is_written(tmp_path: Path):
    words = CalibrationWords(spec=_spec(tmp_path), target="paper", params=("rolling_friction=0:0.3",),
                             budget_core_hours=1.0, out=tmp_path / "out")
    with pytest.raises(SpecError, match=r"spec.toml: scene = 'droplet', but --target paper is a friction law "
                                        r"mu\(H, I\), measured in the tribometer scene; set scene = \"tribometer\" "
                                        r"in .*spec.toml \(allowed: droplet, tribometer\)"):
        prepare(words, say=lambda m: None)
    droplet_target = tmp_path / "droplet"
    (droplet_target / "results").mkdir(parents=True)
    (droplet_target / "results" / "runs.csv").write_text(
        "run_id,amplitude_m,frequency_hz,planned_section_m2,mu_eff,flag,grain_diameter_m\n"
        "a,0.00039,28,1e-05,0.6,ok,0.0003\n")
    (tmp_path / "t").mkdir()
    with pytest.raises(SpecError, match=r"scene = 'tribometer', but --target runs:.* is a droplet's mu_eff, "
                                        r"measured in the droplet scene"):
        prepare(CalibrationWords(spec=_tribometer_spec(tmp_path / "t"), target=f"runs:{droplet_target}",
                                 params=("rolling_friction=0:0.3",), budget_core_hours=1.0, out=tmp_path / "out"),
                say=lambda m: None)
    assert not (tmp_path / "out").exists(), "nothing is written before the input is checked"


@pytest.mark.parametrize("knob, span", [("tilt", "0.02:0.08"), ("tribometer_length_d", "6:20"),
                                        ("tribometer_settle_periods", "2:6"), ("tribometer_shake_periods", "16:40")])
def test_the_tribometers_measuring_knobs_are_held_not_calibrated(tmp_path: Path, knob: str, span: str):
    words = CalibrationWords(spec=_tribometer_spec(tmp_path), target="paper", heights="3,5",
                             params=("rolling_friction=0.02:0.4", f"{knob}={span}"), budget_core_hours=1.0,
                             out=tmp_path / "out")
    with pytest.raises(SpecError, match=rf"--param {knob}: a measuring knob of the tribometer scene \(how mu is "
                                        rf"measured, not what the grains are: tilt, tribometer_length_d, "
                                        rf"tribometer_settle_periods, tribometer_shake_periods\), which a calibration "
                                        rf"holds at the spec's value .*; set it in the spec, and calibrate a contact "
                                        rf"parameter"):
        prepare(words, say=lambda m: None)


def test_a_key_of_the_other_scene_is_refused(tmp_path: Path):
    words = CalibrationWords(spec=_tribometer_spec(tmp_path), target="paper", heights="3,5",
                             params=("box_width_mm=6:10",), budget_core_hours=1.0, out=tmp_path / "out")
    with pytest.raises(SpecError, match=r"--param box_width_mm: a key of the droplet scene, which changes no run of "
                                        r"the spec's scene \(tribometer\)"):
        prepare(words, say=lambda m: None)
    (tmp_path / "d").mkdir()
    target_dir = tmp_path / "target"
    (target_dir / "results").mkdir(parents=True)
    (target_dir / "results" / "runs.csv").write_text(
        "run_id,amplitude_m,frequency_hz,planned_section_m2,mu_eff,flag,grain_diameter_m\n"
        "a,0.00039,28,1e-05,0.6,ok,0.0003\n")
    with pytest.raises(SpecError, match=r"--param tilt: a key of the tribometer scene, which changes no run of the "
                                        r"spec's scene \(droplet\)"):
        prepare(CalibrationWords(spec=_spec(tmp_path / "d"), target=f"runs:{target_dir}", params=("tilt=0.02:0.08",),
                                 budget_core_hours=1.0, out=tmp_path / "out"), say=lambda m: None)


def test_a_law_targets_heights_are_the_tribometers_layer_height_range(tmp_path: Path):
    from campaign.planning.parameters import BY_KEY
    key = BY_KEY["layer_height_d"]
    words = CalibrationWords(spec=_tribometer_spec(tmp_path), target="paper", heights="0.5,4",
                             params=("rolling_friction=0.02:0.4",), budget_core_hours=1.0, out=tmp_path / "out")
    with pytest.raises(SpecError, match=rf"--heights 0.5 is out of range: allowed {key.low:g} <= H <= {key.high:g} "
                                        rf"grain diameters \(the tribometer's layer_height_d\)"):
        prepare(words, say=lambda m: None)


def test_the_tribometers_flags_that_keep_mu_are_the_usable_ones():
    from physics.tribometer import MIN_PERIODS
    from postprocess.spreading import USABLE_FLAGS
    from postprocess.tribometer import FLAGS, analyse_drift
    assert set(USABLE_FLAGS) <= set(FLAGS)
    n = 4 * MIN_PERIODS
    heights = np.full(n, 1.2e-3)
    rng = np.random.default_rng(0)
    drifting = analyse_drift(2e-3 + 1e-5 * rng.standard_normal(n), heights, 0.39e-3, 28.0, 0.05, source="strobe")
    still = analyse_drift(1e-5 * rng.standard_normal(n), heights, 0.39e-3, 28.0, 0.05, source="strobe")
    assert drifting.flag == "ok" and math.isfinite(drifting.mu)
    assert still.flag == "no_drift" and math.isnan(still.mu)
    tribometer = OBSERVABLES[FRICTION]
    assert tribometer.value_column == "mu_eff" and tribometer.error_column == "mu_eff_stderr"
    assert tribometer.flag_column == "flag" and tribometer.layer_column == "layer_height_m"
    from postprocess.pipeline import RUN_COLUMNS
    assert {"scene", "mu_eff", "mu_eff_stderr", "flag", "layer_height_m", "grain_diameter_m"} <= set(RUN_COLUMNS)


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
