"""``campaign predict DIR``: the continuum model's W(t) and W^3 slope for every planned run.

For each run of the manifest, the layer of section ``S`` is released from the confining box of
width ``L`` (a rectangle) and spread by the continuum model (:mod:`physics.continuum`) with an
assumed basal friction: ``--mu`` if given, else :func:`campaign.planning.assumed_friction.expected_friction` (the
spec's ``expected_mu``, else the campaign's measured ``mu_eff`` at that point or the nearest, else
0.70). Written beside the manifest:

* ``DIR/prediction.csv``: one row per run: ``run_id, mu_assumed, mu_source, w3_slope_m3_s,
  transient_s, required_shake_s, planned_shake_s, enough_shaking, skipped`` (``skipped``: why a run
  was not predicted, empty for the others).
* ``DIR/predictions/<run_id>.csv``: ``t_s, width_m, height_m`` (second-moment width and maximum
  height) over ``[0, max(planned_shake_s, required_shake_s)]``, so a run planned too short still
  shows when the spreading law would have been measurable.

How long to shake (:func:`physics.continuum.required_shake_time_s`): the rectangle needs ``1.4 tau`` to come within 5%
of the parabola (``tau = L^3/(72 S U)``, see :data:`physics.continuum.RECTANGLE_TRANSIENT_TAU`);
then the W^3 slope needs a window to be fitted over: ``tau`` (``W^3`` grows by ``L^3`` in it) and at
least :data:`physics.continuum.MEASURING_WINDOW_PERIODS` vibration periods, whichever is longer. ``w3_slope_m3_s`` is
fitted to the model's W^3 over that window, and equals Eq. (8) to about 1e-3. A run whose ``mu`` is
at or above ``Gamma`` does not spread: slope 0, transient and required time ``inf``.

Each run has a time budget (``--budget-s``, :data:`DEFAULT_BUDGET_S`): the model's steps are estimated
before it starts (:func:`estimated_seconds`, from the scheme's stable step and the step time measured on
this machine) and a run over the budget is skipped, as is one that reaches its step limit (the budget
again) or whose run.json is damaged. Skipped runs are named with the reason, the others predicted.
"""
from __future__ import annotations

import csv
import io
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from campaign.atomic import write_text
from campaign.errors import LayoutError, RunError, SpecError
from campaign.planning.assumed_friction import DEFAULT_EXPECTED_MU, ExpectedFriction, expected_friction, measured_runs
from campaign.layout import PREDICTIONS, CampaignLayout
from campaign.record import RunParameters, RunRecord
from physics.continuum import (MEASURING_WINDOW_PERIODS, RECTANGLE_TRANSIENT_TAU, HeightArgument, SpreadingPrediction,
                               box_release_transient_s, rectangle_profile, required_shake_time_s, spread,
                               stable_time_step_s)
from physics.errors import StepLimitError
from physics.frictionlaws import ConstantFriction, FrictionLaw
from physics.grid import cell_centres
from physics.measures import width_from_variance
from physics.theory import gamma, spreading_coefficient_m_s

__all__ = ["DEFAULT_BUDGET_S", "MU_MIN", "MU_MAX", "PREDICTION_COLUMNS", "TRACE_COLUMNS",
           "RunPrediction", "estimated_seconds", "predict_box_release", "predict_run", "predict_campaign",
           "print_prediction_summary"]

#: The assumed friction ``--mu`` must lie in ``[MU_MIN, MU_MAX]`` (dimensionless): the paper's mu stays
#: within 30% of mu_d = 0.6; a tiny mu makes U, the grid and the step count explode (1e-4: minutes).
MU_MIN, MU_MAX = 0.05, 2.0
PREDICTION_COLUMNS = ("run_id", "mu_assumed", "mu_source", "w3_slope_m3_s", "transient_s", "required_shake_s",
                      "planned_shake_s", "enough_shaking", "skipped")
