"""The readers on what the real LIGGGHTS 3.8 binary writes: one run dumped as text, legacy VTK and .vtu
(issue 10), and two of LIGGGHTS' own tutorials, shortened, read with their file names."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from campaign import shell
from campaign.record import RunParameters
from postprocess.dumps import iter_frames
from postprocess.pipeline import measure_frames
import datafiles as df

pytestmark = pytest.mark.liggghts

STEPS = (3000, 3500, 4000, 4500)
COLUMNS = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"]
PATTERNS = {"text": "post/dump*.liggghts", "legacy ascii": "post/grains_*.vtk", "legacy binary": "post/binary_*.vtk",
            "vtu": "post/grains_*.vtu", "vtu zlib": "post/zlib_*.vtu", "vtp": "post/poly_*.vtp"}


def run_liggghts(folder: Path, deck: str) -> None:
    done = shell.run(shell.liggghts_command(deck, "log.liggghts"), cwd=folder, timeout=300)
    (folder / "screen.txt").write_text(done.stdout + done.stderr)
    assert done.returncode == 0, done.stdout[-2000:]
    assert "ERROR" not in done.stdout


@pytest.fixture(scope="module")
def three_ways(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("three-ways")
    shutil.copy(df.THREE_WAYS_DECK, folder / "in.three_ways")
    (folder / "post").mkdir()
    run_liggghts(folder, "in.three_ways")
    return folder


@pytest.fixture(scope="module")
def three_ways_frames(three_ways) -> dict[str, list]:
    return {kind: list(iter_frames(str(three_ways / pattern), COLUMNS, timestep_s=3e-6, time_origin_step=3000))
            for kind, pattern in PATTERNS.items()}


def test_one_run_dumped_three_ways_reads_as_the_same_frames(three_ways, three_ways_frames):
    assert len(list((three_ways / "post").glob("grains_boundingBox_*.vtk"))) == 4  # matched by grains_*.vtk
    assert b'compressor="vtkZLibDataCompressor"' in (three_ways / "post" / "zlib_3000.vtu").read_bytes()[:300]
    assert b"BINARY" in (three_ways / "post" / "binary_3000.vtk").read_bytes()[:100]
    text = three_ways_frames["text"]
    assert [f.timestep for f in text] == list(STEPS)
    assert [f.time_s for f in text] == pytest.approx([0, 1.5e-3, 3e-3, 4.5e-3])
    for kind, frames in three_ways_frames.items():
        assert [f.timestep for f in frames] == list(STEPS), kind
        for ours, reference in zip(frames, text, strict=True):
            assert list(ours.data.columns) == COLUMNS, kind
            assert len(ours.data) == 300, kind
            a = reference.data.sort_values("id").to_numpy()
            b = ours.data.sort_values("id").to_numpy()
            np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-12, err_msg=kind)  # 6 digits of text
            assert ours.time_s == reference.time_s
            if kind != "text":
                assert ours.box.lo == pytest.approx(reference.box.lo) and ours.box.hi == pytest.approx(reference.box.hi)
    moving = np.abs(text[-1].data["vz"]).max()
    assert moving > 1e-3  # the grains still fall: the velocities compared are not all zero


def test_postprocess_measures_the_same_profiles_from_every_layout(three_ways):
    si = RunParameters.from_si({"slice_width_m": 0.0012, "grain_diameter_m": 300e-6})
    derived = {"timestep_s": 3e-6, "shake_start_step": 3000}
    rows = {}
    for kind, pattern in PATTERNS.items():
        rows[kind] = measure_frames([str(three_ways / pattern)], si, derived).rows  # the pattern leaves boxes out
    for kind, got in rows.items():
        assert [r["step"] for r in got] == list(STEPS), kind
        assert [r["n_grains"] for r in got] == [300] * 4
        for ours, reference in zip(got, rows["text"]):
            assert ours["width_m"] == pytest.approx(reference["width_m"], rel=1e-5), kind
            assert ours["height_m"] == pytest.approx(reference["height_m"], rel=1e-4, nan_ok=True), kind


def _tutorial(tmp_path: Path, name: str, edits: dict[str, str]) -> Path:
    """A copy of LIGGGHTS' tutorial ``name`` with its deck shortened by ``edits`` (pattern -> replacement), run."""
    folder = tmp_path / name
    shutil.copytree(df.TUTORIALS / name, folder)
    deck = next(p for p in folder.glob("in.*"))
    text = deck.read_text()
    for pattern, replacement in edits.items():
        text, n = re.subn(pattern, replacement, text, flags=re.M)
        assert n == 1, pattern
    deck.write_text(text)
    (folder / "post").mkdir(exist_ok=True)
    run_liggghts(folder, deck.name)
    return folder


def test_the_packing_tutorial_reads_with_its_file_names(tmp_path):
    folder = _tutorial(tmp_path, "packing", {r"^variable\s+growts equal 50000": "variable growts equal 2800",
                                             r"^variable\s+relaxts equal 20000": "variable relaxts equal 700"})
    frames = list(iter_frames(str(folder / "post" / "packing_*.vtk")))
    assert [f.timestep for f in frames] == list(range(350, 3501, 350))
    n_grains = len(frames[0].data)
    assert n_grains > 200 and all(len(f.data) == n_grains for f in frames)
    assert set(frames[0].data.columns) == set(df.TUTORIAL_COLUMNS)
    assert frames[0].box.lo == pytest.approx((-0.05, -0.05, 0.0)) and frames[0].box.hi == pytest.approx(
        (0.05, 0.05, 0.15))
    radii = [f.data["radius"].mean() for f in frames]
    assert radii[-1] > radii[0] * 1.3  # the tutorial grows its grains (by (0.67 / 0.25) ** (1 / 3) = 1.39)
    assert [f.timestep for f in iter_frames(folder / "post", ["x"])] == [f.timestep for f in frames]  # the folder
    table = measure_frames(sorted((folder / "post").glob("packing_[0-9]*.vtk")), RunParameters.from_si(
        {"slice_width_m": 0.1, "grain_diameter_m": 0.013}), {"timestep_s": 1e-5, "shake_start_step": 350})
    assert [r["n_grains"] for r in table.rows] == [n_grains] * len(frames)
    assert all(0 < r["width_m"] < 0.2 for r in table.rows)


def test_the_chute_wear_tutorial_reads_without_its_mesh_dumps(tmp_path):
    folder = _tutorial(tmp_path, "chute_wear", {r"^run\s+100000 upto": "run    2000 upto"})
    post = folder / "post"
    assert len(list(post.glob("mesh_*.vtk"))) == 10  # dump mesh/gran/VTK writes the surface mesh at every frame
    named = [f.timestep for f in iter_frames(str(post / "chute_*.vtk"), ["x"])]
    assert named == list(range(200, 2001, 200))
    assert [f.timestep for f in iter_frames(str(post / "*.vtk"), ["x"])] == named
    assert [f.timestep for f in iter_frames(post, ["x"])] == named
    sample = list(iter_frames(df.CHUTE_FRAMES))  # the copy kept in tests/data is this run's output
    ours = {f.timestep: f for f in iter_frames(str(post / "chute_*.vtk"))}
    for frame in sample:
        np.testing.assert_array_equal(frame.data.to_numpy(), ours[frame.timestep].data.to_numpy())
