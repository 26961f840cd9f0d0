"""The optional pre-compaction stage in the box: spec keys, run ids, the deck block, its cost, and on the real
binary the packing it leaves at release.

Measured before the real-binary test was written (smoke scene, seeds 0 and 1, 10 periods at 40 Hz, Gamma 1.5):
core packing at release 0.570 (pour) against 0.621-0.625 (x) and 0.605-0.612 (z); one period of the tray's shaking
later 0.551-0.553 (pour) against 0.573-0.582 (x).
"""
from __future__ import annotations

import math

import pytest

from campaign.planning.throughput import MEASURED_CURVE

from cli.campaign import main
from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.plan import build_runs
from campaign.planning.spec import parse_spec
from physics.grains import core_packing_fraction
from postprocess.dumps import iter_frames
from specs import SMOKE_GRID, write_spec

GRID = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [90]}


def plan(**keys):
    grid = keys.pop("grid", GRID)
    spec = parse_spec({"preset": "smoke", **keys, "grid": grid})
    return build_runs(spec, spec_sha="0" * 64, ligg_version="LIGGGHTS-PUBLIC 3.8.0")


def test_off_by_default_leaves_run_ids_and_decks_as_before_the_stage_existed():
    # run ids that main planned before the stage's keys existed (the same spec, the same ids; the modulus and
    # timestep the defaults had then)
    before = {"youngs_modulus_pa": 5e6, "timestep_rayleigh_fraction": 0.2}
    assert [r.run_id for r in plan(**before)] == ["a0.39mm_f28Hz_S90mm2_r0_75e0f409"]
    assert [r.run_id for r in plan(frame="lab", **before)] == ["a0.39mm_f28Hz_S90mm2_r0_b58a5c41"]
    # a stage that is off: its keys change neither the id nor the deck
    off = plan(precompaction_periods=200, precompaction_gamma=3.0)[0]
    assert off.run_id == plan()[0].run_id and off.deck == plan()[0].deck
    assert "prepare" not in off.deck and off.scene.shake_start_step == off.scene.settle_steps


def test_the_stage_enters_the_run_id_and_the_deck_and_its_cost():
    (off,), (on,) = plan(), plan(precompaction="x", precompaction_periods=10)
    longer = plan(precompaction="x", precompaction_periods=20)[0]
    assert len({off.run_id, on.run_id, longer.run_id}) == 3
    s = on.scene
    assert s.precompaction_steps == 10 * s.precompaction_steps_per_period
    assert s.precompaction_steps_per_period * s.timestep_s * 40.0 == pytest.approx(1.0, abs=5e-4)
    assert s.precompaction_amplitude_m * s.precompaction_omega_rad_s ** 2 / 9.81 == pytest.approx(1.5)
    assert s.shake_start_step == s.settle_steps + s.precompaction_steps + s.rest_steps
    assert s.shake_start_step % s.dump_every_steps == 0, "the shaking starts on a frame"
    assert s.rest_steps * s.timestep_s >= 0.02
    assert s.n_steps == off.scene.n_steps + s.precompaction_steps + s.rest_steps
    rate = MEASURED_CURVE.at(s.n_particles)  # no campaign runs yet: the measured curve at the scene's grains
    assert s.est_core_seconds - off.scene.est_core_seconds == pytest.approx(
        s.n_particles * (s.n_steps - off.scene.n_steps) / rate, rel=1e-9), "the cost estimate includes the stage"
    deck = on.deck
    block = deck[deck.index("# pre-compaction in the box"):deck.index("# remove the confining box")]
    assert "fix prepare all gravity v_prep_a vector 1.0 0.0 0.0" in block
    assert f"run {s.precompaction_steps}\nunfix prepare\nrun {s.rest_steps}\n" in block
    assert deck.index("unfix ins") < deck.index("fix prepare") < deck.index("unfix box_lo")
    assert f"variable t0 equal {s.shake_start_step * s.timestep_s:.12g}" in deck, "the tray's clock starts at release"
    assert "vector 0.0 0.0 1.0" in plan(precompaction="z")[0].deck
    assert "precompaction" in on.record["choices"] and "precompaction" not in off.record["choices"]


def test_a_grid_over_a_stage_that_is_off_is_refused_and_off_runs_are_planned_once():
    with pytest.raises(SpecError, match=r"grid.precompaction_periods varies the precompaction stage, which is off"):
        plan(grid={**GRID, "precompaction_periods": [10, 20]})
    with pytest.raises(SpecError, match=r"ladder.precompaction_gamma varies the precompaction stage, which is off"):
        parse_spec({"preset": "smoke", "grid": GRID, "ladder": {"precompaction_gamma": [3.0]}})
    rungs = plan(ladder={"precompaction": ["x"]}, precompaction_periods=10)
    assert [r.run_id for r in rungs][0] == plan()[0].run_id and "precompaction-x" in rungs[1].run_id
    runs = plan(grid={**GRID, "precompaction": ["off", "x"], "precompaction_periods": [10, 20]})
    assert [r.run_id.split("_r0_")[1][:-9] for r in runs] == ["", "precompaction-x_precompaction_periods10",
                                                              "precompaction-x_precompaction_periods20"]
    assert runs[0].run_id == plan()[0].run_id


@pytest.mark.parametrize("key, value, message", [
    ("precompaction", "y", "one of 'off', 'x', 'z'"),
    ("precompaction_gamma", 0, "must be positive"),
    ("precompaction_gamma", 6.0, "above 5 grains are thrown out of the box"),
    ("precompaction_periods", 0, "1 <= precompaction_periods <= 10000"),
    ("precompaction_frequency_hz", 500.0, "1 <= precompaction_frequency_hz <= 200 Hz"),
])
def test_stage_keys_have_ranges(key, value, message):
    with pytest.raises(SpecError, match=message):
        plan(**{"precompaction": "x", key: value})


def core_packing(layout, run_id):
    """The core packing fraction of every frame of a run (t = 0 is the release)."""
    run = layout.run(run_id)
    record = run.read_run_json()
    si, derived = record["si"], record["derived"]
    out = []
    for frame in iter_frames(run.dump_files(), ["type", "x", "z", "radius"], timestep_s=derived["timestep_s"],
                             time_origin_step=derived["shake_start_step"]):
        g = frame.data[frame.data["type"] == 1]
        out.append(core_packing_fraction(g["x"].to_numpy(), g["z"].to_numpy(), g["radius"].to_numpy(),
                                         si["slice_width_m"], si["grain_diameter_m"]))
    return out


@pytest.mark.liggghts
def test_precompaction_packs_the_layer_at_release_and_the_shaking_takes_it_back(tmp_path):
    spec = write_spec(tmp_path, {**SMOKE_GRID, "precompaction": ["off", "x"]}, preset="smoke", shake_s=0.035,
                      precompaction_periods=10)
    assert main(["plan", str(spec), "--out", str(tmp_path / "c")]) == 0
    layout = CampaignLayout(tmp_path / "c")
    assert main(["run", str(layout.root), "--jobs", "2"]) == 0
    pour, packed = (core_packing(layout, run_id) for run_id in layout.run_ids())
    print("core packing (release, one period later): pour", pour, "pre-compacted", packed)
    assert len(pour) == len(packed) == 2 and all(math.isfinite(p) for p in pour + packed)
    assert 0.55 < pour[0] < 0.59, "the loose pour"
    assert packed[0] > pour[0] + 0.035, "10 periods at 40 Hz, Gamma 1.5 pack the layer (measured +0.05)"
    assert packed[1] < packed[0] - 0.03, "one period of the tray's shaking dilates it (measured -0.04 to -0.05)"
