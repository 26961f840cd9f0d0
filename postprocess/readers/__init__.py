"""Dump readers: one module per format, registered explicitly, behind one entry point.

Each format module fills in :class:`~postprocess.readers.base.DumpReader` (``first_timestep``,
``iter_file``, ``index_frames``, ``read_frame``) and is registered below with one line, with the
bytes its files start with::

    register_format("legacy_vtk", "postprocess.readers.legacy_vtk", magic=(b"# vtk DataFile",), ...)

The format of a file is known by its content, never by its name: a text dump starts with
``ITEM: TIMESTEP``, legacy VTK with ``# vtk DataFile``, XML VTK with ``<VTKFile``, and gzip (of any of
them) by its magic bytes. A suffix is only a hint, used in messages. Content that matches no format
is a :class:`~campaign.errors.ReadError` naming the file and the first bytes seen.

:func:`iter_frames` orders the files by their first time step and reads each in one pass, so a
gzip file is decompressed once and memory holds about one frame whatever the size of the dumps.
The bounding-box files ``dump custom/vtk`` writes beside each frame, and surface meshes, are never
frames: a pattern or folder that matches them leaves them out.

A frame whose file ends before the frame does (a run killed while writing) is skipped with a
:class:`TruncatedFrameWarning` when it is the last frame of the sequence; anywhere else it is a
:class:`~campaign.errors.ReadError`, because data in the middle of a run is missing.
"""
from __future__ import annotations

import glob as _glob
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import cast

from campaign.errors import ReadError
from postprocess.readers import source
from postprocess.readers.base import (Box, DumpReader, Frame, FrameRef, NotParticlesError, TruncatedFrameWarning,
                                      missing_column_error)
from postprocess.readers.vtk_boxes import is_box_head, is_box_name


@dataclass(frozen=True)
class FormatEntry:
    """One registered format: its name, the bytes its files start with, the usual suffixes, its module."""

    name: str
    module: str
    magic: tuple[bytes, ...]
    suffixes: tuple[str, ...]
    description: str

    def load(self) -> DumpReader:
        """The reader module (imported on first use)."""
        return cast(DumpReader, import_module(self.module))


_FORMATS: dict[str, FormatEntry] = {}


def register_format(name: str, module: str, *, magic: Sequence[bytes], suffixes: Sequence[str] = (),
                    description: str = "") -> None:
    """Register the reader ``module`` for files whose content starts with one of ``magic``.

    Leading blanks, a byte-order mark and, for XML, the ``<?xml ...?>`` declaration and comments are
    skipped before comparing; gzip files are compared after inflating. ``suffixes`` are the names such
    files usually have: a hint for messages, never a condition.
    """
    _FORMATS[name] = FormatEntry(name, module, tuple(magic), tuple(suffixes), description or name)


register_format("lammps_text", "postprocess.readers.lammps_text", magic=(b"ITEM: TIMESTEP",),
                suffixes=(".txt", ".dump", ".liggghts", ".lammpstrj", ".atom"), description="text `dump custom`")
register_format("legacy_vtk", "postprocess.readers.legacy_vtk", magic=(b"# vtk DataFile",), suffixes=(".vtk",),
                description="legacy VTK of `dump custom/vtk`")
register_format("xml_vtk", "postprocess.readers.xml_vtk", magic=(b"<VTKFile",), suffixes=(".vtu", ".vtp"),
                description="XML VTK of `dump custom/vtk`")


def format_names() -> list[str]:
    """Names of the registered formats."""
    return sorted(_FORMATS)


def _content_start(head: bytes) -> bytes:
    """``head`` without a byte-order mark, leading blanks, an XML declaration and XML comments."""
    text = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    while text.startswith((b"<?", b"<!--")):
        close = b"?>" if text.startswith(b"<?") else b"-->"
        end = text.find(close)
        if end < 0:
            break
        text = text[end + len(close):].lstrip()
    return text


