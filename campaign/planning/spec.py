"""The campaign spec: a TOML file whose only required part is a ``[grid]`` table.

::

    preset = "demo"            # optional: smoke | demo | production (default)
    shake_s = 0.8              # any parameter as a scalar overrides the preset and the default
    [grid]                     # any parameter as a list is a grid axis
    amplitude_mm = [0.25, 0.39]
    frequency_hz = [28]
    section_mm2 = [90]
    seed = [0, 1, 2]           # replicates are an axis too
    [[points]]                 # optional: parameter sets, each crossed with the grid (a design, not a product;
    rolling_friction = 0.1     #   campaign calibrate writes these), every point naming the same keys
    tray_friction = 0.45
    [[points]]
    rolling_friction = 0.2
    tray_friction = 0.6
    [ladder]                   # optional: one knob at a time (campaign ladder writes this table)
    youngs_modulus_pa = [2e7, 5e7]      # each value is a rung: every grid run with this one key changed
    timestep_rayleigh_fraction = [0.1, 1.0]
    beyond_limits = ["timestep_rayleigh_fraction"]   # a stability study: up to the key's study limit

A ``[[points]]`` table names keys the grid does not: each point's runs are the grid's with those keys set, so a
campaign can hold parameter sets that are no product of axes (a calibration's batches). A ``[ladder]`` value
equal to the key's value in the spec is the base rung itself (planned once). A
key named in ``beyond_limits`` may leave its production range, up to its study limits
(:attr:`campaign.planning.parameters.Parameter.study_low`, ``study_high``); such runs record it in run.json
(``study_overrides``) and are expected to fail: that is what a stability study maps.

Every key and its range is in :mod:`campaign.planning.parameters`. Validation raises :class:`SpecError`
with the field, the value, the allowed range with its unit, and what to do.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import tomli_w

from campaign.errors import SpecError, did_you_mean
from campaign.planning.parameters import (BY_KEY, DEFAULT_PRESET, MAX_RUNS, PARAMETERS, PRESET_GRIDS, PRESET_NAMES,
                                 PRESETS, Parameter, is_active)

TOP_LEVEL_WORDS = ("preset", "grid", "points", "ladder")
#: the word of a [ladder] table that names the keys allowed beyond their production range
BEYOND_LIMITS = "beyond_limits"
#: Significant digits a spec's real numbers are kept to: those the deck is written with
#: (:func:`campaign.planning.render.deck_number`), so two values that make the same deck are one value.
SIGNIFICANT_DIGITS = 12


@dataclass(frozen=True)
class Spec:
    """A validated spec: the preset, every non-grid parameter resolved, and the grid axes."""

    preset: str
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    warnings: list[str] = field(default_factory=list)
    #: one knob at a time: key -> the values of its rungs other than the base value (``[ladder]``)
    ladder: dict[str, list[Any]] = field(default_factory=dict)
    #: the ladder keys allowed beyond their production range, up to their study limit
    beyond_limits: tuple[str, ...] = ()
    #: parameter sets, each crossed with the grid (``[[points]]``); every point names the same keys
    points: tuple[dict[str, Any], ...] = ()

    @property
    def point_keys(self) -> list[str]:
        """The keys the points set, in the order of the spec keys (empty without points)."""
        named = set(self.points[0]) if self.points else set()
        return [p.key for p in PARAMETERS if p.key in named]

    def n_grid_runs(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) * max(1, len(self.points))

    def n_runs(self) -> int:
        """Runs of the grid, and of every ladder rung (each rung repeats the grid with one key changed)."""
        return self.n_grid_runs() * (1 + sum(len(v) for v in self.ladder.values()))

    def grid_runs(self) -> Iterator[dict[str, Any]]:
        """The grid's runs (the base rung of a ladder), in grid order; with points, the grid of each point in turn."""
        keys = list(self.grid)
        for point in self.points or ({},):
            for combo in itertools.product(*(self.grid[k] for k in keys)):
                params = dict(self.fixed)
                params.update(point)
                params.update(zip(keys, combo))
                yield {p.key: params[p.key] for p in PARAMETERS}

    def runs(self) -> Iterator[dict[str, Any]]:
        """Every run's complete parameter set (spec keys, spec units): the grid, then each ladder rung's grid."""
        yield from self.grid_runs()
        for key, values in self.ladder.items():
            for value in values:
                for params in self.grid_runs():
                    yield {**params, key: value}

    def id_keys(self, params: dict[str, Any]) -> list[str]:
        """The keys a run's id names besides a, f, S and the seed: the grid axes, the points' keys, and its rung's
        ladder key."""
        return list(self.grid) + self.point_keys + [k for k in self.ladder if params[k] != self.fixed[k]]

    def to_toml(self) -> str:
        """The resolved spec as TOML: every default filled in (stable text for stable input)."""
        doc: dict[str, Any] = {"preset": self.preset}
        doc.update({p.key: self.fixed[p.key] for p in PARAMETERS
                    if p.key in self.fixed and self.fixed[p.key] is not None})  # None: unset (TOML has no null)
        doc["grid"] = {k: list(v) for k, v in self.grid.items()}
        if self.points:
            doc["points"] = [{k: point[k] for k in self.point_keys} for point in self.points]
        if self.ladder:
            doc["ladder"] = {k: list(v) for k, v in self.ladder.items()}
            if self.beyond_limits:
                doc["ladder"][BEYOND_LIMITS] = list(self.beyond_limits)
        header = ("# Resolved campaign spec written by `campaign plan`: every default filled in.\n"
                  "# Plan it again with `campaign plan spec.toml --out <this folder>`.\n")
        return header + tomli_w.dumps(doc)

    def sha256(self) -> str:
        return hashlib.sha256(self.to_toml().encode()).hexdigest()


