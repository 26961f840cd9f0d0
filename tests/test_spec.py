"""The spec: defaults, presets, grid expansion, and every validation path with its message pinned."""
from __future__ import annotations

import math
import tomllib

import pytest

from campaign.errors import SpecError
from campaign.planning.parameters import BY_KEY, PARAMETERS, PRESETS
from campaign.planning.spec import example_spec_text, load_spec, parse_spec

GRID = {"amplitude_mm": [0.25, 0.39], "frequency_hz": [28], "section_mm2": [90]}


def test_grid_only_spec_is_complete_with_paper_defaults():
    spec = parse_spec({"grid": GRID})
    assert spec.preset == "production"
    assert spec.n_runs() == 2
    runs = list(spec.runs())
    assert [r["amplitude_mm"] for r in runs] == [0.25, 0.39]
    first = runs[0]
    assert set(first) == {p.key for p in PARAMETERS}
    assert first["grain_diameter_um"] == 300.0 and first["box_width_mm"] == 40.0
    assert first["grain_friction"] == 0.66 and first["tray_friction"] == 0.60
    assert first["frame"] == "tray" and first["frequency_hz"] == 28.0


def test_preset_sets_scale_and_explicit_keys_override_it():
    spec = parse_spec({"preset": "smoke", "shake_s": 0.5, "grid": GRID})
    run = next(spec.runs())
    assert run["box_width_mm"] == PRESETS["smoke"]["box_width_mm"]
    assert run["shake_s"] == 0.5
    assert run["grain_diameter_um"] == BY_KEY["grain_diameter_um"].default


def test_any_scalar_may_be_a_grid_axis_including_seeds():
    spec = parse_spec({"grid": GRID | {"seed": [0, 1, 2], "youngs_modulus_pa": [5e6, 5e7]}})
    assert spec.n_runs() == 12
    assert {r["seed"] for r in spec.runs()} == {0, 1, 2}
    assert "seed" not in spec.fixed


def test_resolved_toml_round_trips():
    spec = parse_spec({"preset": "demo", "grid": GRID})
    again = parse_spec(tomllib.loads(spec.to_toml()))
    assert again == spec


@pytest.mark.parametrize("doc, message", [
    ({"grid": GRID, "amplitud_mm": 1}, r"unknown key 'amplitud_mm'; did you mean 'amplitude_mm'\?"),
    ({"grid": GRID | {"frequncy_hz": [3]}}, r"unknown grid key grid.frequncy_hz; did you mean 'frequency_hz'\?"),
    ({"grid": GRID, "shake_s": "long"}, r"shake_s = 'long' must be a number \(float\)"),
    ({"grid": GRID, "size_bins": 2.5}, r"size_bins = 2.5 must be a whole number, allowed 1 <= size_bins <= 12"),
    ({"grid": GRID, "seed": True}, r"seed = True must be a number"),
    ({"grid": GRID, "shake_s": math.nan}, r"shake_s = nan is not a finite number"),
    ({"grid": GRID, "settle_s": math.inf}, r"settle_s = inf is not a finite number"),
    ({"grid": GRID | {"amplitude_mm": [0.3, -0.1]}},
     r"grid.amplitude_mm\[1\] = -0.1 mm must be positive: allowed 0 < amplitude_mm <= 5 mm"),
    ({"grid": GRID | {"section_mm2": [0]}}, r"grid.section_mm2\[0\] = 0 mm2 must be positive"),
    ({"grid": GRID, "grain_density_kg_m3": 50000},
     r"grain_density_kg_m3 = 50000 kg/m3 is out of range: allowed 100 <= grain_density_kg_m3 <= 20000 kg/m3"),
    ({"grid": GRID, "poisson_ratio": 0.5}, r"poisson_ratio = 0.5 is out of range: allowed 0 < poisson_ratio < 0.5"),
    ({"grid": GRID, "timestep_rayleigh_fraction": 0.8},
     r"timestep_rayleigh_fraction = 0.8 is out of range: allowed 0 < timestep_rayleigh_fraction <= 0.5 "
     r"\(above about 0.5 t_R Hertz contacts are not resolved"),
    ({"grid": GRID | {"frequency_hz": []}}, r"grid.frequency_hz is empty; give at least one value, allowed 1 <= "),
    ({"grid": GRID | {"amplitude_mm": [0.3, 0.3]}}, r"grid.amplitude_mm lists 0.3 twice"),
    ({"grid": GRID, "amplitude_mm": 0.3}, r"amplitude_mm is given both as a scalar and in \[grid\]"),
    ({"grid": GRID, "shake_s": [1, 2]}, r"shake_s = \[1, 2\] is a list; put lists under \[grid\]"),
    ({"grid": GRID, "frame": "moving"}, r"frame = 'moving' is not allowed: one of 'tray', 'lab'"),
    ({"grid": GRID, "preset": "huge"}, r"preset = 'huge' is not known; choose one of 'smoke', 'demo', 'production'"),
    ({"grid": GRID | {"throughput_particle_steps_per_core_s": [1e6, 5e6]}},
     r"grid.throughput_particle_steps_per_core_s cannot be a grid axis: it is a cost-model figure"),
    ({}, r"no \[grid\] table"),
    ({"grid": {}}, r"\[grid\] is empty"),
    ({"grid": {"seed": list(range(1001)), "amplitude_mm": [0.1 + i / 1000 for i in range(1000)]}},
     r"the grid holds 1,001,000 runs \(1001 seed x 1000 amplitude_mm\), over the limit of 1,000,000"),
])
def test_bad_specs_are_rejected_with_a_clear_message(doc, message):
    with pytest.raises(SpecError, match=message):
        parse_spec(doc)


def test_malformed_toml_names_the_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[grid]\namplitude_mm = [0.3,\nfrequency_hz = 28\n")
    with pytest.raises(SpecError, match=r"not valid TOML: .*line 3"):
        load_spec(path)


def test_missing_spec_file_says_what_to_do(tmp_path):
    with pytest.raises(SpecError, match=r"does not exist; write one with `campaign init`"):
        load_spec(tmp_path / "nope.toml")


def test_a_newline_and_shell_in_a_string_value_never_passes():
    with pytest.raises(SpecError, match=r"is not allowed: one of 'tray', 'lab'"):
        parse_spec({"grid": GRID, "frame": "tray\nshell rm -rf /"})
    with pytest.raises(SpecError, match=r"must be a number"):
        parse_spec({"grid": GRID, "shake_s": "1\nshell touch /tmp/pwned"})


@pytest.mark.parametrize("preset", ["smoke", "demo", "production"])
def test_example_spec_of_each_preset_is_valid_and_documents_every_key(preset):
    text = example_spec_text(preset)
    spec = parse_spec(tomllib.loads(text))
    assert spec.preset == preset
    for p in PARAMETERS:
        assert p.key in text
