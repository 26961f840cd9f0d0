"""What a calibration aims at: the target's conditions, its values and their standard deviations.

Two quantities, each measured in its own scene:

``friction``
    the friction coefficient of a layer of height ``H`` (grain diameters) at a driving point ``(a, f)``: a
    ``mu(H, I)`` law. The tribometer scene measures it directly (a periodic tilted layer of that height).
``spreading``
    the effective friction ``mu_eff`` of a droplet of section ``S`` at ``(a, f)``, from its ``W^3`` slope through
    Eq. (8) (the same inversion for the DEM, the continuum model and measured profiles). The droplet scene.

Targets (``--target``):

``paper``
    the paper's Eq. (10), ``mu = mu_0 + (mu_P(I) - mu_0) (1 - exp(-H/(N d)))`` with ``mu_0 = 0.37``,
    ``N = 7.8`` and ``mu_P(I) = 0.67 - 0.22 (I - 1.5)^2``, at the given ``(a, f)`` points and heights. The
    paper gives no error per point: each has the sd ``--target-sd`` (default 0.01, the last digit of its
    ``mu_0 = 0.37``).
``law:FILE``
    a campaign's ``results/friction_law.json``: its Eq. (9) (``mu_0``, ``N``, ``mu_inf`` per driving condition)
    at the given heights, each point's sd propagated from the parameters' stated errors (the file holds no
    correlations: treated as independent), at least ``--target-sd``.
``runs:DIR``
    the measured points of another campaign ``DIR`` (its ``results/runs.csv``): per condition the mean over its
    seeds and the error of that mean (sd between seeds over sqrt(n); one seed: its run's error bar), at
    least ``--target-sd``. Friction from a
    tribometer campaign, ``mu_eff`` from a droplet campaign. A synthetic target: runs at known parameters.
``profiles:FILE``
    measured profiles ``t_s, x_m, h_m`` through ``postprocess profiles``' analysis: ``mu_eff`` with its error, at
    the profiles' own section and the ``(a, f)`` given.
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign.errors import LayoutError, ReadError, SpecError
from campaign.layout import CampaignLayout
from physics.frictionlaws import MU_0, N_GRAINS, InertialHeightFriction, height_factor
from physics.theory import inertial_number

FRICTION, SPREADING = "friction", "spreading"
#: the scene that measures each quantity
SCENE_OF = {FRICTION: "tribometer", SPREADING: "droplet"}
#: the target kinds of ``--target``
KINDS = ("paper", "law", "runs", "profiles")
DEFAULT_HEIGHTS_D = (2.0, 4.0, 6.0, 8.0, 12.0)
DEFAULT_TARGET_SD = 0.01
#: runs.csv's column naming a run's scene; a runs.csv without it (a campaign before the tribometer) is the droplet's
SCENE_COLUMN = "scene"
DEFAULT_SCENE = "droplet"


@dataclass(frozen=True)
class Observable:
    """Where a scene's run puts a quantity in ``results/runs.csv`` (docs/results.md): the one place a calibration
    reads a run's value, its error, its flag and its layer."""

    quantity: str
    scene: str
    #: the value and its per-run error
    value_column: str
    error_column: str
    #: the run's flag; a value counts only when the flag is one of ``postprocess.spreading.USABLE_FLAGS``
    flag_column: str
    #: the layer's column and the factor to the condition's unit (``layer_unit``): m -> grain diameters needs the
    #: grain diameter (``None``), m2 -> mm2 is 1e6
    layer_column: str
    layer_unit: str
    layer_scale: float | None

    def layer(self, value_si: float, grain_diameter_m: float) -> float:
        """The layer of a runs.csv row in the condition's unit (``H`` in d, or ``S`` in mm2), 6 significant digits."""
        scale = 1.0 / grain_diameter_m if self.layer_scale is None else self.layer_scale
        return float(f"{value_si * scale:.6g}")


