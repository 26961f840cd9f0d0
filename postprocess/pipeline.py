"""``postprocess DIR``: from a campaign's dumps to per-run spreading laws, a table of mu_eff and of points.

For every run whose state is ``done`` (``campaign.running.state``; with ``include_unfinished`` any run with
dumps), in manifest order:

1. per-frame measures (:func:`postprocess.frames.measure_frames`): W from the grains, h(x) and the
   parabola fit, the profile's deviation from the parabola, the core packing phi(t) and
   ``S(t) = V(t) / (L_y phi(t))``;
2. the spreading law, mu_eff with its error, drift and systematic shifts, and the local mu(H)
   (:func:`postprocess.spreading.analyse_spreading`), with ``S`` of the fitted frames.

Outputs, each written atomically: ``results/<run_id>/spreading.csv``, ``local_friction.csv``,
``profiles.csv`` (``t_s, x_m, h_m``: the format ``postprocess profiles`` reads) and ``summary.json``
(the run's row of ``results/runs.csv`` plus details and the dumps' fingerprint); then
``results/runs.csv`` (one row per run, columns in docs/results.md) and ``results/points.csv`` (the seed
replicates of each driving point combined, :mod:`postprocess.points`). A run whose dumps, run.json
and options have the same fingerprint as last time is not read again.

``results/runs.csv`` holds every done run, those that a re-plan left out of the grid too (``in_grid``
False), and those whose dumps are gone (a scratch purge: ``dumps_gone`` True), with their last analysis
from summary.json; such a run is not analysed again (there is nothing to read), and is never dropped. Options other than the defaults (``--every 4``, ``--bin-width-d 3``) write to
``results/variants/<options>/`` (:func:`options_variant`), so that an option never replaces the default
results. One damaged run (its run.json, a dump holding NaN or a grain outside the simulation box, a time
step twice, a frame whose grains or step are not the run's: :mod:`postprocess.frame_checks`) gets a row
flagged ``read_error`` or ``damaged_dump`` with the reason, one these options cannot measure (h(x) in fewer
than 3 bins) ``not_measurable``, and the others go on. A result file that cannot be written (a full disk)
stops the command (:class:`campaign.atomic.WriteError`): what was written before is kept whole.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.errors import LayoutError, ReadError
from campaign.layout import CampaignLayout, ResultPaths, RunPaths
from campaign.record import RunParameters, RunRecord
from campaign.running.state import DAMAGED, DONE
from physics.grains import BIN_WIDTH_DIAMETERS
from physics.linefit import window_median_stderr
from physics.theory import gamma, inertial_number
from postprocess.basal import BASAL_COLUMNS, basal_row
from postprocess.figures.inner import draw_inner_state
from postprocess.frame_checks import DamagedDump, RunExpectation
from postprocess.frames import FrameTable, NotMeasurable, measure_frames
from postprocess.inner_row import CLOSURE_COLUMNS, INNER_COLUMNS, inner_row
from postprocess.options import (PROFILE_OPTIONS, check_bin_holds_grains, check_frame_options,  # noqa: F401
                                 check_profile_options, options_variant)
from postprocess.overlaps import run_overlaps
from postprocess.points import combine_points
from postprocess.run_reads import RunReads
from postprocess.spreading import TRANSIENT_TOLERANCE, SpreadingResult, analyse_spreading
from postprocess.tribometer import TRIBOMETER_COLUMNS, tribometer_row

#: Bump when the analysis changes, so that every run is processed again.
ANALYSIS_VERSION = 10
#: The columns of results/runs.csv, in order (docs/results.md says what each means).
RUN_COLUMNS = ["run_id", "seed", "amplitude_m", "frequency_hz", "section_m2", "gamma", "inertial_number",
               "w3_slope_m3_s", "w3_slope_stderr", "fit_r2", "mu_eff", "mu_eff_stderr", "flag", "reason",
               "mu_drift", "mu_drift_stderr", "mu_sys_section", "mu_sys_width", "mu_sys_start", "w3_slope_change",
               "w3_slope_change_sigmas", "stderr_source", "packing_fraction", "packing_fraction_start",
               "packing_source", "grain_diameter_m", "n_frames", "n_frames_fitted", "transient_end_s",
               "profile_deviation", "residual_centre", "residual_edge", "residual_centre_stderr",
               "residual_edge_stderr", "section_drift", "volume_drift",
               "packing_drift", "section_fit_ratio", "section_start_m2", "planned_section_m2", "in_grid",
               "height_start_m", "height_end_m", "overlap_p99_d", "overlap_max_d", "dumps_gone"]
RUN_COLUMNS += BASAL_COLUMNS  # the floor's force on the layer against mu_eff (postprocess.basal)
RUN_COLUMNS += INNER_COLUMNS + CLOSURE_COLUMNS  # the layer's inner state and the closure (postprocess.inner_row)
RUN_COLUMNS += [c for c in TRIBOMETER_COLUMNS if c not in RUN_COLUMNS]  # the scene; the tribometer's drift

Progress = Callable[[str], None]
def _fingerprint(paths: RunPaths, files: list[Path], options: dict[str, Any]) -> str:
    items = [[p.name, p.stat().st_size, p.stat().st_mtime_ns] for p in files]
    run_json = paths.run_json.stat()
    payload = json.dumps({"dumps": items, "run_json": [run_json.st_size, run_json.st_mtime_ns],
                          "options": options, "version": ANALYSIS_VERSION}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def finite_median(values: pd.Series) -> float:
    """The median of the finite values (NaN when there are none)."""
    finite = values[np.isfinite(values)]
    return float(finite.median()) if len(finite) else math.nan


def analyse_run(table: FrameTable, si: RunParameters, transient_tolerance: float = TRANSIENT_TOLERANCE,
                fit_window: float = 1.0) -> tuple[SpreadingResult, pd.DataFrame]:
    """The spreading law of one run and its spreading.csv table (the frames, with ``in_fit``)."""
    frames = table.frames.copy()
    result = analyse_spreading(frames["t_s"], frames["width_m"], frames["height_m"], frames["profile_deviation"],
                               frames["section_m2"], si.amplitude_m, si.frequency_hz,
                               width_fit_m=frames["width_fit_m"], grain_volume_m3=frames["grain_volume_m3"],
                               packing_fraction=frames["packing_fraction_core"],
                               frames_per_period=si.frames_per_period, noise="integrated",
                               tolerance=transient_tolerance, fit_window=fit_window,
                               grain_diameter_m=si.grain_diameter_m)
    frames["in_fit"] = result.in_fit
    return result, frames


def result_columns(result: SpreadingResult) -> dict[str, Any]:
    """The columns of runs.csv that come from the spreading analysis alone (DEM runs and measured profiles)."""
    change = result.change
    return {"w3_slope_m3_s": result.w3_slope_m3_s, "w3_slope_stderr": result.w3_slope_stderr,
            "fit_r2": result.line.r2, "mu_eff": result.mu_eff, "mu_eff_stderr": result.mu_eff_stderr,
            "flag": result.flag, "reason": result.reason, "mu_drift": result.mu_drift,
            "mu_drift_stderr": result.mu_drift_stderr, "mu_sys_section": result.systematics.section,
            "mu_sys_width": result.systematics.width, "mu_sys_start": result.systematics.start,
            "w3_slope_change": change.difference / result.line.slope if result.line.slope else math.nan,
            "w3_slope_change_sigmas": change.sigmas, "stderr_source": result.line.stderr_source,
            "n_frames": result.n_frames, "n_frames_fitted": result.n_frames_fitted,
            "transient_end_s": result.transient_end_s, "profile_deviation": result.profile_deviation,
            "section_m2": result.section_m2, "section_start_m2": result.section_start_m2,
            "section_drift": result.section_drift}


def run_row(run_id: str, si: RunParameters, table: FrameTable, result: SpreadingResult,
            frames: pd.DataFrame) -> dict[str, Any]:
    """The run's row of runs.csv."""
    a, f, d = si.amplitude_m, si.frequency_hz, si.grain_diameter_m
    fitted = frames[frames["in_fit"]] if len(frames) else frames
    row = {"run_id": run_id, "seed": si.seed, "amplitude_m": a, "frequency_hz": f,
           "gamma": float(gamma(a, f)), "inertial_number": float(inertial_number(a, f, d)),
           "grain_diameter_m": d, "planned_section_m2": si.section_m2}
    row.update(result_columns(result))
    row.update({
        "packing_fraction": finite_median(fitted["packing_fraction"]) if len(fitted) else math.nan,
        "packing_fraction_start": float(frames["packing_fraction"].iloc[0]) if len(frames) else math.nan,
        "packing_source": table.packing_source(frames["in_fit"]) if len(frames) else "",
        "residual_centre": finite_median(fitted["residual_centre"]) if len(fitted) else math.nan,
        "residual_edge": finite_median(fitted["residual_edge"]) if len(fitted) else math.nan,
        "residual_centre_stderr": window_median_stderr(fitted["residual_centre"]) if len(fitted) else math.nan,
        "residual_edge_stderr": window_median_stderr(fitted["residual_edge"]) if len(fitted) else math.nan,
        "volume_drift": result.volume_drift, "packing_drift": result.packing_drift,
        "section_fit_ratio": finite_median(fitted["section_fit_m2"] / fitted["section_m2"]) if len(fitted) else math.nan,
        "height_start_m": float(fitted["height_m"].iloc[0]) if len(fitted) else math.nan,
        "height_end_m": float(fitted["height_m"].iloc[-1]) if len(fitted) else math.nan})
    return row


