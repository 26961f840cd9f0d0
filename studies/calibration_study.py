"""``campaign calibrate SPEC.toml --target TARGET --param NAME=LO:HI ... --budget CORE_HOURS --out DIR``: the words
checked into a :class:`~studies.calibration_ledger.CalibrationRequest` before anything runs, the evaluator of
its model, the loop (:func:`studies.calibrate.calibrate`), then the outputs, the figure and the campaign's report.

Refused before anything runs, each naming the field, the value, the allowed range and what to do: an unknown key, a
key that is no numeric key of the scene, a range outside the key's allowed range, a spec whose grid varies more than
the driving point and the seeds, a target the scene cannot measure, and a budget below one batch's estimated cost.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY
from campaign.planning.spec import parse_spec, read_toml
from studies.calibrate import CalibrationResult, calibrate
from studies.calibration_evaluators import (CONTINUUM, DEM, MODELS, ContinuumEvaluator, DemEvaluator, Evaluator,
                                            check_parameter)
from studies.calibration_ledger import CalibrationRequest, Range
from studies.calibration_output import Verdict, write_outputs
from studies.calibration_target import DEFAULT_TARGET_SD, FRICTION, SCENE_OF, Target, make_target

Say = Callable[[str], None]
DRIVING_KEYS = ("amplitude_mm", "frequency_hz")
#: keys a calibration's spec may not vary in its grid: the target's conditions and the seeds set them
CONDITION_KEYS = ("amplitude_mm", "frequency_hz", "section_mm2", "layer_height_d", "seed")
MAX_PARAMETERS = 4


@dataclass(frozen=True)
class CalibrationWords:
    """The command's words, unchecked."""

    spec: Path
    target: str
    params: tuple[str, ...]
    budget_core_hours: float
    out: Path
    at: tuple[str, ...] = ()
    heights: str | None = None
    target_sd: float = DEFAULT_TARGET_SD
    seeds: int = 2
    batch: int = 8
    max_batches: int = 10
    tolerance: float = 0.2
    model: str = DEM
    sampler_seed: int = 1
    continuum_noise: float = 0.0
    reuse: tuple[Path, ...] = ()


def parse_range(text: str) -> tuple[str, float, float]:
    """``NAME=LO:HI`` into its parts (numbers checked later against the key's range)."""
    name, sep, span = text.partition("=")
    low, colon, high = span.partition(":")
    if not sep or not colon:
        raise SpecError(f"--param {text!r} must be NAME=LO:HI, e.g. --param rolling_friction=0:0.3")
    try:
        return name.strip(), float(low), float(high)
    except ValueError:
        raise SpecError(f"--param {text!r}: {low!r} and {high!r} must be numbers (the range LO:HI in the key's "
                        f"units)") from None


def _numbers(text: str, what: str, example: str) -> list[float]:
    try:
        return [float(w) for w in text.split(",") if w.strip()]
    except ValueError:
        raise SpecError(f"{what} {text!r} must be numbers separated by commas, e.g. {what} {example}") from None


def _base_document(spec_doc: dict[str, Any], names: Sequence[str], source: str) -> tuple[dict[str, Any],
                                                                                           list[tuple[float, float]]]:
    """The spec's scalars (its one-valued grid axes too), without the calibrated keys; and its driving points."""
    grid = spec_doc.get("grid") if isinstance(spec_doc.get("grid"), dict) else {}
    doc = {k: v for k, v in spec_doc.items() if k not in ("grid", "ladder", "points") and k not in names}
    for key, values in grid.items():
        values = values if isinstance(values, list) else [values]
        if key in DRIVING_KEYS or key in CONDITION_KEYS or key in names:
            continue
        if len(values) > 1:
            raise SpecError(f"{source}: grid.{key} has {len(values)} values; a calibration holds every key but the "
                            f"calibrated ones fixed: give {key} one value, or calibrate it with --param {key}=LO:HI")
        doc[key] = values[0]
    amplitudes = grid.get("amplitude_mm", [spec_doc.get("amplitude_mm", BY_KEY["amplitude_mm"].default)])
    frequencies = grid.get("frequency_hz", [spec_doc.get("frequency_hz", BY_KEY["frequency_hz"].default)])
    amplitudes = amplitudes if isinstance(amplitudes, list) else [amplitudes]
    frequencies = frequencies if isinstance(frequencies, list) else [frequencies]
    for key in CONDITION_KEYS:
        doc.pop(key, None)
    return doc, [(float(a), float(f)) for a in amplitudes for f in frequencies]