def _nearest(word: str, options: list[str]) -> str:
    near = did_you_mean(word, options)
    return f"; did you mean {near!r}?" if near else "; valid keys are listed in the README (campaign init writes them all)"


def check_value(param: Parameter, value: Any, where: str, beyond_limits: bool = False) -> Any:
    """Check one value of ``param`` given at ``where`` (e.g. ``grid.amplitude_mm[1]``); return it coerced.

    With ``beyond_limits`` (a ``[ladder]`` key named in ``beyond_limits``) the bounds are the key's study
    limits (:attr:`~campaign.planning.parameters.Parameter.study_low`, ``study_high``) instead of its production range.
    """
    study = param
    if beyond_limits and param.has_study_range:
        param = replace(param, why_range=f"the study limits of {param.key}: {param.why_study}",
                        **({"low": param.study_low, "low_open": False} if param.study_low is not None else {}),
                        **({"high": param.study_high, "high_open": False} if param.study_high is not None else {}))
    unit = f" {param.unit}" if param.unit else ""
    if param.kind is str:
        if not isinstance(value, str):
            raise SpecError(f"{where} = {value!r} must be a string, {param.range_text()}")
        if param.choices and value not in param.choices:
            raise SpecError(f"{where} = {value!r} is not allowed: {param.range_text()}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{where} = {value!r} must be a number ({param.kind.__name__}), "
                        f"allowed {param.range_text()}; write it without quotes")
    if param.kind is int:
        if isinstance(value, float):
            if not value.is_integer():
                raise SpecError(f"{where} = {value!r} must be a whole number, allowed {param.range_text()}")
            value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise SpecError(f"{where} = {value!r} is not a finite number; allowed {param.range_text()}")
    if isinstance(value, float):  # the deck carries 12 significant digits: 0.3900000000000001 is 0.39
        value = float(f"{value:.{SIGNIFICANT_DIGITS}g}")
    below = param.low is not None and (value <= param.low if param.low_open else value < param.low)
    above = param.high is not None and (value >= param.high if param.high_open else value > param.high)
    if below or above:
        why = f" ({param.why_range})" if param.why_range else ""
        if not beyond_limits and study.has_study_range and ((above and study.study_high is not None
                                                             and value <= study.study_high)
                                                            or (below and study.study_low is not None
                                                                and value >= study.study_low)):
            bound = study.study_high if above else study.study_low
            why += (f"; a stability study may go {'up' if above else 'down'} to {_g(bound)}{unit} in a [ladder] "
                    f"table with beyond_limits = [\"{param.key}\"] (campaign ladder --beyond-limits)")
        if param.low == 0 and param.low_open and value <= 0:
            raise SpecError(f"{where} = {value:g}{unit} must be positive: allowed {param.range_text()}{why}")
        raise SpecError(f"{where} = {value:g}{unit} is out of range: allowed {param.range_text()}{why}; "
                        f"change the value or remove the key to use the default")
    return value