#: What ``packing_source`` means, in summary.json's details.
PACKING_NOTES = {
    "fitted_frames": "phi(t) from the core of the fitted frames",
    "other_frames": ("the layer is too thin for a core (about 3.5 d) in the fitted frames: phi(t) is that of "
                     "the nearest frames thick enough for one"),
    "planned": "the layer is never thick enough for a core: the planned packing_fraction is used",
}


def line_details(result: SpreadingResult) -> dict[str, Any]:
    """The W^3 line's error estimates and curvature test, for summary.json."""
    line, change = result.line, result.change
    return {"w3_slope_stderr_ols": line.slope_stderr_ols, "w3_slope_stderr_ar1": line.slope_stderr_ar1,
            "w3_slope_stderr_bootstrap": line.slope_stderr_bootstrap,
            "w3_slope_stderr_windows": line.slope_stderr_windows, "noise": line.noise,
            "block_length_frames": line.block_length, "n_windows": line.n_windows,
            "w3_slope_first_third": change.slope_first, "w3_slope_last_third": change.slope_last,
            "w3_slope_change_stderr": change.stderr_difference, "w0_m": result.w0_m}


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and NaN or infinity as None, for JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return jsonable(value.item())
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


def write_csv(path: Path, frame: pd.DataFrame) -> None:
    """Write a table atomically (full precision)."""
    atomic.write_text(path, frame.to_csv(index=False, float_format="%.10g"))