def _check_counts(words: CalibrationWords) -> None:
    for value, name, low, high, meaning in ((words.seeds, "--seeds", 1, 50, "seed replicates per point and condition"),
                                            (words.batch, "--batch", 2, 200, "points per batch (cma's population)"),
                                            (words.max_batches, "--max-batches", 1, 200, "batches at most")):
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise SpecError(f"{name} {value!r} must be a whole number from {low} to {high} ({meaning})")
    if not (math.isfinite(words.budget_core_hours) and words.budget_core_hours > 0):
        raise SpecError(f"--budget {words.budget_core_hours!r} must be a positive number of core-hours")
    if not (math.isfinite(words.tolerance) and 0 < words.tolerance < 2):
        raise SpecError(f"--tolerance {words.tolerance!r} must be between 0 and 2 (the move of the posterior's centre, "
                        f"in its sds, below which it is stable), e.g. 0.2")
    if not (math.isfinite(words.continuum_noise) and 0 <= words.continuum_noise < 1):
        raise SpecError(f"--continuum-noise {words.continuum_noise!r} must be from 0 to 1 (a seed's scatter drawn "
                        f"by the continuum rung)")
    if words.model not in MODELS:
        raise SpecError(f"--model {words.model!r} is not known; choose one of {', '.join(MODELS)}")


def prepare(words: CalibrationWords, *, say: Say = print, run: Callable | None = None,
            process: Callable | None = None, yes: bool = False) -> tuple[CalibrationRequest, Evaluator]:
    """The checked request and its evaluator; :class:`SpecError` for bad input, before anything runs."""
    _check_counts(words)
    spec_doc = read_toml(Path(words.spec), "spec file", "write one with `campaign init`")
    ranges = [parse_range(text) for text in words.params]
    if not ranges:
        raise SpecError("no --param: give at least one NAME=LO:HI to calibrate, e.g. --param rolling_friction=0:0.3")
    if len(ranges) > MAX_PARAMETERS:
        raise SpecError(f"{len(ranges)} --param: at most {MAX_PARAMETERS} parameters (the response surface needs "
                        f"three evaluations per quadratic coefficient, 45 for four)")
    names = [r[0] for r in ranges]
    if len(set(names)) != len(names):
        raise SpecError(f"--param names a key twice ({', '.join(names)}); give each key one range")
    base, spec_points = _base_document(spec_doc, names, str(words.spec))
    points = [tuple(_numbers(text, "--at", "0.39,28")) for text in words.at] or spec_points
    for point in points:
        if len(point) != 2:
            raise SpecError(f"--at {point} must be two numbers A_MM,F_HZ (amplitude in mm, frequency in Hz)")
    scene = spec_scene(base, str(words.spec))
    resolved = resolve_spec(base, points[0], scene, str(words.spec))
    heights = _numbers(words.heights, "--heights", "2,4,6,8,12") if words.heights else None
    target = make_target(words.target, points=[(float(a), float(f)) for a, f in points], heights_d=heights,
                         grain_diameter_um=float(resolved.fixed["grain_diameter_um"]), sd=words.target_sd)
    if words.model == DEM:
        check_scene(scene, target, words)
    for name, low, high in ranges:
        check_parameter(name, low, high, words.model, scene)
    request = CalibrationRequest(
        spec=str(words.spec), spec_document=base, target=target.record(),
        ranges=tuple(Range(n, lo, hi, BY_KEY[n].kind is int if n in BY_KEY and words.model == DEM else False)
                     for n, lo, hi in ranges),
        model=words.model, seeds=words.seeds, batch_size=words.batch, budget_core_hours=words.budget_core_hours,
        max_batches=words.max_batches, tolerance=words.tolerance, sampler_seed=words.sampler_seed,
        continuum_noise=words.continuum_noise, reuse=tuple(str(p) for p in words.reuse))
    evaluator = make_evaluator(request, target, Path(words.out), say=say, run=run, process=process, yes=yes)
    check_budget(request, evaluator, target)
    return request, evaluator


def make_evaluator(request: CalibrationRequest, target: Target, out: Path, *, say: Say = print,
                   run: Callable | None = None, process: Callable | None = None, yes: bool = False) -> Evaluator:
    """The evaluator of the request's model (the DEM's in ``out``, in the target's scene)."""
    base = dict(request.spec_document)
    if request.model == CONTINUUM:
        spec = resolve_spec(base, target.driving_points()[0], spec_scene(base, request.spec), request.spec)
        return ContinuumEvaluator(target, spec, request.seed_numbers, request.continuum_noise)
    # the spec's own scene (checked against the target's by check_scene): the batches are its runs, never re-scened
    return DemEvaluator(target, base, request.seed_numbers, out, tuple(Path(p) for p in request.reuse),
                        run=run, process=process, say=say, yes=yes)