def _g(value: float) -> str:
    return f"{value:g}"


@dataclass(frozen=True)
class _Axis:
    """How the messages about one table of varied keys read: ``[grid]`` (runs) or ``[ladder]`` (rungs)."""

    table: str
    role: str
    each: str
    same: str


GRID_AXIS = _Axis("grid", "a grid axis", "each value gives a run", "every value would give the same run")
LADDER_AXIS = _Axis("ladder", "a rung", "each value is a rung", "every rung would be the base run")
POINTS_AXIS = _Axis("points", "a key of points", "each point gives its runs", "every point would give the same runs")


def _check_axis_key(source: str, axis: _Axis, key: str) -> None:
    """Refuse a key of ``[grid]`` or ``[ladder]`` that is no spec key, or a cost-model figure that changes no run."""
    if key not in BY_KEY:
        raise SpecError(f"{source}: unknown {axis.table} key {axis.table}.{key}{_nearest(key, list(BY_KEY))}")
    if not BY_KEY[key].in_run_id:
        raise SpecError(f"{source}: {axis.table}.{key} cannot be {axis.role}: it is a cost-model figure that changes "
                        f"no run; give one value at the top level ({key} = ...)")


def _check_stage_on(source: str, axis: _Axis, key: str, grid: dict[str, list[Any]], fixed: dict[str, Any]) -> None:
    """Refuse varying a key of a stage that is switched off (``precompaction_periods`` while ``precompaction`` is
    ``'off'``), or of a scene the spec does not run (``layer_height_d`` in a droplet spec, ``section_mm2`` in a
    tribometer spec): every value would make the same run."""
    param = BY_KEY[key]
    if param.scenes is not None and "scene" not in grid and fixed["scene"] not in param.scenes:
        scene = fixed["scene"]
        raise SpecError(f"{source}: {axis.table}.{key} is a key of the {' and '.join(param.scenes)} scene, and this "
                        f"spec runs scene = {scene!r}: {axis.same}; set scene = {param.scenes[0]!r}, or drop "
                        f"{axis.table}.{key}"
                        + ("; the tribometer's layer is layer_height_d (in grain diameters), not section_mm2"
                           if key == "section_mm2" else ""))
    stage = param.stage
    off = BY_KEY[stage].default if stage else None
    if stage and key != stage and stage not in grid and fixed[stage] == off:
        others = [c for c in BY_KEY[stage].choices or () if c != off]
        raise SpecError(f"{source}: {axis.table}.{key} varies the {stage} stage, which is off ({stage} = {off!r}): "
                        f"{axis.same}; set {stage} = {others[0]!r} (or another of "
                        f"{', '.join(repr(c) for c in others)}), or drop {axis.table}.{key}")


def _axis_values(source: str, axis: _Axis, key: str, values: Any, beyond_limits: bool = False) -> list[Any]:
    """The checked values of one key of ``[grid]`` or ``[ladder]``: a list (one value is one), not empty, each in
    its range (a stability study's ``beyond_limits`` in its study range), none given twice."""
    if not isinstance(values, list):
        values = [values]
    if not values:
        raise SpecError(f"{source}: {axis.table}.{key} is empty; give at least one value, "
                        f"allowed {BY_KEY[key].range_text()}")
    checked = [check_value(BY_KEY[key], v, f"{axis.table}.{key}[{i}]", beyond_limits=beyond_limits)
               for i, v in enumerate(values)]
    if len(set(checked)) != len(checked):
        dup = next(v for v in checked if checked.count(v) > 1)
        given = [values[i] for i, v in enumerate(checked) if v == dup]
        how = "" if len(set(map(repr, given))) == 1 else (
            f" (given as {' and '.join(map(repr, given))}: equal to {SIGNIFICANT_DIGITS} significant digits, "
            f"the precision of the decks, so they make the same run)")
        raise SpecError(f"{source}: {axis.table}.{key} lists {dup!r} twice{how}; {axis.each}, list it once")
    return checked