def write_spreading_outputs(out: Path, frames: pd.DataFrame, result: SpreadingResult) -> None:
    """spreading.csv and local_friction.csv of one run (or one measured series) into ``out``."""
    paths = ResultPaths(out)
    write_csv(paths.spreading, frames)
    local = pd.DataFrame({"t_s": result.local.t_s, "height_m": result.local.height_m, "mu": result.local.mu,
                          "slope_m3_s": result.local.slope_m3_s})
    write_csv(paths.local_friction, local)


#: what run.json must hold for postprocess: block, key, and whether it is a whole number
RUN_JSON_NUMBERS = (("si", "slice_width_m", False), ("si", "grain_diameter_m", False), ("si", "amplitude_m", False),
                    ("si", "frequency_hz", False), ("si", "tray_length_m", False), ("derived", "timestep_s", False),
                    ("derived", "shake_start_step", True))


def check_run_record(record: RunRecord, where: Path) -> RunRecord:
    """``record`` when its run.json (``where``) holds every number postprocess needs (:data:`RUN_JSON_NUMBERS`, the
    simulation box); :class:`LayoutError` naming the file and the key that is missing or not a positive number (a
    hand-edited or damaged file)."""
    recorded = {name: value for name, value in record.parameters.as_si().items() if name not in record.defaulted}
    blocks: dict[str, Mapping[str, Any]] = {"si": recorded, "derived": record.derived}
    for block, key, whole in RUN_JSON_NUMBERS:
        value = blocks[block].get(key)
        number = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if not number or (whole and not float(value).is_integer()) or value < 0 or (value == 0 and not whole):
            raise LayoutError(f"{where}: {block}.{key} = {json.dumps(value)[:40]} is not a "
                              f"{'whole number >= 0' if whole else 'positive number'}; the file is damaged or was "
                              f"edited by hand: plan the campaign again (campaign plan SPEC --out DIR)")
    domain = record.derived.get("domain_m")
    if domain is not None and not (isinstance(domain, dict) and all(
            isinstance(domain.get(k), (int, float)) and not isinstance(domain.get(k), bool)
            and math.isfinite(domain[k]) for k in ("xlo", "xhi", "zlo"))):
        raise LayoutError(f"{where}: derived.domain_m = {json.dumps(domain)[:60]} is not the simulation box "
                          f"(xlo, xhi, zlo in m); the file is damaged or was edited by hand: plan the campaign again "
                          f"(campaign plan SPEC --out DIR)")
    sizes = record.derived.get("grain_diameters_m")
    d = record.parameters.grain_diameter_m
    if sizes is not None and not (isinstance(sizes, list) and sizes and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and 0.3 * d <= v <= 1.7 * d for v in sizes)):
        raise LayoutError(f"{where}: derived.grain_diameters_m = {json.dumps(sizes)[:60]} is not the run's "
                          f"grain sizes (diameters in m within d(1 +- 2 x 0.3) of si.grain_diameter_m = {d:g} m); the "
                          f"file is damaged or was edited by hand: plan the campaign again (campaign plan SPEC --out "
                          f"DIR)")
    return record


