"""Planning the tribometer and clumps: the spec keys, the run ids (the droplet's unchanged), the refusals and
warnings, the step layout, the decks (golden copies), serial-only clumps.

Regenerate the golden decks after an intended template change with:
    CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_tribometer_scene.py
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from campaign.errors import SpecError
from campaign.planning.parameters import BY_KEY, PARAMETERS, is_active
from campaign.planning.plan import build_runs, make_run_id
from campaign.planning.scene import build_scene
from campaign.planning.spec import parse_spec, run_parameter_hash
from campaign.running.runner import check_serial
from physics.clumps import sphere_radius_over_diameter

GOLDEN = Path(__file__).parent / "golden" / "decks"
TRIBO = {"amplitude_mm": [0.39], "frequency_hz": [28], "layer_height_d": [6]}
DROPLET = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [90]}
NEW_KEYS = ("scene", "layer_height_d", "tilt", "tribometer_length_d", "tribometer_settle_periods",
            "tribometer_shake_periods", "grain_shape", "floor_rolling_friction")


def runs(grid, **keys):
    return build_runs(parse_spec({**keys, "grid": grid}), spec_sha="0" * 64, ligg_version="LIGGGHTS-PUBLIC 3.8.0")


def params(grid, **keys):
    return next(parse_spec({**keys, "grid": grid}).runs())


def test_the_droplet_s_run_ids_are_those_before_the_new_keys():
    """The README's example id, and: no new key enters a droplet sphere run's hash."""
    (run,) = runs(DROPLET)
    assert run.run_id == "a0.39mm_f28Hz_S90mm2_r0_7582c9e8"
    p = params(DROPLET)
    assert not any(is_active(BY_KEY[k], p) for k in NEW_KEYS)
    before = {q.key: p[q.key] for q in PARAMETERS if q.key not in NEW_KEYS}
    assert run_parameter_hash(p) == run_parameter_hash({**before, "scene": "droplet", "grain_shape": "sphere",
                                                        "floor_rolling_friction": None, "tilt": 0.3,
                                                        "layer_height_d": 50.0})


def test_a_tribometer_run_is_named_by_its_height_and_ignores_the_droplet_s_keys():
    (run,) = runs(TRIBO, scene="tribometer")
    assert run.run_id.startswith("a0.39mm_f28Hz_H6d_r0_")
    p = params(TRIBO, scene="tribometer")
    assert not any(is_active(BY_KEY[k], p) for k in ("section_mm2", "box_width_mm", "tray_length_mm", "settle_s",
                                                      "shake_s"))
    assert run_parameter_hash(p) == run_parameter_hash({**p, "section_mm2": 12.0, "shake_s": 9.0})
    many = runs({**TRIBO, "layer_height_d": [3, 6, 12], "seed": [0, 1]}, scene="tribometer")
    assert len({r.run_id for r in many}) == 6 and {r.si.layer_height_m for r in many} == {9e-4, 1.8e-3, 3.6e-3}


def test_the_grid_refuses_a_key_of_the_other_scene():
    with pytest.raises(SpecError, match=r"grid.section_mm2 is a key of the droplet scene.*layer_height_d"):
        parse_spec({"scene": "tribometer", "grid": {**TRIBO, "section_mm2": [10, 20]}})
    with pytest.raises(SpecError, match=r"grid.layer_height_d is a key of the tribometer scene.*set scene = "
                                        r"'tribometer'"):
        parse_spec({"grid": {**DROPLET, "layer_height_d": [3, 6]}})


def test_tribometer_steps_are_whole_periods_of_whole_samples():
    scene = build_scene(params(TRIBO, scene="tribometer", preset="smoke"))
    assert scene.steps_per_period % 320 == 0 and scene.basal_sample_steps * 32 == scene.steps_per_period
    assert scene.timestep_s * scene.steps_per_period == pytest.approx(1 / 28, rel=1e-12)
    assert scene.timestep_s <= 0.35 * scene.rayleigh_time_s
    assert scene.shake_start_step == scene.settle_steps == 3 * scene.steps_per_period
    assert scene.shake_steps == 40 * scene.steps_per_period and scene.drift_every_steps == scene.steps_per_period
    assert scene.domain_m["xlo"] == 0.0 and scene.domain_m["xhi"] == pytest.approx(10 * 300e-6)
    mass = 0.6 * 6 * 10 * 3 * (300e-6) ** 3 * 2650
    assert scene.insert_mass_kg == pytest.approx(mass) and 180 < scene.n_grains == scene.n_particles < 220


def test_the_tilt_is_refused_at_half_the_friction_and_warned_above_the_linear_range():
    with pytest.raises(SpecError, match=r"tilt = 0.3 is 0.53 of the friction the planner assumes, mu = 0.57 \(the "
                                        r"tribometer's default\).*allowed tilt < 0.285"):
        build_scene(params(TRIBO, scene="tribometer", tilt=0.3))
    with pytest.raises(SpecError, match="allowed tilt < 0.2"):
        build_scene(params(TRIBO, scene="tribometer", tilt=0.2, expected_mu=0.4))
    warned = build_scene(params(TRIBO, scene="tribometer", tilt=0.15)).warnings
    assert any("above the measured linear range" in w for w in warned)
    assert not any("linear range" in w for w in build_scene(params(TRIBO, scene="tribometer", tilt=0.1)).warnings)
    slow = build_scene(params({**TRIBO, "amplitude_mm": [0.15]}, scene="tribometer")).warnings
    assert any("predicts no drift" in w for w in slow)
    assert any("tilt = 0" in w for w in build_scene(params(TRIBO, scene="tribometer", tilt=0.0)).warnings)


def test_the_tribometer_refuses_what_it_has_no_place_for():
    with pytest.raises(SpecError, match="tray frame only"):
        build_scene(params(TRIBO, scene="tribometer", frame="lab"))
    with pytest.raises(SpecError, match="no confining box"):
        build_scene(params(TRIBO, scene="tribometer", precompaction="x"))
    with pytest.raises(SpecError, match="precompaction = 'off' or grain_shape = 'sphere'"):
        build_scene(params(DROPLET, grain_shape="clump2", precompaction="x"))
    with pytest.raises(SpecError, match="tribometer_length_d >= "):
        build_scene(params(TRIBO, scene="tribometer", tribometer_length_d=4, grain_diameter_rel_spread=0.3))


def test_clumps_take_their_timestep_from_the_smallest_sphere_and_count_their_spheres():
    sphere = build_scene(params(TRIBO, scene="tribometer", preset="smoke"))
    for n in (2, 3, 4):
        clump = build_scene(params(TRIBO, scene="tribometer", preset="smoke", grain_shape=f"clump{n}"))
        ratio = sphere_radius_over_diameter(n)
        assert clump.smallest_sphere_radius_m == pytest.approx(ratio * min(clump.grain_diameters_m))
        assert clump.rayleigh_time_s == pytest.approx(sphere.rayleigh_time_s * ratio / 0.5)
        assert clump.n_particles == n * clump.n_grains and clump.n_grains == sphere.n_grains
        assert clump.spheres_per_grain == n and len(clump.clump_templates_m) == len(clump.grain_diameters_m)
        for spheres, diameter in zip(clump.clump_templates_m, clump.grain_diameters_m):
            assert [s[3] for s in spheres] == pytest.approx([ratio * diameter] * n)
        assert clump.est_core_seconds > 1.5 * n * sphere.est_core_seconds * sphere.timestep_s / clump.timestep_s
        assert "serial runs only" in clump.choices["grain_shape"]


def test_the_rolling_friction_matrix_is_symmetric_with_the_floor_pair_apart():
    (plain,) = runs(DROPLET)
    assert "coefficientRollingFriction peratomtypepair 2 0.2 0.2 0.2 0.2" in plain.deck
    (floor,) = runs(DROPLET, floor_rolling_friction=0.05)
    assert "coefficientRollingFriction peratomtypepair 2 0.2 0.05 0.05 0.05" in floor.deck
    assert floor.run_id != plain.run_id and "0.2 grain-grain and 0.05 grain-floor" in floor.record["choices"][
        "rolling_friction"]
    (clump,) = runs(DROPLET, grain_shape="clump2", rolling_friction=0.0)
    assert "may need none" in clump.record["choices"]["rolling_friction"]


def test_clumps_refuse_more_than_one_rank():
    check_serial({"a": "sphere", "b": "clump2"}, ranks=1)
    check_serial({"a": "sphere"}, ranks=2)
    with pytest.raises(SpecError, match=r"--ranks 2: 1 run\(s\) hold clumps of spheres \(b; grain_shape = "
                                        r"'clump2'\).*serially only; run them with --ranks 1"):
        check_serial({"a": "sphere", "b": "clump2"}, ranks=2)


def golden_decks() -> dict[str, str]:
    smoke = {"preset": "smoke"}
    return {"tribometer.liggghts": runs(TRIBO, scene="tribometer", **smoke)[0].deck,
            "tribometer_clump2.liggghts": runs(TRIBO, scene="tribometer", grain_shape="clump2", **smoke)[0].deck,
            "tray_clump3.liggghts": runs(DROPLET, grain_shape="clump3", **smoke)[0].deck}


@pytest.mark.parametrize("name", sorted(golden_decks()))
def test_rendered_decks_match_golden_copies(name):
    text = golden_decks()[name]
    path = GOLDEN / name
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        path.write_text(text)
    assert path.read_text() == text, f"{name} differs from its golden copy (see this module's docstring)"


def test_one_fix_gravity_carries_gravity_the_tilt_and_the_shaking():
    decks = golden_decks()
    for name, deck in decks.items():
        gravity = [line for line in deck.splitlines() if line.startswith("fix") and " gravity " in line]
        assert len(gravity) == 1, (name, gravity)  # fix multisphere accepts one; the tribometer's spheres use one too
    tribo = decks["tribometer.liggghts"]
    assert "boundary p p fm" in tribo and "fix box_lo" not in tribo and "unfix box" not in tribo
    assert "variable tribo_gx equal (step>=" in tribo and "(0.05+1.23047104656*cos(" in tribo
    assert "fix drift all ave/time" in tribo and "drift.txt" in tribo
    clump = decks["tribometer_clump2.liggghts"]
    assert "fix integr all multisphere allow_group_and_set yes" in clump and "nve/sphere" not in clump
    assert "particletemplate/multisphere" in clump and "ntry_mc 10000" in clump
    assert "mol f_volumeweight_ms" in clump
    assert math.isclose(float(clump.split("nspheres 2 ntry 1000000 spheres ")[1].split()[3]),
                        sphere_radius_over_diameter(2) * 240e-6, rel_tol=1e-9)