#: Seconds of computing one run's prediction may take by default (``campaign predict --budget-s``): a run of
#: the presets takes milliseconds to a second; one planned for 1000 s of shaking at 200 Hz takes hours.
DEFAULT_BUDGET_S = 10.0
#: Courant fraction of the scheme (physics.continuum.spread's default), for the step estimate
COURANT = 0.9
TRACE_COLUMNS = ("t_s", "width_m", "height_m")
_SI_KEYS = ("amplitude_m", "frequency_hz", "section_m2", "box_width_m", "shake_s")


def _grid(amplitude_m: float, frequency_hz: float, section_m2: float, box_width_m: float, duration_s: float,
          law: FrictionLaw, g: float, cells_across_box: int) -> tuple[float, float, float]:
    """(cell width dx (m), half length of the first grid (m), the largest U (m/s)) of a box release."""
    dx = box_width_m / cells_across_box
    h0 = section_m2 / box_width_m
    u_max = float(np.max(spreading_coefficient_m_s(law(np.linspace(0.0, h0, 257)), amplitude_m,
                                                   frequency_hz, g)))
    width_start = width_from_variance(box_width_m**2 / 12.0)  # the rectangle's second-moment width
    width_end = (width_start**3 + 72 * section_m2 * u_max * duration_s) ** (1 / 3)
    return dx, 0.6 * width_end + 8 * dx, u_max


def predict_box_release(amplitude_m: float, frequency_hz: float, section_m2: float, box_width_m: float,
                        duration_s: float, friction: float | FrictionLaw = DEFAULT_EXPECTED_MU,
                        height: HeightArgument = "max",
                        g: float = 9.81, cells_across_box: int = 64, frames: int = 201,
                        max_steps: int = 5_000_000) -> SpreadingPrediction:
    """The continuum model for a layer of section ``S`` released from a box of width ``L``.

    Parameters
    ----------
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    section_m2, box_width_m : float
        Cross-section ``S`` (m^2) and box width ``L`` (m).
    duration_s : float
        Shaking time to predict (s).
    friction, height, g :
        As in :func:`physics.continuum.spread`.
    cells_across_box : int
        Resolution: cells across the initial rectangle (64 gives W^3 slopes to about 1e-4).
    frames : int
        Output times, evenly spaced over ``[0, duration_s]``.
    max_steps : int
        Steps allowed to each integration (:class:`~physics.errors.StepLimitError` beyond).

    Returns
    -------
    SpreadingPrediction
        On a grid that the layer never reaches the ends of (enlarged and re-run if it does).
    """
    law: FrictionLaw = ConstantFriction(friction) if isinstance(friction, (int, float)) else friction
    dx, half_length, _ = _grid(amplitude_m, frequency_hz, section_m2, box_width_m, duration_s, law, g,
                               cells_across_box)
    times = np.linspace(0.0, duration_s, frames)
    for _ in range(8):
        cells = 2 * math.ceil(half_length / dx)
        x = cell_centres(0.5 * cells * dx, cells)
        prediction = spread(x, rectangle_profile(x, box_width_m, section_m2), times, amplitude_m,
                            frequency_hz, law, height=height, g=g, max_steps=max_steps)
        if not prediction.reached_edge:
            return prediction
        half_length *= 1.5
    raise RunError("the continuum layer kept reaching the ends of the grid after 8 enlargements; "
                   "shorten the prediction or assume a larger friction")  # pragma: no cover


def estimated_steps(amplitude_m: float, frequency_hz: float, section_m2: float, box_width_m: float,
                    duration_s: float, mu: float, g: float = 9.81, cells_across_box: int = 64) -> tuple[float, int]:
    """(time steps, grid cells) :func:`predict_box_release` will take, estimated before it starts.

    The stable step ``dx^2/(4 U H)`` grows as the layer flattens: ``H`` stays ``S/L`` until the layer has
    left the box, then follows the parabola's ``3S/(2W)`` with ``W^3 = W0^3 + 72 S U t`` (Eq. (7)); the
    steps are the integral of ``1/dt`` over the duration.
    """
    law = ConstantFriction(mu)
    dx, half_length, u = _grid(amplitude_m, frequency_hz, section_m2, box_width_m, duration_s, law, g,
                               cells_across_box)
    cells = 2 * math.ceil(half_length / dx)
    if u <= 0:
        return 0.0, cells
    t = np.linspace(0.0, duration_s, 401)
    w0 = width_from_variance(box_width_m**2 / 12.0)
    height = np.minimum(section_m2 / box_width_m, 1.5 * section_m2 / (w0**3 + 72 * section_m2 * u * t) ** (1 / 3))
    rate = 1.0 / np.array([COURANT * stable_time_step_s(dx, u, h) for h in height])
    return float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))), cells


