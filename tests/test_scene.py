"""Derived scene numbers against closed forms, and the cross-field checks."""
from __future__ import annotations

import math
import re

import pytest

from campaign.errors import SpecError
from campaign.planning.parameters import BY_KEY
from campaign.planning.scene import build_scene, rayleigh_time_s, seeds_for, size_distribution
from campaign.planning.spec import parse_spec

GRID = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [90]}


def run_params(**overrides):
    params = next(parse_spec({"grid": GRID}).runs())
    params.update(overrides)
    return params


def test_rayleigh_time_matches_the_measured_15_microseconds():
    # liggghts-3.8-facts.md: d = 240-360 um, rho = 2650, E = 5e6, nu = 0.3 -> about 15 us
    assert rayleigh_time_s(120e-6, 2650, 5e6, 0.3) == pytest.approx(1.51e-5, rel=0.01)


def test_timestep_fits_whole_steps_per_period_below_the_limit():
    scene = build_scene(run_params(frames_per_period=4))
    period = 1 / 28
    assert scene.steps_per_period * scene.timestep_s == pytest.approx(period, rel=1e-12)
    assert scene.steps_per_period % 4 == 0 and scene.dump_every_steps * 4 == scene.steps_per_period
    fraction = BY_KEY["timestep_rayleigh_fraction"].default
    assert scene.timestep_s <= fraction * scene.rayleigh_time_s
    assert scene.timestep_s > fraction * scene.rayleigh_time_s * (1 - 4 / scene.steps_per_period)
    # frames fall on dump multiples: shaking starts on one
    assert scene.shake_start_step % scene.dump_every_steps == 0
    assert scene.shake_steps % scene.steps_per_period == 0


def test_gamma_and_inertial_number_closed_forms():
    scene = build_scene(run_params())
    w = 2 * math.pi * 28
    assert scene.gamma == pytest.approx(0.39e-3 * w * w / 9.81, rel=1e-12)
    assert scene.inertial_number == pytest.approx(0.39e-3 * w / math.sqrt(9.81 * 300e-6), rel=1e-12)


def test_size_distribution_is_mass_normalised_and_centred():
    d, w = size_distribution(300e-6, 0.1, 5)
    assert d == pytest.approx([240e-6, 270e-6, 300e-6, 330e-6, 360e-6])
    assert sum(w) == pytest.approx(1.0)
    assert size_distribution(300e-6, 0.1, 1) == ([300e-6], [1.0])
    assert size_distribution(300e-6, 0.0, 5) == ([300e-6], [1.0])


def test_grain_count_follows_section_slice_and_packing():
    scene = build_scene(run_params(size_bins=1, grain_diameter_rel_spread=0.0))
    volume = 0.6 * 90e-6 * BY_KEY["slice_width_d"].default * 300e-6
    assert scene.n_particles == round(volume / (math.pi / 6 * (300e-6) ** 3))


def test_seeds_are_distinct_primes_above_10000():
    for replicate in (0, 1, 99999):
        seeds = seeds_for(replicate, 14)
        assert len(set(seeds)) == 14 and min(seeds) > 10000
        assert all(all(s % k for k in range(2, int(s ** 0.5) + 1)) for s in seeds)
    assert seeds_for(0, 3) != seeds_for(1, 3)


def test_gamma_below_the_expected_mu_is_a_warning_not_an_error():
    scene = build_scene(run_params(expected_mu=1.5))
    assert any("no spreading" in w and "Gamma = a w^2/g = 1.230 <= mu = 1.5 (expected_mu in the spec)" in w
               for w in scene.warnings)
    assert not any("no spreading" in w for w in build_scene(run_params(tray_friction=1.5)).warnings)


def test_the_threshold_is_mu_eff_not_the_contact_coefficient():
    """a = 0.3 mm at 24 Hz: Gamma = 0.70, above tray_friction = 0.6 but not above the DEM's mu_eff."""
    scene = build_scene(run_params(amplitude_mm=0.3, frequency_hz=24.0))
    default = "mu = 0.7 (the default; no run of this campaign has a mu_eff yet)"
    assert any(w.startswith(f"Gamma = a w^2/g = 0.695 <= {default}") and "no spreading" in w for w in scene.warnings)
    assert default in scene.choices["expected_mu"]


def test_thin_layer_warns_and_a_sub_grain_layer_is_refused():
    thin = build_scene(run_params(section_mm2=20.0))  # 0.5 mm in a 40 mm box: 1.7 d
    assert any("thin layer" in w for w in thin.warnings)
    with pytest.raises(SpecError, match=r"less than half a grain; allowed: section_mm2 >= 6 mm2"):
        build_scene(run_params(section_mm2=4.0))


@pytest.mark.parametrize("overrides, message", [
    ({"tray_length_mm": 41.0}, r"tray_length_mm = 41 mm leaves no room to spread"),
    ({"box_width_mm": 1.0, "section_mm2": 1.0}, r"box_width_mm = 1 mm is under 5 of the largest grains"),
    ({"slice_width_d": 1.0}, r"slice_width_d = 1 is narrower than the largest grain"),
])
def test_inconsistent_scenes_are_refused(overrides, message):
    params = run_params()
    params.update(overrides)
    with pytest.raises(SpecError, match=message):
        build_scene(params)


def test_short_settling_warns():
    assert any("settle_s" in w for w in build_scene(run_params(settle_s=0.01)).warnings)


def test_shaking_shorter_than_the_continuum_transient_warns():
    from physics.continuum import required_shake_time_s
    needed = required_shake_time_s(0.39e-3, 28, 90e-6, 40e-3, mu=0.70)
    assert 0.3 < needed < 1.0
    short = build_scene(run_params(shake_s=0.5 * needed))
    assert any("shorter than the" in w and "campaign predict" in w for w in short.warnings)
    assert not any("shorter than the" in w for w in build_scene(run_params(shake_s=1.1 * needed)).warnings)


def test_the_settling_advice_is_never_the_value_it_warns_about():
    # over many layer heights 3 t_fall rounds down to 0.01 s for some: the advice must still ask for 3 t_fall
    rounded_down = 0
    for section_mm2 in range(20, 200, 3):
        scene = build_scene(run_params(section_mm2=section_mm2))
        t_fall = math.sqrt(2.0 * scene.derived_record()["insert_height_m"] / 9.81)
        settle = math.floor(3 * t_fall * 100) / 100  # just below three free-fall times
        warning = next(w for w in build_scene(run_params(section_mm2=section_mm2, settle_s=settle)).warnings
                       if w.startswith("settle_s"))
        advised = float(re.search(r"settle for at least (\S+) s$", warning).group(1))
        assert advised >= 3 * t_fall and advised > settle, warning
        rounded_down += round(3 * t_fall, 2) < 3 * t_fall
    assert rounded_down >= 5  # the case that printed "settle_s = 0.12 s is short ... at least 0.12 s"
