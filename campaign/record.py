"""A run's parameters as one typed, frozen record (:class:`RunParameters`), and its run.json read once
(:class:`RunRecord`).

:class:`RunParameters` has one field per spec key, in SI and named by the key's SI name
(:attr:`campaign.planning.parameters.Parameter.si_name`: ``amplitude_mm`` is ``amplitude_m``), in the order
of :data:`~campaign.planning.parameters.PARAMETERS`. The planner makes it from the resolved spec
(:meth:`RunParameters.from_spec`) and writes :meth:`RunParameters.as_si` as run.json's ``si`` block; every
reader makes it back from that block (:meth:`RunParameters.from_si`). A reader that needs several parts of
run.json reads the file once (:meth:`RunRecord.read`) and hands the record down.
"""
from __future__ import annotations

import json
import types
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from campaign.errors import LayoutError
from campaign.layout import RunPaths
from campaign.planning.parameters import BY_KEY, PARAMETERS, Parameter

#: what a reader of a damaged run.json should do
PLAN_AGAIN = ("the file is damaged or was edited by hand: plan the campaign again (campaign plan SPEC --out DIR) "
              "to write it anew")


@dataclass(frozen=True)
class RunParameters:
    """Every parameter of one run in SI, named by its spec key's SI name (run.json's ``si`` block).

    Attributes
    ----------
    amplitude_m : float
        Tray vibration amplitude a [m]; the tray moves as a(cos wt - 1) along x.
    frequency_hz : float
        Tray vibration frequency f [Hz].
    section_m2 : float
        Cross-section S of the layer in the x-z plane, packed-equivalent [m^2].
    box_width_m : float
        Inner width Lx of the confining box along x [m].
    tray_length_m : float
        Length of the tray along x [m]; end walls stand at +-tray_length_m/2.
    grain_diameter_m : float
        Mean grain diameter d [m].
    grain_diameter_rel_spread : float
        Relative standard deviation of the grain diameter [-].
    size_bins : int
        Number of discrete grain sizes [-].
    grain_density_kg_m3 : float
        Grain material density [kg/m^3].
    youngs_modulus_pa : float
        Young's modulus of grains and tray [Pa].
    poisson_ratio : float
        Poisson's ratio of grains and tray [-].
    restitution : float
        Normal coefficient of restitution, grain-grain and grain-tray [-].
    grain_friction : float
        Coulomb friction coefficient grain-grain [-].
    tray_friction : float
        Coulomb friction coefficient grain-tray [-].
    rolling_friction : float
        Rolling friction coefficient (epsd2) [-].
    slice_width_m : float
        Width of the y-periodic slice [m] (the spec's ``slice_width_d`` times d).
    packing_fraction : float
        Packing fraction that turns the section S into a grain mass [-].
    timestep_rayleigh_fraction : float
        Largest timestep as a fraction of the smallest grain's Rayleigh time [-].
    settle_s : float
        Settling time in the confining box [s].
    shake_s : float
        Shaking time after the box is removed [s] (rounded up to whole periods by the planner).
    frames_per_period : int
        Dump frames per vibration period [-].
    seed : int
        Replicate number; sets the LIGGGHTS seeds [-].
    frame : str
        ``"tray"`` (still floor, pseudo-force) or ``"lab"`` (moving floor and end walls).
    precompaction : str
        ``"off"``, ``"x"`` or ``"z"``: the shaking in the box before release.
    precompaction_frequency_hz : float
        Frequency of the pre-compaction shaking [Hz].
    precompaction_gamma : float
        Peak acceleration a w^2/g of the pre-compaction shaking [-].
    precompaction_periods : int
        Periods of pre-compaction shaking [-].
    scene : str
        ``"droplet"`` (the paper's spreading layer) or ``"tribometer"`` (a periodic layer drifting under a tilt).
    layer_height_m : float
        Tribometer: height H of the layer, packed-equivalent [m] (the spec's ``layer_height_d`` times d).
    tilt : float
        Tribometer: the body force along x as a fraction of g, s = F/N [-].
    tribometer_length_m : float
        Tribometer: length Lx of the x-periodic box [m] (the spec's ``tribometer_length_d`` times d).
    tribometer_settle_periods : int
        Tribometer: settling time after the pour, in vibration periods [-].
    tribometer_shake_periods : int
        Tribometer: shaking time, in vibration periods [-].
    grain_shape : str
        ``"sphere"``, or ``"clump2"``, ``"clump3"``, ``"clump4"``: rigid clumps of 2-4 overlapping spheres.
    floor_rolling_friction : float or None
        Rolling friction coefficient grain-floor [-]; None when the spec leaves it unset (then ``rolling_friction``).
    throughput_particle_steps_per_core_s : float or None
        LIGGGHTS throughput the cost estimates assume [particle-steps/(core s)]; None: the measured curve.
    expected_mu : float or None
        Basal friction mu_eff the planner's warnings assume [-]; None when the spec leaves it unset.
    """

    amplitude_m: float
    frequency_hz: float
    section_m2: float
    box_width_m: float
    tray_length_m: float
    grain_diameter_m: float
    grain_diameter_rel_spread: float
    size_bins: int
    grain_density_kg_m3: float
    youngs_modulus_pa: float
    poisson_ratio: float
    restitution: float
    grain_friction: float
    tray_friction: float
    rolling_friction: float
    slice_width_m: float
    packing_fraction: float
    timestep_rayleigh_fraction: float
    settle_s: float
    shake_s: float
    frames_per_period: int
    seed: int
    frame: str
    precompaction: str
    precompaction_frequency_hz: float
    precompaction_gamma: float
    precompaction_periods: int
    scene: str
    layer_height_m: float
    tilt: float
    tribometer_length_m: float
    tribometer_settle_periods: int
    tribometer_shake_periods: int
    grain_shape: str
    floor_rolling_friction: float | None
    throughput_particle_steps_per_core_s: float | None
    expected_mu: float | None

    @classmethod
    def from_spec(cls, params: Mapping[str, Any]) -> "RunParameters":
        """The parameters of a run from its resolved spec keys in the spec's units (``amplitude_mm``, ...).

        A key in grain diameters (``slice_width_d``, ``layer_height_d``, ``tribometer_length_d``) is multiplied by
        the grain diameter; every other key by its SI factor
        (:attr:`~campaign.planning.parameters.Parameter.to_si`). The values are otherwise taken as the spec
        resolved them.
        """
        diameter_m = params["grain_diameter_um"] * BY_KEY["grain_diameter_um"].to_si
        return cls(**{p.si_name: _in_si(p, params[p.key], diameter_m) for p in PARAMETERS})

    @classmethod
    def from_si(cls, si: Any, where: str = "run.json") -> "RunParameters":
        """The parameters from a run.json ``si`` block (``where`` names the file in messages).

        A key the block lacks (a run.json written before the key existed) takes the key's default in SI.
        Raises :class:`~campaign.errors.LayoutError` naming the key, the value and what to do when a value
        has the wrong type (a number where a string belongs, a fraction where a whole number belongs) or
        is not one of its key's choices; keys the block holds beyond these are left out.
        """
        if not isinstance(si, Mapping):
            raise LayoutError(f"{where}: si = {_shown(si)} is not the object of the run's parameters in SI; "
                              f"{PLAN_AGAIN}")
        values: dict[str, Any] = {}
        for p in PARAMETERS:
            if p.si_name in si:
                values[p.si_name] = _checked(p, si[p.si_name], where)
        diameter_m = values.get("grain_diameter_m", _in_si(BY_KEY["grain_diameter_um"],
                                                           BY_KEY["grain_diameter_um"].default, 0.0))
        for p in PARAMETERS:
            values.setdefault(p.si_name, _in_si(p, p.default, diameter_m))
        return cls(**values)

    def as_si(self) -> dict[str, Any]:
        """The ``si`` block run.json stores: SI name -> value, in the order of the spec keys."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _in_si(param: Parameter, value: Any, diameter_m: float) -> Any:
    """``value`` of ``param`` (in the spec's unit) in SI; a key in grain diameters (unit ``d``) needs the diameter."""
    if param.unit == "d":
        return value * diameter_m
    if param.kind is float and param.to_si != 1.0 and value is not None:
        return value * param.to_si
    return value


def _shown(value: Any) -> str:
    return json.dumps(value, default=repr)[:40]


def _checked(param: Parameter, value: Any, where: str) -> Any:
    """``value`` of ``param``'s SI name in run.json, as its field's type; :class:`LayoutError` if it has none."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if param.kind is str:
        if isinstance(value, str) and (param.choices is None or value in param.choices):
            return value
        expected = param.range_text() if param.choices else "a string"
    elif param.kind is int:
        if number and (isinstance(value, int) or value.is_integer()):
            return int(value)
        expected = "a whole number"
    elif number:
        return float(value)
    elif value is None and param.default is None:
        return None
    else:
        expected = "a number, or null when the spec leaves it unset" if param.default is None else "a number"
    raise LayoutError(f"{where}: si.{param.si_name} = {_shown(value)} must be {expected}; {PLAN_AGAIN}")


def _mapping(value: Any) -> Mapping[str, Any]:
    """A block of run.json as a read-only mapping (empty when the file holds no object there)."""
    return types.MappingProxyType(dict(value) if isinstance(value, Mapping) else {})


@dataclass(frozen=True)
class RunRecord:
    """One run's run.json (docs/run-json.md), read once.

    Attributes
    ----------
    run_id : str
        The run's id (its folder's name).
    parameters : RunParameters
        The ``si`` block, typed.
    spec_parameters : Mapping
        The ``parameters`` block: the resolved spec keys in the spec's own units (``amplitude_mm``).
    derived : Mapping
        The ``derived`` block (the planner's :class:`~campaign.planning.scene.Scene` numbers); empty when
        run.json holds none, and each reader checks the numbers it needs.
    choices : Mapping
        One sentence per modelling choice.
    warnings : tuple of str
        The planner's warnings for this run.
    provenance : Mapping
        Hashes and versions of the plan (``deck_sha256``, ``liggghts_version``, ...).
    study_overrides : Mapping
        The keys beyond their production range (a stability study's runs only; else empty).
    defaulted : frozenset of str
        The SI names the ``si`` block lacked, which took their defaults (a run.json older than the key).
    """

    run_id: str
    parameters: RunParameters
    spec_parameters: Mapping[str, Any] = field(default_factory=lambda: _mapping(None))
    derived: Mapping[str, Any] = field(default_factory=lambda: _mapping(None))
    choices: Mapping[str, Any] = field(default_factory=lambda: _mapping(None))
    warnings: tuple[str, ...] = ()
    provenance: Mapping[str, Any] = field(default_factory=lambda: _mapping(None))
    study_overrides: Mapping[str, Any] = field(default_factory=lambda: _mapping(None))
    defaulted: frozenset[str] = frozenset()

    @classmethod
    def read(cls, paths: RunPaths) -> "RunRecord":
        """The run.json of ``paths``; :class:`~campaign.errors.LayoutError` naming the file if it is missing or
        damaged (:meth:`campaign.layout.RunPaths.read_run_json`), or naming the key of a value of the wrong type."""
        return cls.from_json(paths.read_run_json(), paths.run_id, str(paths.run_json))

    @classmethod
    def from_json(cls, record: Mapping[str, Any], run_id: str, where: str = "run.json") -> "RunRecord":
        """The record of run ``run_id`` from run.json's object ``record`` (``where`` names the file in messages)."""
        si = record.get("si")
        warnings = record.get("warnings")
        return cls(run_id=run_id, parameters=RunParameters.from_si(si, where),
                   spec_parameters=_mapping(record.get("parameters")), derived=_mapping(record.get("derived")),
                   choices=_mapping(record.get("choices")),
                   warnings=tuple(str(w) for w in warnings) if isinstance(warnings, list) else (),
                   provenance=_mapping(record.get("provenance")),
                   study_overrides=_mapping(record.get("study_overrides")),
                   defaulted=frozenset(p.si_name for p in PARAMETERS if p.si_name not in si))


__all__ = ["PLAN_AGAIN", "RunParameters", "RunRecord"]