def parse_ladder(doc: Any, grid: dict[str, list[Any]], fixed: dict[str, Any],
                 source: str) -> tuple[dict[str, list[Any]], tuple[str, ...]]:
    """The ``[ladder]`` table: each key's rung values other than its base value, and ``beyond_limits``."""
    if not isinstance(doc, dict):
        raise SpecError(f"{source}: ladder must be a table ([ladder]) of keys and lists of values, "
                        f"not {type(doc).__name__}")
    beyond = doc.get(BEYOND_LIMITS, [])
    if not isinstance(beyond, list) or not all(isinstance(k, str) for k in beyond):
        raise SpecError(f"{source}: ladder.{BEYOND_LIMITS} = {beyond!r} must be a list of key names, "
                        f"e.g. [\"timestep_rayleigh_fraction\"]")
    studied = [p.key for p in PARAMETERS if p.has_study_range]
    for key in beyond:
        if key not in doc:
            raise SpecError(f"{source}: ladder.{BEYOND_LIMITS} names {key!r}, which is not a key of [ladder]; "
                            f"name only keys the ladder varies")
        if BY_KEY.get(key) is None or not BY_KEY[key].has_study_range:
            raise SpecError(f"{source}: ladder.{BEYOND_LIMITS} names {key!r}, which has no study limit; only "
                            f"{', '.join(studied)} may leave the production range")
    ladder: dict[str, list[Any]] = {}
    for key, values in doc.items():
        if key == BEYOND_LIMITS:
            continue
        _check_axis_key(source, LADDER_AXIS, key)
        if key in grid:
            raise SpecError(f"{source}: {key} is both a grid axis and a ladder key; a rung changes a key the grid "
                            f"keeps fixed: keep it in one of them")
        _check_stage_on(source, LADDER_AXIS, key, grid, fixed)
        checked = _axis_values(source, LADDER_AXIS, key, values, beyond_limits=key in beyond)
        ladder[key] = [v for v in checked if v != fixed[key]]
    return {k: v for k, v in ladder.items() if v}, tuple(k for k in beyond if ladder.get(k))


def parse_points(doc: Any, grid: dict[str, list[Any]], fixed: dict[str, Any],
                 source: str) -> tuple[dict[str, Any], ...]:
    """The ``[[points]]`` tables: each a set of keys the grid does not vary, every point naming the same keys, each
    value in its key's range, no point given twice."""
    if not isinstance(doc, list) or not doc or not all(isinstance(point, dict) and point for point in doc):
        raise SpecError(f"{source}: points must be a non-empty array of tables ([[points]]), each naming keys and "
                        f"values, e.g. [[points]] rolling_friction = 0.1")
    keys = set(doc[0])
    points: list[dict[str, Any]] = []
    for i, point in enumerate(doc):
        if set(point) != keys:
            differ = sorted(keys ^ set(point))
            raise SpecError(f"{source}: points[{i}] names {', '.join(sorted(point))}, points[0] names "
                            f"{', '.join(sorted(keys))} ({', '.join(differ)} differ); every point names the same "
                            f"keys (give each point every key)")
        checked: dict[str, Any] = {}
        for key, value in point.items():
            if key not in BY_KEY:
                raise SpecError(f"{source}: unknown key points[{i}].{key}{_nearest(key, list(BY_KEY))}")
            if not BY_KEY[key].in_run_id:
                raise SpecError(f"{source}: points[{i}].{key} is a cost-model figure that changes no run; give one "
                                f"value at the top level ({key} = ...)")
            if key in grid:
                raise SpecError(f"{source}: {key} is both a grid axis and a key of points; each point's runs are "
                                f"the grid's with the point's keys set: keep {key} in one of them")
            checked[key] = check_value(BY_KEY[key], value, f"points[{i}].{key}")
        if checked in points:
            raise SpecError(f"{source}: points[{i}] repeats points[{points.index(checked)}] ({checked}); each point "
                            f"gives its runs, list it once")
        points.append(checked)
    for key in sorted(keys):
        _check_stage_on(source, POINTS_AXIS, key, grid, fixed)
    return tuple(points)


