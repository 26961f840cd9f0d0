"""A run's frames for ParaView and its h(x, t) in Parquet.

* :func:`write_pvd_series`: every frame of the run's dumps (read through
  :func:`postprocess.dumps.iter_frames`, any registered format) as a ``.vtu`` of points (one vertex
  cell per grain, with ``radius``, ``type``, ``id``, the velocity vector and ``speed``), written with
  meshio, and a ``.pvd`` collection that lists them with their real times (s since shaking began),
  so ParaView opens the time series directly.
* :func:`write_profiles_parquet`: ``profiles.csv`` (``t_s, x_m, h_m``) as Parquet, with polars.

Files go where :class:`campaign.layout.ResultPaths` says, each written atomically; a series whose
``.pvd`` records the dumps it was made from (their names, sizes and times, in a comment), still the same,
and whose every ``.vtu`` is there, is not written again.
"""
from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np
import polars as pl

from campaign import atomic
from campaign.layout import ResultPaths, RunPaths
from postprocess.dumps import TruncatedFrameWarning, iter_frames

COLUMNS = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius"]


@dataclass(frozen=True)
class SeriesFrame:
    """One frame of a written series: time step, time (s) and its ``.vtu``."""

    timestep: int
    time_s: float
    path: Path


def _write_vtu(path: Path, data) -> None:
    points = data[["x", "y", "z"]].to_numpy(dtype=float)
    velocity = data[["vx", "vy", "vz"]].to_numpy(dtype=float)
    mesh = meshio.Mesh(points, [("vertex", np.arange(len(points)).reshape(-1, 1))],
                       point_data={"radius": data["radius"].to_numpy(dtype=float),
                                   "type": data["type"].to_numpy(dtype=np.int32),
                                   "id": data["id"].to_numpy(dtype=np.int64),
                                   "velocity": velocity, "speed": np.linalg.norm(velocity, axis=1)})
    atomic.write_with(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu", binary=True))


#: bump when the series written changes, so that every series is written again
SERIES_VERSION = 2


def dumps_fingerprint(dumps: list[Path]) -> str:
    """What a series is made from: the dumps' names, sizes and modification times, the columns and the version."""
    items = [[p.name, p.stat().st_size, p.stat().st_mtime_ns] for p in dumps]
    payload = json.dumps({"dumps": items, "columns": COLUMNS, "version": SERIES_VERSION}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def _made_from(pvd: Path) -> str | None:
    """The fingerprint a ``.pvd`` written here records (None for another file, or one that cannot be read)."""
    try:
        head = pvd.read_text(encoding="utf-8")[:400]
    except (OSError, UnicodeDecodeError):
        return None
    marker = "<!-- made from dumps "
    start = head.find(marker)
    return head[start + len(marker): start + len(marker) + 64] if start >= 0 else None


def pvd_text(frames: list[SeriesFrame], relative_to: Path, made_from: str = "") -> str:
    """The ``.pvd`` collection of ``frames`` (file names relative to the ``.pvd``'s folder), recording in a comment
    the fingerprint of the dumps it was ``made_from``."""
    lines = ['<?xml version="1.0"?>'] + ([f"<!-- made from dumps {made_from} -->"] if made_from else []) + \
        ['<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    for frame in frames:
        name = os.path.relpath(frame.path, relative_to)
        lines.append(f'    <DataSet timestep="{frame.time_s:.9g}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


def read_pvd(path: Path) -> list[tuple[float, Path]]:
    """(time, file) of every data set of a ``.pvd``, in its order."""
    import xml.etree.ElementTree as ElementTree

    root = ElementTree.parse(path).getroot()
    return [(float(d.get("timestep")), path.parent / d.get("file")) for d in root.iter("DataSet")]


def write_pvd_series(run: RunPaths, results: ResultPaths, timestep_s: float, shake_start_step: int,
                     force: bool = False) -> list[SeriesFrame]:
    """Write the run's frames as ``.vtu`` and its ``.pvd``; return the frames (read back when up to date: the
    ``.pvd`` was made from these dumps and lists only ``.vtu`` files that are there)."""
    dumps = run.dump_files()
    pvd = results.pvd(run.run_id)
    made_from = dumps_fingerprint(dumps)
    if not force and dumps and _made_from(pvd) == made_from:
        listed = [SeriesFrame(-1, t, p) for t, p in read_pvd(pvd)]
        if all(frame.path.is_file() for frame in listed):
            return listed
    results.paraview.mkdir(parents=True, exist_ok=True)
    frames = []
    with warnings.catch_warnings():  # a last frame cut short is left out here as in the pipeline, which says so
        warnings.simplefilter("ignore", TruncatedFrameWarning)
        for frame in iter_frames(dumps, COLUMNS, timestep_s=timestep_s, time_origin_step=shake_start_step):
            path = results.frame_vtu(frame.timestep)
            _write_vtu(path, frame.data)
            frames.append(SeriesFrame(frame.timestep, float(frame.time_s), path))
    atomic.write_text(pvd, pvd_text(frames, results.paraview, made_from))
    return frames


def write_profiles_parquet(results: ResultPaths) -> Path | None:
    """``profiles.csv`` as ``profiles.parquet`` (same columns, float64); None when there is no profiles.csv."""
    if not results.profiles.is_file():
        return None
    table = pl.read_csv(results.profiles, schema_overrides={"t_s": pl.Float64, "x_m": pl.Float64, "h_m": pl.Float64})
    atomic.write_with(results.profiles_parquet, lambda tmp: table.write_parquet(tmp))
    return results.profiles_parquet