def read_run_record(paths: RunPaths) -> RunRecord:
    """The run's run.json, read once and checked (:func:`check_run_record`); :class:`LayoutError` naming the file
    and the key when it is missing, damaged or lacks a number postprocess needs."""
    return check_run_record(RunRecord.read(paths), paths.run_json)


#: flags of a row without a measurement: its files could not be read, were damaged, could not be measured with
#: the options asked, or are gone before any analysis (the reason says which file and what to do)
FAILURE_FLAGS = ("read_error", "damaged_dump", "not_measurable", "no_dumps")


def check_bin_width(reads: RunReads, run_ids: list[str], bin_width_d: float) -> None:
    """Raise :class:`SpecError` before anything is read if a bin of ``bin_width_d`` diameters is narrower than the
    largest planned grain of one of the runs (run.json ``derived.grain_diameters_m``; a run.json that cannot be
    read is that run's read_error later)."""
    for run_id in run_ids:
        try:
            record = check_run_record(reads.record(run_id), reads.layout.run(run_id).run_json)
        except (LayoutError, OSError):
            continue
        check_bin_holds_grains(bin_width_d, run_id, record.parameters.grain_diameter_m,
                               record.derived.get("grain_diameters_m"))


def read_summary(path: Path) -> dict[str, Any]:
    """A run's summary.json as written by :func:`process_run` ({} if it is missing or damaged)."""
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return summary if isinstance(summary, dict) and isinstance(summary.get("row"), dict) else {}


def kept_row(layout: CampaignLayout, run_id: str, variant: str | None) -> tuple[dict[str, Any], str]:
    """The row runs.csv keeps for a done run whose dumps are gone, and a note saying so: its last analysis (its
    summary.json; with other options, theirs), or, never analysed, a row flagged ``no_dumps``. Never read again."""
    summary = read_summary(layout.results_for_run(run_id, variant).summary)
    if summary:
        details = summary.get("details") if isinstance(summary.get("details"), dict) else {}
        version = details.get("analysis_version")
        made = f"analysis version {version}" if version is not None else "an earlier analysis version"
        return dict(summary["row"]), (f"its dumps are gone (dumps/ holds no frame); its last analysis ({made}) is "
                                      f"kept and it cannot be analysed again: `campaign run {layout.root} --rerun "
                                      f"{run_id}` runs it anew")
    reason = (f"done, but {layout.run(run_id).dumps} holds no frame (deleted or purged) and the run was never "
              f"analysed{' with these options' if variant else ''}: nothing to measure; `campaign run {layout.root} "
              f"--rerun {run_id}` runs it again")
    return _failed_row(run_id, None, "no_dumps", reason), "its dumps are gone and it was never analysed"