#: What each quantity's scene writes (docs/results.md). The tribometer's row (postprocess.tribometer.tribometer_row)
#: holds its drift's mu in ``mu_eff`` and its error (the per-period error, the seed term added in quadrature) in
#: ``mu_eff_stderr``, its flag in ``flag``, ``scene = "tribometer"``, and its planned height H in ``layer_height_m``.
#: Its flags (``postprocess.tribometer.FLAGS``): ``ok``, ``not_linear`` and ``compacting`` keep mu, the droplet's
#: usable flags (``postprocess.spreading.USABLE_FLAGS``); ``no_drift``, ``no_tilt``, ``transient_only`` and
#: ``grains_lost`` give none (tests/test_calibrate_scenes.py checks both against the code). The droplet's row holds
#: its ``W^3`` slope's mu in the same two columns and its section in ``planned_section_m2``.
OBSERVABLES = {
    FRICTION: Observable(FRICTION, SCENE_OF[FRICTION], "mu_eff", "mu_eff_stderr", "flag", "layer_height_m", "d",
                         None),
    SPREADING: Observable(SPREADING, SCENE_OF[SPREADING], "mu_eff", "mu_eff_stderr", "flag", "planned_section_m2",
                          "mm2", 1e6),
}


def scene_rows(table: pd.DataFrame, scene: str) -> pd.DataFrame:
    """The rows of runs.csv ``table`` that ran in ``scene`` (a table without a scene column is the droplet's)."""
    if SCENE_COLUMN not in table.columns:
        return table if scene == DEFAULT_SCENE else table.iloc[0:0]
    return table[table[SCENE_COLUMN].fillna(DEFAULT_SCENE).astype(str) == scene]


def usable(row: dict[str, Any], observable: Observable) -> bool:
    """Whether a runs.csv row gives the observable: finite, its flag a usable one, and run in its scene."""
    from postprocess.spreading import USABLE_FLAGS
    if str(row.get(SCENE_COLUMN) or DEFAULT_SCENE) != observable.scene:
        return False
    try:
        value = float(row.get(observable.value_column, math.nan))
    except (TypeError, ValueError):
        return False
    return math.isfinite(value) and row.get(observable.flag_column) in USABLE_FLAGS


@dataclass(frozen=True)
class Condition:
    """One observable of the target: a driving point and a layer (``H`` in grain diameters, or ``S`` in mm2)."""

    amplitude_mm: float
    frequency_hz: float
    layer: float
    quantity: str

    @property
    def layer_key(self) -> str:
        """The spec key of the layer: ``layer_height_d`` (tribometer) or ``section_mm2`` (droplet)."""
        return "layer_height_d" if self.quantity == FRICTION else "section_mm2"

    @property
    def key(self) -> str:
        unit = "d" if self.quantity == FRICTION else "mm2"
        letter = "H" if self.quantity == FRICTION else "S"
        return f"a{self.amplitude_mm:g}mm_f{self.frequency_hz:g}Hz_{letter}{self.layer:g}{unit}"

    def spec_keys(self) -> dict[str, float]:
        return {"amplitude_mm": self.amplitude_mm, "frequency_hz": self.frequency_hz, self.layer_key: self.layer}


@dataclass(frozen=True)
class Target:
    """The target: its conditions, values and sds (dimensionless friction coefficients), and where it came from."""

    kind: str
    quantity: str
    conditions: tuple[Condition, ...]
    values: tuple[float, ...]
    sds: tuple[float, ...]
    source: str
    grain_diameter_um: float = 300.0

    @property
    def scene(self) -> str:
        return SCENE_OF[self.quantity]

    @property
    def value_array(self) -> np.ndarray:
        return np.array(self.values, float)

    @property
    def sd_array(self) -> np.ndarray:
        return np.array(self.sds, float)

    def driving_points(self) -> list[tuple[float, float]]:
        """The target's ``(a, f)`` pairs, in order of first appearance."""
        return list(dict.fromkeys((c.amplitude_mm, c.frequency_hz) for c in self.conditions))

    def record(self) -> dict[str, Any]:
        return {"kind": self.kind, "quantity": self.quantity, "source": self.source,
                "grain_diameter_um": self.grain_diameter_um,
                "conditions": [{"amplitude_mm": c.amplitude_mm, "frequency_hz": c.frequency_hz, "layer": c.layer,
                                "key": c.key, "value": v, "sd": s}
                               for c, v, s in zip(self.conditions, self.values, self.sds)]}

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> "Target":
        quantity = record["quantity"]
        rows = record["conditions"]
        return cls(kind=record["kind"], quantity=quantity, source=record["source"],
                   grain_diameter_um=float(record.get("grain_diameter_um", 300.0)),
                   conditions=tuple(Condition(float(r["amplitude_mm"]), float(r["frequency_hz"]), float(r["layer"]),
                                              quantity) for r in rows),
                   values=tuple(float(r["value"]) for r in rows), sds=tuple(float(r["sd"]) for r in rows))


