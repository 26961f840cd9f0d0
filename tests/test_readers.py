"""The one contract every dump reader passes, over plain and gzip copies of real tiny dumps.

Every registered reader (``postprocess.readers.format_names()``) has a plain and a gzip entry in
``datafiles.DUMPS``: the same four frames of one LIGGGHTS run, written as text (three names), XML VTK
and legacy VTK (ASCII and BINARY). Each test below runs over every entry.
"""
from __future__ import annotations

import gzip
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from campaign.errors import ReadError
from postprocess.dumps import TruncatedFrameWarning, index_frames, iter_frames
from postprocess.readers import DumpReader, format_for, format_names
import datafiles as df

ALL = pytest.mark.parametrize("name", sorted(df.DUMPS))


def frames(name: str, columns=("id", "x", "z", "radius"), **kw):
    return list(iter_frames(df.DUMPS[name], list(columns) if columns else None, timestep_s=df.TINY_TIMESTEP_S,
                            time_origin_step=df.TINY_SHAKE_START_STEP, **kw))


def test_every_registered_reader_has_plain_and_gzip_contract_data():
    for fmt in format_names():
        entries = [name for name, f in df.DUMP_FORMATS.items() if f == fmt]
        assert any(not n.endswith("-gz") for n in entries), fmt
        assert any(n.endswith("-gz") for n in entries), fmt
    assert set(df.DUMP_FORMATS.values()) == set(format_names())


@pytest.mark.parametrize("fmt", format_names())
def test_every_registered_reader_fills_in_the_reader_protocol(fmt):
    from postprocess.readers import _FORMATS

    module = _FORMATS[fmt].load()
    assert isinstance(module, DumpReader)
    assert module.FORMAT == fmt


@ALL
def test_the_format_is_known_from_the_content(name):
    first = sorted(Path(df.DUMPS[name]).parent.glob(Path(df.DUMPS[name]).name))[0]
    assert format_for(first).name == df.DUMP_FORMATS[name]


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
def test_no_columns_means_the_same_columns_in_every_format(name):
    for frame in frames(name, columns=None):
        assert sorted(frame.data.columns) == sorted(df.TINY_COLUMNS)


@ALL
def test_every_format_gives_the_same_frames_and_numbers(name):
    reference = frames("text-per-frame", columns=df.TINY_COLUMNS)
    got = frames(name, columns=df.TINY_COLUMNS)
    for ref, frame in zip(reference, got, strict=True):
        assert frame.timestep == ref.timestep
        a = ref.data.sort_values("id").to_numpy()
        b = frame.data.sort_values("id").to_numpy()
        # text keeps 6 significant digits (%g); legacy ASCII VTK prints float32 points with 6 digits too,
        # so a value rounded twice (double -> float32 -> 6 digits) may differ by one unit of the 6th digit
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-12)


@ALL
def test_without_timestep_time_is_unknown(name):
    assert all(f.time_s is None for f in iter_frames(df.DUMPS[name], ["x"]))


@ALL
def test_every_nth_frame(name):
    assert [f.timestep for f in frames(name, every=2)] == [9000, 10000]
    assert [f.timestep for f in frames(name, every=3)] == [9000, 10500]


@ALL
def test_a_missing_column_names_it_and_the_dump_keyword(name):
    with pytest.raises(ReadError, match=r"column 'fx' is not in dump .*add the keyword `fx` to the deck's "
                                        r"`dump custom` line"):
        frames(name, columns=("x", "fx"))


@ALL
def test_the_index_lists_every_frame(name):
    refs = index_frames(df.DUMPS[name])
    assert [r.timestep for r in refs] == list(df.TINY_STEPS)
    assert all(r.complete and r.format == df.DUMP_FORMATS[name] for r in refs)


@ALL
def test_random_access_to_one_indexed_frame(name):
    refs = index_frames(df.DUMPS[name])
    third = refs[2]
    frame = format_for(third.path).load().read_frame(third, ["id", "x"])
    expected = frames(name, columns=("id", "x"))[2]
    assert frame.timestep == expected.timestep == 10000
    np.testing.assert_array_equal(frame.data.to_numpy(), expected.data.to_numpy())


