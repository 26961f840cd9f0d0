"""No traceback from any reader on any input (issue 12): damaged copies of real dumps either read or raise
ReadError, never another exception.

The inputs are real files of tests/data mutated as files get damaged: cut short, bytes flipped, lines
dropped, duplicated or swapped, numbers replaced by garbage, a garbage first line, random bytes put
in; then optionally gzip-compressed, and the gzip stream optionally cut or flipped too. The examples
are derandomized (the same inputs every run, so CI never fails by chance) and few enough to take a
few seconds; the deadline is off because the machine is shared. A longer random search:
``CAMPAIGN_FUZZ_EXAMPLES=3000 .venv/bin/python -m pytest tests/test_reader_fuzz.py``.
"""
from __future__ import annotations

import gzip
import os
import tempfile
import warnings
from pathlib import Path
from unittest import mock

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from campaign.errors import ReadError
from postprocess.dumps import TruncatedFrameWarning, index_frames, iter_frames
from postprocess.readers import format_for, source
import datafiles as df

#: Real files to damage: (name to write them under, their bytes). Two text frames, so that a damaged
#: count or header can sit in the middle of a file.
SEEDS = {
    "text": ("dump.9000.txt", (df.TINY / "dump.9000.txt").read_bytes() + (df.TINY / "dump.9500.txt").read_bytes()),
    "legacy-ascii": ("dump.9000.vtk", (df.TINY / "legacy" / "dump.9000.vtk").read_bytes()),
    "legacy-binary": ("dump.9000.vtk", (df.TINY / "binary" / "dump.9000.vtk").read_bytes()),
    "vtu": ("dump.9000.vtu", (df.TINY / "dump.9000.vtu").read_bytes()),
}
GARBAGE = st.binary(min_size=1, max_size=40) | st.sampled_from(
    [b"nan", b"-inf", b"1e999", b"99999999999999999999", b"-1", b"ITEM: TIMESTEP", b"ITEM: ATOMS", b"POINTS",
     b"FIELD FieldData 9", b"POINT_DATA 7", b"double", b"\x00\xff", b"  ", b"\t", b"\n\n", b"# vtk DataFile",
     b"<VTKFile", b"</DataArray>", b"ITEM: NUMBER OF ATOMS\n300", b"\x1f\x8b"])


def _lines(data: bytearray) -> list[bytes]:
    return bytes(data).split(b"\n")


@st.composite
def damaged(draw: st.DrawFn, seed: bytes) -> bytes:
    """``seed`` with one to four kinds of damage, then maybe gzip-compressed (and that damaged too).

    Half the time the damage spares the first lines, so that it reaches the data behind the header.
    """
    data = bytearray(seed)
    spared_lines = draw(st.sampled_from([0, 6]))
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["cut", "flip", "drop", "duplicate", "swap", "number", "first line", "insert"]))
        lines = _lines(data)
        first = min(len(data), sum(len(line) + 1 for line in lines[:spared_lines]))
        size = max(len(data), first + 1)
        if kind == "cut":
            del data[draw(st.integers(first, size)):]
        elif kind == "flip":
            for _ in range(draw(st.integers(1, 8))):
                at = draw(st.integers(first, size - 1))
                if at < len(data):
                    data[at] = draw(st.integers(0, 255))
        elif kind in ("drop", "duplicate", "swap", "number"):
            low = min(spared_lines, len(lines) - 1)
            at = draw(st.integers(low, len(lines) - 1))
            if kind == "drop":
                del lines[at]
            elif kind == "duplicate":
                lines[at:at] = [lines[at]] * draw(st.integers(1, 20))
            elif kind == "swap":
                other = draw(st.integers(low, len(lines) - 1))
                lines[at], lines[other] = lines[other], lines[at]
            else:
                words = lines[at].split(b" ")
                words[draw(st.integers(0, len(words) - 1))] = draw(GARBAGE)
                lines[at] = b" ".join(words)
            data = bytearray(b"\n".join(lines))
        elif kind == "first line" and not spared_lines:
            data[:data.find(b"\n") + 1] = draw(GARBAGE) + b"\n"
        else:
            at = draw(st.integers(first, size))
            data[at:at] = draw(GARBAGE)
    out = bytes(data)
    if draw(st.booleans()):
        out = gzip.compress(out, mtime=0)
        damage = draw(st.sampled_from(["none", "cut", "flip"]))
        if damage == "cut":
            out = out[:draw(st.integers(2, len(out)))]
        elif damage == "flip":
            at = draw(st.integers(10, len(out) - 1))
            out = out[:at] + bytes([draw(st.integers(0, 255))]) + out[at + 1:]
    return out


def read_everything(path: Path) -> None:
    """Everything a user can ask of a file: sniff, all frames, asked columns, every 2nd, index, random access."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedFrameWarning)
        for call in (lambda: format_for(path), lambda: list(iter_frames(path)),
                     lambda: list(iter_frames(path, ["id", "x", "z", "radius"], timestep_s=3e-6)),
                     lambda: list(iter_frames(path, ["x"], every=2)), lambda: index_frames(path)):
            try:
                call()
            except ReadError:
                pass
        try:
            refs = index_frames(path)
        except ReadError:
            return
        for ref in refs:
            try:
                format_for(path).load().read_frame(ref, None)
            except ReadError:
                pass


FUZZ = settings(max_examples=int(os.environ.get("CAMPAIGN_FUZZ_EXAMPLES", "60")), deadline=None,
                derandomize="CAMPAIGN_FUZZ_EXAMPLES" not in os.environ, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _check(name: str, data: bytes, streamed: bool = False) -> None:
    file_name, _ = SEEDS[name]
    with tempfile.TemporaryDirectory() as tmp, mock.patch.object(source, "WHOLE_BYTES", -1 if streamed else
                                                                 source.WHOLE_BYTES):
        path = Path(tmp) / file_name
        path.write_bytes(data)
        read_everything(path)  # any exception but ReadError fails the test, with the input shown


@FUZZ
@given(data=damaged(SEEDS["text"][1]), streamed=st.booleans())
def test_damaged_text_dumps_read_or_raise_read_error(data, streamed):
    _check("text", data, streamed)  # a gzip file read whole, or in pieces as a large one is


@FUZZ
@given(data=damaged(SEEDS["legacy-ascii"][1]))
def test_damaged_legacy_ascii_dumps_read_or_raise_read_error(data):
    _check("legacy-ascii", data)


@FUZZ
@given(data=damaged(SEEDS["legacy-binary"][1]))
def test_damaged_legacy_binary_dumps_read_or_raise_read_error(data):
    _check("legacy-binary", data)


@settings(FUZZ, max_examples=25)
@given(data=damaged(SEEDS["vtu"][1]))
def test_damaged_vtu_dumps_read_or_raise_read_error(data):
    _check("vtu", data)


def test_the_fuzz_inputs_are_real_dumps_that_read():
    for name, (file_name, data) in SEEDS.items():
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / file_name
            path.write_bytes(data)
            frames = list(iter_frames(path, ["id", "x"]))
            assert frames and all(len(f.data) == df.TINY_N_ATOMS for f in frames), name