def _words(text: str) -> tuple[str, str]:
    kind, _, rest = text.partition(":")
    if kind not in KINDS:
        raise SpecError(f"--target {text!r}: unknown target {kind!r}; give one of paper, law:FILE "
                        f"(a friction_law.json), runs:DIR (another campaign's measured points), profiles:FILE "
                        f"(measured profiles t_s,x_m,h_m)")
    if kind != "paper" and not rest:
        raise SpecError(f"--target {text!r}: {kind} needs a path, e.g. --target {kind}:"
                        f"{'DIR' if kind == 'runs' else 'FILE'}")
    if kind == "paper" and rest:
        raise SpecError(f"--target {text!r}: paper takes no path; its points are --at A_MM,F_HZ and --heights")
    return kind, rest


def _check_heights(heights_d: Sequence[float]) -> tuple[float, ...]:
    """The heights of a law target, each inside the tribometer's ``layer_height_d`` range, none twice."""
    from campaign.planning.parameters import BY_KEY
    key = BY_KEY["layer_height_d"]
    low, high = float(key.low), float(key.high)
    if not heights_d:
        raise SpecError("--heights is empty; give layer heights in grain diameters, e.g. --heights 2,4,6,8,12")
    for h in heights_d:
        if not (math.isfinite(h) and low <= h <= high):
            raise SpecError(f"--heights {h:g} is out of range: allowed {low:g} <= H <= {high:g} grain diameters (the "
                            f"tribometer's layer_height_d); change the value")
    if len(set(heights_d)) != len(heights_d):
        raise SpecError(f"--heights lists a height twice ({', '.join(f'{h:g}' for h in heights_d)}); list each once")
    return tuple(float(h) for h in heights_d)


def _check_sd(sd: float) -> float:
    if not (math.isfinite(sd) and 0 < sd < 1):
        raise SpecError(f"--target-sd {sd!r} must be between 0 and 1 (the standard deviation of a target point, a "
                        f"friction coefficient), e.g. --target-sd {DEFAULT_TARGET_SD:g}")
    return float(sd)


def paper_target(points: Sequence[tuple[float, float]], heights_d: Sequence[float], grain_diameter_um: float,
                 sd: float = DEFAULT_TARGET_SD) -> Target:
    """Eq. (10) at each ``(a, f)`` of ``points`` (mm, Hz) and each height of ``heights_d`` (grain diameters)."""
    heights, sd, d = _check_heights(heights_d), _check_sd(sd), grain_diameter_um * 1e-6
    conditions, values = [], []
    for a_mm, f_hz in points:
        law = InertialHeightFriction.from_driving(a_mm * 1e-3, f_hz, d)
        for h in heights:
            conditions.append(Condition(a_mm, f_hz, h, FRICTION))
            values.append(float(law(h * d)))
    where = ", ".join(f"a = {a:g} mm, f = {f:g} Hz (I = {float(inertial_number(a * 1e-3, f, d)):.3g})"
                      for a, f in points)
    return Target("paper", FRICTION, tuple(conditions), tuple(values), (sd,) * len(values),
                  f"the paper's Eq. (10) (mu_0 = {MU_0:g}, N = {N_GRAINS:g}, mu_P(I) = 0.67 - 0.22 (I - 1.5)^2) at "
                  f"{where}, H = {', '.join(f'{h:g}' for h in heights)} d, sd {sd:g} each", grain_diameter_um)


def _entry(document: dict[str, Any], name: str, path: Path) -> tuple[float, float]:
    entry = document.get(name)
    if not isinstance(entry, dict) or entry.get("value") is None:
        raise ReadError(f"{path}: the law has no value of {name} ({(entry or {}).get('reason', 'missing')}); a "
                        f"target needs a fitted or held Eq. (9): give runs:DIR (the campaign's points) instead")
    return float(entry["value"]), float(entry.get("stderr") or 0.0)


