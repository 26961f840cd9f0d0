"""What one driving point costs at the experiment's scale, from a measured LIGGGHTS throughput.

The experiment's layer is poured in a box 40 mm long (x) and ``L_y = 150 mm`` deep (y, the paper's
"lateral dimension"). A production run simulates a periodic slice ``slice_width_d`` grain diameters deep
of it; its cost grows with the grains, so with the slice. This module plans the scene of the
``production`` preset at one point with the slice widened to the full depth (the planner's own
:func:`campaign.planning.scene.build_scene`: grains, steps) and divides its particle-steps by the throughput
at its own grain count: the measured curve (:data:`campaign.planning.throughput.MEASURED_CURVE`, particle-steps
per CPU second against grains, docs/fidelity.md), or a constant given. Beyond the curve's largest size the rate
is the largest size's (the curve is flat there), so a cost at more grains is a lower bound.
:func:`markdown_cost_block` writes the page's block from it (tests/test_fidelity_doc.py compares the two).
"""
from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import Any

from campaign.planning.scene import build_scene
from campaign.planning.spec import parse_spec
from campaign.planning.throughput import MEASURED_CURVE, ThroughputCurve

#: the experiment's lateral depth L_y of the layer (m): "L_y = 150 mm in the lateral dimension" (the paper)
EXPERIMENT_DEPTH_M = 0.150


@dataclass(frozen=True)
class PointCost:
    """One run of a driving point at a scale: its grains, steps and CPU cost."""

    n_particles: int
    n_steps: int
    slice_width_d: float
    core_s: float
    #: the particle-steps per CPU second the cost assumes (the curve's at ``n_particles``)
    throughput: float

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


def point_cost(params: dict[str, Any], throughput: ThroughputCurve | float = MEASURED_CURVE,
               depth_m: float | None = None) -> PointCost:
    """The cost of one run of ``params``, its slice widened to ``depth_m`` (m) when given.

    Parameters
    ----------
    params : dict
        Resolved spec keys (:func:`resolved_parameters`).
    throughput : ThroughputCurve or float
        LIGGGHTS' particle-steps per CPU second: a curve against the grain count (read at the run's own size;
        default the measured one) or one constant.
    depth_m : float, optional
        The depth of the layer along y (m); None keeps ``slice_width_d``.
    """
    params = dict(params)
    if depth_m is not None:
        params["slice_width_d"] = depth_m / (float(params["grain_diameter_um"]) * 1e-6)
    curve = throughput if isinstance(throughput, ThroughputCurve) else ThroughputCurve.constant(throughput, "given")
    scene = build_scene(params, throughput=curve)
    rate = curve.at(scene.n_particles)
    return PointCost(n_particles=int(scene.n_particles), n_steps=int(scene.n_steps),
                     slice_width_d=float(params["slice_width_d"]), core_s=scene.n_particles * scene.n_steps / rate,
                     throughput=float(rate))


#: the Fig. 2 point (a in mm, f in Hz, S in mm2) whose cost docs/fidelity.md and docs/scene.md quote
FIG2_POINT = (0.39, 28.0, 90.0)
#: the defaults before docs/fidelity.md chose them, and the slice production runs had then
OLD_DEFAULTS = {"youngs_modulus_pa": 5e6, "timestep_rayleigh_fraction": 0.2}
OLD_SLICE_D = 4.0


def _rate(value: float) -> str:
    """``1.84e6``: a rate in three digits, its exponent bare."""
    mantissa, exponent = f"{value:.2e}".split("e")
    return f"{float(mantissa):g}e{int(exponent)}"


def markdown_cost_block(curve: ThroughputCurve = MEASURED_CURVE) -> str:
    """The block of docs/fidelity.md between ``<!-- cost:start -->`` and ``<!-- cost:end -->``: one run of the Fig. 2
    point in its slice and at the experiment's full depth, now and with the old defaults, each at the curve's rate
    at its own grain count, the count named."""
    now = resolved_parameters(FIG2_POINT)
    old = resolved_parameters(FIG2_POINT, overrides=OLD_DEFAULTS)
    in_slice, full = point_cost(now, curve), point_cost(now, curve, EXPERIMENT_DEPTH_M)
    old_slice = point_cost(resolved_parameters(FIG2_POINT, overrides=OLD_DEFAULTS | {"slice_width_d": OLD_SLICE_D}),
                           curve)
    old_full = point_cost(old, curve, EXPERIMENT_DEPTH_M)
    largest = int(max(n for n, _ in curve.points))
    text = (f"In its {now['slice_width_d']:g} d slice a run has {in_slice.n_particles:,} grains and "
            f"{in_slice.n_steps:,} steps; at the measured curve's {_rate(in_slice.throughput)} particle-steps per CPU "
            f"second at that size it costs {in_slice.core_minutes:.1f} core-minutes (it was "
            f"{old_slice.core_minutes:.1f} at {OLD_SLICE_D:g} d, 5e6 Pa, 0.2 t_R: {old_slice.n_particles:,} grains, "
            f"{old_slice.n_steps:,} steps).\n"
            f"At full depth a run has {full.n_particles:,} grains and {full.n_steps:,} steps; the curve's rate at its "
            f"largest measured size ({largest:,} grains), {_rate(full.throughput)}, gives "
            f"{full.core_minutes / 60:.1f} core-hours a run, against {old_full.core_minutes / 60:.1f} with the "
            f"defaults before this page. The rate falls with the grain count up to there and is not extrapolated "
            f"beyond, so at full depth this is a lower bound.\n")
    return "".join(textwrap.fill(paragraph, 115) + "\n" for paragraph in text.splitlines())


__all__ = ["EXPERIMENT_DEPTH_M", "FIG2_POINT", "OLD_DEFAULTS", "PointCost", "markdown_cost_block", "point_cost",
           "resolved_parameters"]
