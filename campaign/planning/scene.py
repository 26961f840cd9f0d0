"""From one run's parameters to the numbers its deck needs: sizes, masses, timestep, steps, seeds, cost.

Pure functions, SI units. Every modelling choice made here is returned as a sentence in
``Scene.choices`` and recorded in the run's ``run.json``.
"""
from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

from campaign.errors import SpecError
from campaign.planning.assumed_friction import DEFAULT_TRIBOMETER_MU, ExpectedFriction, expected_friction
from campaign.planning.parameters import BY_KEY, PARAMETERS
from campaign.planning.shapes import MULTISPHERE_COST_FACTOR, Shape, floor_rolling_friction, grain_counts, grain_shape
from campaign.planning.tribometer import tribometer_steps
from campaign.record import RunParameters
from campaign.planning.throughput import ThroughputCurve, planning_curve
from physics.continuum import required_shake_time_s
from physics import theory

G = 9.81  # m/s^2
#: Volume fraction of the loose random packing that `insert/pack` builds before settling.
INSERT_PACKING = 0.2
#: Gaussian diameters are truncated at this many standard deviations.
SIZE_TRUNCATION_SIGMA = 2.0
#: The most steps one LIGGGHTS ``run`` command takes: N is read as a 64-bit integer and refused above
#: INT_MAX ("Invalid run command N value", src/run.cpp of LIGGGHTS-PUBLIC 3.8). The step counter itself is
#: 64-bit in the Debian build (a run past step 2^31 was measured to work), so only each ``run`` is limited.
MAX_RUN_STEPS = 2**31 - 1
#: The floor's force is averaged over every 10th step (the same averages as every step within 1%, at 1.06x the cost
#: of a run instead of 1.47x: notes/issue11-findings.md section 3), into about this many samples per period.
BASAL_EVERY_STEPS = 10
BASAL_SAMPLES_PER_PERIOD = 32
#: The layer's inner state (templates/decks/base.liggghts.j2, block inner; docs/run-json.md) is written this many
#: times a period, each row the mean of INNER_REPEAT samples: the scene makes steps_per_period a multiple of their
#: product, so that every row falls at one of INNER_SAMPLES_PER_PERIOD fixed phases.
INNER_SAMPLES_PER_PERIOD = 24
INNER_REPEAT = 2
#: After a pre-compaction stage the layer rests this long in the box before release: its kinetic energy falls
#: about 10x per 0.01 s (notes/issue11-findings.md section 4).
PRECOMPACTION_REST_S = 0.02
#: The paper's regime, beyond which the planner warns: its tray reaches a = 1 mm at 15-30 Hz, so Gamma = a w^2/g
#: up to 3.6; and its layers are shallow, H much smaller than the box width W (0.06 at the production default
#: S = 90 mm2 in 40 mm): a layer released taller than half its width is a column collapsing, not a layer spreading.
PAPER_GAMMA_MAX = 1e-3 * (2.0 * math.pi * 30.0) ** 2 / G
MAX_SHALLOW_ASPECT = 0.5


def rayleigh_time_s(radius_m: float, density_kg_m3: float, youngs_modulus_pa: float,
                    poisson_ratio: float) -> float:
    """Rayleigh-wave time of a sphere, t_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)) [s]."""
    shear = youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
    return math.pi * radius_m * math.sqrt(density_kg_m3 / shear) / (0.1631 * poisson_ratio + 0.8766)


def size_distribution(mean_d_m: float, rel_spread: float, bins: int) -> tuple[list[float], list[float]]:
    """Discrete diameters [m] and mass fractions for a Gaussian diameter distribution.

    Diameters are equally spaced over mean·(1 ± 2 rel_spread); number weights follow the Gaussian
    density, mass fractions are number weights times d³, normalised. One bin (or no spread) is
    monodisperse.
    """
    if bins == 1 or rel_spread == 0.0:
        return [mean_d_m], [1.0]
    zs = [-SIZE_TRUNCATION_SIGMA + 2 * SIZE_TRUNCATION_SIGMA * k / (bins - 1) for k in range(bins)]
    diameters = [mean_d_m * (1.0 + rel_spread * z) for z in zs]
    number = [math.exp(-0.5 * z * z) for z in zs]
    mass = [n * dd ** 3 for n, dd in zip(number, diameters)]
    total = sum(mass)
    return diameters, [m / total for m in mass]


