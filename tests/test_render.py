"""Deck rendering: tested number filters, no injection, StrictUndefined, golden decks per frame.

Regenerate the golden decks after an intended template change with:
    CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_render.py
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from campaign.errors import SpecError
from campaign.plan import build_runs
from campaign.render import deck_int, deck_number, deck_word, render
from campaign.spec import parse_spec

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
    from campaign.render import deck_path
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
    files = {f"{frame}.liggghts": run.deck}
    if run.plate is not None:
        files["plate.stl"] = run.plate
    for name, text in files.items():
        path = GOLDEN / name
        if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        assert path.read_text() == text, f"{name} differs from its golden copy (see this module's docstring)"


def test_frames_differ_only_in_floor_and_vibration_blocks():
    runs = golden_runs()
    tray, lab = runs["tray"].deck, runs["lab"].deck
    assert "fix shake all gravity v_ax vector 1.0 0.0 0.0" in tray and "move/mesh" not in tray
    assert "viblin axis 1.0 0.0 0.0 order 1 amplitude 0.00039 phase 1.57079632679" in lab
    assert "mesh/surface/planar file plate.stl" in lab and "primitive type 2 zplane" not in lab
    assert "shell" not in tray and "shell" not in lab


def test_one_environment_renders_decks_and_job_scripts_and_refuses_a_name_in_both(tmp_path, monkeypatch):
    from campaign import render as rendering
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
