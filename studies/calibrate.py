"""``campaign calibrate`` as one study: batches of evaluations until the posterior is stable or the budget spent.

The loop (docs/calibration.md):

1. **Ask** a batch: CMA-ES in the unit box proposes ``batch_size`` points (:mod:`studies.calibration_sampler`);
   once the posterior has been stable for a batch (after at least :data:`MIN_SEARCH_BATCHES`), one last
   **refinement** batch is drawn from it instead, its covariance doubled. The batch's points are written
   (``batches/<n>.json``) before anything runs, with the sampler's state.
2. **Check the cost**: the planner's estimate of the batch's runs not yet done, against the budget left; a batch
   that would overrun it is not started.
3. **Evaluate** every point at every target condition and seed (:mod:`studies.calibration_evaluators`: the DEM
   plans, runs and waits through the execution layer, then postprocesses; the continuum rung computes).
4. **Record** the batch's rows in the ledger, tell the sampler each point's chi-square (the target's sd and the
   seeds' measured noise of a mean combined), and fit the posterior to every evaluation so far
   (:mod:`studies.calibration_posterior`).

Killed at any moment, the same command resumes: finished batches are read from the ledger, an asked batch is
evaluated again (its done runs kept), the sampler is restored from its pickle (or rebuilt by replaying the ledger),
so that the calibration ends with the posterior an unkilled one would have reached.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import filelock
import numpy as np
import pandas as pd

from campaign import atomic
from campaign.errors import SpecError
from campaign.layout import CalibrationPaths, CampaignLayout
from studies.calibration_evaluators import Evaluator
from studies.calibration_ledger import Batch, CalibrationRequest, Ledger, write_request
from studies.calibration_posterior import (Posterior, chi_square, is_stable, refinement_points,
                                           response_surface_posterior)
from studies.calibration_sampler import CmaSampler, to_physical

Say = Callable[[str], None]

#: search batches before the stability rule may end the search
MIN_SEARCH_BATCHES = 3
SEARCH, REFINE = "search", "refine"
BATCH_COLUMNS = ["batch", "kind", "points", "runs", "new_runs", "reused_runs", "failed_runs", "core_hours",
                 "cumulative_core_hours", "evaluations_used", "chi2_min", "stable"]


@dataclass
class CalibrationResult:
    """What a calibration reached: its posterior (None with too few evaluations), why it stopped, its batches."""

    request: CalibrationRequest
    posterior: Posterior | None
    stop_reason: str
    batches: pd.DataFrame
    paths: CalibrationPaths
    spent_core_hours: float
    history: list[Posterior | None] = field(default_factory=list)


class _State:
    """The calibration's working state, made again from the folder at every start."""

    def __init__(self, request: CalibrationRequest, paths: CalibrationPaths) -> None:
        self.request, self.paths = request, paths
        self.target = request.target_object()
        self.keys = [c.key for c in self.target.conditions]
        self.ledger = Ledger.read(paths, request.names)

    def observations(self, upto: int | None = None):
        batches = None if upto is None else [b for b in self.ledger.batches if b <= upto]
        return self.ledger.observations(self.keys, self.request.seeds, batches)

    def selection_sd(self, upto: int | None = None) -> np.ndarray:
        mean_sd = self.observations(upto).mean_sd(self.request.seeds)
        return np.sqrt(self.target.sd_array**2 + mean_sd**2)

    def posterior(self, upto: int | None = None) -> Posterior | None:
        obs = self.observations(upto)
        if len(obs.theta) == 0:
            return None
        return response_surface_posterior(self.request.names, obs.theta, obs.means, self.target.value_array,
                                          self.target.sd_array, self.selection_sd(upto), self.request.low,
                                          self.request.high)

    def objective(self, batch: Batch) -> list[float]:
        """Each point's chi-square against the target (NaN for a point with a failed condition), with the noise
        of a seeds' mean measured up to this batch."""
        obs = self.observations(batch.number)
        sd = self.selection_sd(batch.number)
        by_point = {point: i for i, (b, point) in enumerate(obs.where) if b == batch.number}
        return [float(chi_square(obs.means[by_point[k]], self.target.value_array, sd)[0]) if k in by_point
                else math.nan for k in range(len(batch.points))]