def _is_prime(n: int) -> bool:
    if n < 2 or n % 2 == 0:
        return n == 2
    return all(n % k for k in range(3, math.isqrt(n) + 1, 2))


@lru_cache(maxsize=8192)  # a grid of many replicates asks for each replicate's seeds again and again
def _seeds(replicate: int, count: int) -> tuple[int, ...]:
    out: list[int] = []
    n = 10001 + 1000 * replicate
    while len(out) < count:
        if _is_prime(n):
            out.append(n)
        n += 2
    return tuple(out)


def seeds_for(replicate: int, count: int) -> list[int]:
    """``count`` distinct primes above 10000 for replicate number ``replicate`` (LIGGGHTS wants primes > 10000)."""
    return list(_seeds(replicate, count))


@dataclass(frozen=True)
class Scene:
    """The derived numbers of one run (SI)."""

    gamma: float
    inertial_number: float
    omega_rad_s: float
    period_s: float
    rayleigh_time_s: float
    timestep_s: float
    steps_per_period: int
    dump_every_steps: int
    settle_steps: int
    shake_steps: int
    n_steps: int
    shake_start_step: int
    precompaction_steps: int
    precompaction_steps_per_period: int
    precompaction_omega_rad_s: float
    precompaction_amplitude_m: float
    rest_steps: int
    basal_every_steps: int
    basal_sample_steps: int
    #: the inner state's fix ave/time and ave/spatial: Nevery, Nfreq, and rows a period (Nfreq = Nrepeat Nevery)
    inner_every_steps: int
    inner_sample_steps: int
    inner_samples_per_period: int
    thermo_every_steps: int
    n_particles: int
    grain_diameters_m: list[float]
    mass_fractions: list[float]
    insert_mass_kg: float
    insert_height_m: float
    layer_height_m: float
    domain_m: dict[str, float]
    tray_meshes_m: dict[str, dict[str, list[float]]]
    neighbor_skin_m: float
    seeds: list[int]
    est_core_seconds: float
    #: the deck allows a Young's modulus below LIGGGHTS' SI floor (``soft_particles yes``)
    soft_particles: bool = False
    #: grains (clumps count once; ``n_particles`` counts the spheres LIGGGHTS integrates)
    n_grains: int = 0
    #: the grain shape (campaign.planning.shapes): spheres per grain, r/D of a clump's spheres, the smallest sphere,
    #: each size's clump template ([x, y, z, r] per sphere, m), LIGGGHTS' Monte Carlo tries
    spheres_per_grain: int = 1
    sphere_radius_over_diameter: float = 0.5
    smallest_sphere_radius_m: float = 0.0
    clump_templates_m: list[list[list[float]]] = field(default_factory=list)
    multisphere_ntry: int = 0
    multisphere_ntry_mc: int = 0
    #: the grain-floor rolling friction coefficient (floor_rolling_friction, else rolling_friction)
    floor_rolling_friction: float = 0.0
    #: the tribometer's stroboscopic samples of the layer's centre of mass, every this many steps (0: none)
    drift_every_steps: int = 0
    choices: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def derived_record(self) -> dict[str, Any]:
        """The ``derived`` block of run.json (docs/run-json.md)."""
        record = asdict(self)
        record.pop("choices")
        record.pop("warnings")
        return record


class _Notes:
    """The modelling choices (a sentence each, for run.json) and the warnings gathered while building."""

    def __init__(self) -> None:
        self.choices: dict[str, str] = {}
        self.warnings: list[str] = []


class _Sizes(NamedTuple):
    diameters_m: list[float]
    mass_fractions: list[float]

    @property
    def smallest_m(self) -> float:
        return min(self.diameters_m)

    @property
    def largest_m(self) -> float:
        return max(self.diameters_m)


