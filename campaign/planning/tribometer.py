"""The tribometer scene's derived numbers: a layer periodic in x and y on the droplet's floor, shaken the same way,
tilted by a small body force ``s g`` along x, so that it drifts (docs/scene.md).

A step of :func:`campaign.planning.scene.build_scene` for runs with ``scene = "tribometer"``, in the order of the
droplet's steps: the geometry checks, the tilt checks (refused at ``s >= mu/2``, warned above the measured linear
range and where ``Gamma <= mu``: no drift), the timestep and step counts (whole periods, each period a whole number
of force samples and frames), the grains poured over the whole box, and the domain. Pure functions, SI units; the
modelling choices go to the run's ``choices``.
"""
from __future__ import annotations

import math
from typing import Any

from campaign.errors import SpecError
from campaign.planning.assumed_friction import ExpectedFriction
from campaign.record import RunParameters
from physics.tribometer import MIN_PERIODS, RELEASE_PERIODS

#: The refusal: a tilt this fraction of mu or more is not a small push (the slider's inversion has no root near
#: it: at s = 0.25 with mu about 0.5 none was found with mu > 2 s; notes/tribometer.md).
MAX_TILT_OVER_MU = 0.5
#: The measured linear range of the DEM layer (docs/scene.md): mu from the drift is flat within the seeds' scatter
#: up to s = 0.10 at mu about 0.57 (s/mu = 0.18) and 10% lower at s = 0.15 (s/mu = 0.27).
LINEAR_TILT_OVER_MU = 0.18
#: The floor's force is sampled this many times a period (fix ave/time every BASAL_EVERY_STEPS steps): a period is
#: then a whole number of samples, and the per-period means exact.
SAMPLES_PER_PERIOD = 32
BASAL_EVERY_STEPS = 10


def _check_scene_keys(si: RunParameters) -> None:
    """Refuse the droplet's options the tribometer has no place for."""
    if si.frame != "tray":
        raise SpecError(f"frame = {si.frame!r} with scene = 'tribometer': the tribometer shakes in the tray frame "
                        f"only (a still floor, the tray's pseudo-force folded with gravity and the tilt into one fix "
                        f"gravity); set frame = 'tray'")
    if si.precompaction != "off":
        raise SpecError(f"precompaction = {si.precompaction!r} with scene = 'tribometer': the tribometer has no "
                        f"confining box to pre-compact in (its layer settles, then shakes); set precompaction = 'off'")


def _check_geometry(si: RunParameters, largest_m: float, choices: dict[str, str], warnings: list[str]) -> None:
    d = si.grain_diameter_m
    if si.tribometer_length_m < 3.0 * largest_m:
        raise SpecError(f"tribometer_length_d = {si.tribometer_length_m / d:g} is under 3 of the largest grains "
                        f"({3 * largest_m / d:.3g} d): a grain would touch its own periodic image; allowed "
                        f"tribometer_length_d >= {3 * largest_m / d:.3g}")
    if si.slice_width_m < 1.2 * largest_m:
        raise SpecError(f"slice_width_d = {si.slice_width_m / d:g} is narrower than the largest grain (1.2 d_max = "
                        f"{1.2 * largest_m / d:.3g} d); allowed slice_width_d >= {1.2 * largest_m / d:.3g}")
    if si.layer_height_m < 2.0 * d:
        warnings.append(f"layer_height_d = {si.layer_height_m / d:g} (< 2 d): one or two grains deep; its drift "
                        f"measures the floor's contacts more than a layer's friction")
    choices["tribometer_box"] = (
        f"a box periodic in x ({si.tribometer_length_m / d:g} d) and y ({si.slice_width_m / d:g} d) over the droplet's "
        f"floor: a uniform layer of height {si.layer_height_m / d:g} d (packed-equivalent at "
        f"packing_fraction = {si.packing_fraction:g}), no walls, no edges")


def check_tilt(si: RunParameters, gamma: float, friction: ExpectedFriction, choices: dict[str, str],
               warnings: list[str]) -> None:
    """Refuse a tilt of half the assumed friction or more; warn above the measured linear range, where Gamma is at
    or below the friction (no drift), and for no tilt at all (the floor's friction only)."""
    s, mu = si.tilt, friction.mu
    if s >= MAX_TILT_OVER_MU * mu:
        raise SpecError(f"tilt = {s:g} is {s / mu:.2f} of the friction the planner assumes, {friction.describe()}: "
                        f"at s >= mu/2 ({MAX_TILT_OVER_MU * mu:.3g}) the layer is pushed, not probed, and the drift "
                        f"no longer measures mu; allowed tilt < {MAX_TILT_OVER_MU * mu:.3g} (0.05 is the working "
                        f"value; set expected_mu if the friction is known to differ)")
    choices["tilt"] = (f"a body force {s:g} M g along x on every grain from the first shaking period on (F/N = s), "
                       f"in the one fix gravity with g and the tray's pseudo-force: acceleration g (s + Gamma cos w t, "
                       f"0, -1); mu from the drift at linear order, v = a w beta(Gamma/mu) s/mu")
    if s == 0.0:
        warnings.append("tilt = 0: the layer does not drift; the run measures the floor's friction mu_b only (and a "
                        "drift of zero within its error)")
        return
    if s > LINEAR_TILT_OVER_MU * mu:
        warnings.append(f"tilt = {s:g} is {s / mu:.2f} of {friction.describe()}, above the measured linear range "
                        f"(s/mu <= {LINEAR_TILT_OVER_MU:g}: mu from the drift read 10% low at s/mu = 0.27; "
                        f"docs/scene.md); "
                        f"lower the tilt (0.05 is the working value)")
    if gamma <= mu:
        warnings.append(f"Gamma = a w^2/g = {gamma:.3f} <= {friction.describe()}: the slider model predicts no drift "
                        f"(beta = 0); the run will measure only mu >= Gamma")