_STEP_SECONDS: dict[int, float] = {}


def seconds_per_step(cells: int) -> float:
    """Wall seconds one step of the scheme takes on a grid of ``cells`` cells, measured here (cached per size)."""
    size = 1 << max(6, math.ceil(math.log2(max(cells, 1))))
    if size not in _STEP_SECONDS:
        x = cell_centres(0.05, size)
        h = rectangle_profile(x, 0.02, 1e-5)
        steps = 200
        dt = 0.5 * stable_time_step_s(float(x[1] - x[0]), 0.01, float(h.max()))
        start = time.perf_counter()
        spread(x, h, np.array([0.0, steps * dt]), 0.39e-3, 28.0, 0.6, time_step_s=dt)
        _STEP_SECONDS[size] = (time.perf_counter() - start) / steps * cells / size + 1e-7
    return _STEP_SECONDS[size]


def estimated_seconds(amplitude_m: float, frequency_hz: float, section_m2: float, box_width_m: float,
                      duration_s: float, mu: float) -> tuple[float, float, float]:
    """(wall seconds, time steps, seconds per step) the prediction of one run is expected to take here."""
    steps, cells = estimated_steps(amplitude_m, frequency_hz, section_m2, box_width_m, duration_s, mu)
    per_step = seconds_per_step(cells)
    return steps * per_step, steps, per_step


@dataclass(frozen=True)
class RunPrediction:
    """The continuum prediction of one planned run (SI units)."""

    run_id: str
    mu_assumed: float
    mu_source: str
    w3_slope_m3_s: float
    transient_s: float
    required_shake_s: float
    planned_shake_s: float
    enough_shaking: bool
    t_s: np.ndarray
    width_m: np.ndarray
    height_m: np.ndarray
    tray_length_m: float | None = None
    #: why the run was not predicted (its numbers are then NaN and its arrays empty), else None
    skipped: str | None = None

    @classmethod
    def not_predicted(cls, run_id: str, mu: float, reason: str, planned_shake_s: float = math.nan,
                      mu_source: str = "") -> "RunPrediction":
        empty = np.empty(0)
        return cls(run_id=run_id, mu_assumed=mu, mu_source=mu_source, w3_slope_m3_s=math.nan, transient_s=math.nan,
                   required_shake_s=math.nan, planned_shake_s=planned_shake_s, enough_shaking=False, t_s=empty,
                   width_m=empty, height_m=empty, skipped=reason)

    @property
    def leaves_tray(self) -> bool:
        """The predicted layer grows wider than the tray before the planned shaking ends."""
        if self.tray_length_m is None:
            return False
        return bool(np.any(self.width_m[self.t_s <= self.planned_shake_s] > self.tray_length_m))


def _positive(value: float, name: str, run_id: str) -> float:
    """``value`` of ``si.<name>``; :class:`LayoutError` unless it is a positive number."""
    if not math.isfinite(value) or value <= 0:
        raise LayoutError(f"run {run_id}: si.{name} = {value!r} must be a positive number")
    return value


def _recorded(record: RunRecord) -> RunParameters:
    """The record's parameters; :class:`LayoutError` naming the first of :data:`_SI_KEYS` its run.json lacks."""
    for name in _SI_KEYS:
        if name in record.defaulted:
            raise LayoutError(f"run {record.run_id}: run.json has no usable si.{name}; plan the campaign again "
                              f"(campaign plan)")
    return record.parameters


