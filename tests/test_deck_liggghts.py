"""Planned decks run in the real LIGGGHTS 3.8 binary: smoke runs of both frames, and the paper's
[grid]-only spec under every preset (durations shortened so the test takes seconds)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from campaign import shell
from cli.campaign import main
from campaign.layout import CampaignLayout
from specs import PAPER_GRID, write_spec

pytestmark = pytest.mark.liggghts

DUMP_COLUMNS = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"]


def run_deck(run_paths):
    done = shell.run(shell.liggghts_command("in.liggghts", "log.liggghts"), cwd=run_paths.root, timeout=300)
    run_paths.screen.write_text(done.stdout + done.stderr)
    return done


def thermo(screen_text):
    """(step, atoms, kinetic energy) rows of every thermo block."""
    rows = []
    for line in screen_text.splitlines():
        words = line.split()
        if len(words) == 3:
            try:
                rows.append((int(words[0]), int(words[1]), float(words[2])))
            except ValueError:
                continue
    return np.array(rows)


def read_dump(path):
    lines = path.read_text().splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and lines[8].startswith("ITEM: ATOMS")
    return int(lines[1]), lines[8].split()[2:], np.loadtxt(lines[9:], ndmin=2)


@pytest.fixture(scope="module", params=["tray", "lab"])
def smoke_run(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"smoke-{request.param}")
    spec = write_spec(folder, preset="smoke", frame=request.param)
    assert main(["plan", str(spec), "--out", str(folder / "c")]) == 0
    layout = CampaignLayout(folder / "c")
    run = layout.run(layout.run_ids()[0])
    done = run_deck(run)
    return run, run.read_run_json(), done


def test_smoke_deck_exits_cleanly_without_losing_a_grain(smoke_run):
    run, record, done = smoke_run
    assert done.returncode == 0, done.stdout[-2000:]
    assert "ERROR" not in done.stdout
    rows = thermo(run.screen.read_text())
    expected = record["derived"]["n_particles"]
    assert rows[-1, 0] == record["derived"]["n_steps"]
    inserted = rows[rows[:, 1] > 0]
    assert "Less insertions than requested" not in done.stdout
    assert inserted[0, 1] == pytest.approx(expected, rel=0.005), "the planned mass is inserted"
    assert np.all(inserted[:, 1] == inserted[0, 1]), "no grain is lost"


def test_smoke_layer_settles_in_the_box(smoke_run):
    run, record, _ = smoke_run
    rows = thermo(run.screen.read_text())
    settle = rows[rows[:, 0] <= record["derived"]["settle_steps"]]
    peak = settle[:, 2].max()
    assert settle[-1, 2] < 1e-3 * peak, "kinetic energy falls by three decades while settling"


def test_smoke_dumps_have_the_columns_and_grains_postprocessing_needs(smoke_run):
    run, record, _ = smoke_run
    derived = record["derived"]
    files = run.dump_files()
    n_frames = derived["shake_steps"] // derived["dump_every_steps"] + 1
    assert len(files) == n_frames
    steps = []
    for path in files:
        step, columns, data = read_dump(path)
        steps.append(step)
        assert columns == DUMP_COLUMNS
        assert data.shape[1] == len(DUMP_COLUMNS) and data.shape[0] == pytest.approx(derived["n_particles"], rel=0.005)
        assert np.all(data[:, 1] == 1) and np.all(data[:, 4] > 0)
    assert steps[0] == derived["shake_start_step"]
    assert np.all(np.diff(steps) == derived["dump_every_steps"])
    first, last = read_dump(files[0])[2], read_dump(files[-1])[2]
    width = lambda d: np.sqrt(20 * np.average((d[:, 2] - np.average(d[:, 2], weights=d[:, 9])) ** 2,
                                              weights=d[:, 9]))
    box = record["si"]["box_width_m"]
    # a rectangle of width Lx has 20<x^2> = (5/3) Lx^2; the released layer has barely slumped yet
    assert width(first) == pytest.approx(np.sqrt(5 / 3) * box, rel=0.05), "the layer starts as the box"
    assert width(last) > 1.3 * width(first), "Gamma = 1.23 > mu: the layer spreads"


@pytest.mark.parametrize("preset", ["smoke", "demo", "production"])
def test_paper_grid_only_spec_plans_decks_that_run(tmp_path, preset):
    spec = write_spec(tmp_path, PAPER_GRID, preset=preset)
    # one period of shaking, a quarter period of settling: enough to show the deck runs
    short = write_spec(tmp_path, PAPER_GRID, name="short.toml", preset=preset, settle_s=0.004, shake_s=0.01,
                       frames_per_period=4)
    assert main(["plan", str(spec), "--out", str(tmp_path / "full")]) == 0
    assert main(["plan", str(short), "--out", str(tmp_path / "short")]) == 0
    full, layout = CampaignLayout(tmp_path / "full"), CampaignLayout(tmp_path / "short")
    # the shortened deck differs from the planned one only in its step counts
    full_deck = full.run(full.run_ids()[1]).deck.read_text().splitlines()
    short_deck = layout.run(layout.run_ids()[1]).deck.read_text().splitlines()
    differing = [a for a, b in zip(full_deck, short_deck) if a != b]
    allowed = ("run ", "variable t0", "# shaking phase", "thermo ", "# campaign run ", "timestep ", "dump frames",
               "variable ax", "fix basal ")
    assert differing and all(line.startswith(allowed) for line in differing), differing
    run = layout.run(layout.run_ids()[1])
    done = run_deck(run)
    assert done.returncode == 0, done.stdout[-2000:]
    assert "Less insertions than requested" not in done.stdout
    rows = thermo(run.screen.read_text())
    planned = run.read_run_json()["derived"]["n_particles"]
    # LIGGGHTS rounds the count of each size class itself: within 0.5% of the plan, and none lost
    assert rows[-1, 1] == pytest.approx(planned, rel=0.005)
    assert rows[-1, 1] == rows[rows[:, 1] > 0, 1].max()


def test_liggghts_is_the_debian_3_8_binary():
    assert shutil.which("liggghts")
    assert shell.liggghts_version() == "LIGGGHTS-PUBLIC 3.8.0"