def study_overrides(params: dict[str, Any]) -> dict[str, dict[str, float]]:
    """The keys of a run beyond their production range (a stability study's ``[ladder] beyond_limits``):
    key -> its value, the production limit and the study limit, in the key's unit (run.json ``study_overrides``)."""
    out: dict[str, dict[str, float]] = {}
    for p in PARAMETERS:
        if p.beyond_production(params[p.key]):
            above = p.high is not None and params[p.key] > p.high
            out[p.key] = {"value": params[p.key], "production_limit": p.high if above else p.low,
                          "study_limit": p.study_high if above else p.study_low}
    return out


def _note_overrides(params: dict[str, Any], notes: _Notes) -> None:
    """A sentence and a warning for every key beyond its production range: such a run is a stability study's."""
    for key, limits in study_overrides(params).items():
        notes.choices[f"study_override_{key}"] = (
            f"{key} = {limits['value']:g}, beyond its production limit {limits['production_limit']:g} (allowed up to "
            f"{limits['study_limit']:g} by [ladder] beyond_limits for a stability study)")
        notes.warnings.append(f"{key} = {limits['value']:g} is beyond its production limit "
                              f"{limits['production_limit']:g} (stability study): the run may lose grains or blow "
                              f"up, and its results are no production result")


def _driving(si: RunParameters) -> dict[str, float]:
    """The tray's motion: omega, period, Gamma = a omega^2/g and I = a omega/sqrt(g d)."""
    a, f = si.amplitude_m, si.frequency_hz
    return {"omega_rad_s": 2.0 * math.pi * f, "period_s": 1.0 / f, "gamma": float(theory.gamma(a, f, G)),
            "inertial_number": float(theory.inertial_number(a, f, si.grain_diameter_m, G))}


def _sizes(si: RunParameters, notes: _Notes) -> _Sizes:
    """The discrete grain sizes and their mass fractions."""
    diameters, fractions = size_distribution(si.grain_diameter_m, si.grain_diameter_rel_spread,
                                             si.size_bins)
    notes.choices["size_distribution"] = (
        f"{len(diameters)} discrete sizes over d(1 +- {SIZE_TRUNCATION_SIGMA:g} sigma), Gaussian number weights "
        f"(LIGGGHTS 3.8 has no continuous radius distribution)")
    return _Sizes(diameters, fractions)