def _sampler(state: _State, search_batches: list[Batch]) -> CmaSampler:
    """The sampler as it was after the last told batch: its pickle, else the ledger replayed."""
    request, paths = state.request, state.paths
    dimension = len(request.ranges)
    sampler = None
    if paths.sampler.is_file():
        sampler = CmaSampler.loads(paths.sampler.read_bytes())
    if sampler is None:
        history = [(b.unit, state.objective(b)) for b in search_batches]
        return CmaSampler.replay(dimension, request.batch_size, request.sampler_seed, history)
    for batch in search_batches[sampler.told:]:  # recorded, but killed before the sampler was told
        asked = sampler.ask()
        if not np.allclose(np.array(asked.unit), np.array(batch.unit), atol=1e-12):
            raise SpecError(f"{paths.sampler} does not match batch {batch.number} of the ledger; delete it and "
                            f"resume (the ledger is replayed)")
        sampler.tell(asked, state.objective(batch))
    return sampler


def _points(request: CalibrationRequest, values: np.ndarray) -> tuple[dict[str, float], ...]:
    return tuple({r.name: r.rounded(v) for r, v in zip(request.ranges, row)} for row in np.atleast_2d(values))


def _batch_row(state: _State, batch: Batch, posterior: Posterior | None, stable: bool) -> dict[str, object]:
    table = state.ledger.table[state.ledger.table["batch"] == batch.number]
    runs = table[table["run_id"] != ""] if (table["run_id"] != "").any() else table
    return {"batch": batch.number, "kind": batch.kind, "points": len(batch.points), "runs": len(runs),
            "new_runs": int(((runs["reused_from"] == "") & (runs["state"] == "done")).sum()),
            "reused_runs": int((runs["reused_from"] != "").sum()),
            "failed_runs": int((runs["state"] != "done").sum()),
            "core_hours": state.ledger.core_hours(batch.number),
            "cumulative_core_hours": state.ledger.core_hours() if batch.number == max(state.ledger.batches)
            else float(state.ledger.table[state.ledger.table["batch"] <= batch.number]["core_s"].sum()) / 3600,
            "evaluations_used": posterior.n_used if posterior is not None else 0,
            "chi2_min": posterior.chi2_min if posterior is not None else math.nan, "stable": stable}


def _say_batch(say: Say, request: CalibrationRequest, row: dict[str, object], posterior: Posterior | None) -> None:
    text = (f"batch {row['batch']} ({row['kind']}): {row['points']} points, {row['runs']} evaluations "
            f"({row['reused_runs']} reused, {row['failed_runs']} failed), {float(row['core_hours']):.3f} core-h "
            f"(total {float(row['cumulative_core_hours']):.3f} of {request.budget_core_hours:g})")
    if posterior is not None:
        text += "; " + ", ".join(f"{n} = {m:.4g} +- {s:.2g}{'' if ok else ' (not identified)'}"
                                 for n, m, s, ok in zip(posterior.names, posterior.mean, posterior.sd,
                                                        posterior.identified))
        text += f"; chi2_min {posterior.chi2_min:.3g} for {posterior.dof} dof"
    say(text)


def calibrate(request: CalibrationRequest, evaluator: Evaluator, out: Path, *, say: Say = print) -> CalibrationResult:
    """Run (or resume) the calibration ``request`` in ``out`` with ``evaluator`` (see the module docstring)."""
    paths = CampaignLayout(Path(out)).calibration
    paths.root.mkdir(parents=True, exist_ok=True)
    lock = filelock.FileLock(str(paths.lock))
    try:
        lock.acquire(timeout=0)
    except filelock.Timeout:
        raise SpecError(f"another campaign calibrate works in {out} (it holds {paths.lock}); wait for it, or "
                        f"calibrate into another --out folder") from None
    try:
        return _loop(write_request(paths, request), evaluator, paths, say)
    finally:
        lock.release()


