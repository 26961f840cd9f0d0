"""Dump readers: one module per format, registered explicitly, behind one entry point.

Each format module provides four functions and is registered here with one line::

    first_timestep(path) -> int                     # cheap: orders the files
    iter_file(path, columns, select) -> Iterator[(FrameRef, Frame | None)]   # one pass over a file
    index_frames(path) -> list[FrameRef]            # where each frame is (byte offsets)
    read_frame(ref, columns) -> Frame               # random access to one indexed frame

:func:`iter_frames` orders the files by their first time step and reads each in one pass, so a
gzip file is decompressed once and memory holds about one frame whatever the size of the dumps.

A frame whose file ends before the frame does (a run killed while writing) is skipped with a
:class:`TruncatedFrameWarning` when it is the last frame of the sequence; anywhere else it is a
:class:`~campaign.errors.ReadError`, because data in the middle of a run is missing.
"""
from __future__ import annotations

import glob as _glob
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from types import ModuleType

import pandas as pd

from campaign.errors import ReadError


class TruncatedFrameWarning(UserWarning):
    """A frame was cut short (its file ends early) and was left out."""


@dataclass(frozen=True)
class Box:
    """The simulation box of one frame, metres; ``boundary`` holds LIGGGHTS' flags (``ff pp ff``)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    boundary: str = ""

    @property
    def lengths(self) -> tuple[float, float, float]:
        """Box edge lengths along x, y, z, metres."""
        return (self.hi[0] - self.lo[0], self.hi[1] - self.lo[1], self.hi[2] - self.lo[2])


@dataclass(frozen=True)
class FrameRef:
    """Where one frame lives: a file, and for multi-frame files the byte span of the frame.

    Offsets count bytes of the decompressed stream for ``.gz`` files. ``complete`` is False
    when the file ends inside this frame.
    """

    path: Path
    format: str
    timestep: int
    n_atoms: int
    offset: int = 0
    length: int = -1
    columns: tuple[str, ...] = ()
    box: Box | None = None
    complete: bool = True
    extra: dict = field(default_factory=dict, compare=False, hash=False)


@dataclass
class Frame:
    """One frame: time step, time since the origin (s, when known), box and the asked columns."""

    timestep: int
    time_s: float | None
    box: Box | None
    data: pd.DataFrame
    path: Path


@dataclass(frozen=True)
class FormatEntry:
    name: str
    suffixes: tuple[str, ...]
    module: str

    def load(self) -> ModuleType:
        return import_module(self.module)


_FORMATS: dict[str, FormatEntry] = {}


def register_format(name: str, suffixes: Sequence[str], module: str) -> None:
    """Register the reader module ``module`` for files ending in one of ``suffixes``.

    A trailing ``.gz`` is accepted for every format; do not list it.
    """
    _FORMATS[name] = FormatEntry(name, tuple(suffixes), module)


register_format("lammps_text", (".txt", ".dump", ".lammpstrj", ".atom"), "postprocess.readers.lammps_text")
register_format("vtu", (".vtu",), "postprocess.readers.vtu")


def format_names() -> list[str]:
    """Names of the registered formats."""
    return sorted(_FORMATS)


def format_for(path: Path, format: str | None = None) -> FormatEntry:
    """The registered format of ``path`` (by suffix, ``.gz`` ignored), or the one named ``format``."""
    if format is not None:
        try:
            return _FORMATS[format]
        except KeyError:
            raise ReadError(f"dump format {format!r} is not known; choose one of {', '.join(format_names())}") from None
    name = path.name[:-3] if path.name.endswith(".gz") else path.name
    for entry in _FORMATS.values():
        if any(name.endswith(suffix) for suffix in entry.suffixes):
            return entry
    known = ", ".join(s for e in _FORMATS.values() for s in e.suffixes)
    raise ReadError(f"dump file {path} has a suffix no reader knows; known suffixes are {known} "
                    f"(each also as .gz); rename the file or pass format= one of {', '.join(format_names())}")


def _known(candidates: Sequence[Path]) -> list[Path]:
    """The files among ``candidates`` that a registered format reads (LIGGGHTS' .vtr boxes are not dumps)."""
    files = []
    for candidate in candidates:
        try:
            format_for(candidate)
        except ReadError:
            continue
        if candidate.is_file():
            files.append(candidate)
    return files


def expand_paths(path_or_glob: str | Path | Sequence[str | Path]) -> list[Path]:
    """The files named by a path, a glob pattern, a folder (every known dump in it) or a list of these."""
    if isinstance(path_or_glob, (list, tuple)):
        found: list[Path] = []
        for item in path_or_glob:
            found.extend(expand_paths(item))
        return found
    text = str(path_or_glob)
    path = Path(text)
    if path.is_file():
        return [path]
    if path.is_dir():
        files = _known(sorted(path.iterdir()))
        if files:
            return files
        raise ReadError(f"folder {path} holds no dump file; expected names like dump.<step>.txt or .vtu")
    if any(ch in text for ch in "*?["):
        files = _known([Path(p) for p in sorted(_glob.glob(text))])
        if files:
            return files
        raise ReadError(f"no dump file matches {text!r}; check the pattern and that the run wrote dumps")
    raise ReadError(f"dump file {path} does not exist; check the path (or pass a glob like 'dumps/dump.*.txt')")


def index_frames(path_or_glob: str | Path | Sequence[str | Path], format: str | None = None) -> list[FrameRef]:
    """Every frame of the named files, in time-step order (ties keep file order)."""
    refs: list[FrameRef] = []
    for path in expand_paths(path_or_glob):
        refs.extend(format_for(path, format).load().index_frames(path))
    refs.sort(key=lambda ref: ref.timestep)  # stable: frames of one file keep their order
    return refs


def iter_frames(path_or_glob: str | Path | Sequence[str | Path], columns: Sequence[str] | None = None, *,
                timestep_s: float | None = None, time_origin_step: int = 0,
                format: str | None = None, every: int = 1) -> Iterator[Frame]:
    """Yield the frames of one or many dump files in time order, one at a time.

    Parameters
    ----------
    path_or_glob
        A file, a glob pattern (``"run/dumps/dump.*.txt"``), a folder, or a list of these.
        Plain and ``.gz`` files may be mixed.
    columns
        The columns to read (``["x", "z", "radius"]``); ``None`` reads every column of the dump.
        Only these are converted by the parser, which is what makes reading fast.
    timestep_s
        The integration time step, s. With it each frame gets
        ``time_s = (timestep - time_origin_step) * timestep_s``; without it ``time_s`` is the
        dump's own ``ITEM: TIME`` when it has one, else None.
    time_origin_step
        The time step counted as t = 0 (the run.json's ``derived.shake_start_step``).
    format
        Force a registered format instead of guessing it from the suffix.
    every
        Yield only every ``every``-th frame (counted in time order); the others are not parsed.

    Yields
    ------
    Frame
        With ``.timestep``, ``.time_s``, ``.box`` and ``.data`` (a DataFrame of ``columns``).
    """
    if every < 1:
        raise ReadError(f"every = {every} is not allowed; it must be a whole number >= 1 (1 reads every frame)")
    wanted = None if columns is None else list(columns)
    files = [(path, format_for(path, format).load()) for path in expand_paths(path_or_glob)]
    files.sort(key=lambda item: item[1].first_timestep(item[0]))  # stable: ties keep the given order
    counter = {"seen": 0}

    def select(ref: FrameRef) -> bool:
        keep = counter["seen"] % every == 0
        counter["seen"] += 1
        return keep

    cut: FrameRef | None = None
    last: FrameRef | None = None
    for path, module in files:
        empty = True
        for ref, frame in module.iter_file(path, wanted, select):
            empty = False
            if cut is not None:
                raise ReadError(f"frame at step {cut.timestep} of {cut.path} is cut short but later frames exist; "
                                f"the dump is damaged: rerun the run or delete that file")
            if not ref.complete:
                cut = ref
                continue
            if last is not None and ref.timestep < last.timestep:
                raise ReadError(f"frames are not in time order: step {ref.timestep} of {ref.path} comes after step "
                                f"{last.timestep} of {last.path}; read overlapping dump files separately")
            last = ref
            if frame is None:
                continue
            if timestep_s is not None:
                frame.time_s = (frame.timestep - time_origin_step) * timestep_s
            yield frame
        if empty:
            raise ReadError(f"dump {path} holds no frame (no 'ITEM: TIMESTEP' line); "
                            f"is it a `dump custom` text file?")
    if cut is not None:
        warnings.warn(f"the last frame (step {cut.timestep}) of {cut.path} is cut short "
                      f"(the run was probably stopped while writing); it is left out",
                      TruncatedFrameWarning, stacklevel=2)


def missing_column_error(column: str, path: Path, available: Sequence[str]) -> ReadError:
    """The error for a column the dump does not hold, naming the `dump custom` keyword that adds it."""
    if column.startswith(("c_", "f_", "v_")):
        how = (f"define the compute, fix or variable behind {column!r} in the deck and add {column} "
               f"to its `dump custom` line")
    else:
        how = (f"add the keyword `{column}` to the deck's `dump custom` line "
               f"(e.g. `dump d all custom N dump.*.txt ... {column}`) and run again")
    return ReadError(f"column {column!r} is not in dump {path} (it holds {' '.join(available)}); {how}")


__all__ = ["Box", "Frame", "FrameRef", "TruncatedFrameWarning", "expand_paths", "format_for", "format_names",
           "index_frames", "iter_frames", "missing_column_error", "register_format"]