@ALL
def test_no_warning_on_complete_dumps(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        list(iter_frames(df.DUMPS[name], ["x"]))


@ALL
def test_frame_data_can_be_changed_in_place(name):
    frame = frames(name)[0]
    frame.data.loc[0, "x"] = 1.0
    frame.data["z"] -= 0.001
    assert frame.data.loc[0, "x"] == 1.0


def copy_dumps(pattern: str, dest: Path) -> list[Path]:
    """Copy the files of ``pattern`` and every bounding box beside them into ``dest``; the copied frames."""
    source = Path(pattern).parent
    out = []
    for path in sorted(source.glob(Path(pattern).name)):
        shutil.copy(path, dest / path.name)
        out.append(dest / path.name)
    for box in source.glob("*boundingBox*"):
        shutil.copy(box, dest / box.name)
    return [p for p in out if "boundingBox" not in p.name]


def truncate(path: Path, keep_fraction: float, last_frame_only: bool = False) -> None:
    """Cut ``path`` as a killed run would: keep ``keep_fraction`` of it (of its last frame, if asked)."""
    gz = path.read_bytes()[:2] == b"\x1f\x8b"
    text = gzip.decompress(path.read_bytes()) if gz else path.read_bytes()
    start = text.rfind(b"ITEM: TIMESTEP") if last_frame_only else 0
    text = text[: start + int((len(text) - start) * keep_fraction)]
    if gz:
        path.write_bytes(gzip.compress(text)[:-8])  # the gzip stream is cut short too: no trailer
    else:
        path.write_bytes(text)


def step_of(path: Path) -> int:
    return int(re.findall(r"\d+", path.name.removesuffix(".gz"))[-1])


@ALL
@pytest.mark.parametrize("keep", [0.97, 0.5, 0.02])
def test_a_truncated_last_frame_is_skipped_with_a_warning(name, keep, tmp_path):
    files = copy_dumps(df.DUMPS[name], tmp_path)
    target = files[0] if len(files) == 1 else max(files, key=step_of)
    truncate(target, keep, last_frame_only=len(files) == 1)
    pattern = str(tmp_path / Path(df.DUMPS[name]).name)
    with pytest.warns(TruncatedFrameWarning, match=r"the last frame \(step 10500\) of .* is cut short"):
        got = [f.timestep for f in iter_frames(pattern, ["x", "z"])]
    assert got == [9000, 9500, 10000]


@pytest.mark.parametrize("name", sorted(df.PER_FRAME_DUMPS))
def test_a_truncated_frame_before_the_last_is_an_error(name, tmp_path):
    files = copy_dumps(df.DUMPS[name], tmp_path)
    middle = [p for p in files if step_of(p) == 9500][0]
    truncate(middle, 0.5)
    with pytest.raises(ReadError, match=r"frame at step 9500 of .* is cut short but later frames exist"):
        list(iter_frames(str(tmp_path / Path(df.DUMPS[name]).name), ["x"]))


def test_plain_and_gzip_files_and_formats_can_be_mixed_in_one_call(tmp_path):
    texts = {step_of(p): p for p in copy_dumps(df.TEXT_PER_FRAME, tmp_path)}
    for step in (9000, 9500):
        with open(texts[step], "rb") as src, gzip.open(str(texts[step]) + ".gz", "wb") as dst:
            shutil.copyfileobj(src, dst)
        texts[step].unlink()
    texts[10500].unlink()
    for path in copy_dumps(df.LEGACY_BINARY, tmp_path):  # with their boxes, which dump.* matches too
        if step_of(path) != 10500:
            path.unlink()
    got = list(iter_frames(str(tmp_path / "dump.*"), ["x"]))
    assert [f.timestep for f in got] == list(df.TINY_STEPS)
    assert [f.path.name for f in got] == ["dump.9000.txt.gz", "dump.9500.txt.gz", "dump.10000.txt", "dump.10500.vtk"]


@pytest.fixture
def streamed(monkeypatch):
    """gzip text dumps read as a large one is: in small pieces (frame marks fall across pieces), not whole."""
    from postprocess.readers import source

    monkeypatch.setattr(source, "WHOLE_BYTES", 0)
    monkeypatch.setattr(source, "INFLATE_BYTES", 997)


@pytest.mark.parametrize("name", sorted(n for n in df.TEXT_DUMPS if n.endswith("-gz")))
@pytest.mark.parametrize("keep", [1.0, 0.97, 0.5])
def test_gzip_text_read_in_pieces_gives_the_same_frames(streamed, name, keep, tmp_path):
    reference = frames(name, columns=df.TINY_COLUMNS)
    files = copy_dumps(df.DUMPS[name], tmp_path)
    if keep < 1:
        truncate(max(files, key=step_of) if len(files) > 1 else files[0], keep, last_frame_only=len(files) == 1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = list(iter_frames(str(tmp_path / Path(df.DUMPS[name]).name), list(df.TINY_COLUMNS),
                               timestep_s=df.TINY_TIMESTEP_S, time_origin_step=df.TINY_SHAKE_START_STEP))
    assert any(issubclass(w.category, TruncatedFrameWarning) for w in caught) == (keep < 1)
    assert [f.timestep for f in got] == list(df.TINY_STEPS[:4 if keep == 1 else 3])
    for ours, ref in zip(got, reference):
        np.testing.assert_array_equal(ours.data.to_numpy(), ref.data.to_numpy())
    assert [(r.offset, r.length) for r in index_frames(df.DUMPS[name])] == [
        (r.offset, r.length) for r in index_frames(df.DUMPS[name].replace(".gz", ""))]


def test_no_inflating_thread_outlives_the_reading(tmp_path):
    import threading
    import time

    def inflaters() -> list[threading.Thread]:
        return [t for t in threading.enumerate() if t.name.startswith("inflate ")]

    assert [f.timestep for f in iter_frames(df.TEXT_PER_FRAME_GZ, ["x"])] == list(df.TINY_STEPS)
    for _ in iter_frames(df.LEGACY_BINARY_GZ, ["x"]):
        break  # stopped after the first frame: the next file was being inflated
    deadline = time.monotonic() + 5
    while inflaters() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not inflaters()
