"""The one contract every dump reader passes, over plain and gzip copies of real tiny dumps."""
from __future__ import annotations

import gzip
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from campaign.errors import ReadError
from postprocess.dumps import TruncatedFrameWarning, index_frames, iter_frames
import datafiles as df

ALL = pytest.mark.parametrize("name", sorted(df.DUMPS))
TEXT = pytest.mark.parametrize("name", sorted(df.TEXT_DUMPS))


def frames(name: str, columns=("id", "x", "z", "radius"), **kw):
    return list(iter_frames(df.DUMPS[name], list(columns) if columns else None, timestep_s=df.TINY_TIMESTEP_S,
                            time_origin_step=df.TINY_SHAKE_START_STEP, **kw))


@ALL
def test_frames_come_in_time_order_with_time_and_box(name):
    got = frames(name)
    assert [f.timestep for f in got] == list(df.TINY_STEPS)  # not the file-name (lexicographic) order
    assert [f.time_s for f in got] == pytest.approx([(s - 9000) * 3e-6 for s in df.TINY_STEPS])
    for frame in got:
        assert frame.box is not None
        assert frame.box.lo == pytest.approx(df.TINY_BOX_LO)
        assert frame.box.hi == pytest.approx(df.TINY_BOX_HI)


@ALL
def test_data_holds_the_asked_columns_in_the_asked_order(name):
    for frame in frames(name, columns=("radius", "z", "id")):
        assert list(frame.data.columns) == ["radius", "z", "id"]
        assert len(frame.data) == df.TINY_N_ATOMS
        assert frame.data["id"].dtype == np.int64
        assert frame.data["z"].dtype == np.float64
        assert sorted(frame.data["id"]) == list(range(1, df.TINY_N_ATOMS + 1))


@ALL
def test_no_columns_means_every_column(name):
    frame = frames(name, columns=None)[0]
    assert set(df.TINY_COLUMNS) <= set(frame.data.columns)


@ALL
def test_every_format_gives_the_same_numbers(name):
    reference = frames("text-per-frame", columns=("id", "x", "y", "z", "vx", "radius", "mass"))
    got = frames(name, columns=("id", "x", "y", "z", "vx", "radius", "mass"))
    for ref, frame in zip(reference, got, strict=True):
        a = ref.data.sort_values("id").to_numpy()
        b = frame.data.sort_values("id").to_numpy()
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-12)  # text keeps 6 significant digits


@ALL
def test_without_timestep_time_is_unknown(name):
    assert all(f.time_s is None for f in iter_frames(df.DUMPS[name], ["x"]))


@ALL
def test_every_nth_frame(name):
    assert [f.timestep for f in frames(name, every=2)] == [9000, 10000]


@ALL
def test_a_missing_column_names_it_and_the_dump_keyword(name):
    with pytest.raises(ReadError, match=r"column 'fx' is not in dump .*add the keyword `fx` to the deck's "
                                        r"`dump custom` line"):
        frames(name, columns=("x", "fx"))


def _copy(pattern: str, dest: Path) -> list[Path]:
    out = []
    for path in sorted(Path(pattern).parent.glob(Path(pattern).name)):
        shutil.copy(path, dest / path.name)
        out.append(dest / path.name)
    for box in Path(pattern).parent.glob("*.vtr"):
        shutil.copy(box, dest / box.name)
    return out


def _truncate(path: Path, keep_fraction: float, last_frame_only: bool = False) -> None:
    """Cut ``path`` as a killed run would: keep ``keep_fraction`` of it (of its last frame, if asked)."""
    gz = path.name.endswith(".gz")
    text = gzip.decompress(path.read_bytes()) if gz else path.read_bytes()
    start = text.rfind(b"ITEM: TIMESTEP") if last_frame_only else 0
    text = text[: start + int((len(text) - start) * keep_fraction)]
    if gz:
        path.write_bytes(gzip.compress(text)[:-8])  # the gzip stream is cut short too: no trailer
    else:
        path.write_bytes(text)


def _last_file(files: list[Path]) -> Path:
    return max(files, key=lambda p: int("".join(c for c in p.name.split(".")[1] if c.isdigit()) or 0))


@ALL
@pytest.mark.parametrize("keep", [0.97, 0.5, 0.02])
def test_a_truncated_last_frame_is_skipped_with_a_warning(name, keep, tmp_path):
    files = _copy(df.DUMPS[name], tmp_path)
    target = files[0] if len(files) == 1 else _last_file(files)
    _truncate(target, keep, last_frame_only=len(files) == 1)
    pattern = str(tmp_path / Path(df.DUMPS[name]).name)
    with pytest.warns(TruncatedFrameWarning, match=r"the last frame \(step 10500\) of .* is cut short"):
        got = [f.timestep for f in iter_frames(pattern, ["x", "z"])]
    assert got == [9000, 9500, 10000]


