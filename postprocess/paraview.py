"""A run's frames for ParaView and its h(x, t) in Parquet.

* :func:`write_pvd_series`: every frame of the run's dumps (read through
  :func:`postprocess.dumps.iter_frames`, any registered format) as a ``.vtu`` of points (one vertex
  cell per grain, with ``radius``, ``type``, ``id``, the velocity vector and ``speed``), written with
  meshio, and a ``.pvd`` collection that lists them with their real times (s since shaking began),
  so ParaView opens the time series directly.
* :func:`write_profiles_parquet`: ``profiles.csv`` (``t_s, x_m, h_m``) as Parquet, with polars.

Files go where :class:`campaign.layout.ResultPaths` says, each written atomically; a series whose
``.pvd`` is newer than every dump is not written again.
"""
from __future__ import annotations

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


def pvd_text(frames: list[SeriesFrame], relative_to: Path) -> str:
    """The ``.pvd`` collection of ``frames`` (file names relative to the ``.pvd``'s folder)."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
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
    """Write the run's frames as ``.vtu`` and its ``.pvd``; return the frames (read back when up to date)."""
    dumps = run.dump_files()
    pvd = results.pvd(run.run_id)
    if not force and pvd.is_file() and dumps and pvd.stat().st_mtime_ns > max(p.stat().st_mtime_ns for p in dumps):
        return [SeriesFrame(-1, t, p) for t, p in read_pvd(pvd)]
    results.paraview.mkdir(parents=True, exist_ok=True)
    frames = []
    with warnings.catch_warnings():  # a last frame cut short is left out here as in the pipeline, which says so
        warnings.simplefilter("ignore", TruncatedFrameWarning)
        for frame in iter_frames(dumps, COLUMNS, timestep_s=timestep_s, time_origin_step=shake_start_step):
            path = results.frame_vtu(frame.timestep)
            _write_vtu(path, frame.data)
            frames.append(SeriesFrame(frame.timestep, float(frame.time_s), path))
    atomic.write_text(pvd, pvd_text(frames, results.paraview))
    return frames


def write_profiles_parquet(results: ResultPaths) -> Path | None:
    """``profiles.csv`` as ``profiles.parquet`` (same columns, float64); None when there is no profiles.csv."""
    if not results.profiles.is_file():
        return None
    table = pl.read_csv(results.profiles, schema_overrides={"t_s": pl.Float64, "x_m": pl.Float64, "h_m": pl.Float64})
    atomic.write_with(results.profiles_parquet, lambda tmp: table.write_parquet(tmp))
    return results.profiles_parquet