def _check_geometry(params: dict[str, Any], si: RunParameters, sizes: _Sizes, notes: _Notes) -> float:
    """Refuse a layer, box, tray or slice that cannot make a valid deck; return the layer's mean height (m)."""
    d, d_max = si.grain_diameter_m, sizes.largest_m
    lx, tray, ly = si.box_width_m, si.tray_length_m, si.slice_width_m
    layer_h = si.section_m2 / lx
    if layer_h < 0.5 * d:
        raise SpecError(f"section_mm2 = {params['section_mm2']:g} mm2 in box_width_mm = {params['box_width_mm']:g} mm "
                        f"gives a layer {layer_h / d:.2f} d thick, less than half a grain; allowed: "
                        f"section_mm2 >= {0.5 * d * lx * 1e6:.3g} mm2 for this box")
    if layer_h < 2.0 * d:
        notes.warnings.append(f"layer mean height {layer_h / d:.2f} d (< 2 d): a thin layer, where the depth-averaged "
                              f"spreading law is not expected to hold")
    domain_x = tray + 2.0 * (4.0 * si.amplitude_m + 2.0 * d_max)  # the x extent of _box's domain
    if layer_h > domain_x:
        raise SpecError(f"section_mm2 = {params['section_mm2']:g} mm2 in box_width_mm = {params['box_width_mm']:g} mm "
                        f"is a layer {layer_h:.3g} m tall (S / box width), taller than the simulation domain is wide "
                        f"({domain_x * 1e3:.4g} mm: the tray and its margins): it cannot spread as a layer; allowed: "
                        f"section_mm2 <= {domain_x * lx * 1e6:.4g} mm2 for this box and tray (a wider box_width_mm "
                        f"or a longer tray_length_mm allows more)")
    if layer_h > MAX_SHALLOW_ASPECT * lx:
        notes.warnings.append(f"the layer is released {layer_h / lx:.3g} times as tall as it is wide (H/W = S / "
                              f"box_width^2; above {MAX_SHALLOW_ASPECT:g}): a column collapsing rather than the "
                              f"paper's shallow layer, whose spreading law assumes H much smaller than W")
    if lx < 5.0 * d_max:
        raise SpecError(f"box_width_mm = {params['box_width_mm']:g} mm is under 5 of the largest grains "
                        f"({5 * d_max * 1e3:.3g} mm); allowed box_width_mm >= {5 * d_max * 1e3:.3g} mm")
    if tray < lx + 10.0 * d_max:
        raise SpecError(f"tray_length_mm = {params['tray_length_mm']:g} mm leaves no room to spread beyond the "
                        f"box ({params['box_width_mm']:g} mm); allowed tray_length_mm >= "
                        f"{(lx + 10 * d_max) * 1e3:.4g} mm (about 3x box_width_mm is typical)")
    if ly < 1.2 * d_max:
        raise SpecError(f"slice_width_d = {params['slice_width_d']:g} is narrower than the largest grain "
                        f"(1.2 d_max = {1.2 * d_max / d:.3g} d); allowed slice_width_d >= {1.2 * d_max / d:.3g}")
    return layer_h


def _check_spreading(si: RunParameters, gamma: float, friction: ExpectedFriction, notes: _Notes) -> None:
    """Warn when the slider model predicts no spreading at the expected mu_eff, or the shaking is too short."""
    notes.choices["expected_mu"] = f"the warnings assume {friction.describe()}"
    if gamma > PAPER_GAMMA_MAX:
        notes.warnings.append(f"Gamma = a w^2/g = {gamma:.3g}, beyond the paper's {PAPER_GAMMA_MAX:.2g} (a up to 1 mm "
                              f"at 15-30 Hz): the slider model and the W^3 law are untested there")
    if gamma <= friction.mu:
        notes.warnings.append(f"Gamma = a w^2/g = {gamma:.3f} <= {friction.describe()}: the slider model predicts "
                              f"no spreading (beta = 0); the run will measure only mu >= Gamma")
        return
    needed = required_shake_time_s(si.amplitude_m, si.frequency_hz, si.section_m2, si.box_width_m,
                                   mu=friction.mu)
    if si.shake_s < needed:
        notes.warnings.append(f"shake_s = {si.shake_s:g} s is shorter than the {needed:.3g} s the continuum model "
                              f"({friction.describe()}) needs to leave the box-release transient and fit the W^3 "
                              f"slope; raise shake_s (campaign predict DIR shows the expected W(t))")


#: LIGGGHTS 3.8 refuses a Young's modulus below this in SI units unless the deck says ``soft_particles yes``
LIGGGHTS_SOFT_FLOOR_PA = 5e6


def _contacts(si: RunParameters, notes: _Notes) -> dict[str, Any]:
    """Whether the deck must allow soft particles (a modulus below LIGGGHTS' sanity floor of 5e6 Pa)."""
    soft = si.youngs_modulus_pa < LIGGGHTS_SOFT_FLOOR_PA
    if soft:
        notes.choices["soft_particles"] = (
            f"youngs_modulus_pa = {si.youngs_modulus_pa:g} is below LIGGGHTS' floor of {LIGGGHTS_SOFT_FLOOR_PA:g} "
            f"Pa for SI units, so the deck says soft_particles yes; check the overlaps (postprocess reports them)")
    return {"soft_particles": soft}