def predict_run(run_id: str, si: RunParameters, mu: float = DEFAULT_EXPECTED_MU, mu_source: str = "the default",
                budget_s: float = DEFAULT_BUDGET_S) -> RunPrediction:
    """Predict one run from its parameters (run.json's ``si`` block, see docs/run-json.md) with friction ``mu``.

    A run expected to take more than ``budget_s`` seconds here, or that reaches the step limit the budget
    allows, is returned :meth:`~RunPrediction.not_predicted` with the reason; a run whose amplitude,
    frequency, section, box width or shaking time is not a positive number raises :class:`LayoutError`.
    """
    a, f, s, box, shake = (_positive(value, name, run_id) for name, value in zip(
        _SI_KEYS, (si.amplitude_m, si.frequency_hz, si.section_m2, si.box_width_m, si.shake_s)))
    transient = box_release_transient_s(a, f, s, box, mu)
    required = required_shake_time_s(a, f, s, box, mu)
    duration = shake if math.isinf(required) else max(shake, required)
    seconds, steps, per_step = estimated_seconds(a, f, s, box, duration, mu)
    over = (f"over the time budget of {budget_s:g} s per run (--budget-s); raise --budget-s, shorten shake_s or "
            f"assume a larger --mu")
    if seconds > budget_s:
        return RunPrediction.not_predicted(run_id, mu, f"the continuum prediction over {duration:.3g} s would take "
                                                       f"about {seconds:.3g} s ({steps:.3g} time steps), {over}",
                                           shake, mu_source)
    try:
        model = predict_box_release(a, f, s, box, duration, friction=mu,
                                    max_steps=max(1000, int(3 * budget_s / per_step)))
    except StepLimitError as exc:
        return RunPrediction.not_predicted(run_id, mu, f"the continuum prediction with mu = {mu:.3g} over "
                                                       f"{duration:.3g} s needs about {exc.steps_needed:,} time steps "
                                                       f"(limit {exc.max_steps:,}), {over}", shake, mu_source)
    slope = 0.0 if math.isinf(transient) else model.w3_slope_m3_s(start_s=transient)
    return RunPrediction(run_id=run_id, mu_assumed=mu, mu_source=mu_source, w3_slope_m3_s=slope, transient_s=transient,
                         required_shake_s=required, planned_shake_s=shake, enough_shaking=shake >= required,
                         t_s=model.t_s, width_m=model.width_m, height_m=model.max_height_m,
                         tray_length_m=si.tray_length_m)


def _cell(value: Any) -> str:
    return repr(float(value)) if isinstance(value, (float, np.floating)) else str(value)