def has_measured_files(reads: RunReads, run_id: str) -> bool:
    """Whether what the run's analysis reads is there: its dumps, or a tribometer run's drift.txt (its mu comes
    from the drift, not the frames: it is analysed again while that file is kept)."""
    paths = reads.layout.run(run_id)
    if paths.dump_files():
        return True
    try:
        return reads.record(run_id).parameters.scene == "tribometer" and paths.drift.is_file()
    except (LayoutError, OSError):
        return False


def _row_words(row: dict[str, Any]) -> str:
    """A row as the progress line shows it: the flag, mu_eff and its error, and for a failure the reason."""
    mu = row.get("mu_eff")
    mu_text = (f" mu_eff = {mu:.3f} +/- {row.get('mu_eff_stderr'):.3f}"
               if isinstance(mu, float) and math.isfinite(mu) else "")
    why = f" ({row.get('reason')})" if row.get("flag") in FAILURE_FLAGS else ""
    return f"{row.get('flag')}{mu_text}{why}"


def _failed_row(run_id: str, si: RunParameters | None, flag: str, reason: str) -> dict[str, Any]:
    row: dict[str, Any] = {c: math.nan for c in RUN_COLUMNS}
    row.update(run_id=run_id, flag=flag, reason=reason)
    if si is not None:
        row.update(amplitude_m=si.amplitude_m, frequency_hz=si.frequency_hz)
    return row


def process_run(layout: CampaignLayout, run_id: str, *, bin_width_d: float = BIN_WIDTH_DIAMETERS, every: int = 1,
                force: bool = False, progress: Progress | None = None, transient_tolerance: float = TRANSIENT_TOLERANCE,
                fit_window: float = 1.0, reads: RunReads | None = None) -> tuple[dict[str, Any], bool]:
    """Process one run (or reuse its results); return its row and whether it was read again.

    Its run.json is read once (through ``reads``, when the caller has one for the campaign) and its parts are
    handed down. Results of non-default options go to ``results/variants/<options>/`` (:func:`options_variant`).
    A run.json that is damaged raises :class:`LayoutError`; a dump that cannot be read, that LIGGGHTS
    cannot have written or that is not one of the run's frames gives a row flagged ``read_error`` or
    ``damaged_dump`` with the reason, and frames these options cannot measure ``not_measurable``.
    Raises :class:`SpecError` for a ``bin_width_d`` below 1 grain diameter or an ``every`` below 1.
    """
    check_frame_options(bin_width_d, every, transient_tolerance, fit_window)
    paths = layout.run(run_id)
    results = layout.results_for_run(run_id, options_variant(bin_width_d, every, transient_tolerance, fit_window))
    out = results.root
    files = paths.dump_files()
    options = {"bin_width_d": bin_width_d, "every": every, "transient_tolerance": transient_tolerance,
               "fit_window": fit_window}
    fingerprint = _fingerprint(paths, files + [p for p in (paths.basal, paths.inner, paths.inner_depth, paths.drift)
                                               if p.is_file()], options)
    summary_path = results.summary
    if not force:
        old = read_summary(summary_path)
        if old.get("fingerprint") == fingerprint:
            return old["row"], False
    record = check_run_record((reads or RunReads(layout)).record(run_id), paths.run_json)
    si, derived = record.parameters, record.derived
    if si.scene == "tribometer":
        return _process_tribometer(run_id, paths, si, derived, summary_path, fingerprint), True
    try:
        table = measure_frames(files, si, derived, bin_width_d, every, progress,
                               expect=RunExpectation.from_derived(derived))
    except (ReadError, NotMeasurable) as exc:
        flag = ("damaged_dump" if isinstance(exc, DamagedDump) else "not_measurable"
                if isinstance(exc, NotMeasurable) else "read_error")
        row = _failed_row(run_id, si, flag, str(exc))
        atomic.write_json(summary_path, jsonable({"row": row, "fingerprint": fingerprint,
                                                  "details": {"analysis_version": ANALYSIS_VERSION}}))
        return jsonable(row), True
    result, frames = analyse_run(table, si, transient_tolerance, fit_window)
    row = run_row(run_id, si, table, result, frames)
    row.update(scene=si.scene, grain_shape=si.grain_shape)
    overlaps = run_overlaps(files, si)
    row.update(overlap_p99_d=overlaps.p99_d, overlap_max_d=overlaps.max_d)
    if overlaps.soft:
        row["reason"] = f"{row['reason']}; {overlaps.words()}"
    row.update(basal_row(paths, si, derived, row))
    inner_columns, inner_details, inner = inner_row(paths, si, derived, row)
    row.update(inner_columns)
    atomic.write_json(results.inner_state, jsonable(inner_details))
    if inner is not None:
        draw_inner_state(inner.values, inner.profiles, results.inner_figure, run_id)
    write_spreading_outputs(out, frames, result)
    profiles = pd.concat(table.profiles, ignore_index=True) if table.profiles else pd.DataFrame(
        columns=["t_s", "x_m", "h_m"])
    write_csv(results.profiles, profiles)
    details = line_details(result)
    details.update({"packing_note": PACKING_NOTES.get(row["packing_source"], ""),
                    "bin_width_m": bin_width_d * si.grain_diameter_m, "bin_width_d": bin_width_d,
                    "transient_tolerance": transient_tolerance, "fit_window": fit_window,
                    "analysis_version": ANALYSIS_VERSION})
    atomic.write_json(summary_path, jsonable({"row": row, "details": details, "fingerprint": fingerprint}))
    return jsonable(row), True


