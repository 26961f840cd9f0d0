"""The campaign spec: a TOML file whose only required part is a ``[grid]`` table.

::

    preset = "demo"            # optional: smoke | demo | production (default)
    shake_s = 0.8              # any parameter as a scalar overrides the preset and the default
    [grid]                     # any parameter as a list is a grid axis
    amplitude_mm = [0.25, 0.39]
    frequency_hz = [28]
    section_mm2 = [90]
    seed = [0, 1, 2]           # replicates are an axis too

Every key and its range is in :mod:`campaign.parameters`. Validation raises :class:`SpecError`
with the field, the value, the allowed range with its unit, and what to do.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from campaign.errors import SpecError, did_you_mean
from campaign.parameters import (BY_KEY, DEFAULT_PRESET, MAX_RUNS, PARAMETERS, PRESET_GRIDS, PRESET_NAMES,
                                 PRESETS, Parameter)

TOP_LEVEL_WORDS = ("preset", "grid")


@dataclass(frozen=True)
class Spec:
    """A validated spec: the preset, every non-grid parameter resolved, and the grid axes."""

    preset: str
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    warnings: list[str] = field(default_factory=list)

    def n_runs(self) -> int:
        return math.prod(len(v) for v in self.grid.values())

    def runs(self) -> Iterator[dict[str, Any]]:
        """Every run's complete parameter set (spec keys, spec units), in grid order."""
        keys = list(self.grid)
        for combo in itertools.product(*(self.grid[k] for k in keys)):
            params = dict(self.fixed)
            params.update(zip(keys, combo))
            yield {p.key: params[p.key] for p in PARAMETERS}

    def to_toml(self) -> str:
        """The resolved spec as TOML: every default filled in (stable text for stable input)."""
        doc: dict[str, Any] = {"preset": self.preset}
        doc.update({p.key: self.fixed[p.key] for p in PARAMETERS if p.key in self.fixed})
        doc["grid"] = {k: list(v) for k, v in self.grid.items()}
        header = ("# Resolved campaign spec written by `campaign plan`: every default filled in.\n"
                  "# Plan it again with `campaign plan spec.toml --out <this folder>`.\n")
        return header + tomli_w.dumps(doc)

    def sha256(self) -> str:
        return hashlib.sha256(self.to_toml().encode()).hexdigest()


def _nearest(word: str, options: list[str]) -> str:
    near = did_you_mean(word, options)
    return f"; did you mean {near!r}?" if near else "; valid keys are listed in the README (campaign init writes them all)"


def check_value(param: Parameter, value: Any, where: str) -> Any:
    """Check one value of ``param`` given at ``where`` (e.g. ``grid.amplitude_mm[1]``); return it coerced."""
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
    below = param.low is not None and (value <= param.low if param.low_open else value < param.low)
    above = param.high is not None and (value >= param.high if param.high_open else value > param.high)
    if below or above:
        why = f" ({param.why_range})" if param.why_range else ""
        if param.low == 0 and param.low_open and value <= 0:
            raise SpecError(f"{where} = {value:g}{unit} must be positive: allowed {param.range_text()}{why}")
        raise SpecError(f"{where} = {value:g}{unit} is out of range: allowed {param.range_text()}{why}; "
                        f"change the value or remove the key to use the default")
    return value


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
            fixed[key] = check_value(BY_KEY[key], value, key)
    grid: dict[str, list[Any]] = {}
    for key, values in grid_doc.items():
        if key not in BY_KEY:
            raise SpecError(f"{source}: unknown grid key grid.{key}{_nearest(key, list(BY_KEY))}")
        if not BY_KEY[key].in_run_id:
            raise SpecError(f"{source}: grid.{key} cannot be a grid axis: it is a cost-model figure that changes no "
                            f"run; give one value at the top level ({key} = ...)")
        if not isinstance(values, list):
            values = [values]
        if not values:
            raise SpecError(f"{source}: grid.{key} is empty; give at least one value, "
                            f"allowed {BY_KEY[key].range_text()}")
        checked = [check_value(BY_KEY[key], v, f"grid.{key}[{i}]") for i, v in enumerate(values)]
        if len(set(checked)) != len(checked):
            dup = next(v for v in checked if checked.count(v) > 1)
            raise SpecError(f"{source}: grid.{key} lists {dup!r} twice; each value gives a run, list it once")
        grid[key] = checked
        fixed.pop(key, None)
    n_runs = math.prod(len(v) for v in grid.values()) if grid else 0
    if n_runs == 0:
        raise SpecError(f"{source}: [grid] is empty; give at least amplitude_mm, frequency_hz, section_mm2")
    if n_runs > MAX_RUNS:
        sizes = " x ".join(f"{len(v)} {k}" for k, v in grid.items())
        raise SpecError(f"{source}: the grid holds {n_runs:,} runs ({sizes}), over the limit of "
                        f"{MAX_RUNS:,}; split the campaign or use fewer values per axis")
    return Spec(preset=preset, fixed={k: v for k, v in fixed.items() if k not in grid}, grid=grid)


def read_toml(path: Path, what: str, how_to_write: str) -> dict[str, Any]:
    """The TOML document in ``path``; a :class:`SpecError` naming ``what`` (``spec file``, ``cluster profile``)
    and the file otherwise, with ``how_to_write`` one when it does not exist."""
    try:
        text = path.read_text(encoding="utf-8")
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
    """A stable hash of the parameters that define a run (cost-model keys excluded)."""
    physical = {p.key: params[p.key] for p in PARAMETERS if p.in_run_id}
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
        lines.append(f"# {p.key} = {_toml_value(values[p.key])}")
    lines += ["", "[grid]"]
    for key, axis in PRESET_GRIDS[preset].items():
        lines.append(f"# {BY_KEY[key].doc} [{BY_KEY[key].unit}]")
        lines.append(f"{key} = {_toml_value(axis)}")
    lines.append("# seed = [0, 1, 2]   # replicates")
    return "\n".join(lines) + "\n"


def write_example_spec(path: Path, preset: str = "demo", force: bool = False) -> None:
    """Write :func:`example_spec_text` to ``path`` (refuses to overwrite unless ``force``)."""
    from campaign.atomic import write_text
    path = Path(path)
    if path.exists() and not force:
        raise SpecError(f"{path} exists; choose another --out or pass --force to overwrite it")
    write_text(path, example_spec_text(preset))


def parameter_reference_markdown() -> str:
    """The README's table of every spec key: unit, production default, presets, allowed range, meaning."""
    rows = ["| key | unit | default | smoke | demo | allowed | meaning |", "|---|---|---|---|---|---|---|"]
    for p in PARAMETERS:
        smoke = PRESETS["smoke"].get(p.key, "")
        demo = PRESETS["demo"].get(p.key, "")
        rows.append(f"| `{p.key}` | {p.unit or '-'} | {_toml_value(p.default)} | "
                    f"{'' if smoke == '' else _toml_value(smoke)} | {'' if demo == '' else _toml_value(demo)} | "
                    f"{p.range_text().replace('|', '/')} | {p.doc} |")
    return "\n".join(rows) + "\n"
