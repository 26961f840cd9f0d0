"""A calibration's record: what was asked (``request.json``), and the ledger of every evaluation
(``evaluations.csv``), the truth from which the posterior, the figure and the report are made again at any time.

The ledger has one row per seed of each target condition of each evaluated point: the batch, the point's
parameters, the condition, the seed, the measured value, the run's state and id, the CPU it cost this calibration
and where a run done before came from. A batch's rows are written together, after its last run ended, so that a
calibration killed in the middle of a batch finds none of them and evaluates the batch again: its finished runs
are then found done in their folders, never run twice (:mod:`studies.calibration_evaluators`).
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.errors import SpecError
from campaign.layout import CalibrationPaths
from studies.calibration_evaluators import RunResult
from studies.calibration_target import Target

LEDGER_COLUMNS = ["batch", "kind", "point", "condition", "seed", "value", "state", "run_id", "note", "core_s",
                  "reused_from"]
#: the request's fields a resumed calibration may change (the others must be as the folder recorded them)
CHANGEABLE = ("budget_core_hours", "max_batches", "reuse")


@dataclass(frozen=True)
class Range:
    """One calibrated parameter: its name and the box of the search, in the key's own units."""

    name: str
    low: float
    high: float
    integer: bool = False

    @property
    def digits(self) -> int:
        """Decimals a proposed value is rounded to: 1e-4 of the range or finer (so that run ids repeat)."""
        return max(0, math.ceil(-math.log10((self.high - self.low) / 1e4)))

    def rounded(self, value: float) -> float | int:
        value = min(max(float(value), self.low), self.high)
        return int(round(value)) if self.integer else round(value, self.digits)


@dataclass(frozen=True)
class CalibrationRequest:
    """What ``campaign calibrate`` was asked (``request.json``)."""

    spec: str
    spec_document: dict[str, Any]
    target: dict[str, Any]
    ranges: tuple[Range, ...]
    model: str = "dem"
    seeds: int = 2
    batch_size: int = 8
    budget_core_hours: float = 1.0
    max_batches: int = 10
    tolerance: float = 0.2
    sampler_seed: int = 1
    continuum_noise: float = 0.0
    reuse: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.ranges)

    @property
    def low(self) -> np.ndarray:
        return np.array([r.low for r in self.ranges], float)

    @property
    def high(self) -> np.ndarray:
        return np.array([r.high for r in self.ranges], float)

    @property
    def seed_numbers(self) -> tuple[int, ...]:
        return tuple(range(self.seeds))

    def target_object(self) -> Target:
        return Target.from_record(self.target)

    def record(self) -> dict[str, Any]:
        record = asdict(self)
        record["ranges"] = [asdict(r) for r in self.ranges]
        record["reuse"] = list(self.reuse)
        return record

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> "CalibrationRequest":
        values = dict(record)
        values["ranges"] = tuple(Range(**r) for r in record["ranges"])
        values["reuse"] = tuple(record.get("reuse", ()))
        return cls(**values)

    def differences(self, other: "CalibrationRequest") -> list[str]:
        """The fields, other than :data:`CHANGEABLE`, in which ``other`` differs from this request."""
        mine, theirs = self.record(), other.record()
        return [k for k in mine if k not in CHANGEABLE and mine[k] != theirs.get(k)]


def write_request(paths: CalibrationPaths, request: CalibrationRequest) -> CalibrationRequest:
    """Record ``request``, or check it against the one the folder holds (a resumed calibration): the same request
    but for the budget, the batch limit and the reused campaigns. Returns the request to follow."""
    if paths.request.is_file():
        try:
            recorded = CalibrationRequest.from_record(json.loads(paths.request.read_text(encoding="utf-8")))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise SpecError(f"{paths.request} is damaged ({exc}); calibrate into a new --out folder") from exc
        changed = recorded.differences(request)
        if changed:
            shown = "; ".join(f"{k}: recorded {recorded.record()[k]!r}, now {request.record()[k]!r}"
                              for k in changed)
            raise SpecError(f"{paths.root.parent} holds a calibration asked differently ({shown[:600]}); "
                            f"resume it with the same arguments (only --budget, --max-batches and --reuse may "
                            f"change), or calibrate into a new --out folder")
    atomic.write_json(paths.request, request.record())
    return request