def _check_step_counts(si: RunParameters, steps: dict[str, float], dt_s: float, t_r: float) -> None:
    """Refuse a settling or shaking phase of more than :data:`MAX_RUN_STEPS` steps (one LIGGGHTS ``run`` each).

    ``steps`` holds each phase's count by its spec key (``settle_s``, ``shake_s``); it is checked in
    floating point before any count is rounded (a timestep of 1e-300 t_R overflows nothing), then exactly.
    """
    for key, count in steps.items():
        if count <= MAX_RUN_STEPS:
            continue
        longest = MAX_RUN_STEPS * dt_s
        planned_s = {"settle_s": si.settle_s, "shake_s": si.shake_s}[key]
        raise SpecError(f"{key} = {planned_s:g} s is {count:.3g} steps at the timestep {dt_s:.3g} s "
                        f"(timestep_rayleigh_fraction = {si.timestep_rayleigh_fraction:g} of the Rayleigh time "
                        f"{t_r:.3g} s of the smallest grain), over LIGGGHTS' limit of {MAX_RUN_STEPS:,} steps per "
                        f"run command (2^31 - 1); allowed: {key} <= {longest:.3g} s at this timestep; shorten {key}, "
                        f"raise timestep_rayleigh_fraction (at most 0.5), or lower youngs_modulus_pa (a softer grain "
                        f"takes a longer step)")


def _time_steps(si: RunParameters, smallest_radius_m: float, period_s: float, notes: _Notes) -> dict[str, Any]:
    """The timestep (a fraction of the Rayleigh time of the smallest sphere: the smallest grain, or a clump's sphere;
    a whole number per frame) and step counts."""
    t_r = rayleigh_time_s(smallest_radius_m, si.grain_density_kg_m3, si.youngs_modulus_pa, si.poisson_ratio)
    dt_max = si.timestep_rayleigh_fraction * t_r
    fpp = si.frames_per_period
    n_periods = math.ceil(si.shake_s * si.frequency_hz - 1e-9)
    rough = {key: (seconds / dt_max if dt_max > 0 else math.inf)
             for key, seconds in (("settle_s", si.settle_s), ("shake_s", n_periods * period_s))}
    _check_step_counts(si, rough, dt_max, t_r)
    # a whole number of steps per frame, and per inner-state sample (INNER_SAMPLES_PER_PERIOD x INNER_REPEAT a period)
    inner_steps = INNER_SAMPLES_PER_PERIOD * INNER_REPEAT
    per_frame_multiple = inner_steps // math.gcd(inner_steps, fpp)
    per_frame = math.ceil(math.ceil(period_s / (fpp * dt_max)) / per_frame_multiple) * per_frame_multiple
    steps_per_period = per_frame * fpp
    dt = period_s / steps_per_period
    notes.choices["timestep"] = (f"{dt:.4g} s = {dt / t_r:.3f} t_R of the smallest grain (limit "
                                 f"{si.timestep_rayleigh_fraction:g} t_R), shortened to {steps_per_period} steps "
                                 f"per period so frames fall at the same tray phase")
    notes.choices["inner_sampling"] = (
        f"the layer's inner state is written {INNER_SAMPLES_PER_PERIOD} rows a period, each the mean of "
        f"{INNER_REPEAT} samples {steps_per_period // inner_steps} steps apart: {steps_per_period} steps per period is "
        f"a multiple of {inner_steps} (and of the {fpp} frames), so every row falls at one of "
        f"{INNER_SAMPLES_PER_PERIOD} fixed tray phases")
    settle_steps = math.ceil(si.settle_s / dt / per_frame) * per_frame
    shake_steps = n_periods * steps_per_period
    _check_step_counts(si, {"settle_s": settle_steps, "shake_s": shake_steps}, dt, t_r)
    prepare = _preparation(si, dt, per_frame, settle_steps, shake_steps, notes)
    shake_start = settle_steps + prepare["precompaction_steps"] + prepare["rest_steps"]
    n_steps = shake_start + shake_steps
    return {"rayleigh_time_s": t_r, "timestep_s": dt, "steps_per_period": steps_per_period,
            "dump_every_steps": per_frame, "settle_steps": settle_steps, "shake_steps": shake_steps,
            "n_steps": n_steps, "shake_start_step": shake_start, **prepare, "basal_every_steps": BASAL_EVERY_STEPS,
            "basal_sample_steps": BASAL_EVERY_STEPS * max(1, round(steps_per_period / (BASAL_EVERY_STEPS *
                                                                                      BASAL_SAMPLES_PER_PERIOD))),
            "inner_every_steps": steps_per_period // inner_steps,
            "inner_sample_steps": steps_per_period // INNER_SAMPLES_PER_PERIOD,
            "inner_samples_per_period": INNER_SAMPLES_PER_PERIOD,
            "thermo_every_steps": max(100, int(round(n_steps / 400, -2)))}


