"""3D pictures of a run, rendered offscreen with pyvista: the grains as spheres coloured by speed, the tray.

Three frames of the run's ``.pvd`` series (:mod:`postprocess.paraview`): the start, the middle and
the end of shaking. The grains are spheres of their own radius; the tray is its floor (a plate under
the slice, as long as the tray) and its two end walls, at rest (in the lab frame the plate moves by
at most 2a, a fraction of a grain at these amplitudes). The camera looks along y, across the
periodic slice, a little from above. pyvista's offscreen plotter needs no display (VTK may print a
harmless "bad X server connection" line). The pictures are not drawn again while ``snapshots/.made_from``
records the same frames (the bytes of their ``.vtu``) and sizes, and the pictures it drew are there as drawn.
"""
from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from campaign import atomic
from campaign.layout import ResultPaths
from postprocess.paraview import SeriesFrame

#: Which frames, by name: (name, position in the series from 0 to 1).
MOMENTS = (("start", 0.0), ("middle", 0.5), ("end", 1.0))
WINDOW = (1200, 560)
#: bump when the pictures change, so that they are drawn again
SNAPSHOT_VERSION = 2


def _sha256(path: Path) -> str:
    try:
        with path.open("rb") as handle:
            return hashlib.file_digest(handle, "sha256").hexdigest()
    except OSError:
        return "absent"


def chosen_frames(frames: Sequence[SeriesFrame]) -> list[tuple[str, SeriesFrame]]:
    """The start, middle and end frames of a series (fewer if it has fewer frames)."""
    if not frames:
        return []
    out, used = [], set()
    for name, where in MOMENTS:
        index = int(round(where * (len(frames) - 1)))
        if index not in used:
            used.add(index)
            out.append((name, frames[index]))
    return out


def _tray(pv, tray_length_m: float, slice_width_m: float, wall_height_m: float, thickness_m: float):
    half = tray_length_m / 2
    floor = pv.Box(bounds=(-half, half, 0.0, slice_width_m, -thickness_m, 0.0))
    walls = [pv.Box(bounds=(x0, x1, 0.0, slice_width_m, -thickness_m, wall_height_m))
             for x0, x1 in ((-half - thickness_m, -half), (half, half + thickness_m))]
    return floor, walls


def render_snapshots(frames: Sequence[SeriesFrame], results: ResultPaths, tray_length_m: float, slice_width_m: float,
                     grain_diameter_m: float, title: str = "") -> list[Path]:
    """Render :func:`chosen_frames` to ``results.snapshot(name)``; return the paths.

    Parameters
    ----------
    frames : sequence of SeriesFrame
        The run's frames (``.vtu`` files and times).
    results : ResultPaths
        The run's result folder (the pictures go to ``snapshots/``).
    tray_length_m, slice_width_m, grain_diameter_m : float
        The tray's length along x, the slice's width along y and the mean grain diameter (m).
    title : str
        Written above each picture with the frame's time.
    """
    chosen = chosen_frames(frames)
    wanted = [results.snapshot(name) for name, _ in chosen]
    record = results.snapshots_record
    inputs = hashlib.sha256(json.dumps([[name, frame.time_s, _sha256(frame.path)] for name, frame in chosen] +
                                       [tray_length_m, slice_width_m, grain_diameter_m, title, SNAPSHOT_VERSION],
                                       sort_keys=True).encode()).hexdigest()
    try:
        made = json.loads(record.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        made = {}
    if wanted and made == {"inputs": inputs, "pictures": {p.name: _sha256(p) for p in wanted}}:
        return wanted  # up to date: the same frames, and the pictures as they were drawn
    import pyvista as pv

    meshes = [(name, frame, pv.read(frame.path)) for name, frame in chosen]
    top_speed = max([float(np.max(m["speed"])) if m.n_points else 0.0 for _, _, m in meshes] + [1e-9])
    heights = [float(np.max(m.points[:, 2])) if m.n_points else 0.0 for _, _, m in meshes]
    floor, walls = _tray(pv, tray_length_m, slice_width_m, max(heights + [grain_diameter_m]) * 1.2,
                         grain_diameter_m)
    sphere = pv.Sphere(radius=1.0, theta_resolution=12, phi_resolution=12)
    paths = []
    for name, frame, mesh in meshes:
        plotter = pv.Plotter(off_screen=True, window_size=WINDOW)
        plotter.set_background("white")
        plotter.add_mesh(floor, color="#8c8c8c")
        for wall in walls:
            plotter.add_mesh(wall, color="#b0b0b0", opacity=0.6)
        if mesh.n_points:
            mesh = mesh.copy()
            mesh["speed_mm_s"] = mesh["speed"] * 1e3
            glyphs = mesh.glyph(geom=sphere, scale="radius", orient=False, factor=1.0)
            plotter.add_mesh(glyphs, scalars="speed_mm_s", cmap="viridis", clim=(0.0, top_speed * 1e3),
                             scalar_bar_args={"title": "grain speed (mm/s)", "color": "black", "vertical": True,
                                              "position_x": 0.88, "position_y": 0.15, "height": 0.7})
        plotter.add_text(f"{title}  t = {frame.time_s:.3f} s ({name} of shaking)", font_size=10, color="black")
        plotter.camera_position = "xz"
        plotter.camera.elevation = 18.0
        plotter.camera.zoom(1.6)
        path = results.snapshot(name)
        atomic.write_with(path, lambda tmp, plotter=plotter: plotter.screenshot(str(tmp)))
        plotter.close()
        paths.append(path)
    atomic.write_json(record, {"inputs": inputs, "pictures": {p.name: _sha256(p) for p in paths}})
    return paths