def _match(head: bytes) -> FormatEntry | None:
    """The format whose magic ``head`` starts with; a file shorter than the magic (cut short while its
    first line was written) goes to the format it is the start of."""
    start = _content_start(head)
    for entry in _FORMATS.values():
        if any(start.startswith(magic) for magic in entry.magic):
            return entry
    if start and len(start) == len(head.strip()):
        for entry in _FORMATS.values():
            if any(magic.startswith(start) for magic in entry.magic):
                return entry
    return None


def _unknown_content(path: Path, head: bytes) -> ReadError:
    if not head:
        return ReadError(f"dump file {path} is empty; rerun the run that writes it, or leave it out")
    gz = " (after inflating the gzip file)" if source.is_gzip(path) else ""
    name = path.name[:-3] if path.name.endswith(".gz") else path.name
    hint = next((f"; its name says {e.description}, but the content does not" for e in _FORMATS.values()
                 if any(name.endswith(s) for s in e.suffixes)), "")
    entries = list(_FORMATS.values())
    starts = ", ".join(f"{e.description} with {e.magic[0].decode()!r}" for e in entries[1:])
    return ReadError(f"dump file {path} is in no format this tool reads: it starts with {head[:48]!r}{gz}{hint}; "
                     f"a {entries[0].description} starts with {entries[0].magic[0].decode()!r}, {starts}, "
                     f"plain or gzip-compressed")


def format_for(path: Path, format: str | None = None) -> FormatEntry:
    """The registered format of ``path``, known by its content; or the one named ``format``."""
    if format is not None:
        try:
            return _FORMATS[format]
        except KeyError:
            raise ReadError(f"dump format {format!r} is not known; choose one of {', '.join(format_names())}") from None
    head = source.head(Path(path), 512)
    entry = _match(head)
    if entry is None:
        raise _unknown_content(Path(path), head)
    return entry


def _is_dump(path: Path) -> bool:
    """Whether ``path`` holds a known format and is not a bounding box (for folders)."""
    try:
        head = source.head(path, 512)
    except (ReadError, OSError):
        return False
    return _match(head) is not None and not is_box_head(head)


def _expand(path_or_glob: str | Path | Sequence[str | Path]) -> list[tuple[Path, bool]]:
    """The files named, each with whether it was named on its own (not matched by a pattern or a folder)."""
    if isinstance(path_or_glob, (list, tuple)):
        found: list[tuple[Path, bool]] = []
        for item in path_or_glob:
            found.extend(_expand(item))
        return found
    text = str(path_or_glob)
    path = Path(text)
    if path.is_file():
        return [(path, True)]
    if path.is_dir():
        files = [p for p in sorted(path.iterdir()) if p.is_file() and not is_box_name(p) and _is_dump(p)]
        if files:
            return [(p, False) for p in files]
        raise ReadError(f"folder {path} holds no dump file (text `dump custom`, or `dump custom/vtk` .vtk or .vtu, "
                        f"plain or gzip); check the folder")
    if any(ch in text for ch in "*?["):
        matched = [Path(p) for p in sorted(_glob.glob(text))]
        files = [p for p in matched if p.is_file() and not is_box_name(p)]
        if files:
            return [(p, False) for p in files]
        what = "only bounding-box files match" if matched else "no dump file matches"
        raise ReadError(f"{what} {text!r}; check the pattern and that the run wrote dumps")
    raise ReadError(f"dump file {path} does not exist; check the path (or pass a glob like 'post/dump*.liggghts')")


def expand_paths(path_or_glob: str | Path | Sequence[str | Path]) -> list[Path]:
    """The files named by a path, a glob pattern, a folder (every dump in it) or a list of these.

    Bounding-box companions (``*_boundingBox_*``) that a pattern or folder matches are left out.
    """
    return [path for path, _ in _expand(path_or_glob)]


def index_frames(path_or_glob: str | Path | Sequence[str | Path], format: str | None = None) -> list[FrameRef]:
    """Every frame of the named files, in time-step order (ties keep file order)."""
    refs: list[FrameRef] = []
    for path, named in _expand(path_or_glob):
        try:
            refs.extend(format_for(path, format).load().index_frames(path))
        except NotParticlesError:
            if named:
                raise
    refs.sort(key=lambda ref: ref.timestep)  # stable: frames of one file keep their order
    return refs


