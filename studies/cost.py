"""What one driving point costs at the experiment's scale, from a measured LIGGGHTS throughput.

The experiment's layer is poured in a box 40 mm long (x) and ``L_y = 150 mm`` deep (y, the paper's
"lateral dimension"). A production run simulates a periodic slice ``slice_width_d`` grain diameters deep
of it; its cost grows with the grains, so with the slice. This module plans the scene of the
``production`` preset at one point with the slice widened to the full depth (the planner's own
:func:`campaign.planning.scene.build_scene`: grains, steps) and divides its particle-steps by a throughput
measured in particle-steps per CPU second (``cpu_s`` of finished runs, docs/fidelity.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from campaign.planning.scene import build_scene
from campaign.planning.spec import parse_spec

#: the experiment's lateral depth L_y of the layer (m): "L_y = 150 mm in the lateral dimension" (the paper)
EXPERIMENT_DEPTH_M = 0.150


@dataclass(frozen=True)
class PointCost:
    """One run of a driving point at a scale: its grains, steps and CPU cost."""

    n_particles: int
    n_steps: int
    slice_width_d: float
    core_s: float

    @property
    def core_minutes(self) -> float:
        """CPU core-minutes of one run."""
        return self.core_s / 60.0

    @property
    def particle_steps(self) -> float:
        return float(self.n_particles) * float(self.n_steps)


def resolved_parameters(point: tuple[float, float, float], preset: str = "production",
                        overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The resolved spec keys of one run of ``preset`` at ``point`` = (a in mm, f in Hz, S in mm2)."""
    amplitude_mm, frequency_hz, section_mm2 = point
    doc: dict[str, Any] = {"preset": preset, **(overrides or {}),
                           "grid": {"amplitude_mm": [amplitude_mm], "frequency_hz": [frequency_hz],
                                    "section_mm2": [section_mm2]}}
    spec = parse_spec(doc, source=f"the {preset} preset")
    (params,) = list(spec.grid_runs())
    return params


def point_cost(params: dict[str, Any], throughput_particle_steps_per_cpu_s: float,
               depth_m: float | None = None) -> PointCost:
    """The cost of one run of ``params``, its slice widened to ``depth_m`` (m) when given.

    Parameters
    ----------
    params : dict
        Resolved spec keys (:func:`resolved_parameters`).
    throughput_particle_steps_per_cpu_s : float
        Measured LIGGGHTS throughput (particle-steps per CPU second).
    depth_m : float, optional
        The depth of the layer along y (m); None keeps ``slice_width_d``.
    """
    params = dict(params)
    if depth_m is not None:
        params["slice_width_d"] = depth_m / (float(params["grain_diameter_um"]) * 1e-6)
    scene = build_scene(params, throughput=throughput_particle_steps_per_cpu_s)
    core_s = scene.n_particles * scene.n_steps / throughput_particle_steps_per_cpu_s
    return PointCost(n_particles=int(scene.n_particles), n_steps=int(scene.n_steps),
                     slice_width_d=float(params["slice_width_d"]), core_s=float(core_s))


__all__ = ["EXPERIMENT_DEPTH_M", "PointCost", "point_cost", "resolved_parameters"]
