"""Every spec key: unit, SI conversion, default, allowed range and meaning. The README table is made from here.

A key's unit is in its name (``amplitude_mm``). Defaults are the ``production`` scene; the
``smoke`` and ``demo`` presets override the scene scale (box, slice, durations), never the physics
of the grains. Sources: the paper ("Spreading of a granular droplet") for the sand and the tray,
``../shared/notes/liggghts-3.8-facts.md`` for what LIGGGHTS 3.8 needs (rolling friction, seeds).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Parameter:
    """One spec key.

    ``low``/``high`` bound the value; ``low_open``/``high_open`` make a bound strict.
    ``in_run_id`` is False for keys that change neither the deck nor the physics (cost model).
    """

    key: str
    si_name: str
    to_si: float
    unit: str
    kind: type
    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    in_run_id: bool = True
    why_range: str = ""
    #: the bounds a stability study may reach ([ladder] beyond_limits); None: the production bound holds
    study_low: float | None = None
    study_high: float | None = None
    why_study: str = ""

    @property
    def has_study_range(self) -> bool:
        return self.study_low is not None or self.study_high is not None

    def beyond_production(self, value: Any) -> bool:
        """Whether ``value`` lies outside the production range (only possible in a stability study)."""
        if not self.has_study_range or isinstance(value, str):
            return False
        below = self.low is not None and (value <= self.low if self.low_open else value < self.low)
        above = self.high is not None and (value >= self.high if self.high_open else value > self.high)
        return below or above
    #: For a key whose default is unset (None): the value an example spec shows, and the README's default text.
    example: Any = None
    unset: str = ""
    #: the switch of an optional stage this key belongs to (``precompaction``): while the switch is ``"off"`` the
    #: key changes no deck and stays out of the run id, so runs planned before the stage existed keep their ids
    stage: str | None = None
    #: the scenes this key belongs to (``("droplet",)``: the droplet's section, box and tray); None: every scene. In
    #: another scene the key changes no deck and stays out of the run id
    scenes: tuple[str, ...] | None = None

    def range_text(self) -> str:
        """The allowed range in words, with the unit: ``0 < value <= 5 mm``."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        unit = f" {self.unit}" if self.unit else ""
        if self.low is not None and self.high is not None:
            lo = "<" if self.low_open else "<="
            hi = "<" if self.high_open else "<="
            return f"{_fmt(self.low)} {lo} {self.key} {hi} {_fmt(self.high)}{unit}"
        if self.low is not None:
            return f"{self.key} {'>' if self.low_open else '>='} {_fmt(self.low)}{unit}"
        if self.high is not None:
            return f"{self.key} {'<' if self.high_open else '<='} {_fmt(self.high)}{unit}"
        return "any value"


def _fmt(x: float) -> str:
    return f"{x:g}"


def _p(key: str, si_name: str, to_si: float, unit: str, kind: type, default: Any, doc: str,
       **kw: Any) -> Parameter:
    return Parameter(key, si_name, to_si, unit, kind, default, doc, **kw)


#: The scenes (``scene``): the droplet spreading from a confining box (the paper), and the tribometer, a layer periodic
#: in x and y drifting under a small tilt (docs/scene.md)
SCENES = ("droplet", "tribometer")
DROPLET, TRIBOMETER = ("droplet",), ("tribometer",)
#: The grain shapes (``grain_shape``): spheres, or rigid clumps of 2, 3 or 4 equal overlapping spheres
GRAIN_SHAPES = ("sphere", "clump2", "clump3", "clump4")