def _process_tribometer(run_id: str, paths: RunPaths, si: RunParameters, derived: Mapping[str, Any],
                        summary_path: Path, fingerprint: str) -> dict[str, Any]:
    """A tribometer run's row (:func:`postprocess.tribometer.tribometer_row`), or one flagged ``read_error``."""
    try:
        row = _failed_row(run_id, si, "ok", "") | tribometer_row(paths, si, derived)
    except ReadError as exc:
        row = _failed_row(run_id, si, "read_error", str(exc)) | {"scene": si.scene}
    row.update(run_id=run_id, seed=si.seed, gamma=float(gamma(si.amplitude_m, si.frequency_hz)),
               inertial_number=float(inertial_number(si.amplitude_m, si.frequency_hz, si.grain_diameter_m)),
               grain_diameter_m=si.grain_diameter_m)
    atomic.write_json(summary_path, jsonable({"row": row, "details": {"analysis_version": ANALYSIS_VERSION},
                                              "fingerprint": fingerprint}))
    return jsonable(row)


@dataclass
class CampaignResult:
    """What :func:`process_campaign` did: rows of runs.csv, and which runs were read or skipped."""

    table: pd.DataFrame
    processed: list[str]
    reused: list[str]
    skipped: dict[str, str]
    #: where runs.csv was written (results/runs.csv, or a variant's for non-default options)
    table_path: Path | None = None
    #: the results folder of non-default options (see :func:`options_variant`), None for the defaults
    variant: str | None = None
    #: done runs whose dumps are gone, kept with their last analysis (:func:`kept_row`): run id -> note
    kept: dict[str, str] = field(default_factory=dict)


def _point_records(reads: RunReads, table: pd.DataFrame) -> dict[str, RunParameters]:
    """run id -> its parameters for the rows whose run.json can be read (the others join no point)."""
    records: dict[str, RunParameters] = {}
    for run_id in table["run_id"]:
        try:
            records[run_id] = reads.record(run_id).parameters
        except (LayoutError, OSError):
            continue
    return records


def _plain_progress(message: str) -> None:
    print(message, file=sys.stdout, flush=True)