def law_target(path: Path, heights_d: Sequence[float] | None, sd: float = DEFAULT_TARGET_SD) -> Target:
    """A campaign's ``friction_law.json`` (Eq. (9)) at ``heights_d`` (default: 5 heights across its span)."""
    path, sd = Path(path), _check_sd(sd)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SpecError(f"--target law:{path}: no such file; give a campaign's results/friction_law.json "
                        f"(postprocess DIR writes it)") from None
    except (json.JSONDecodeError, UnicodeDecodeError, IsADirectoryError) as exc:
        raise SpecError(f"--target law:{path} is not a friction_law.json ({exc})") from exc
    mu_0, mu_0_err = _entry(document, "mu_0", path)
    n, n_err = _entry(document, "n_grains", path)
    if heights_d is None:
        span = [float(h) for h in document.get("height_span_d") or (2.0, 12.0)]
        heights_d = tuple(float(f"{h:.3g}") for h in np.linspace(max(span[0], 1.0), span[-1], 5))
    heights = _check_heights(heights_d)
    conditions, values, sds = [], [], []
    diameter_um = 300.0
    for entry in document.get("mu_inf", []):
        if entry.get("value") is None:
            continue
        a_mm, f_hz = float(entry["amplitude_m"]) * 1e3, float(entry["frequency_hz"])
        diameter_um = float(entry.get("grain_diameter_m") or 300e-6) * 1e6
        mu_inf, mu_inf_err = float(entry["value"]), float(entry.get("stderr") or 0.0)
        for h in heights:
            zeta = float(height_factor(h, n))
            dzeta_dn = -h / n**2 * math.exp(-h / n)
            value = mu_0 + (mu_inf - mu_0) * zeta
            err = math.sqrt((zeta * mu_inf_err) ** 2 + ((1 - zeta) * mu_0_err) ** 2
                            + ((mu_inf - mu_0) * dzeta_dn * n_err) ** 2)
            conditions.append(Condition(float(f"{a_mm:.6g}"), f_hz, h, FRICTION))
            values.append(value)
            sds.append(max(err, sd))
    if not conditions:
        raise SpecError(f"--target law:{path}: the law has no mu_inf of any driving condition; postprocess the "
                        f"campaign first, or give runs:DIR")
    return Target("law", FRICTION, tuple(conditions), tuple(values), tuple(sds),
                  f"Eq. (9) of {path} (mu_0 = {mu_0:.3g}, N = {n:.3g}), at H = {', '.join(f'{h:g}' for h in heights)} "
                  f"d; sd from its parameters' errors, at least {sd:g}", diameter_um)


def runs_target(directory: Path, sd: float = DEFAULT_TARGET_SD) -> Target:
    """The measured points of campaign ``directory`` (its runs.csv): mean over seeds and its error per condition."""
    layout, sd = CampaignLayout(Path(directory)), _check_sd(sd)
    if not layout.results_table.is_file():
        raise SpecError(f"--target runs:{directory}: {layout.results_table} does not exist; run and postprocess "
                        f"that campaign first (postprocess {directory})")
    table = pd.read_csv(layout.results_table)
    scenes = [q for q in (FRICTION, SPREADING) if len(scene_rows(table, SCENE_OF[q]))]
    if len(scenes) > 1:
        raise SpecError(f"--target runs:{directory}: its runs.csv holds runs of both the tribometer and the droplet "
                        f"scene ({SCENE_COLUMN} column); a target is one scene's: give a campaign of one scene")
    quantity = scenes[0] if scenes else SPREADING
    observable = OBSERVABLES[quantity]
    column = observable.value_column
    if column not in table.columns:
        raise SpecError(f"--target runs:{directory}: its runs.csv has no {column} column; postprocess it again "
                        f"(postprocess {directory})")
    rows = [r for r in scene_rows(table, observable.scene).to_dict("records") if usable(r, observable)]
    table = pd.DataFrame(rows, columns=table.columns)
    layer = observable.layer_column
    if layer not in table.columns or table.empty:
        raise SpecError(f"--target runs:{directory}: no run with a usable {column} (and its {layer}); run and "
                        f"postprocess the campaign, or check its flags")
    conditions, values, sds = [], [], []
    for (a_m, f_hz, layer_value), group in table.groupby(["amplitude_m", "frequency_hz", layer], sort=True):
        mu = group[column].astype(float).to_numpy()
        if mu.size >= 2:
            err = float(np.std(mu, ddof=1) / math.sqrt(mu.size))
        else:  # one seed: its own error bar, when runs.csv has one
            err = float(group[observable.error_column].iloc[0]) if observable.error_column in group.columns \
                else math.nan
        diameter_m = float(group["grain_diameter_m"].iloc[0]) if "grain_diameter_m" in group.columns else 300e-6
        conditions.append(Condition(float(f"{a_m * 1e3:.6g}"), float(f_hz),
                                    observable.layer(float(layer_value), diameter_m), quantity))
        values.append(float(mu.mean()))
        sds.append(max(err, sd) if math.isfinite(err) else sd)
    diameter_um = float(table["grain_diameter_m"].iloc[0]) * 1e6 if "grain_diameter_m" in table.columns else 300.0
    n_seeds = int(table.groupby(["amplitude_m", "frequency_hz", layer]).size().min())
    return Target("runs", quantity, tuple(conditions), tuple(values), tuple(sds),
                  f"the measured {column} of {directory} ({len(table)} runs, at least {n_seeds} seeds per condition; "
                  f"sd the error of the seeds' mean, at least {sd:g})", diameter_um)