def _cut_error(cut: FrameRef) -> ReadError:
    counts = ""
    if "atom_lines" in cut.extra:
        counts = f" (it says NUMBER OF ATOMS {cut.n_atoms} and holds {cut.extra['atom_lines']} atom lines)"
    return ReadError(f"frame at step {cut.timestep} of {cut.path} is cut short but later frames exist{counts}; "
                     f"the dump is damaged: rerun the run or delete that file")


def iter_frames(path_or_glob: str | Path | Sequence[str | Path], columns: Sequence[str] | None = None, *,
                timestep_s: float | None = None, time_origin_step: int = 0,
                format: str | None = None, every: int = 1) -> Iterator[Frame]:
    """Yield the frames of one or many dump files in time order, one at a time.

    Parameters
    ----------
    path_or_glob
        A file, a glob pattern (``"post/dump*.liggghts"``, ``"post/packing_*.vtk"``), a folder, or a list
        of these. Formats, plain and gzip files may be mixed; bounding boxes and meshes that a pattern
        or folder matches are left out.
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
        Force a registered format instead of knowing it from the content.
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
    files = [(path, named, format_for(path, format).load()) for path, named in _expand(path_or_glob)]
    files.sort(key=lambda item: item[2].first_timestep(item[0]))  # stable: ties keep the given order
    counter = {"seen": 0}

    def select(ref: FrameRef) -> bool:
        keep = counter["seen"] % every == 0
        counter["seen"] += 1
        return keep

    cut: FrameRef | None = None
    last: FrameRef | None = None
    read_any = False
    try:
        for index, (path, named, module) in enumerate(files):
            if index + 1 < len(files):
                source.prepare(files[index + 1][0])  # inflated while this file is parsed
            empty = True
            try:
                for ref, frame in module.iter_file(path, wanted, select):
                    empty = False
                    if cut is not None:
                        raise _cut_error(cut)
                    if not ref.complete:
                        cut = ref
                        continue
                    if last is not None and ref.timestep < last.timestep:
                        raise ReadError(f"frames are not in time order: step {ref.timestep} of {ref.path} comes "
                                        f"after step {last.timestep} of {last.path}; read overlapping dump files "
                                        f"separately")
                    if last is not None and ref.timestep == last.timestep and ref.path != last.path:
                        raise ReadError(f"step {ref.timestep} is in two files, {last.path} and {ref.path}: two dumps "
                                        f"of the same frames (a plain and a gzip copy, or two dump lines) are read "
                                        f"as one; name one series, e.g. post/name_*.vtk")
                    last = ref
                    if frame is None:
                        continue
                    if timestep_s is not None:
                        frame.time_s = (frame.timestep - time_origin_step) * timestep_s
                    yield frame
            except NotParticlesError:
                if named:
                    raise
                continue
            read_any = True
            if empty:
                raise ReadError(f"dump {path} holds no frame (no 'ITEM: TIMESTEP' line); "
                                f"is it a `dump custom` text file?")
    finally:
        for path, _, _ in files:
            source.forget(path)
    if not read_any and files:
        raise ReadError(f"no file of {path_or_glob!s} holds grains: they are bounding boxes or surface meshes "
                        f"(dump mesh/...); name the files of the `dump custom` or `dump custom/vtk` line")
    if cut is not None:
        warnings.warn(f"the last frame (step {cut.timestep}) of {cut.path} is cut short "
                      f"(the run was probably stopped while writing); it is left out",
                      TruncatedFrameWarning, stacklevel=2)


__all__ = ["Box", "DumpReader", "Frame", "FrameRef", "NotParticlesError", "TruncatedFrameWarning", "expand_paths",
           "format_for", "format_names", "index_frames", "iter_frames", "missing_column_error", "register_format"]