def periods_layout(si: RunParameters, period_s: float, smallest_radius_m: float, rayleigh_s: float,
                   choices: dict[str, str]) -> dict[str, Any]:
    """The timestep and step counts: a period of whole force samples and frames, settling and shaking in periods."""
    dt_max = si.timestep_rayleigh_fraction * rayleigh_s
    unit = math.lcm(SAMPLES_PER_PERIOD * BASAL_EVERY_STEPS, si.frames_per_period)
    steps_per_period = math.ceil(period_s / dt_max / unit) * unit
    dt = period_s / steps_per_period
    settle = si.tribometer_settle_periods * steps_per_period
    shake = si.tribometer_shake_periods * steps_per_period
    if si.tribometer_shake_periods < RELEASE_PERIODS + MIN_PERIODS:
        raise SpecError(f"tribometer_shake_periods = {si.tribometer_shake_periods} leaves fewer than {MIN_PERIODS} "
                        f"periods after the {RELEASE_PERIODS} the analysis always cuts; allowed "
                        f"tribometer_shake_periods >= {RELEASE_PERIODS + MIN_PERIODS}")
    choices["timestep"] = (f"{dt:.4g} s = {dt / rayleigh_s:.3f} t_R of the smallest sphere (limit "
                           f"{si.timestep_rayleigh_fraction:g} t_R), shortened to {steps_per_period} steps per period: "
                           f"{SAMPLES_PER_PERIOD} force samples of {steps_per_period // SAMPLES_PER_PERIOD} steps and "
                           f"{si.frames_per_period} frame(s) a period, so that every period holds whole samples")
    n_steps = settle + shake
    return {"rayleigh_time_s": rayleigh_s, "timestep_s": dt, "steps_per_period": steps_per_period,
            "dump_every_steps": steps_per_period // si.frames_per_period, "settle_steps": settle,
            "shake_steps": shake, "n_steps": n_steps, "shake_start_step": settle, "precompaction_steps": 0,
            "precompaction_steps_per_period": 0, "precompaction_omega_rad_s": 0.0, "precompaction_amplitude_m": 0.0,
            "rest_steps": 0, "basal_every_steps": BASAL_EVERY_STEPS,
            "basal_sample_steps": steps_per_period // SAMPLES_PER_PERIOD, "drift_every_steps": steps_per_period,
            "thermo_every_steps": max(100, int(round(n_steps / 400, -2)))}


def layer_and_box(si: RunParameters, largest_m: float, period_s: float, g: float, insert_packing: float,
                  choices: dict[str, str], warnings: list[str]) -> dict[str, Any]:
    """The mass poured (packing_fraction x H x Lx x Ly x rho), the height it is poured from, the domain."""
    lx, ly, h = si.tribometer_length_m, si.slice_width_m, si.layer_height_m
    insert_mass = si.packing_fraction * h * lx * ly * si.grain_density_kg_m3
    insert_h = h * si.packing_fraction / insert_packing + largest_m
    t_fall = math.sqrt(2.0 * insert_h / g)
    settle_s = si.tribometer_settle_periods * period_s
    if settle_s < 2.0 * t_fall:
        warnings.append(f"tribometer_settle_periods = {si.tribometer_settle_periods} ({settle_s:.3g} s) is short: "
                        f"grains fall from up to {insert_h * 1e3:.3g} mm (free fall {t_fall:.3f} s); settle for at "
                        f"least {math.ceil(2.0 * t_fall / period_s)} periods")
    choices["insertion"] = (f"{insert_mass:.4g} kg = packing_fraction x H x Lx x Ly x rho, poured loose (volume "
                            f"fraction {insert_packing:g}) over the whole box up to {insert_h * 1e3:.3g} mm, settled "
                            f"{si.tribometer_settle_periods} periods before the tilt and the shaking start")
    domain = {"xlo": 0.0, "xhi": lx, "ylo": 0.0, "yhi": ly, "zlo": 0.0, "zhi": insert_h + 20.0 * largest_m}
    choices["domain"] = (f"x periodic over {lx * 1e3:.4g} mm, y periodic over {ly * 1e3:.4g} mm, z shrink-wrapped "
                         f"above {domain['zhi'] * 1e3:.3g} mm so no grain is lost")
    choices["frame"] = ("tray frame: a still floor; gravity, the tray's pseudo-force a w^2 cos(w t) and the tilt "
                        "in one fix gravity, the tray at rest when the shaking starts")
    return {"insert_mass_kg": insert_mass, "insert_height_m": insert_h, "layer_height_m": h, "domain_m": domain,
            "tray_meshes_m": {}}


def tribometer_steps(si: RunParameters, gamma: float, period_s: float, largest_m: float, smallest_radius_m: float,
                     rayleigh_s: float, friction: ExpectedFriction, g: float, insert_packing: float,
                     choices: dict[str, str], warnings: list[str]) -> dict[str, Any]:
    """Every Scene field of a tribometer run that differs from the droplet's steps (module docstring)."""
    _check_scene_keys(si)
    _check_geometry(si, largest_m, choices, warnings)
    check_tilt(si, gamma, friction, choices, warnings)
    steps = periods_layout(si, period_s, smallest_radius_m, rayleigh_s, choices)
    layer = layer_and_box(si, largest_m, period_s, g, insert_packing, choices, warnings)
    return {**steps, **layer}


__all__ = ["LINEAR_TILT_OVER_MU", "MAX_TILT_OVER_MU", "check_tilt", "tribometer_steps"]