def profiles_target(path: Path, point: tuple[float, float], grain_diameter_um: float,
                    sd: float = DEFAULT_TARGET_SD) -> Target:
    """Measured profiles through ``postprocess profiles``' analysis: ``mu_eff`` at their section and ``point``."""
    from postprocess.measured import analyse_measured, check_magnitudes, read_profiles_csv
    path, sd = Path(path), _check_sd(sd)
    a_mm, f_hz = point
    try:
        table = read_profiles_csv(path)
        check_magnitudes(table, grain_diameter_um * 1e-6, path)
    except (ReadError, LayoutError) as exc:
        raise SpecError(f"--target profiles:{path}: {exc}") from exc
    measured = analyse_measured(table, a_mm * 1e-3, f_hz, grain_diameter_um * 1e-6)
    mu, err = float(measured.spreading.mu_eff), float(measured.spreading.mu_eff_stderr)
    if not math.isfinite(mu):
        raise SpecError(f"--target profiles:{path}: the profiles give no mu_eff ({measured.spreading.reason}); a "
                        f"target needs a spreading law")
    section_mm2 = float(f"{measured.section_m2 * 1e6:.3g}")
    return Target("profiles", SPREADING, (Condition(a_mm, f_hz, section_mm2, SPREADING),), (mu,),
                  (max(err, sd) if math.isfinite(err) else sd,),
                  f"the measured profiles {path} at a = {a_mm:g} mm, f = {f_hz:g} Hz: mu_eff {mu:.3f} +- {err:.3f} "
                  f"at S = {section_mm2:g} mm2", grain_diameter_um)


def make_target(text: str, *, points: Sequence[tuple[float, float]], heights_d: Sequence[float] | None,
                grain_diameter_um: float, sd: float = DEFAULT_TARGET_SD) -> Target:
    """The target ``--target text`` names; ``points`` are the ``(a, f)`` of ``--at`` (or the spec's)."""
    kind, rest = _words(text)
    if kind == "paper":
        return paper_target(points, heights_d or DEFAULT_HEIGHTS_D, grain_diameter_um, sd)
    if kind == "law":
        return law_target(Path(rest), heights_d, sd)
    if heights_d is not None:
        raise SpecError(f"--heights is for a law target (paper, law:FILE); {kind}:... brings its own conditions")
    if kind == "runs":
        return runs_target(Path(rest), sd)
    if len(points) != 1:
        raise SpecError(f"--target profiles: give the one driving point of the profiles with --at A_MM,F_HZ")
    return profiles_target(Path(rest), points[0], grain_diameter_um, sd)


__all__ = ["Condition", "DEFAULT_HEIGHTS_D", "DEFAULT_SCENE", "DEFAULT_TARGET_SD", "FRICTION", "KINDS",
           "OBSERVABLES", "Observable", "SCENE_COLUMN", "SCENE_OF", "SPREADING", "scene_rows", "usable", "Target", "make_target", "paper_target", "law_target", "profiles_target",
           "runs_target"]