def _preparation(si: RunParameters, dt: float, per_frame: int, settle_steps: int, shake_steps: int,
                 notes: _Notes) -> dict[str, Any]:
    """The pre-compaction stage in the box (zero steps when ``precompaction`` is off): shaking along x or z as the
    pseudo-force m a w^2 cos(w t) on the grains, a whole number of steps per period (so it ends where it began),
    then a rest padded so that the shaking starts on a frame."""
    if si.precompaction == "off":
        return {"precompaction_steps": 0, "precompaction_steps_per_period": 0, "precompaction_omega_rad_s": 0.0,
                "precompaction_amplitude_m": 0.0, "rest_steps": 0}
    per_period = max(1, round(1.0 / (si.precompaction_frequency_hz * dt)))
    omega = 2.0 * math.pi / (per_period * dt)
    amplitude = si.precompaction_gamma * G / omega ** 2
    steps = si.precompaction_periods * per_period
    rest = math.ceil(PRECOMPACTION_REST_S / dt)
    rest += -(settle_steps + steps + rest) % per_frame
    axis = {"x": "horizontal (x)", "z": "vertical (z)"}[si.precompaction]
    notes.choices["precompaction"] = (
        f"{axis} shaking in the box at {omega / (2 * math.pi):.4g} Hz ({per_period} steps a period), Gamma "
        f"{si.precompaction_gamma:g} (a = {amplitude * 1e3:.4g} mm), {si.precompaction_periods} periods, then "
        f"{rest * dt:.3g} s at rest before release: {steps + rest} steps, {(steps + rest) / shake_steps:.0%} of the "
        f"shaking's")
    return {"precompaction_steps": steps, "precompaction_steps_per_period": per_period,
            "precompaction_omega_rad_s": omega, "precompaction_amplitude_m": amplitude, "rest_steps": rest}


def _grain_counts(insert_mass: float, si: RunParameters, sizes: _Sizes, shape: Shape) -> dict[str, int]:
    """The grains a mass makes and the spheres LIGGGHTS integrates; :class:`SpecError` under 20 grains."""
    n_grains, n_particles = grain_counts(insert_mass, si.grain_density_kg_m3, sizes.diameters_m, sizes.mass_fractions,
                                         shape)
    if n_grains < 20:
        key = "layer_height_d or tribometer_length_d" if si.scene == "tribometer" else "section_mm2"
        raise SpecError(f"the layer holds only {n_grains} grains; raise {key} or slice_width_d "
                        f"(at least 20 grains are needed for a height profile)")
    return {"n_grains": n_grains, "n_particles": n_particles}


def _grains(si: RunParameters, sizes: _Sizes, shape: Shape, layer_h: float, notes: _Notes) -> dict[str, Any]:
    """The mass poured into the slice, the grain count it makes, and the height it is poured from."""
    slice_volume = si.section_m2 * si.slice_width_m
    insert_mass = si.packing_fraction * slice_volume * si.grain_density_kg_m3
    counts = _grain_counts(insert_mass, si, sizes, shape)
    insert_h = layer_h * si.packing_fraction / INSERT_PACKING + sizes.largest_m
    t_fall = math.sqrt(2.0 * insert_h / G)
    if si.settle_s < 3.0 * t_fall:
        notes.warnings.append(f"settle_s = {si.settle_s:g} s is short: grains fall from up to "
                              f"{insert_h * 1e3:.3g} mm (free fall {t_fall:.3f} s); settle for at least "
                              f"{math.ceil(3 * t_fall * 100 - 1e-9) / 100:.2f} s")  # rounded up: never the value refused
    notes.choices["insertion"] = (f"{insert_mass:.4g} kg = packing_fraction x S x slice x rho, poured loose "
                                  f"(volume fraction {INSERT_PACKING:g}) into the box up to {insert_h * 1e3:.3g} mm")
    return {"insert_mass_kg": insert_mass, **counts, "insert_height_m": insert_h}


