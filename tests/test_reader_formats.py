"""What the readers do beyond the contract: formats known by content, bounding boxes and meshes left
out, counts that disagree, the legacy VTK parser checked against VTK's own, and the text reader's
layouts. The contract every reader passes is in test_readers.py."""
from __future__ import annotations

import gzip
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from campaign.errors import ReadError
from postprocess.dumps import TruncatedFrameWarning, expand_paths, index_frames, iter_frames
from postprocess.readers import NotParticlesError, format_for
from postprocess.readers.legacy_parse import parse_legacy
import datafiles as df

COLUMNS = ["id", "type", "x", "z", "radius"]


def one_text_frame(step: int = 9000) -> bytes:
    """The text frame of the tiny run at ``step``, as LIGGGHTS wrote it."""
    return (df.TINY / f"dump.{step}.txt").read_bytes()


def gzip_bytes(data: bytes) -> bytes:
    return gzip.compress(data, mtime=0)


# --- the format is known by the content, not the name -----------------------------------------------

@pytest.mark.parametrize("name", ["frames.xyz", "dump.packing", "dump.liggghts_init", "dump9000.vtk", "9000"])
def test_a_text_dump_is_read_whatever_its_name(name, tmp_path):
    path = tmp_path / name
    path.write_bytes(one_text_frame())
    frame = next(iter(iter_frames(path, COLUMNS)))
    assert frame.timestep == 9000 and len(frame.data) == df.TINY_N_ATOMS


@pytest.mark.parametrize("layout", ["gzip named .txt", "plain named .gz"])
def test_gzip_is_known_by_its_magic_bytes(layout, tmp_path):
    data = one_text_frame()
    path = tmp_path / ("dump.9000.txt" if layout == "gzip named .txt" else "dump.9000.txt.gz")
    path.write_bytes(gzip_bytes(data) if layout == "gzip named .txt" else data)
    frame = next(iter(iter_frames(path, COLUMNS)))
    expected = next(iter(iter_frames(df.TINY / "dump.9000.txt", COLUMNS)))
    np.testing.assert_array_equal(frame.data.to_numpy(), expected.data.to_numpy())


def test_a_legacy_vtk_frame_is_read_under_a_text_name(tmp_path):
    shutil.copy(df.TINY / "binary" / "dump.9500.vtk", tmp_path / "frame_9500.txt")
    assert format_for(tmp_path / "frame_9500.txt").name == "legacy_vtk"
    frame = next(iter(iter_frames(tmp_path / "frame_9500.txt", ["id", "x"])))
    assert frame.timestep == 9500 and len(frame.data) == df.TINY_N_ATOMS


@pytest.mark.parametrize("content, shown", [
    (b"LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\nrun 100\n", r"b'LIGGGHTS \(Version LIGGGHTS-PUBLIC 3\.8\.0\)\\nrun"),
    (b"solid ascii\n facet normal 0 0 1\n", r"b'solid ascii\\n facet normal"),
    (b"\x00\x01\x02binary", r"b'\\x00\\x01\\x02binary'"),
])
def test_content_no_reader_knows_is_an_error_naming_the_file_and_its_first_bytes(content, shown, tmp_path):
    path = tmp_path / "log.liggghts"
    path.write_bytes(content)
    with pytest.raises(ReadError, match=r"dump file .*log\.liggghts is in no format this tool reads: it starts with "
                                        + shown + r".*a text `dump custom` starts with 'ITEM: TIMESTEP'"):
        list(iter_frames(path))


def test_a_suffix_is_only_a_hint_in_the_message(tmp_path):
    path = tmp_path / "dump.100.vtk"
    path.write_bytes(gzip_bytes(b"not a dump\n"))
    with pytest.raises(ReadError, match=r"starts with b'not a dump\\n' \(after inflating the gzip file\); its name "
                                        r"says legacy VTK of `dump custom/vtk`, but the content does not"):
        list(iter_frames(path))


def test_an_empty_file_is_an_error(tmp_path):
    (tmp_path / "dump.100.txt").write_bytes(b"")
    with pytest.raises(ReadError, match=r"dump file .*dump\.100\.txt is empty"):
        list(iter_frames(tmp_path / "dump.100.txt"))