PARAMETERS: tuple[Parameter, ...] = (
    # --- vibration and layer (the paper's control parameters a, f, S) ---
    _p("amplitude_mm", "amplitude_m", 1e-3, "mm", float, 0.39,
       "tray vibration amplitude a (tray motion a(cos wt - 1) along x)", low=0.0, high=5.0, low_open=True,
       why_range="the paper reaches 1 mm; beyond 5 mm the slice model and timestep choice are untested"),
    _p("frequency_hz", "frequency_hz", 1.0, "Hz", float, 28.0,
       "tray vibration frequency f (the paper uses 15-30 Hz)", low=1.0, high=200.0),
    _p("section_mm2", "section_m2", 1e-6, "mm2", float, 90.0,
       "cross-section S of the layer in the x-z plane (packed-equivalent), the paper's S", low=0.0,
       high=10000.0, low_open=True, scenes=DROPLET),
    _p("box_width_mm", "box_width_m", 1e-3, "mm", float, 40.0,
       "inner width Lx of the confining box along x (the paper: 40 mm)", low=0.0, high=1000.0, low_open=True,
       scenes=DROPLET),
    _p("tray_length_mm", "tray_length_m", 1e-3, "mm", float, 200.0,
       "length of the tray along x; end walls stand at +-tray_length/2", low=0.0, high=5000.0, low_open=True,
       scenes=DROPLET),
    # --- grains (Fontainebleau-like sand) ---
    _p("grain_diameter_um", "grain_diameter_m", 1e-6, "um", float, 300.0,
       "mean grain diameter d (the paper: about 300 um)", low=10.0, high=10000.0),
    _p("grain_diameter_rel_spread", "grain_diameter_rel_spread", 1.0, "", float, 0.1,
       "relative standard deviation of the (Gaussian, truncated at +-2 sigma) grain diameter", low=0.0,
       high=0.3, why_range="above 0.3 the truncated Gaussian reaches diameters below 0.4 d"),
    _p("size_bins", "size_bins", 1.0, "", int, 5,
       "number of discrete grain sizes that represent the distribution", low=1, high=12,
       why_range="LIGGGHTS 3.8 mixes discrete templates; 12 was checked to work"),
    _p("grain_density_kg_m3", "grain_density_kg_m3", 1.0, "kg/m3", float, 2650.0,
       "grain material density (quartz)", low=100.0, high=20000.0),
    _p("youngs_modulus_pa", "youngs_modulus_pa", 1.0, "Pa", float, 2e6,
       "Young's modulus of grains and tray (soft grains: 2e6 Pa gives mu_eff within 2% of 5e7 Pa's on the demo "
       "and smoke ladders, at a quarter of 5e7 Pa's cost; docs/fidelity.md)", low=1e5, high=1e12,
       why_range="below 1e5 Pa grains overlap by several percent of d (docs/fidelity.md)",
       study_low=1e3, why_study="the stability map of docs/fidelity.md goes down to where grains overlap by "
       "several percent of d; a softer bed sinks into itself"),
    _p("poisson_ratio", "poisson_ratio", 1.0, "", float, 0.3, "Poisson's ratio of grains and tray",
       low=0.0, high=0.5, low_open=True, high_open=True),
    _p("restitution", "restitution", 1.0, "", float, 0.6,
       "normal coefficient of restitution, grain-grain and grain-tray", low=0.05, high=1.0),
    _p("grain_friction", "grain_friction", 1.0, "", float, 0.66,
       "Coulomb friction coefficient grain-grain (the paper's static friction of the sand, mu_s = 0.66)",
       low=0.0, high=2.0),
    _p("tray_friction", "tray_friction", 1.0, "", float, 0.60,
       "Coulomb friction coefficient grain-tray (the paper's dynamic friction, mu_d = 0.60)",
       low=0.0, high=2.0),
    _p("rolling_friction", "rolling_friction", 1.0, "", float, 0.2,
       "rolling friction coefficient (epsd2); stands in for grain angularity: without it spheres have "
       "no angle of repose", low=0.0, high=1.0),
    # --- scene and numerics (model knobs the ladder will chart) ---
    _p("slice_width_d", "slice_width_m", None, "d", float, 3.0,
       "width of the y-periodic slice in grain diameters (3 d: within 1% of 6 d in mu_eff on the demo and smoke "
       "ladders; 2 d doubles to triples the seeds' scatter; docs/fidelity.md)", low=1.0, high=200.0),
    _p("packing_fraction", "packing_fraction", 1.0, "", float, 0.6,
       "packing fraction used to turn the section S into a grain mass", low=0.3, high=0.74),
    _p("timestep_rayleigh_fraction", "timestep_rayleigh_fraction", 1.0, "", float, 0.35,
       "largest timestep as a fraction of the Rayleigh time of the smallest grain (the actual step is "
       "shortened to fit a whole number of steps per period; 0.35: within 2% of 0.1 in mu_eff on the demo and "
       "smoke ladders, every bed at rest; docs/fidelity.md)", low=0.0, high=0.5, low_open=True,
       why_range="above about 0.5 t_R Hertz contacts are not resolved (at 2 t_R the bed explodes)",
       study_high=3.0, why_study="the stability map of docs/fidelity.md spans 0.1-3 t_R; beyond, every grain "
       "is lost within a few steps and there is nothing left to map"),
    _p("settle_s", "settle_s", 1.0, "s", float, 0.2,
       "settling time in the confining box before it is removed", low=0.0, high=100.0, low_open=True,
       scenes=DROPLET),
    _p("shake_s", "shake_s", 1.0, "s", float, 3.0,
       "shaking time after the box is removed (rounded up to whole periods)", low=0.0, high=1000.0,
       low_open=True, scenes=DROPLET),
    _p("frames_per_period", "frames_per_period", 1.0, "", int, 1,
       "dump frames per vibration period (1 = stroboscopic, same tray phase every frame)", low=1, high=100),
    _p("seed", "seed", 1.0, "", int, 0,
       "replicate number; sets the LIGGGHTS seeds (primes above 10000, all distinct)", low=0, high=100000),
    _p("frame", "frame", 1.0, "", str, "tray",
       "'tray': still floor and end walls, the pseudo-force m a w^2 cos(wt) on the grains; 'lab': the floor and "
       "end walls as meshes moving together as a(cos wt - 1)",
       choices=("tray", "lab")),
    # --- preparation: an optional stage in the confining box before release (README: why it is off) ---
    _p("precompaction", "precompaction", 1.0, "", str, "off",
       "pre-compaction in the confining box before release: 'x' shakes it horizontally (the paper's preparation, "
       "40 Hz for a minute), 'z' vertically; 'off' releases the poured, settled layer",
       choices=("off", "x", "z"), stage="precompaction"),
    _p("precompaction_frequency_hz", "precompaction_frequency_hz", 1.0, "Hz", float, 40.0,
       "frequency of the pre-compaction shaking (the paper: 40 Hz)", low=1.0, high=200.0, stage="precompaction"),
    _p("precompaction_gamma", "precompaction_gamma", 1.0, "", float, 1.5,
       "peak acceleration a w^2/g of the pre-compaction shaking", low=0.0, high=5.0, low_open=True,
       stage="precompaction",
       why_range="measured at 1.5, 2 and 3; above 5 grains are thrown out of the box"),
    _p("precompaction_periods", "precompaction_periods", 1.0, "", int, 20,
       "periods of pre-compaction shaking (the paper's minute at 40 Hz is 2400), then 0.02 s at rest in the box",
       low=1, high=10000, stage="precompaction"),
    # --- the scene: the droplet (default) or the tribometer, a periodic layer drifting under a tilt (docs/scene.md) ---
    _p("scene", "scene", 1.0, "", str, "droplet",
       "'droplet': the paper's layer released from a confining box, mu from its spreading (Eq. (8)); 'tribometer': a "
       "layer periodic in x and y on the same floor, shaken the same way, tilted by a small body force, mu from its "
       "drift (docs/scene.md)", choices=SCENES, stage="scene"),
    _p("layer_height_d", "layer_height_m", None, "d", float, 6.0,
       "tribometer: height H of the layer (packed-equivalent, at packing_fraction) in grain diameters",
       low=1.0, high=100.0, scenes=TRIBOMETER,
       why_range="below 1 d there is no layer; above 100 d the run costs hours and the droplet's layers are 3-12 d"),
    _p("tilt", "tilt", 1.0, "", float, 0.05,
       "tribometer: the tilt s, a body force s g along x on every grain (F/N = s); linear response needs s well "
       "below mu (s <= 0.1 measured linear; docs/scene.md)", low=0.0, high=0.5, high_open=True, scenes=TRIBOMETER,
       why_range="the layer must not slide on the tilt alone (s < mu); the planner refuses s >= mu/2 and warns "
                 "above the linear range"),
    _p("tribometer_length_d", "tribometer_length_m", None, "d", float, 10.0,
       "tribometer: length Lx of the x-periodic box in grain diameters (its width along y is slice_width_d)",
       low=4.0, high=1000.0, scenes=TRIBOMETER,
       why_range="a box under 4 d lets a grain touch its own periodic image"),
    _p("tribometer_settle_periods", "tribometer_settle_periods", 1.0, "periods", int, 3,
       "tribometer: settling time after the pour, in vibration periods, before tilt and shaking start",
       low=1, high=1000, scenes=TRIBOMETER),
    _p("tribometer_shake_periods", "tribometer_shake_periods", 1.0, "periods", int, 40,
       "tribometer: shaking time in vibration periods (the drift is measured over the periods after the transient)",
       low=8, high=100000, scenes=TRIBOMETER,
       why_range="the analysis cuts at least 2 periods of transient and needs 4 blocks of periods after it"),
    # --- grain shape: spheres or clumps of overlapping spheres, in either scene ---
    _p("grain_shape", "grain_shape", 1.0, "", str, "sphere",
       "'sphere', or 'clump2' / 'clump3' / 'clump4': rigid clumps of 2, 3 or 4 equal overlapping spheres "
       "(a dumbbell, a triangle, a tetrahedron) of the same volume-equivalent diameter and size distribution, "
       "an angular grain (fix multisphere: serial runs only)", choices=GRAIN_SHAPES, stage="grain_shape"),
    _p("floor_rolling_friction", "floor_rolling_friction", 1.0, "", float, None,
       "rolling friction coefficient grain-floor (epsd2), apart from the grain-grain rolling_friction; unset: "
       "rolling_friction", low=0.0, high=1.0, example=0.2, unset="unset: rolling_friction"),
    # --- cost model (changes no deck) ---
    _p("throughput_particle_steps_per_core_s", "throughput_particle_steps_per_core_s", 1.0,
       "particle-steps/(core s)", float, None,
       "LIGGGHTS throughput the cost estimates assume, in particle-steps per CPU second; unset: the curve measured "
       "against the grain count (docs/fidelity.md), scaled to this campaign's finished runs", low=1e3,
       high=1e10, in_run_id=False, example=4.2e6, unset="unset: the measured curve"),
    _p("expected_mu", "expected_mu", 1.0, "", float, None,
       "basal friction mu_eff the planner's warnings and `campaign predict` assume (the threshold of spreading "
       "is Gamma = mu_eff, not tray_friction); unset: the median mu_eff of this campaign's measured runs, else "
       "0.70, the DEM's mu_eff with the default contacts", low=0.05, high=2.0, in_run_id=False,
       why_range="the continuum model's step count explodes for a tiny mu; the paper's mu stays within 30% of 0.6",
       example=0.7, unset="unset: measured, else 0.7"),
)