def _tray_meshes(tray_m: float, slice_m: float, wall_height_m: float) -> dict[str, dict[str, list[float]]]:
    """The lab frame's tray as three planar rectangles: the floor z = 0 for |x| <= L/2 and the end walls x = -+L/2
    up to ``wall_height_m``; each ``corners`` (4 points, m) in order around its ``normal`` (towards the grains)."""
    h, ly, top = tray_m / 2.0, slice_m, wall_height_m
    return {"floor": {"normal": [0.0, 0.0, 1.0],
                      "corners": [[-h, 0.0, 0.0], [h, 0.0, 0.0], [h, ly, 0.0], [-h, ly, 0.0]]},
            "wall_lo": {"normal": [1.0, 0.0, 0.0],
                        "corners": [[-h, 0.0, 0.0], [-h, ly, 0.0], [-h, ly, top], [-h, 0.0, top]]},
            "wall_hi": {"normal": [-1.0, 0.0, 0.0],
                        "corners": [[h, 0.0, 0.0], [h, 0.0, top], [h, ly, top], [h, ly, 0.0]]}}


def _box(si: RunParameters, sizes: _Sizes, insert_h: float, notes: _Notes) -> dict[str, Any]:
    """The simulation domain, the lab frame's tray meshes, the neighbour skin, and the frame's choice."""
    a, d, d_max = si.amplitude_m, si.grain_diameter_m, sizes.largest_m
    tray, ly = si.tray_length_m, si.slice_width_m
    # the lab frame's tray spans [-L/2 - 2a, L/2] over a period: the margin keeps it inside the domain
    margin = 4.0 * a + 2.0 * d_max
    half = tray / 2.0 + margin
    domain = {"xlo": -half, "xhi": half, "ylo": 0.0, "yhi": ly, "zlo": 0.0, "zhi": insert_h + 20.0 * d_max}
    notes.choices["domain"] = (f"x within +-{half * 1e3:.4g} mm (tray ends at +-{tray / 2 * 1e3:.4g} mm), y periodic "
                               f"over {ly / d:.3g} d, z shrink-wrapped above {domain['zhi'] * 1e3:.3g} mm so no grain "
                               f"is lost")
    notes.choices["frame"] = (
        "tray frame: a still floor and the pseudo-force m a w^2 cos(w t) along x, tray at rest at t=0"
        if si.frame == "tray" else
        "lab frame: the floor and both end walls (three planar meshes, walls as high as the pour) move together as "
        "a(cos(w t) - 1) along x from the release (move/mesh viblin; phase -w dt/2 makes its Euler sum the "
        "midpoint rule of that motion), at rest and in place at t=0")
    skin = 0.5 * d
    notes.choices["neighbor_skin"] = f"{skin:.3g} m = d/2"
    return {"domain_m": domain, "tray_meshes_m": _tray_meshes(tray, ly, insert_h), "neighbor_skin_m": skin}


#: the scene of a run whose deck writes no inner state (the tribometer, a clump droplet): its inner steps are 0
NO_INNER_STATE = {"inner_every_steps": 0, "inner_sample_steps": 0, "inner_samples_per_period": 0}