@pytest.mark.parametrize("name", ["text-per-frame", "text-per-frame-gz", "vtu-per-frame"])
def test_a_truncated_frame_before_the_last_is_an_error(name, tmp_path):
    files = _copy(df.DUMPS[name], tmp_path)
    middle = [p for p in files if ".9500." in p.name][0]
    _truncate(middle, 0.5)
    with pytest.raises(ReadError, match=r"frame at step 9500 of .* is cut short but later frames exist"):
        list(iter_frames(str(tmp_path / Path(df.DUMPS[name]).name), ["x"]))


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


def test_plain_and_gzip_files_can_be_mixed_in_one_call(tmp_path):
    files = _copy(df.TEXT_PER_FRAME, tmp_path)
    for path in files[:2]:
        with open(path, "rb") as src, gzip.open(str(path) + ".gz", "wb") as dst:
            shutil.copyfileobj(src, dst)
        path.unlink()
    got = [f.timestep for f in iter_frames(str(tmp_path / "dump.*"), ["x"])]
    assert got == list(df.TINY_STEPS)


def test_a_folder_reads_every_dump_in_it(tmp_path):
    _copy(df.TEXT_PER_FRAME, tmp_path)
    assert [f.timestep for f in iter_frames(tmp_path, ["x"])] == list(df.TINY_STEPS)


def test_no_matching_file_is_an_error(tmp_path):
    with pytest.raises(ReadError, match=r"no dump file matches .*dump\.\*\.txt'; check the pattern"):
        list(iter_frames(str(tmp_path / "dump.*.txt")))
    with pytest.raises(ReadError, match=r"dump file .*nothing.txt does not exist"):
        list(iter_frames(tmp_path / "nothing.txt"))


def test_an_unknown_suffix_is_an_error(tmp_path):
    path = tmp_path / "frames.xyz"
    path.write_text("3\n")
    with pytest.raises(ReadError, match=r"frames.xyz has a suffix no reader knows; known suffixes are .*\.vtu"):
        list(iter_frames(path))


def test_a_file_that_is_not_a_dump_is_an_error(tmp_path):
    path = tmp_path / "log.txt"
    path.write_text("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\nrun 100\n")
    with pytest.raises(ReadError, match=r"holds no frame \(no 'ITEM: TIMESTEP' line\)"):
        list(iter_frames(path))


def test_every_must_be_positive():
    with pytest.raises(ReadError, match=r"every = 0 is not allowed; it must be a whole number >= 1"):
        list(iter_frames(df.TEXT_ONE_FILE, every=0))


def test_a_legacy_vtk_name_is_refused_with_advice(tmp_path):
    path = tmp_path / "dump.100.vtk"
    path.write_text("# vtk DataFile Version 2.0\n")
    with pytest.raises(ReadError, match=r"suffix no reader knows"):
        list(iter_frames(path))


def test_no_warning_on_complete_dumps():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for pattern in df.DUMPS.values():
            list(iter_frames(pattern, ["x"]))


@pytest.mark.parametrize("name", ["text-one-file", "text-one-file-gz", "text-per-frame", "vtu-per-frame-gz"])
def test_random_access_to_one_indexed_frame(name):
    from postprocess.readers import format_for

    refs = index_frames(df.DUMPS[name])
    third = refs[2]
    frame = format_for(third.path).load().read_frame(third, ["id", "x"])
    expected = frames(name, columns=("id", "x"))[2]
    assert frame.timestep == expected.timestep == 10000
    np.testing.assert_array_equal(frame.data.to_numpy(), expected.data.to_numpy())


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
    columns = ["id", "type", "x", "z", "radius"]
    reference = list(iter_frames(df.TEXT_ONE_FILE, columns))
    got = list(iter_frames(path, columns))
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


def test_frame_data_can_be_changed_in_place():
    frame = frames("text-per-frame")[0]
    frame.data.loc[0, "x"] = 1.0
    frame.data["z"] -= 0.001
    assert frame.data.loc[0, "x"] == 1.0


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
def reader_without_isal(monkeypatch):
    """The text reader as it is where python-isal is not installed: inflating with zlib."""
    import importlib
    import sys

    from postprocess.readers import lammps_text

    monkeypatch.setitem(sys.modules, "isal", None)  # import isal now raises ImportError
    importlib.reload(lammps_text)
    yield lammps_text
    monkeypatch.undo()
    importlib.reload(lammps_text)


@pytest.mark.parametrize("keep", [1.0, 0.5])
def test_gzip_dumps_are_read_with_zlib_where_isal_is_missing(reader_without_isal, keep, tmp_path):
    import zlib

    assert reader_without_isal._zlib is zlib
    files = _copy(df.TEXT_ONE_FILE_GZ, tmp_path)
    if keep < 1:
        _truncate(files[0], keep, last_frame_only=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = [f.timestep for f in iter_frames(files[0], ["x"])]
    assert got == (list(df.TINY_STEPS) if keep == 1 else [9000, 9500, 10000])
    assert any(issubclass(w.category, TruncatedFrameWarning) for w in caught) == (keep < 1)