def process_campaign(directory: Path, *, include_unfinished: bool = False, force: bool = False,
                     bin_width_d: float = BIN_WIDTH_DIAMETERS, every: int = 1,
                     progress: Progress | None = _plain_progress, transient_tolerance: float = TRANSIENT_TOLERANCE,
                     fit_window: float = 1.0, run_ids: list[str] | None = None,
                     reads: RunReads | None = None) -> CampaignResult:
    """Process every finished run of the campaign in ``directory``; write results/runs.csv and results/points.csv.

    ``run_ids`` limits it to those runs (a ladder's analysis rung re-analyses its base rung's runs): the
    tables then hold those runs only. Each run's run.json and state are read once, through ``reads`` (an
    analysis that processes the campaign again with other options passes the same one). Raises
    :class:`SpecError` for bad options (see :func:`check_frame_options`, :func:`check_bin_width`) before anything
    is read. A done run whose dumps are gone keeps its last row (:func:`kept_row`). A result that cannot be
    written raises :class:`~campaign.atomic.WriteError` (runs.csv is then left as it was).
    """
    check_frame_options(bin_width_d, every, transient_tolerance, fit_window)
    layout = CampaignLayout(Path(directory))
    if layout.root.exists() and not layout.root.is_dir():
        raise LayoutError(f"{layout.root} is a file, not a campaign folder; give the folder `campaign plan` wrote")
    if not layout.root.is_dir():
        raise LayoutError(f"campaign folder {layout.root} does not exist; give the folder `campaign plan` wrote")
    reads = reads if reads is not None else RunReads(layout)
    planned = layout.run_ids()
    # done runs that a re-plan left out of the grid keep their row (marked in_grid False)
    stale = [run_id for run_id in layout.stale_run_ids() if reads.state(run_id).state == DONE]
    wanted = set(run_ids) if run_ids is not None else None
    run_ids = [r for r in planned + stale if wanted is None or r in wanted]
    variant = options_variant(bin_width_d, every, transient_tolerance, fit_window)
    check_bin_width(reads, run_ids, bin_width_d)
    rows: list[dict[str, Any]] = []
    processed, reused, skipped, kept = [], [], {}, {}
    for position, run_id in enumerate(run_ids, start=1):
        paths = layout.run(run_id)
        state = reads.state(run_id)
        has_dumps = has_measured_files(reads, run_id)
        label = f"[{position}/{len(run_ids)}] {run_id}"
        if not has_dumps and state.state == DONE:  # a scratch purge: the run's analysis outlives its dumps
            row, kept[run_id] = kept_row(layout, run_id, variant)
            rows.append({**row, "in_grid": run_id not in stale, "dumps_gone": True})
            if progress is not None:
                progress(f"{label}: {_row_words(row)} kept: {kept[run_id]}")
            continue
        if not has_dumps:
            skipped[run_id] = f"state {state.state}, no dumps yet"
            continue
        if state.state == DAMAGED and not include_unfinished:
            skipped[run_id] = f"damaged: {state.reason}"
            continue
        if state.state != DONE and not include_unfinished:
            skipped[run_id] = f"state {state.state} (pass --include-unfinished to read it anyway)"
            continue
        frame_progress = None if progress is None else (lambda m, label=label: progress(f"{label}: {m}"))
        try:
            row, fresh = process_run(layout, run_id, bin_width_d=bin_width_d, every=every, force=force,
                                     transient_tolerance=transient_tolerance, fit_window=fit_window,
                                     progress=frame_progress, reads=reads)
        except atomic.WriteError:
            raise  # a full disk or a file-size limit: every later run would fail the same way
        except (LayoutError, OSError) as exc:  # this run's files only: the others go on
            reason = (str(exc) if isinstance(exc, LayoutError) else
                      f"cannot read {exc.filename or paths.root}: {exc.strerror or exc}")
            row, fresh = _failed_row(run_id, None, "read_error", reason), True
        (processed if fresh else reused).append(run_id)
        rows.append({**row, "in_grid": run_id not in stale, "dumps_gone": False})
        if progress is not None:
            grid = " (no longer in the grid)" if run_id in stale else ""
            progress(f"{label}: {_row_words(row)}{grid}{'' if fresh else ' (unchanged, not read again)'}")
    table = pd.DataFrame(rows, columns=RUN_COLUMNS)
    table_path = layout.results_table_for(variant)
    write_csv(table_path, table)
    write_csv(layout.points_table_for(variant), combine_points(table, _point_records(reads, table)))
    if progress is not None and kept:
        progress(f"kept the last analysis of {len(kept)} done run(s) whose dumps are gone (dumps_gone in "
                 f"{table_path.name}): " + ", ".join(kept))
    if progress is not None and skipped:
        progress(f"skipped {len(skipped)} run(s) not done: " + "; ".join(f"{k}: {v}" for k, v in skipped.items()))
    return CampaignResult(table, processed, reused, skipped, table_path, variant, kept)
