"""Deck rendering: tested number filters, no injection, StrictUndefined, golden decks per frame.

Regenerate the golden decks after an intended template change with:
    CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_render.py
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from campaign.errors import SpecError
from campaign.planning.plan import build_runs
from campaign.planning.render import deck_int, deck_number, deck_word, render
from campaign.planning.spec import parse_spec

GOLDEN = Path(__file__).parent / "golden" / "decks"
GRID = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [90]}


@pytest.mark.parametrize("value, text", [(0.00039, "0.00039"), (5e6, "5000000"), (3, "3"), (-0.02, "-0.02"),
                                         (1 / 3, "0.333333333333"), (2.5e-12, "2.5e-12")])
def test_deck_number_formats(value, text):
    assert deck_number(value) == text
    assert float(deck_number(value)) == pytest.approx(value, rel=1e-11)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "1", True, None, "1\nshell ls"])
def test_deck_number_refuses_non_numbers(bad):
    with pytest.raises(SpecError, match="deck number"):
        deck_number(bad)


def test_deck_int_and_word():
    assert deck_int(10007) == "10007" and deck_int(4.0) == "4"
    with pytest.raises(SpecError):
        deck_int(2.5)
    assert deck_word("plate.stl") == "plate.stl"
    for bad in ["a b", "x\nshell rm -rf /", "$(rm)", "a;b", "", 3]:
        with pytest.raises(SpecError, match="deck word"):
            deck_word(bad)


def test_deck_path():
    from campaign.planning.render import deck_path
    assert deck_path("dumps/dump.*.txt") == "dumps/dump.*.txt" and deck_path("plate.stl") == "plate.stl"
    for bad in ["/etc/passwd", "../x", "a b/c", "*", "d/\nshell ls", "a//b"]:
        with pytest.raises(SpecError, match="deck path"):
            deck_path(bad)


def test_missing_variable_is_an_error():
    with pytest.raises(SpecError, match="undefined"):
        render("tray.liggghts.j2", {"run_id": "x"})


def golden_runs():
    out = {}
    for frame in ("tray", "lab"):
        spec = parse_spec({"preset": "smoke", "frame": frame, "grid": GRID})
        out[frame] = build_runs(spec, spec_sha="0" * 64, ligg_version="LIGGGHTS-PUBLIC 3.8.0")[0]
    return out


@pytest.mark.parametrize("frame", ["tray", "lab"])
def test_rendered_decks_match_golden_copies(frame):
    run = golden_runs()[frame]
    files = {f"{frame}.liggghts": run.deck} | {f"{name}.stl": text for name, text in run.meshes.items()}
    assert set(files) == ({f"{frame}.liggghts"} | ({"floor.stl", "wall_lo.stl", "wall_hi.stl"} if frame == "lab"
                                                   else set()))
    for name, text in files.items():
        path = GOLDEN / name
        if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        assert path.read_text() == text, f"{name} differs from its golden copy (see this module's docstring)"


def test_frames_differ_only_in_the_tray_and_its_motion():
    runs = golden_runs()
    tray, lab = runs["tray"].deck, runs["lab"].deck
    assert "fix shake all gravity v_ax vector 1.0 0.0 0.0" in tray and "move/mesh" not in tray
    assert "primitive type 2 zplane 0.0" in tray and "fix tray_lo" in tray and "fix tray_hi" in tray
    # the lab frame: floor and end walls are three planar meshes in one wall/gran fix, each with the same motion
    assert "primitive type 2 zplane" not in lab and "tray_lo" not in lab and "tray_hi" not in lab
    for name in ("floor", "wall_lo", "wall_hi"):
        assert f"fix {name}_mesh all mesh/surface/planar file {name}.stl type 2" in lab
    assert "mesh n_meshes 3 meshes floor_mesh wall_lo_mesh wall_hi_mesh" in lab
    moves = [line for line in lab.splitlines() if line.startswith("fix") and "move/mesh" in line]
    motions = {line.split(" viblin ")[1] for line in moves}
    derived = runs["lab"].record["derived"]
    phase = -derived["omega_rad_s"] * derived["timestep_s"] / 2
    assert len(moves) == 3 and motions == {f"axis 1.0 0.0 0.0 order 1 amplitude 0.00039 phase {phase:.12g} "
                                           f"period {derived['period_s']:.12g}"}
    # the box walls and everything else are the same in both frames
    differing = [line for line in set(tray.splitlines()) ^ set(lab.splitlines())
                 if line and not line.startswith(("#", "fix floor", "fix tray_", "fix vib_", "fix wall_", "variable",
                                                   "fix shake"))]
    assert differing == [], differing
    assert "shell" not in tray and "shell" not in lab


def test_lab_frame_meshes_span_the_tray_and_its_end_walls():
    run = golden_runs()["lab"]
    si, derived = run.si, run.record["derived"]
    half, ly = si.tray_length_m / 2, si.slice_width_m
    vertices = {name: [[float(v) for v in line.split()[1:]] for line in text.splitlines()
                       if line.strip().startswith("vertex")] for name, text in run.meshes.items()}
    floor, low, high = (sorted(map(tuple, vertices[n])) for n in ("floor", "wall_lo", "wall_hi"))
    assert {v[0] for v in floor} == {-half, half} and {v[1] for v in floor} == {0.0, ly} and {v[2] for v in floor} == {0.0}
    assert {v[0] for v in low} == {-half} and {v[0] for v in high} == {half}
    assert {v[2] for v in low} == {v[2] for v in high} == {0.0, float(f"{derived['insert_height_m']:.12g}")}
    # the tray moves over [-L/2 - 2a, L/2]: inside the simulation box
    assert derived["domain_m"]["xlo"] < -half - 2 * si.amplitude_m and derived["domain_m"]["xhi"] > half


def test_one_environment_renders_decks_and_job_scripts_and_refuses_a_name_in_both(tmp_path, monkeypatch):
    from campaign.planning import render as rendering
    env = rendering.environment()
    assert env.get_template("tray.liggghts.j2") and env.get_template("slurm.sh.j2")
    assert {"num", "int", "word", "nums", "path", "shell_quote", "shell_join"} <= set(env.filters)
    for folder in ("decks", "jobs"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "base.j2").write_text("x")
    monkeypatch.setattr(rendering, "templates_root", lambda: tmp_path)
    rendering.environment.cache_clear()
    try:
        with pytest.raises(SpecError, match=r"template\(s\) base.j2 stand in both .*decks and .*jobs; rename one"):
            rendering.environment()
    finally:
        rendering.environment.cache_clear()