BY_KEY: dict[str, Parameter] = {p.key: p for p in PARAMETERS}


def is_active(param: Parameter, params: dict[str, Any]) -> bool:
    """Whether ``param`` changes the run ``params`` describe: always, unless its stage is switched off (its switch at
    the switch's default: ``precompaction = "off"``, ``scene = "droplet"``, ``grain_shape = "sphere"``), it belongs
    to another scene, or it is a key left unset (``floor_rolling_friction``: the value of another key)."""
    if param.scenes is not None and params.get("scene", BY_KEY["scene"].default) not in param.scenes:
        return False
    if param.stage is not None and params[param.stage] == BY_KEY[param.stage].default:
        return False
    return not (param.default is None and params.get(param.key) is None)

#: Scene scale per preset: explicit keys in the spec override these.
PRESETS: dict[str, dict[str, Any]] = {
    "smoke": {"box_width_mm": 8.0, "tray_length_mm": 30.0, "slice_width_d": 3.0, "size_bins": 3,
              "settle_s": 0.09, "shake_s": 0.15},
    "demo": {"box_width_mm": 16.0, "tray_length_mm": 60.0, "slice_width_d": 3.0, "size_bins": 4,
             "settle_s": 0.12, "shake_s": 0.6, "frames_per_period": 4},
    "production": {},
}

#: The grid `campaign init` writes for each preset (a small campaign of that scale).
PRESET_GRIDS: dict[str, dict[str, list[Any]]] = {
    "smoke": {"amplitude_mm": [0.39], "frequency_hz": [28.0], "section_mm2": [10.0]},
    "demo": {"amplitude_mm": [0.3, 0.5], "frequency_hz": [28.0], "section_mm2": [16.0, 32.0]},
    "production": {"amplitude_mm": [0.3, 0.39, 0.5, 0.7], "frequency_hz": [24.0, 28.0],
                   "section_mm2": [90.0]},
}

PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)
DEFAULT_PRESET = "production"
MAX_RUNS = 1_000_000