def parse_spec(doc: dict[str, Any], source: str = "spec") -> Spec:
    """Validate a parsed TOML document and resolve defaults, the preset and the grid."""
    valid = list(BY_KEY) + list(TOP_LEVEL_WORDS)
    for key in doc:
        if key not in BY_KEY and key not in TOP_LEVEL_WORDS:
            raise SpecError(f"{source}: unknown key {key!r}{_nearest(key, valid)}")
    preset = doc.get("preset", DEFAULT_PRESET)
    if preset not in PRESET_NAMES:
        raise SpecError(f"{source}: preset = {preset!r} is not known; choose one of "
                        f"{', '.join(repr(p) for p in PRESET_NAMES)}")
    grid_doc = doc.get("grid")
    if grid_doc is None:
        raise SpecError(f"{source}: no [grid] table; add one, e.g. [grid] amplitude_mm = [0.39] "
                        f"frequency_hz = [28] section_mm2 = [90]")
    if not isinstance(grid_doc, dict):
        raise SpecError(f"{source}: grid must be a table ([grid]), not {type(grid_doc).__name__}")
    fixed: dict[str, Any] = {p.key: p.default for p in PARAMETERS}
    fixed.update(PRESETS[preset])
    for key, value in doc.items():
        if key in BY_KEY:
            if isinstance(value, list):
                raise SpecError(f"{source}: {key} = {value!r} is a list; put lists under [grid] "
                                f"to vary {key}, or give one value here")
            if key in grid_doc:
                raise SpecError(f"{source}: {key} is given both as a scalar and in [grid]; keep one")
            if isinstance(doc.get("points"), list) and any(isinstance(q, dict) and key in q for q in doc["points"]):
                raise SpecError(f"{source}: {key} is given both as a scalar and in [[points]]; keep one")
            fixed[key] = check_value(BY_KEY[key], value, key)
    grid: dict[str, list[Any]] = {}
    for key, values in grid_doc.items():
        _check_axis_key(source, GRID_AXIS, key)
        grid[key] = _axis_values(source, GRID_AXIS, key, values)
        fixed.pop(key, None)
    for key in grid:
        _check_stage_on(source, GRID_AXIS, key, grid, fixed)
    n_runs = math.prod(len(v) for v in grid.values()) if grid else 0
    if n_runs == 0:
        raise SpecError(f"{source}: [grid] is empty; give at least amplitude_mm, frequency_hz, section_mm2")
    fixed = {k: v for k, v in fixed.items() if k not in grid}
    points = parse_points(doc["points"], grid, fixed, source) if "points" in doc else ()
    if points and "ladder" in doc:
        raise SpecError(f"{source}: a spec holds [[points]] or a [ladder] table, not both; plan the ladder of one "
                        f"point, or the points without rungs")
    for key in points[0] if points else ():
        fixed.pop(key, None)
    n_runs *= max(1, len(points))
    ladder, beyond = parse_ladder(doc["ladder"], grid, fixed, source) if "ladder" in doc else ({}, ())
    n_runs *= 1 + sum(len(v) for v in ladder.values())
    if n_runs > MAX_RUNS:
        sizes = " x ".join(f"{len(v)} {k}" for k, v in grid.items())
        rungs = f" x {1 + sum(len(v) for v in ladder.values())} ladder rungs" if ladder else ""
        raise SpecError(f"{source}: the grid holds {n_runs:,} runs ({sizes}{rungs}), over the limit of "
                        f"{MAX_RUNS:,}; split the campaign or use fewer values per axis")
    return Spec(preset=preset, fixed=fixed, grid=grid, ladder=ladder, beyond_limits=beyond, points=points)