def _csv(header: tuple[str, ...], rows: list[list[Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[_cell(v) for v in row] for row in rows])
    return buffer.getvalue()


def predict_campaign(campaign_dir: Path, mu: float | None = None,
                     budget_s: float = DEFAULT_BUDGET_S) -> list[RunPrediction]:
    """Predict every planned run of ``campaign_dir`` and write ``prediction.csv`` and ``predictions/``.

    ``mu`` (``--mu``) is assumed for every run when given; else each run's
    :func:`campaign.planning.assumed_friction.expected_friction`.
    Raises :class:`~campaign.errors.SpecError` for a ``mu`` outside ``[MU_MIN, MU_MAX]`` or a ``budget_s``
    that is not positive, and :class:`~campaign.errors.LayoutError` if the folder is not a planned campaign,
    before anything is computed. A run over the time budget, whose run.json is damaged, or of the tribometer scene
(whose periodic layer does not spread) is skipped
    (:attr:`RunPrediction.skipped` says why; its row in prediction.csv too) and the others are predicted.
    """
    if mu is not None and not (isinstance(mu, (int, float)) and math.isfinite(mu) and MU_MIN <= mu <= MU_MAX):
        raise SpecError(f"--mu = {mu!r} is not allowed: the assumed basal friction (dimensionless) must be in "
                        f"[{MU_MIN:g}, {MU_MAX:g}], since the paper's mu stays within 30% of mu_d = 0.6; "
                        f"give e.g. --mu {DEFAULT_EXPECTED_MU:g}, or leave it out to use the measured mu_eff")
    if not (isinstance(budget_s, (int, float)) and math.isfinite(budget_s) and budget_s > 0):
        raise SpecError(f"--budget-s = {budget_s!r} is not allowed: the time budget per run must be above 0 s; "
                        f"the default is {DEFAULT_BUDGET_S:g} s")
    layout = CampaignLayout(campaign_dir).require()
    measured = measured_runs(layout) if mu is None else []
    predictions = []
    for run_id in layout.run_ids():
        try:
            si = _recorded(RunRecord.read(layout.run(run_id)))
            if si.scene == "tribometer":  # a periodic layer does not spread: there is nothing to predict
                predictions.append(RunPrediction.not_predicted(
                    run_id, math.nan if mu is None else mu, "a tribometer run: its periodic layer drifts under the "
                    "tilt and does not spread; the continuum model of the droplet has nothing to predict"))
                continue
            if mu is not None:
                friction = ExpectedFriction(float(mu), "--mu on the command line")
            else:
                a, f = (_positive(value, name, run_id) for name, value in
                        (("amplitude_m", si.amplitude_m), ("frequency_hz", si.frequency_hz)))
                friction = expected_friction(si, float(gamma(a, f)), measured)
            predictions.append(predict_run(run_id, si, friction.mu, friction.source, budget_s))
        except LayoutError as exc:  # this run's file only: the others are predicted
            predictions.append(RunPrediction.not_predicted(run_id, math.nan if mu is None else mu, str(exc)))
    for p in predictions:
        if p.skipped is None:
            rows = [[t, w, h] for t, w, h in zip(p.t_s, p.width_m, p.height_m)]
            write_text(layout.prediction_trace(p.run_id), _csv(TRACE_COLUMNS, rows))
    table = [[p.run_id, p.mu_assumed, p.mu_source, p.w3_slope_m3_s, p.transient_s, p.required_shake_s,
              p.planned_shake_s, p.enough_shaking, p.skipped or ""] for p in predictions]
    write_text(layout.prediction, _csv(PREDICTION_COLUMNS, table))
    return predictions


def print_prediction_summary(predictions: list[RunPrediction], campaign_dir: Path,
                             out: TextIO | None = None, err: TextIO | None = None) -> None:
    """One line per run on ``out``; a warning on ``err`` for runs shaken too briefly or leaving the tray."""
    out = out or sys.stdout
    err = err or sys.stderr
    for p in predictions:
        if p.skipped is not None:
            print(f"campaign predict: skipped {p.run_id}: {p.skipped}", file=err)
            continue
        slope_mm3 = p.w3_slope_m3_s * 1e9
        print(f"{p.run_id}: mu = {p.mu_assumed:.3g} ({p.mu_source}), dW^3/dt = {slope_mm3:.4g} mm^3/s, transient "
              f"{p.transient_s:.3g} s, needs {p.required_shake_s:.3g} s of shaking, planned "
              f"{p.planned_shake_s:.3g} s", file=out)
        if math.isinf(p.required_shake_s):
            print(f"campaign predict: warning: {p.run_id}: mu = {p.mu_assumed:.3g} ({p.mu_source}) >= Gamma: the "
                  f"continuum model predicts no spreading", file=err)
        elif not p.enough_shaking:
            print(f"campaign predict: warning: {p.run_id}: shake_s = {p.planned_shake_s:g} s is shorter than the "
                  f"{p.required_shake_s:.3g} s needed to leave the initial transient and fit the W^3 slope; "
                  f"raise shake_s", file=err)
        if p.leaves_tray:
            print(f"campaign predict: warning: {p.run_id}: the layer is predicted to grow wider than the tray "
                  f"({p.tray_length_m * 1e3:g} mm) before the shaking ends", file=err)  # type: ignore[operator]
    layout = CampaignLayout(campaign_dir)
    done = [p for p in predictions if p.skipped is None]
    skipped = len(predictions) - len(done)
    print(f"wrote {layout.prediction} and {len(done)} files in {layout.prediction.parent / PREDICTIONS}"
          + (f"; skipped {skipped} run(s), named above" if skipped else ""), file=out)