def build_scene(params: dict[str, Any], *, throughput: ThroughputCurve | float | None = None,
                friction: ExpectedFriction | None = None) -> Scene:
    """Derive the scene of a run from its resolved parameters (spec keys and units).

    The steps, in order: the driving, the grain sizes, the grains' shape and rolling friction
    (:mod:`campaign.planning.shapes`), the geometry checks, the spreading warnings, the timestep and step counts, the
    grains poured, the domain (each step gives the :class:`Scene` fields it derives; a tribometer run's geometry,
    tilt, steps, layer and box are :func:`campaign.planning.tribometer.tribometer_steps`); then the cost and the
    seeds.
    Raises :class:`SpecError` for combinations that cannot make a valid deck; returns warnings
    for those that run but fall in a known failure region (no spreading, thin layer...). The
    spreading warnings assume ``friction`` (:func:`campaign.planning.assumed_friction.expected_friction`; by default
    the spec's ``expected_mu``, else :data:`campaign.planning.assumed_friction.DEFAULT_EXPECTED_MU`).
    """
    si = RunParameters.from_spec(params)
    notes = _Notes()
    _note_overrides(params, notes)
    driving = _driving(si)
    sizes = _sizes(si, notes)
    shape = grain_shape(si, sizes.diameters_m, notes.choices)
    floor_rolling = floor_rolling_friction(si, shape, notes.choices)
    if friction is None:  # no campaign to measure in: the spec's expected_mu, else the scene's default
        friction = (ExpectedFriction(DEFAULT_TRIBOMETER_MU, "the tribometer's default")
                    if si.scene == "tribometer" and si.expected_mu is None
                    else expected_friction(si, driving["gamma"], []))
    if si.scene == "tribometer":
        t_r = rayleigh_time_s(shape.smallest_sphere_radius_m, si.grain_density_kg_m3, si.youngs_modulus_pa,
                              si.poisson_ratio)
        layout = tribometer_steps(si, driving["gamma"], driving["period_s"], sizes.largest_m,
                                  shape.smallest_sphere_radius_m, t_r, friction, G, INSERT_PACKING, notes.choices,
                                  notes.warnings)
        counts = _grain_counts(layout["insert_mass_kg"], si, sizes, shape)
        # the tribometer's deck has no inner-state block (its layer is uniform: no halves, no core)
        parts = {**layout, **counts, "neighbor_skin_m": 0.5 * si.grain_diameter_m, **NO_INNER_STATE}
    else:
        layer_h = _check_geometry(params, si, sizes, notes)
        _check_spreading(si, driving["gamma"], friction, notes)
        steps = _time_steps(si, shape.smallest_sphere_radius_m, driving["period_s"], notes)
        grains = _grains(si, sizes, shape, layer_h, notes)
        box = _box(si, sizes, grains["insert_height_m"], notes)
        parts = {**steps, **grains, **box, "layer_height_m": layer_h}
        if shape.clumps:  # every sphere of a clump carries the clump's whole mass: the halves' and the core's
            # mass-weighted sums would count a clump once per sphere, so a clump droplet writes no inner state
            parts.update(NO_INNER_STATE)
            notes.choices["inner_sampling"] = ("no inner state: a clump's spheres each carry its whole mass, so the "
                                               "deck's mass-weighted sums would count a clump once per sphere")
    contacts = _contacts(si, notes)
    curve = throughput if isinstance(throughput, ThroughputCurve) else \
        planning_curve(None, throughput or si.throughput_particle_steps_per_core_s)
    rate = curve.at(parts["n_particles"])
    cost = MULTISPHERE_COST_FACTOR if shape.clumps else 1.0
    return Scene(**driving, **parts, **contacts, **shape.record(), grain_diameters_m=sizes.diameters_m,
                 mass_fractions=sizes.mass_fractions, floor_rolling_friction=floor_rolling,
                 seeds=seeds_for(si.seed, len(sizes.diameters_m) + 2),
                 est_core_seconds=parts["n_particles"] * parts["n_steps"] * cost / rate + 0.4,
                 choices=notes.choices, warnings=notes.warnings)


__all__ = ["BY_KEY", "Scene", "build_scene", "rayleigh_time_s", "seeds_for", "size_distribution", "study_overrides"]
