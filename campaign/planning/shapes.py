"""The grains' shape (``grain_shape``): spheres, or rigid clumps of 2-4 overlapping spheres (:mod:`physics.clumps`)
of the same volume-equivalent diameters and mass fractions; and the rolling friction the deck gives each pair.

A step of :func:`campaign.planning.scene.build_scene`: the sphere templates of each grain size (positions and radii
in m, body frame), the smallest sphere (the timestep is a fraction of its Rayleigh time, not the grain's), the
number of spheres per grain (LIGGGHTS' atoms), the Monte Carlo tries LIGGGHTS spends on each template's mass and
inertia, and the sentences of run.json's ``choices``. Pure functions, SI units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from campaign.errors import SpecError
from campaign.record import RunParameters
from physics.clumps import clump_centres, sphere_radius_over_diameter, union_volume

#: Monte Carlo tries of ``fix particletemplate/multisphere``: LIGGGHTS computes each template's volume (so its mass)
#: and inertia with them; 1e6 tries put the mass within about 0.05% of rho times the union's volume.
MULTISPHERE_NTRY = 1_000_000
#: ``fix insert/pack``'s tries to place clumps (``ntry_mc``; the scratch runs of notes/tribometer.md used it).
MULTISPHERE_NTRY_MC = 10000
#: CPU per sphere-step of a clump run over a sphere run's (fix multisphere's bookkeeping), measured on tribometer
#: runs of 2-, 3- and 4-clumps against spheres (docs/fidelity.md): about 1.7-1.8.
MULTISPHERE_COST_FACTOR = 1.75


@dataclass(frozen=True)
class Shape:
    """The grains as the deck builds them.

    ``spheres_per_grain`` is 1 for spheres; ``templates_m`` holds, per grain size, the spheres ``[x, y, z, r]`` (m)
    of its clump in the body frame (empty for spheres); ``smallest_sphere_radius_m`` the radius the timestep is
    set by; ``sphere_radius_over_diameter`` r/D of a clump's spheres (0.5 for a sphere).
    """

    spheres_per_grain: int
    sphere_radius_over_diameter: float
    smallest_sphere_radius_m: float
    templates_m: list[list[list[float]]] = field(default_factory=list)

    @property
    def clumps(self) -> bool:
        return self.spheres_per_grain > 1

    def record(self) -> dict[str, Any]:
        """The fields of run.json's ``derived`` block this step gives."""
        return {"spheres_per_grain": self.spheres_per_grain,
                "sphere_radius_over_diameter": self.sphere_radius_over_diameter,
                "smallest_sphere_radius_m": self.smallest_sphere_radius_m, "clump_templates_m": self.templates_m,
                "multisphere_ntry": MULTISPHERE_NTRY if self.clumps else 0,
                "multisphere_ntry_mc": MULTISPHERE_NTRY_MC if self.clumps else 0}


def spheres_per_grain(grain_shape: str) -> int:
    """1 for ``"sphere"``, n for ``"clumpn"``."""
    return 1 if grain_shape == "sphere" else int(grain_shape.removeprefix("clump"))


def grain_shape(si: RunParameters, diameters_m: list[float], choices: dict[str, str]) -> Shape:
    """The shape step: :class:`Shape` for the grain sizes ``diameters_m`` (volume-equivalent, m), its sentences in
    ``choices``. Raises :class:`SpecError` for what fix multisphere cannot do in this deck (a second gravity fix:
    the pre-compaction stage)."""
    n = spheres_per_grain(si.grain_shape)
    if n == 1:
        return Shape(1, 0.5, min(diameters_m) / 2.0)
    if si.precompaction != "off":
        raise SpecError(f"grain_shape = {si.grain_shape!r} with precompaction = {si.precompaction!r}: LIGGGHTS' fix "
                        f"multisphere accepts one fix gravity only, and the pre-compaction stage shakes the box with a "
                        f"second one; set precompaction = 'off' or grain_shape = 'sphere'")
    ratio = sphere_radius_over_diameter(n)
    centres = clump_centres(n)
    templates = [[[float(c) * ratio * d for c in centre] + [ratio * d] for centre in centres] for d in diameters_m]
    geometry = {2: "a dumbbell (aspect ratio 1.5)", 3: "an equilateral triangle", 4: "a regular tetrahedron"}[n]
    volume_ratio = n * 4.0 * math.pi / 3.0 / union_volume(n)
    choices["grain_shape"] = (
        f"clumps of {n} equal spheres, {geometry}, centres one sphere radius apart, rigid (fix multisphere); sphere "
        f"radius r = {ratio:.4f} D so that the union's volume is pi D^3/6 for each volume-equivalent diameter D of "
        f"the size distribution (the spheres' summed volume is {volume_ratio:.3f} times it: they overlap); LIGGGHTS "
        f"computes each template's mass and inertia by Monte Carlo ({MULTISPHERE_NTRY:.0e} tries); gravity, the "
        f"tray's pseudo-force and any tilt are one fix gravity (fix multisphere accepts one); serial runs only")
    return Shape(n, ratio, ratio * min(diameters_m), templates)


def floor_rolling_friction(si: RunParameters, shape: Shape, choices: dict[str, str]) -> float:
    """The grain-floor rolling friction coefficient (``floor_rolling_friction``, else ``rolling_friction``), and the
    sentence that states the deck's rolling friction choice."""
    floor = si.rolling_friction if si.floor_rolling_friction is None else si.floor_rolling_friction
    pairs = (f"epsd2 rolling friction {si.rolling_friction:g} grain-grain and {floor:g} grain-floor "
             f"(coefficientRollingFriction peratomtypepair, a symmetric matrix: LIGGGHTS refuses another)")
    if shape.clumps:
        pairs += ("; a clump resists rolling by its shape, so it may need none: with 2-clumps, rolling friction 0 "
                  "gave the same tribometer mu as 0.2 within the seeds' scatter (docs/scene.md), and set to 0 it "
                  "leaves the contacts Hertz and Coulomb alone")
    else:
        pairs += ("; spheres need it: without rolling friction a pile of spheres has no angle of repose, and the "
                  "floor's friction is rolling-limited through the grains above the basal ones (docs/scene.md)")
    choices["rolling_friction"] = pairs
    return floor


def grain_counts(insert_mass_kg: float, density_kg_m3: float, diameters_m: list[float],
                 mass_fractions: list[float], shape: Shape) -> tuple[int, int]:
    """The grains a mass makes (each grain of diameter D has the mass rho pi D^3 / 6, a clump's union too) and the
    spheres LIGGGHTS integrates (``spheres_per_grain`` per grain)."""
    grain_mass = [density_kg_m3 * math.pi / 6.0 * d ** 3 for d in diameters_m]
    grains = int(round(insert_mass_kg * sum(w / m for w, m in zip(mass_fractions, grain_mass))))
    return grains, grains * shape.spheres_per_grain


__all__ = ["MULTISPHERE_COST_FACTOR", "MULTISPHERE_NTRY", "Shape", "floor_rolling_friction", "grain_counts",
           "grain_shape", "spheres_per_grain"]