def read_toml(path: Path, what: str, how_to_write: str) -> dict[str, Any]:
    """The TOML document in ``path``; a :class:`SpecError` naming ``what`` (``spec file``, ``cluster profile``)
    and the file otherwise, with ``how_to_write`` one when it does not exist."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (Windows editors) is not part of the TOML
    except FileNotFoundError as exc:
        raise SpecError(f"{what} {path} does not exist; {how_to_write}") from exc
    except UnicodeDecodeError as exc:
        raise SpecError(f"{what} {path} is not UTF-8 text; give the path of a TOML file") from exc
    except OSError as exc:  # a folder, no permission, ...
        raise SpecError(f"{what} {path} cannot be read ({exc.strerror or exc}); give the path of a TOML file") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{what} {path}: not valid TOML: {exc}; fix that line") from exc


def load_spec(path: Path) -> Spec:
    """Read and validate a spec file."""
    path = Path(path)
    return parse_spec(read_toml(path, "spec file", "write one with `campaign init`"), source=str(path))


def run_parameter_hash(params: dict[str, Any]) -> str:
    """A stable hash of the parameters that define a run (cost-model keys and the keys of a stage that is off
    excluded: a run planned before a stage existed keeps its id)."""
    physical = {p.key: params[p.key] for p in PARAMETERS if p.in_run_id and is_active(p, params)}
    return hashlib.sha256(json.dumps(physical, sort_keys=True).encode()).hexdigest()


def _toml_value(value: Any) -> str:
    return tomli_w.dumps({"x": value}).split("=", 1)[1].strip()


def example_spec_text(preset: str) -> str:
    """A commented example spec for ``preset``: its grid, and every other key at its value, commented out."""
    if preset not in PRESET_NAMES:
        raise SpecError(f"preset = {preset!r} is not known; choose one of {', '.join(PRESET_NAMES)}")
    lines = [f"# campaign spec ({preset} preset). Only [grid] is required; every other key has a default.",
             "# Uncomment a key to change it; put any key under [grid] as a list to vary it.",
             f'preset = "{preset}"', ""]
    values = {p.key: p.default for p in PARAMETERS} | PRESETS[preset]
    for p in PARAMETERS:
        if p.key in PRESET_GRIDS[preset]:
            continue
        unit = f" [{p.unit}]" if p.unit else ""
        lines.append(f"# {p.doc}{unit}; allowed {p.range_text()}")
        shown = values[p.key] if values[p.key] is not None else p.example  # an unset key: show a valid value
        lines.append(f"# {p.key} = {_toml_value(shown)}")
    lines += ["", "[grid]"]
    for key, axis in PRESET_GRIDS[preset].items():
        lines.append(f"# {BY_KEY[key].doc} [{BY_KEY[key].unit}]; allowed {BY_KEY[key].range_text()}")
        lines.append(f"{key} = {_toml_value(axis)}")
    lines.append("# seed = [0, 1, 2]   # replicates")
    return "\n".join(lines) + "\n"


def write_example_spec(path: Path, preset: str = "demo", force: bool = False) -> None:
    """Write :func:`example_spec_text` to ``path`` (refuses to overwrite unless ``force``)."""
    from campaign.atomic import write_text
    path = Path(path)
    if path.is_dir():  # bad input, not a failed write: --force cannot overwrite a folder with a file
        raise SpecError(f"cannot use {path}: Is a directory; --out names the spec file to write, e.g. "
                        f"{path / 'campaign.toml'}")
    if path.exists() and not force:
        raise SpecError(f"{path} exists; choose another --out or pass --force to overwrite it")
    write_text(path, example_spec_text(preset))


def parameter_reference_markdown() -> str:
    """The README's table of every spec key: unit, production default, presets, allowed range, meaning."""
    rows = ["| key | unit | default | smoke | demo | allowed | meaning |", "|---|---|---|---|---|---|---|"]
    for p in PARAMETERS:
        smoke = PRESETS["smoke"].get(p.key, "")
        demo = PRESETS["demo"].get(p.key, "")
        default = _toml_value(p.default) if p.default is not None else p.unset
        rows.append(f"| `{p.key}` | {p.unit or '-'} | {default} | "
                    f"{'' if smoke == '' else _toml_value(smoke)} | {'' if demo == '' else _toml_value(demo)} | "
                    f"{p.range_text().replace('|', '/')} | {p.doc} |")
    return "\n".join(rows) + "\n"