def test_a_format_can_be_forced_and_an_unknown_one_is_refused():
    got = [f.timestep for f in iter_frames(df.TEXT_ONE_FILE, ["x"], format="lammps_text")]
    assert got == list(df.TINY_STEPS)
    with pytest.raises(ReadError, match=r"dump format 'xyz' is not known; choose one of lammps_text, legacy_vtk, xml_vtk"):
        list(iter_frames(df.TEXT_ONE_FILE, format="xyz"))


def test_a_damaged_gzip_stream_is_an_error(tmp_path):
    data = bytearray(gzip_bytes(one_text_frame() * 3))
    data[len(data) // 2: len(data) // 2 + 40] = b"\xff" * 40
    path = tmp_path / "dump.9000.txt.gz"
    path.write_bytes(bytes(data))
    with pytest.raises(ReadError, match=r"dump .*dump\.9000\.txt\.gz is not a readable gzip file"):
        list(iter_frames(path, ["x"]))


def test_gzip_members_one_after_the_other_and_trailing_zeros_are_read(tmp_path):
    path = tmp_path / "all.txt.gz"
    path.write_bytes(b"".join(gzip_bytes(one_text_frame(s)) for s in df.TINY_STEPS) + b"\0" * 100)
    assert [f.timestep for f in iter_frames(path, ["x"])] == list(df.TINY_STEPS)


# --- NUMBER OF ATOMS against the atom lines --------------------------------------------------------

def _with_atoms(data: bytes, says: int | None = None, extra_lines: int = 0, drop_lines: int = 0) -> bytes:
    lines = data.split(b"\n")
    at = lines.index(b"ITEM: NUMBER OF ATOMS") + 1
    if says is not None:
        lines[at] = str(says).encode()
    atoms = [i for i, line in enumerate(lines) if line and i > at + 6]
    if extra_lines:
        lines[atoms[-1] + 1:atoms[-1] + 1] = lines[atoms[0]:atoms[0] + extra_lines]
    for _ in range(drop_lines):
        del lines[atoms[len(atoms) // 2]]
    return b"\n".join(lines)


def _write(path: Path, data: bytes, gz: bool) -> Path:
    path = path.with_name(path.name + ".gz") if gz else path
    path.write_bytes(gzip_bytes(data) if gz else data)
    return path


@pytest.mark.parametrize("gz", [False, True], ids=["plain", "gzip"])
@pytest.mark.parametrize("every", [1, 2])
def test_more_atom_lines_than_number_of_atoms_is_an_error_naming_both_counts(gz, every, tmp_path):
    frames = [one_text_frame(s) for s in df.TINY_STEPS]
    frames[2] = _with_atoms(frames[1].replace(b"9500", b"10000", 1), says=50)  # says 50, holds 60
    frames[1] = _with_atoms(frames[1], extra_lines=12)  # says 60, holds 72 (a frame every=2 skips)
    path = _write(tmp_path / "all_frames.txt", b"".join(frames), gz)
    with pytest.raises(ReadError, match=r"dump .*all_frames\.txt(\.gz)?, frame at step 9500: ITEM: NUMBER OF "
                                        r"ATOMS says 60 but the frame holds 72 atom lines"):
        list(iter_frames(path, ["x"], every=every))
    frames[1] = one_text_frame(9500)
    path = _write(tmp_path / "all_frames.txt", b"".join(frames), gz)
    with pytest.raises(ReadError, match=r"frame at step 10000: ITEM: NUMBER OF ATOMS says 50 but the frame holds "
                                        r"60 atom lines"):
        list(iter_frames(path, ["x"]))


@pytest.mark.parametrize("gz", [False, True], ids=["plain", "gzip"])
def test_the_issue_12_example_300_said_372_held_is_never_read_as_300_grains(gz, tmp_path):
    frame = one_text_frame()
    body = frame[frame.index(b"ITEM: ATOMS"):].split(b"\n", 1)[1]
    lines = body.splitlines(keepends=True)
    many = frame.replace(body, b"".join((lines * 7)[:372])).replace(b"NUMBER OF ATOMS\n60\n", b"NUMBER OF ATOMS\n300\n")
    path = _write(tmp_path / "dump.9000.txt", many, gz)
    with pytest.raises(ReadError, match=r"dump\.9000\.txt(\.gz)?, frame at step 9000: ITEM: NUMBER OF ATOMS says 300 "
                                        r"but the frame holds 372 atom lines"):
        list(iter_frames(path, ["x"]))


@pytest.mark.parametrize("gz", [False, True], ids=["plain", "gzip"])
def test_fewer_atom_lines_with_a_frame_after_is_an_error_naming_both_counts(gz, tmp_path):
    frames = [one_text_frame(s) for s in df.TINY_STEPS]
    frames[1] = _with_atoms(frames[1], drop_lines=5)
    path = _write(tmp_path / "all_frames.txt", b"".join(frames), gz)
    for every in (1, 2):
        with pytest.raises(ReadError, match=r"frame at step 9500: ITEM: NUMBER OF ATOMS says 60 but the frame holds "
                                            r"55 atom lines"):
            list(iter_frames(path, ["x"], every=every))


@pytest.mark.parametrize("gz", [False, True], ids=["plain", "gzip"])
def test_fewer_atom_lines_at_the_end_of_the_last_file_is_a_cut_frame(gz, tmp_path):
    frames = [one_text_frame(s) for s in df.TINY_STEPS]
    frames[3] = b"\n".join(frames[3].split(b"\n")[:30]) + b"\n"  # cut at a line end: 21 of 60 atom lines
    path = _write(tmp_path / "all_frames.txt", b"".join(frames), gz)
    with pytest.warns(TruncatedFrameWarning, match=r"the last frame \(step 10500\)"):
        assert [f.timestep for f in iter_frames(path, ["x"])] == [9000, 9500, 10000]


def test_a_cut_file_before_the_last_names_the_counts(tmp_path):
    for step in df.TINY_STEPS:
        data = one_text_frame(step)
        (tmp_path / f"dump.{step}.txt").write_bytes(b"\n".join(data.split(b"\n")[:30]) + b"\n" if step == 9500
                                                    else data)
    with pytest.raises(ReadError, match=r"frame at step 9500 of .*dump\.9500\.txt is cut short but later frames exist "
                                        r"\(it says NUMBER OF ATOMS 60 and holds 21 atom lines\)"):
        list(iter_frames(str(tmp_path / "dump.*.txt"), ["x"]))


def test_a_negative_number_of_atoms_is_an_error(tmp_path):
    path = tmp_path / "dump.9000.txt"
    path.write_bytes(_with_atoms(one_text_frame(), says=-3))
    with pytest.raises(ReadError, match=r"frame at step 9000 says NUMBER OF ATOMS -3, a negative count"):
        list(iter_frames(path))


# --- bounding boxes and meshes are never frames ----------------------------------------------------

@pytest.mark.parametrize("pattern", ["legacy/dump*.vtk", "binary/*.vtk.gz", "dump*.vt[ru]", "legacy folder"])
def test_bounding_boxes_that_a_pattern_or_folder_matches_are_left_out(pattern, tmp_path):
    if pattern == "legacy folder":
        for path in (df.TINY / "legacy").glob("*.vtk"):
            shutil.copy(path, tmp_path)
        target: str | Path = tmp_path
        matched = [p.name for p in tmp_path.iterdir()]
    else:
        target = str(df.TINY / pattern)
        matched = [p.name for p in (df.TINY / pattern).parent.glob((df.TINY / pattern).name)]
    assert any("boundingBox" in name for name in matched)  # the pattern does match boxes
    files = expand_paths(target)
    assert len(files) == 4 and not any("boundingBox" in p.name for p in files)
    assert [f.timestep for f in iter_frames(target, ["x"])] == list(df.TINY_STEPS)


@pytest.mark.parametrize("box", ["legacy/dump.boundingBox_9000.vtk", "binary/dump.boundingBox_9000.vtk.gz",
                                 "dump.boundingBox_9000.vtr"])
def test_a_bounding_box_named_alone_is_not_a_frame(box):
    with pytest.raises(NotParticlesError, match=r"is a bounding box .* not grains; read the frames beside it"):
        list(iter_frames(df.TINY / box))


def test_a_pattern_matching_only_boxes_is_an_error():
    with pytest.raises(ReadError, match=r"only bounding-box files match .*boundingBox"):
        list(iter_frames(str(df.TINY / "legacy" / "*boundingBox*")))


def test_without_its_box_file_a_frame_has_no_box(tmp_path):
    shutil.copy(df.TINY / "legacy" / "dump.9000.vtk", tmp_path)
    frame = next(iter(iter_frames(tmp_path / "dump.9000.vtk", ["x"])))
    assert frame.box is None and len(frame.data) == df.TINY_N_ATOMS


def _mesh_file(path: Path, binary: bool) -> Path:
    """A surface mesh of two triangles with cell data, written by VTK itself (as dump mesh/vtk writes)."""
    import pyvista as pv

    mesh = pv.PolyData(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float),
                       faces=np.array([3, 0, 1, 2, 3, 1, 3, 2]))
    mesh.cell_data["wear"] = np.array([0.1, 0.2])
    mesh.save(path, binary=binary)
    return path


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_a_surface_mesh_is_not_a_frame_and_a_pattern_leaves_it_out(binary, tmp_path):
    for path in sorted((df.TINY / "legacy").glob("*.vtk")):
        shutil.copy(path, tmp_path)
        if "boundingBox" not in path.name:
            _mesh_file(tmp_path / f"mesh_{path.name.split('.')[1]}.vtk", binary)
    with pytest.raises(NotParticlesError, match=r"mesh_9000\.vtk holds a surface mesh \(2 POLYGONS\), as dump "
                                                r"mesh/vtk or mesh/gran/VTK write, not grains"):
        list(iter_frames(tmp_path / "mesh_9000.vtk"))
    assert [f.timestep for f in iter_frames(str(tmp_path / "*.vtk"), ["x"])] == list(df.TINY_STEPS)
    assert [f.timestep for f in iter_frames(tmp_path, ["x"], every=2)] == [9000, 10000]  # meshes are not counted
    with pytest.raises(ReadError, match=r"no file of .*mesh_\*\.vtk holds grains"):
        list(iter_frames(str(tmp_path / "mesh_*.vtk")))


@pytest.mark.parametrize("second", ["dump.9500.txt.gz", "frame_9500.vtk"])
def test_the_same_step_in_two_files_is_an_error(second, tmp_path):
    for step in df.TINY_STEPS:
        shutil.copy(df.TINY / f"dump.{step}.txt", tmp_path)
    source = df.TINY / ("dump.9500.txt.gz" if second.endswith(".gz") else "legacy/dump.9500.vtk")
    shutil.copy(source, tmp_path / second)
    with pytest.raises(ReadError, match=r"step 9500 is in two files, .* name one series"):
        list(iter_frames(tmp_path, ["x"]))


def test_a_folder_reads_every_dump_in_it_and_nothing_else(tmp_path):
    for path in sorted((df.TINY / "legacy").glob("dump.*.vtk")):
        shutil.copy(path, tmp_path)
    (tmp_path / "log.liggghts").write_text("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\n")
    shutil.copy(df.TINY_DECK, tmp_path)
    assert [f.timestep for f in iter_frames(tmp_path, ["x"])] == list(df.TINY_STEPS)


def test_no_matching_file_is_an_error(tmp_path):
    with pytest.raises(ReadError, match=r"no dump file matches .*dump\.\*\.txt'; check the pattern"):
        list(iter_frames(str(tmp_path / "dump.*.txt")))
    with pytest.raises(ReadError, match=r"dump file .*nothing.txt does not exist"):
        list(iter_frames(tmp_path / "nothing.txt"))
    with pytest.raises(ReadError, match=r"folder .* holds no dump file"):
        list(iter_frames(tmp_path))


def test_every_must_be_positive():
    with pytest.raises(ReadError, match=r"every = 0 is not allowed; it must be a whole number >= 1"):
        list(iter_frames(df.TEXT_ONE_FILE, every=0))


# --- the tutorial sample, with its own file names --------------------------------------------------

def test_the_chute_wear_tutorial_frames_read_with_their_names_columns_and_box():
    got = list(iter_frames(df.CHUTE_FRAMES))
    assert [f.timestep for f in got] == list(df.CHUTE_STEPS)
    assert [len(f.data) for f in got] == list(df.CHUTE_N_ATOMS)
    for frame in got:
        assert list(frame.data.columns) == ["x", "y", "z", "id", "type", "ix", "iy", "iz", "vx", "vy", "vz", "fx",
                                            "fy", "fz", "radius", "omegax", "omegay", "omegaz"]
        assert set(frame.data.columns) == set(df.TUTORIAL_COLUMNS)
        assert frame.box.lo == pytest.approx(df.CHUTE_BOX_LO) and frame.box.hi == pytest.approx(df.CHUTE_BOX_HI)
        assert frame.data["ix"].dtype == np.int64
        assert set(frame.data["radius"]) <= {0.0015, 0.0025}  # the tutorial's two particle templates


# --- the legacy parser against VTK's own reader ----------------------------------------------------

def _vtk_arrays(path: Path) -> dict[str, np.ndarray]:
    import pyvista as pv

    mesh = pv.read(path)
    arrays = {"points": np.asarray(mesh.points)}
    arrays.update({name: np.asarray(mesh.point_data[name]) for name in mesh.point_data.keys()})
    return arrays


LEGACY_FILES = sorted([*(df.TINY / "legacy").glob("dump.*.vtk"), *(df.TINY / "binary").glob("dump.*.vtk"),
                       *Path(df.CHUTE_FRAMES).parent.glob("*.vtk")])


@pytest.mark.parametrize("path", LEGACY_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_legacy_parser_reads_what_vtk_reads_from_liggghts_files(path):
    legacy = parse_legacy(path.read_bytes(), path)
    expected = _vtk_arrays(path)
    if legacy.dataset == "RECTILINEAR_GRID":
        return  # pyvista gives the grid's 8 corners; the box itself is checked in the contract
    assert legacy.complete
    assert set(legacy.point_data) == set(expected) - {"points"}
    for name, values in expected.items():
        ours = legacy.points if name == "points" else legacy.point_data[name]
        np.testing.assert_array_equal(ours.astype(values.dtype), values)  # ASCII floats are parsed as float64


@pytest.mark.parametrize("version", [42, 51])
@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_the_legacy_parser_reads_files_vtk_writes(version, binary, tmp_path):
    import pyvista as pv
    import vtk

    rng = np.random.default_rng(15485863)
    cloud = pv.PolyData(rng.uniform(-1e-3, 1e-3, (7, 3)))
    cloud.point_data["id"] = np.arange(1, 8, dtype=np.int32)
    cloud.point_data["v"] = rng.normal(0, 1e-2, (7, 3))
    cloud.point_data["radius"] = np.full(7, 1.5e-4)
    cloud.point_data["c_stress[1-3]"] = rng.normal(0, 1, (7, 3))
    cloud.point_data["tensor"] = rng.normal(0, 1, (7, 9))
    cloud.point_data.active_vectors_name = "v"  # written as VECTORS
    cloud.point_data.active_scalars_name = "id"  # written as SCALARS with a LOOKUP_TABLE
    cloud.point_data.GetArray("radius").SetComponentName(0, "r")  # written with a METADATA block
    writer = vtk.vtkPolyDataWriter()
    writer.SetInputData(cloud)
    writer.SetFileName(str(tmp_path / "cloud_100.vtk"))
    writer.SetFileVersion(version)
    writer.SetFileTypeToBinary() if binary else writer.SetFileTypeToASCII()
    assert writer.Write() == 1
    text = (tmp_path / "cloud_100.vtk").read_bytes()
    assert (b"OFFSETS" in text) == (version == 51) and b"METADATA" in text and b"LOOKUP_TABLE" in text
    frame = next(iter(iter_frames(tmp_path / "cloud_100.vtk")))
    assert frame.timestep == 100
    data = frame.data
    np.testing.assert_allclose(data[["x", "y", "z"]].to_numpy(), cloud.points, rtol=1e-10)
    np.testing.assert_array_equal(data["id"], np.arange(1, 8))
    np.testing.assert_allclose(data[["vx", "vy", "vz"]].to_numpy(), cloud.point_data["v"], rtol=1e-10)
    np.testing.assert_allclose(data[["c_stress[1]", "c_stress[2]", "c_stress[3]"]].to_numpy(),
                               cloud.point_data["c_stress[1-3]"], rtol=1e-10)
    np.testing.assert_allclose(data[[f"tensor[{k}]" for k in range(1, 10)]].to_numpy(), cloud.point_data["tensor"],
                               rtol=1e-10)
    assert data["radius"].tolist() == [1.5e-4] * 7


# --- the text reader: layouts, values and offsets --------------------------------------------------

def test_the_index_holds_byte_offsets_of_each_frame():
    refs = index_frames(df.TEXT_ONE_FILE)
    raw = Path(df.TEXT_ONE_FILE).read_bytes()
    assert [r.timestep for r in refs] == list(df.TINY_STEPS)
    for ref in refs:
        assert raw[ref.extra["frame_offset"]:].startswith(b"ITEM: TIMESTEP\n%d\n" % ref.timestep)
        lines = raw[ref.offset: ref.offset + ref.length].splitlines()
        assert len(lines) == df.TINY_N_ATOMS and ref.complete
    gz_refs = index_frames(df.TEXT_ONE_FILE_GZ)
    assert [(r.offset, r.length) for r in gz_refs] == [(r.offset, r.length) for r in refs]


def _rewrite_atom_lines(source: Path, dest: Path, rewrite) -> Path:
    """A copy of the text dump ``source`` with every atom line replaced by ``rewrite(words)``."""
    out, in_atoms = [], False
    for line in source.read_text().splitlines():
        if line.startswith("ITEM:"):
            in_atoms = line.startswith("ITEM: ATOMS")
            out.append(line)
        elif in_atoms:
            out.append(rewrite(line.split()))
        else:
            out.append(line)
    dest.write_text("\n".join(out) + "\n")
    return dest


@pytest.mark.parametrize("layout", ["aligned", "tabs"])
def test_atom_lines_split_by_runs_of_blanks_give_the_same_numbers(layout, tmp_path):
    join = {"aligned": lambda words: "".join(f"{w:>15}" for w in words),
            "tabs": lambda words: "\t".join(words)}[layout]
    path = _rewrite_atom_lines(Path(df.TEXT_ONE_FILE), tmp_path / "all_frames.txt", join)
    reference = list(iter_frames(df.TEXT_ONE_FILE, COLUMNS))
    got = list(iter_frames(path, COLUMNS))
    assert [f.timestep for f in got] == list(df.TINY_STEPS)
    for ref, frame in zip(reference, got, strict=True):
        assert frame.data["id"].dtype == np.int64
        np.testing.assert_array_equal(frame.data.to_numpy(), ref.data.to_numpy())


def test_nan_and_inf_values_are_read_as_such(tmp_path):
    path = tmp_path / "dump.100.txt"
    path.write_text("ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff pp ff\n0 1\n0 1\n0 1\n"
                    "ITEM: ATOMS id type x z \n1 1 nan 0.5 \n2 1 inf -nan \n3 1 -inf 1e-300 \n")
    frame = next(iter(iter_frames(path, ["id", "x", "z"])))
    np.testing.assert_array_equal(frame.data["x"], [np.nan, np.inf, -np.inf])
    assert np.isnan(frame.data["z"][1]) and frame.data["z"][2] == 1e-300


@pytest.mark.parametrize("bad, match", [
    ("5 1 0.1 0.2", r"the first atom line holds 4 values but the ITEM: ATOMS line names 5 columns \(id type x y z\)"),
    ("5 1 0.1 oops 0.3", r"atom lines cannot be parsed \(could not parse `oops` .*column 'y'.*\); the file is damaged"),
    ("5 1.5 0.1 0.2 0.3", r"atom lines cannot be parsed \(could not parse `1\.5` .*column 'type'.*\); the file is"),
])
def test_a_damaged_atom_line_names_the_frame(bad, match, tmp_path):
    path = tmp_path / "dump.100.txt"
    path.write_text("ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff pp ff\n0 1\n0 1\n0 1\n"
                    f"ITEM: ATOMS id type x y z \n{bad} \n6 1 0.4 0.5 0.6 \n")
    with pytest.raises(ReadError, match=r"dump .*dump\.100\.txt, frame at step 100: " + match):
        list(iter_frames(path, ["type", "y"]))


def test_a_short_line_in_the_middle_of_a_frame_is_an_error(tmp_path):
    path = tmp_path / "dump.100.txt"
    path.write_text("ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff pp ff\n0 1\n0 1\n0 1\n"
                    "ITEM: ATOMS id type x y z \n1 1 0.1 0.2 0.3 \n2 1 0.4 \n3 1 0.7 0.8 0.9 \n")
    with pytest.raises(ReadError, match=r"frame at step 100: atom lines cannot be parsed \(1 atom line\(s\) with no "
                                        r"value in column z\)"):
        list(iter_frames(path, ["x", "z"]))


@pytest.fixture
def source_without_isal(monkeypatch):
    """The byte source as it is where python-isal is not installed: inflating with zlib."""
    import importlib
    import sys

    from postprocess.readers import source

    monkeypatch.setitem(sys.modules, "isal", None)  # import isal now raises ImportError
    importlib.reload(source)
    yield source
    monkeypatch.undo()
    importlib.reload(source)


@pytest.mark.parametrize("keep", [1.0, 0.5])
def test_gzip_dumps_are_read_with_zlib_where_isal_is_missing(source_without_isal, keep, tmp_path):
    import zlib

    from test_readers import copy_dumps, truncate

    assert source_without_isal._zlib is zlib
    files = copy_dumps(df.TEXT_ONE_FILE_GZ, tmp_path)
    if keep < 1:
        truncate(files[0], keep, last_frame_only=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = [f.timestep for f in iter_frames(files[0], ["x"])]
    assert got == (list(df.TINY_STEPS) if keep == 1 else [9000, 9500, 10000])
    assert any(issubclass(w.category, TruncatedFrameWarning) for w in caught) == (keep < 1)


# --- the XML parser against meshio and VTK's own writer ---------------------------------------------

@pytest.mark.parametrize("path", sorted(df.TINY.glob("dump.*.vtu")), ids=lambda p: p.name)
def test_the_xml_parser_reads_what_meshio_reads_from_liggghts_files(path):
    import meshio

    from postprocess.readers.xml_parse import parse_xml

    ours = parse_xml(path.read_bytes(), path)
    theirs = meshio.read(path)
    np.testing.assert_array_equal(ours.points, theirs.points)
    assert set(ours.point_data) == set(theirs.point_data)
    for name, values in theirs.point_data.items():
        np.testing.assert_array_equal(ours.point_data[name], values)
    assert not ours.is_mesh()


@pytest.mark.parametrize("mode", ["ascii", "binary", "zlib", "appended", "raw"])
@pytest.mark.parametrize("kind", ["vtu", "vtp"])
def test_the_xml_parser_reads_files_vtk_writes(kind, mode, tmp_path):
    import pyvista as pv
    import vtk

    rng = np.random.default_rng(32452843)
    cloud = pv.PolyData(rng.uniform(-1e-3, 1e-3, (9, 3)))
    cloud.point_data["id"] = np.arange(1, 10, dtype=np.int32)
    cloud.point_data["v"] = rng.normal(0, 1e-2, (9, 3))
    cloud.point_data["radius"] = np.full(9, 1.5e-4)
    data = cloud if kind == "vtp" else cloud.cast_to_unstructured_grid()
    writer = vtk.vtkXMLPolyDataWriter() if kind == "vtp" else vtk.vtkXMLUnstructuredGridWriter()
    writer.SetInputData(data)
    writer.SetFileName(str(tmp_path / f"cloud_200.{kind}"))
    {"ascii": writer.SetDataModeToAscii, "binary": writer.SetDataModeToBinary, "zlib": writer.SetDataModeToBinary,
     "appended": writer.SetDataModeToAppended, "raw": writer.SetDataModeToAppended}[mode]()
    writer.SetCompressorTypeToZLib() if mode == "zlib" else writer.SetCompressorTypeToNone()
    if mode == "appended":
        writer.EncodeAppendedDataOn()
    if mode == "raw":
        writer.EncodeAppendedDataOff()
    assert writer.Write() == 1
    path = tmp_path / f"cloud_200.{kind}"
    if mode == "raw":
        with pytest.raises(ReadError, match=r"(raw appended data are not read|not well-formed XML)"):
            list(iter_frames(path))
        return
    frame = next(iter(iter_frames(path)))
    assert frame.timestep == 200
    np.testing.assert_allclose(frame.data[["x", "y", "z"]].to_numpy(), cloud.points, rtol=1e-6)
    np.testing.assert_array_equal(frame.data["id"], np.arange(1, 10))
    np.testing.assert_allclose(frame.data[["vx", "vy", "vz"]].to_numpy(), cloud.point_data["v"], rtol=1e-10)


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_an_xml_surface_mesh_is_not_a_frame(binary, tmp_path):
    import pyvista as pv

    mesh = pv.PolyData(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), faces=np.array([3, 0, 1, 2]))
    mesh.save(tmp_path / "mesh_100.vtp", binary=binary)
    mesh.cast_to_unstructured_grid().save(tmp_path / "mesh_100.vtu", binary=binary)
    for name in ("mesh_100.vtp", "mesh_100.vtu"):
        with pytest.raises(NotParticlesError, match=r"holds a mesh \(lines or surfaces\), not grains"):
            list(iter_frames(tmp_path / name))