def spec_scene(base: dict[str, Any], source: str) -> str:
    """The scene the calibration's spec chooses: its ``scene`` key (a scalar, or a grid axis of one value, which
    :func:`_base_document` made a scalar); the droplet when it has none."""
    scene = str(base.get("scene", BY_KEY["scene"].default))
    choices = BY_KEY["scene"].choices or ()
    if scene not in choices:
        raise SpecError(f"{source}: scene = {scene!r} is not a scene; allowed: {', '.join(choices)}")
    return scene


def resolve_spec(base: dict[str, Any], point: tuple[float, float], scene: str, source: str) -> Any:
    """The spec at one driving point and the scene's default layer: its resolved scalars (grain diameter, box)."""
    layer = "layer_height_d" if scene == SCENE_OF[FRICTION] else "section_mm2"
    return parse_spec({**base, "grid": {"amplitude_mm": [point[0]], "frequency_hz": [point[1]],
                                        layer: [BY_KEY[layer].default]}}, source=source)


def check_scene(scene: str, target: Target, words: CalibrationWords) -> None:
    """Refuse a DEM calibration whose spec's scene cannot measure the target's quantity. The scene is the spec's
    choice (its ``scene`` key); calibrate never changes it."""
    if scene == target.scene:
        return
    what = {"friction": "a friction law mu(H, I)", "spreading": "a droplet's mu_eff"}[target.quantity]
    raise SpecError(f"{words.spec}: scene = {scene!r}, but --target {words.target} is {what}, measured in the "
                    f"{target.scene} scene; set scene = \"{target.scene}\" in {words.spec} (allowed: "
                    f"{', '.join(sorted(set(SCENE_OF.values())))}), or give a target of the {scene} scene")


def check_budget(request: CalibrationRequest, evaluator: Evaluator, target: Target) -> float:
    """One batch's estimated cost (core-hours, at the box's lower corner, centre and upper corner, the dearest);
    a :class:`SpecError` if the budget is below it."""
    corners = [{r.name: r.rounded(v) for r, v in zip(request.ranges, row)}
               for row in (request.low, (request.low + request.high) / 2, request.high)]
    per_point = max(evaluator.estimate_core_hours([corner]) for corner in corners)
    batch = per_point * request.batch_size
    if batch > request.budget_core_hours:
        runs = request.batch_size * request.seeds * len(target.conditions)
        raise SpecError(f"--budget {request.budget_core_hours:g} core-hours is below one batch's estimated cost, "
                        f"~{batch:.3g} core-hours ({request.batch_size} points x {len(target.conditions)} conditions "
                        f"x {request.seeds} seeds = {runs} runs); raise --budget to at least {batch:.3g}, or give a "
                        f"smaller --batch, fewer --seeds or fewer target conditions")
    return batch


def default_runner(*, backend: str | None = None, jobs: int | None = None, ranks: int = 1, reporter: Any = None,
                   say: Say = print, **options: Any) -> Callable[[CampaignLayout, list[str]], dict[str, str]]:
    """How a DEM batch runs: here in the foreground, or through ``backend`` (:func:`studies.waiting.run_and_wait`)."""
    from studies.waiting import run_and_wait

    def run(layout: CampaignLayout, run_ids: list[str]) -> dict[str, str]:
        return run_and_wait(layout, backend=backend, run_ids=run_ids, jobs=jobs, ranks=ranks, reporter=reporter,
                            say=say, **options).states
    return run


def default_process(directory: Path) -> Any:
    """``postprocess DIR`` without its progress lines: runs.csv of every done run (each run read once, cached)."""
    from postprocess.pipeline import process_campaign
    return process_campaign(directory, progress=None).table


@dataclass(frozen=True)
class CalibrationStudy:
    result: CalibrationResult
    verdict: Verdict
    figure: list[Path]
    report: Path | None


def run_calibration(words: CalibrationWords, *, say: Say = print, run: Callable | None = None,
                    process: Callable | None = None, yes: bool = False, report: bool = True) -> CalibrationStudy:
    """Check the words, run (or resume) the calibration, write its outputs and the campaign's report."""
    from studies.calibration_figure import plot_calibration
    from studies.calibration_output import verdict
    request, evaluator = prepare(words, say=say, run=run or default_runner(say=say), process=process or default_process,
                                 yes=yes)
    result = calibrate(request, evaluator, Path(words.out), say=say)
    words_ = verdict(result)
    figure = plot_calibration(request.target_object(), result.posterior, words_, result.paths.figure)
    write_outputs(result, figure, words_)
    page = None
    layout = CampaignLayout(Path(words.out))
    if report and request.model == DEM and layout.results_table.is_file():
        from postprocess.report import build_results
        page = build_results(layout.root, snapshots=False, force=True)
    return CalibrationStudy(result, words_, figure, page)


__all__ = ["CalibrationStudy", "CalibrationWords", "check_budget", "check_scene", "default_process", "default_runner",
           "make_evaluator", "parse_range", "prepare", "resolve_spec", "run_calibration", "spec_scene"]