@dataclass(frozen=True)
class Batch:
    """One batch as asked: its number, kind (``search``: the sampler's; ``refine``: drawn from the posterior),
    the points in the parameters' units and, for a search batch, the sampler's unit-box coordinates."""

    number: int
    kind: str
    points: tuple[dict[str, float], ...]
    unit: tuple[tuple[float, ...], ...] = ()

    def write(self, paths: CalibrationPaths) -> None:
        atomic.write_json(paths.batch(self.number), {"number": self.number, "kind": self.kind,
                                                     "points": list(self.points), "unit": list(self.unit)})

    @classmethod
    def read(cls, paths: CalibrationPaths, number: int) -> "Batch | None":
        try:
            record = json.loads(paths.batch(number).read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        return cls(int(record["number"]), str(record["kind"]), tuple(dict(p) for p in record["points"]),
                   tuple(tuple(u) for u in record.get("unit", ())))


@dataclass
class Ledger:
    """The evaluations so far (``evaluations.csv``), with the request's parameter names as columns."""

    names: tuple[str, ...]
    table: pd.DataFrame = field(default_factory=pd.DataFrame)

    @classmethod
    def read(cls, paths: CalibrationPaths, names: Sequence[str]) -> "Ledger":
        columns = LEDGER_COLUMNS[:4] + list(names) + LEDGER_COLUMNS[4:]
        if not paths.evaluations.is_file():
            return cls(tuple(names), pd.DataFrame(columns=columns))
        table = pd.read_csv(paths.evaluations, keep_default_na=False, na_values=[""],
                            dtype={"run_id": str, "note": str, "reused_from": str, "kind": str, "state": str})
        for text in ("run_id", "note", "reused_from"):
            table[text] = table[text].fillna("")
        return cls(tuple(names), table[columns])

    @property
    def batches(self) -> list[int]:
        return sorted(int(b) for b in self.table["batch"].unique()) if len(self.table) else []

    def add(self, batch: Batch, results: Sequence[RunResult], condition_keys: Sequence[str]) -> None:
        rows = []
        for r in results:
            theta = batch.points[r.point]
            rows.append({"batch": batch.number, "kind": batch.kind, "point": r.point,
                         "condition": condition_keys[r.condition], **{n: theta[n] for n in self.names},
                         "seed": r.seed, "value": r.value, "state": r.state, "run_id": r.run_id, "note": r.note,
                         "core_s": r.core_s, "reused_from": r.reused_from})
        new = pd.DataFrame(rows, columns=self.table.columns)
        kept = self.table[self.table["batch"] != batch.number]
        self.table = pd.concat([kept, new], ignore_index=True) if len(kept) else new

    def write(self, paths: CalibrationPaths) -> None:
        atomic.write_text(paths.evaluations, self.table.to_csv(index=False, float_format="%.10g"))

    def observations(self, condition_keys: Sequence[str], seeds: int,
                     batches: Sequence[int] | None = None) -> "Observations":
        """Every point whose every condition has at least one usable seed: parameters, the seeds' means, and the
        seeds' values (NaN where a run failed)."""
        table = self.table if batches is None else self.table[self.table["batch"].isin(list(batches))]
        p, m = len(self.names), len(condition_keys)
        index = {key: i for i, key in enumerate(condition_keys)}
        condition = table["condition"].map(index).to_numpy(float)
        seed = table["seed"].to_numpy(float)
        usable = np.isfinite(condition) & (seed < seeds)
        table = table[usable]
        condition, seed = condition[usable].astype(int), seed[usable].astype(int)
        pairs = table["batch"].to_numpy(np.int64) * 1_000_000 + table["point"].to_numpy(np.int64)
        keys, first, inverse = np.unique(pairs, return_index=True, return_inverse=True)
        grid = np.full((keys.size, m, seeds), np.nan)
        grid[inverse, condition, seed] = table["value"].to_numpy(float)
        complete = np.all(np.isfinite(grid).any(axis=2), axis=1)
        theta = table[list(self.names)].to_numpy(float)[first][complete].reshape(-1, p)
        grid = grid[complete]
        with np.errstate(invalid="ignore"):
            means = np.nanmean(grid, axis=2) if grid.size else np.empty((0, m))
        where = [(int(k // 1_000_000), int(k % 1_000_000)) for k in keys[complete]]
        return Observations(theta, means.reshape(-1, m), grid.reshape(-1, m, seeds), where)

    def core_hours(self, batch: int | None = None) -> float:
        table = self.table if batch is None else self.table[self.table["batch"] == batch]
        return float(pd.to_numeric(table["core_s"], errors="coerce").fillna(0).sum()) / 3600.0


@dataclass(frozen=True)
class Observations:
    """The usable points: parameters (n, p), the seeds' means (n, m), the seeds' values (n, m, K)."""

    theta: np.ndarray
    means: np.ndarray
    values: np.ndarray
    where: list[tuple[int, int]]

    def seed_sd(self) -> np.ndarray:
        """The seeds' sd per condition (m), pooled over every point with two seeds or more (NaN without)."""
        finite = np.isfinite(self.values)
        counts = finite.sum(axis=2)
        centred = np.where(finite, self.values - self.means[:, :, None], 0.0)
        squares = np.sum(centred**2, axis=2)
        dof = np.clip(counts - 1, 0, None)
        total = dof.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, squares.sum(axis=0) / total, np.nan) ** 0.5

    def mean_sd(self, seeds: int) -> np.ndarray:
        """The sd of a point's mean over ``seeds`` seeds (m): the pooled seed sd over sqrt(seeds), 0 if unknown."""
        sd = self.seed_sd()
        return np.where(np.isfinite(sd), sd / math.sqrt(seeds), 0.0)


__all__ = ["Batch", "CalibrationRequest", "LEDGER_COLUMNS", "Ledger", "Observations", "Range", "write_request"]