def _loop(request: CalibrationRequest, evaluator: Evaluator, paths: CalibrationPaths, say: Say) -> CalibrationResult:
    state = _State(request, paths)
    finished = state.ledger.batches
    if finished != list(range(len(finished))):
        raise SpecError(f"{paths.evaluations} holds batches {finished}, not 0..{len(finished) - 1}; it was edited: "
                        f"calibrate into a new --out folder")
    batches = [Batch.read(paths, n) for n in finished]
    if any(b is None for b in batches):
        raise SpecError(f"{paths.batches_dir} lacks the points of a recorded batch; calibrate into a new --out folder")
    sampler = _sampler(state, [b for b in batches if b is not None and b.kind == SEARCH])
    history = [state.posterior(n) for n in finished]
    move = request.tolerance
    rows = [_batch_row(state, b, p, _stable(history, i, move)) for i, (b, p) in enumerate(zip(batches, history))]
    stop_reason = ""
    number = len(finished)
    while not stop_reason:
        last_kind = batches[-1].kind if batches else None
        if last_kind == REFINE:
            stop_reason = "stable, then refined by one batch drawn from the posterior"
            break
        if number >= request.max_batches:
            stop_reason = (f"--max-batches {request.max_batches} reached before the posterior was stable; the same "
                           f"command with a larger --max-batches continues")
            break
        batch = Batch.read(paths, number)
        if batch is None:
            kind = REFINE if number >= MIN_SEARCH_BATCHES and _stable(history, len(history) - 1, move) else SEARCH
            if kind == SEARCH:
                asked = sampler.ask()
                values = to_physical(np.array(asked.unit), request.low, request.high)
                batch = Batch(number, SEARCH, _points(request, values), asked.unit)
            else:
                rng = np.random.default_rng([request.sampler_seed, number])
                drawn = refinement_points(history[-1], request.batch_size, request.low, request.high, rng)
                batch = Batch(number, REFINE, _points(request, drawn))
        spent = state.ledger.core_hours()
        estimate = evaluator.estimate_core_hours(batch.points)
        if spent + estimate > request.budget_core_hours + 1e-12:
            stop_reason = (f"budget: batch {number} would cost ~{estimate:.3g} core-hours and {spent:.3g} of "
                           f"{request.budget_core_hours:g} are spent; the same command with a larger --budget "
                           f"continues")
            break
        batch.write(paths)
        if batch.kind == SEARCH:
            atomic.write_bytes(paths.sampler, sampler.dumps())
        say(f"batch {number} ({batch.kind}) starts: {len(batch.points)} points, ~{estimate:.3g} core-hours")
        earlier = [p for b in batches for p in b.points]  # type: ignore[union-attr]
        results = evaluator.evaluate(batch.points, earlier)
        state.ledger.add(batch, results, state.keys)
        state.ledger.write(paths)
        state.ledger = Ledger.read(paths, request.names)  # the ledger as written is the truth, also for a resumed one
        if batch.kind == SEARCH:
            asked = sampler.ask()  # the pending batch (asked again if the state was saved before the ask)
            if not np.allclose(np.array(asked.unit), np.array(batch.unit), atol=1e-12):
                raise SpecError(f"{paths.sampler} does not match {paths.batch(number)}; delete the sampler's state "
                                f"and resume (the ledger is replayed)")
            sampler.tell(asked, state.objective(batch))
            atomic.write_bytes(paths.sampler, sampler.dumps())
        batches.append(batch)
        history.append(state.posterior(number))
        rows.append(_batch_row(state, batch, history[-1], _stable(history, number, move)))
        atomic.write_text(paths.batches, pd.DataFrame(rows, columns=BATCH_COLUMNS).to_csv(index=False,
                                                                                          float_format="%.6g"))
        _say_batch(say, request, rows[-1], history[-1])
        number += 1
    table = pd.DataFrame(rows, columns=BATCH_COLUMNS)
    atomic.write_text(paths.batches, table.to_csv(index=False, float_format="%.6g"))
    return CalibrationResult(request, history[-1] if history else None, stop_reason, table, paths,
                             state.ledger.core_hours(), history)


def _stable(history: list[Posterior | None], index: int, move_sd: float) -> bool:
    """Whether the posterior after batch ``index`` is stable against the one before (:func:`is_stable`)."""
    if index < 1 or index >= len(history) or history[index] is None:
        return False
    return is_stable(history[index - 1], history[index], move_sd)  # type: ignore[arg-type]


__all__ = ["BATCH_COLUMNS", "CalibrationResult", "MIN_SEARCH_BATCHES", "calibrate"]
