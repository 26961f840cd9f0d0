"""The on-disk layout of a campaign folder. This module is the only one that knows paths.

::

    DIR/
      spec.toml            the resolved spec (every default filled in)
      manifest.csv         one row per planned run (SI units)
      plan.json            provenance of the plan: spec hash, package and template versions
      throughput.json     measured throughput, written after runs finish (optional)
      scheduler.json       array job ids submitted for this campaign (optional)
      prediction.csv       continuum-model W^3 slope and required shaking per run (campaign predict)
      predictions/<run_id>.csv   continuum-model W(t), H(t) of each run
      cluster.toml         the cluster profile of this campaign (optional; campaign submit)
      ladder.json          a ladder's request: point, knobs, replicates (campaign ladder; studies.ladder)
      ladder.csv           one row per rung of a ladder: cost, mu_eff, its spread, its error (campaign ladder)
      ladder.png, ladder.svg   the ladder's chart: cost against error, the Pareto front, the chosen defaults
      calibration/         a calibration's record (campaign calibrate; studies.calibrate), CalibrationPaths:
        request.json       what was asked: target, parameters and ranges, seeds, batch size, budget, model
        evaluations.csv    the ledger: one row per seed of each condition of each evaluated point (its run id)
        batches/<n>.json   the points of batch n as asked (written before its runs start)
        sampler.pkl        the sampler's state after the last ask or tell (a cache of the ledger)
        batches.csv        one row per finished batch: runs, core-hours, the posterior after it
        posterior.json     the parameters' posterior, correlations and checks; summary.json what the report shows
        fragment.toml      the calibrated values as spec keys, to paste into a spec
        calibration.png, calibration.svg   the calibrated mu against the target
      jobs/submit-<n>.sh   the n-th job script campaign submit wrote (1, 2, ...)
      jobs/logs/<job>_<task>.out|.err   stdout and stderr of each scheduler task
      .campaign.lock       held while a runner claims a run (and while campaign plan replaces the manifest)
      .campaign.lock.holder   who took it last: pid, host, command, since (shown to a process that waits)
      runs/<run_id>/
        in.liggghts        the deck (run with the run folder as working directory)
        floor.stl, wall_lo.stl, wall_hi.stl   lab frame only: the tray's floor and end walls (planar meshes)
        run.json           every resolved parameter, derived scene numbers, provenance
        state.json         planned | running | done | failed, written atomically
        state.json.damaged a damaged state file, set aside when the state was rebuilt from the outputs
        screen.txt         LIGGGHTS screen output
        log.liggghts       LIGGGHTS log
        dumps/dump.<step>.txt   text dumps of the shaking phase
        basal.txt          the floor's force on the layer and the layer's velocity, ~32 samples per period
        inner.txt          the layer's inner state: halves, core stress, base, 24 rows a period (docs/run-json.md)
        inner_depth.txt    the core's mass, momentum and stress per depth bin of one grain diameter, 24 rows a period
        drift.txt          tribometer only: the layer's centre of mass and velocity at the end of every period
      results/
        runs.csv           one row per processed run (every done run, those no longer planned marked)
        friction_law.json  the friction law across runs (Eq. (9), mu_P(I), zeta, Eq. (10))
        law_windows.csv    the independent windows that law was fitted to
        report.html        the campaign report (figures/ beside it)
        figures/           the paper's figures from this campaign, PNG and SVG
        points.csv         one row per driving point: its seed replicates combined
        inner_study.csv    the inner-state study's table: mu_eff, mu_b, K, R against H per point (studies.inner_study)
        <run_id>/          per-run results of postprocess (ResultPaths):
          spreading.csv, local_friction.csv, profiles.csv, summary.json,
          inner.json, inner.png and inner.svg (the layer's inner state: postprocess.inner),
          profiles.parquet, snapshots/<when>.png, paraview/<run_id>.pvd and paraview/frame_<step>.vtu
        variants/<options>/   the same for postprocess options other than the defaults (every4_bin3d):
                           written beside, so that no option ever replaces the default results
"""
from __future__ import annotations

import csv
import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Iterator
from typing import Any

from campaign.errors import LayoutError

SPEC = "spec.toml"
MANIFEST = "manifest.csv"
PLAN = "plan.json"
THROUGHPUT = "throughput.json"
SCHEDULER = "scheduler.json"
PREDICTION = "prediction.csv"
PREDICTIONS = "predictions"
CLUSTER_PROFILE = "cluster.toml"
JOBS = "jobs"
LADDER_RECORD = "ladder.json"
LADDER_TABLE = "ladder.csv"
LADDER_CHART = "ladder"
CALIBRATION = "calibration"
LOCK = ".campaign.lock"
RUNS = "runs"
RESULTS = "results"
VARIANTS = "variants"

DECK = "in.liggghts"
#: The lab frame's tray meshes: name in the deck -> file in the run folder (floor, then the end walls at -L/2, +L/2).
TRAY_MESHES = {"floor": "floor.stl", "wall_lo": "wall_lo.stl", "wall_hi": "wall_hi.stl"}
RUN_JSON = "run.json"
STATE = "state.json"
SCREEN = "screen.txt"
LOG = "log.liggghts"
DUMPS = "dumps"
#: What a run id is made of: it names a folder in runs/ (campaign.planning.plan.make_run_id writes such ids)
RUN_ID = re.compile(r"[A-Za-z0-9_.+\-]{1,200}")
#: The floor's force on the layer and the layer's velocity while it shakes (fix ave/time; docs/run-json.md).
BASAL = "basal.txt"
#: The layer's inner state while it shakes (fix ave/time and fix ave/spatial of the deck's inner block; docs/run-json.md).
INNER = "inner.txt"
INNER_DEPTH = "inner_depth.txt"
#: The tribometer's stroboscopic samples of the layer's centre of mass and velocity (fix ave/time; docs/run-json.md).
DRIFT = "drift.txt"
#: The dump file pattern the deck writes, relative to the run folder (``*`` is the time step).
DUMP_PATTERN = "dumps/dump.*.txt"


def deck_sha256(text: str) -> str:
    """The hash of a deck's text, as run.json's ``provenance.deck_sha256`` records it at plan time."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class RunPaths:
    """Paths of one run folder."""

    root: Path

    @property
    def run_id(self) -> str:
        return self.root.name

    @property
    def deck(self) -> Path:
        return self.root / DECK

    def tray_mesh(self, name: str) -> Path:
        """The STL file of one of the lab frame's tray meshes (a name of :data:`TRAY_MESHES`)."""
        return self.root / TRAY_MESHES[name]

    @property
    def run_json(self) -> Path:
        return self.root / RUN_JSON

    @property
    def state(self) -> Path:
        return self.root / STATE

    @property
    def damaged_state(self) -> Path:
        """Where a damaged state file is kept when the run's state is rebuilt from its outputs."""
        return self.root / f"{STATE}.damaged"

    @property
    def basal(self) -> Path:
        """The floor's force on the layer and its velocity relative to the tray, ~32 samples per period."""
        return self.root / BASAL

    @property
    def inner(self) -> Path:
        """The layer's inner state: per half, the core and the base, 24 rows a period."""
        return self.root / INNER

    @property
    def inner_depth(self) -> Path:
        """The core's mass, momentum and stress per depth bin, 24 rows a period."""
        return self.root / INNER_DEPTH

    @property
    def drift(self) -> Path:
        """The tribometer's centre of mass and velocity of the layer at the end of every period."""
        return self.root / DRIFT

    @property
    def screen(self) -> Path:
        return self.root / SCREEN

    @property
    def log(self) -> Path:
        return self.root / LOG

    @property
    def dumps(self) -> Path:
        return self.root / DUMPS

    def dump_files(self) -> list[Path]:
        """Text dump files of this run, in time-step order."""
        def step(p: Path) -> int:
            try:
                return int(p.name.split(".")[1])
            except (IndexError, ValueError):
                return -1
        return sorted(self.dumps.glob("dump.*.txt*"), key=step)

    def deck_edit(self) -> tuple[str, str] | None:
        """(planned hash, hash now) when the deck differs from the one run.json records, else None (also when
        run.json records no hash: a plan made before decks were hashed)."""
        try:
            planned = self.read_run_json().get("provenance", {}).get("deck_sha256")
            now = deck_sha256(self.deck.read_text(encoding="utf-8"))
        except (LayoutError, AttributeError, OSError, UnicodeDecodeError):
            return None
        return None if not isinstance(planned, str) or planned == now else (planned, now)

    def read_run_json(self) -> dict[str, Any]:
        """run.json as a dictionary; :class:`LayoutError` naming the file if it is missing or damaged."""
        again = "plan the campaign again (campaign plan SPEC --out DIR) to write it anew"
        try:
            record = json.loads(self.run_json.read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise LayoutError(f"{self.run_json} is missing: {again}") from exc
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError, IsADirectoryError) as exc:
            raise LayoutError(f"{self.run_json} is damaged (not JSON: {exc}); {again}") from exc
        if not isinstance(record, dict):
            raise LayoutError(f"{self.run_json} holds a JSON {type(record).__name__}, not the object of a run's "
                              f"record; {again}")
        return record


@dataclass(frozen=True)
class ResultPaths:
    """Result files of one run (``results/<run_id>/``) or of one ``postprocess profiles --out`` folder."""

    root: Path

    @property
    def spreading(self) -> Path:
        """Per-frame W, H, S and fit residuals."""
        return self.root / "spreading.csv"

    @property
    def local_friction(self) -> Path:
        """Local mu(t) against H(t) from sliding windows."""
        return self.root / "local_friction.csv"

    @property
    def summary(self) -> Path:
        """The run's row of runs.csv, details and the dumps' fingerprint."""
        return self.root / "summary.json"

    @property
    def profiles(self) -> Path:
        """h(x, t) as ``t_s, x_m, h_m`` (what ``postprocess profiles`` reads)."""
        return self.root / "profiles.csv"

    @property
    def inner_state(self) -> Path:
        """The layer's inner state of one run: phase-resolved K, the response, slip and shear, the friction loop."""
        return self.root / "inner.json"

    @property
    def inner_figure(self) -> Path:
        """The stem of the run's inner-state figure (``inner.png`` and ``inner.svg``)."""
        return self.root / "inner"

    @property
    def profiles_parquet(self) -> Path:
        """h(x, t) as Parquet (columns ``t_s, x_m, h_m``)."""
        return self.root / "profiles.parquet"

    @property
    def snapshots(self) -> Path:
        """3D pictures of the run (``start.png``, ``middle.png``, ``end.png``)."""
        return self.root / "snapshots"

    @property
    def paraview(self) -> Path:
        """The run's frames as ``.vtu`` and the ``.pvd`` collection that lists them with their times."""
        return self.root / "paraview"

    def pvd(self, run_id: str) -> Path:
        return self.paraview / f"{run_id}.pvd"

    def frame_vtu(self, timestep: int) -> Path:
        """One frame of the ParaView series."""
        return self.paraview / f"frame_{timestep}.vtu"

    def snapshot(self, moment: str) -> Path:
        """The 3D picture at ``moment`` (``start``, ``middle``, ``end``)."""
        return self.snapshots / f"{moment}.png"

    @property
    def snapshots_record(self) -> Path:
        """What the pictures were drawn from and the bytes they were drawn with (they are not drawn again while so)."""
        return self.snapshots / ".made_from"


@dataclass(frozen=True)
class CalibrationPaths:
    """The files of a calibration (``DIR/calibration/``, see the module docstring)."""

    root: Path

    @property
    def request(self) -> Path:
        return self.root / "request.json"

    @property
    def evaluations(self) -> Path:
        return self.root / "evaluations.csv"

    @property
    def batches_dir(self) -> Path:
        return self.root / "batches"

    def batch(self, number: int) -> Path:
        """The points of batch ``number`` as asked."""
        return self.batches_dir / f"{number:03d}.json"

    @property
    def sampler(self) -> Path:
        return self.root / "sampler.pkl"

    @property
    def batches(self) -> Path:
        return self.root / "batches.csv"

    @property
    def posterior(self) -> Path:
        return self.root / "posterior.json"

    @property
    def summary(self) -> Path:
        return self.root / "summary.json"

    @property
    def fragment(self) -> Path:
        return self.root / "fragment.toml"

    @property
    def figure(self) -> Path:
        """The figure's stem (``.png`` and ``.svg`` are written)."""
        return self.root / "calibration"

    @property
    def lock(self) -> Path:
        """Held by the one calibration that works in this folder."""
        return self.root / ".calibration.lock"


@dataclass(frozen=True)
class CampaignLayout:
    """Paths of a campaign folder; ``CampaignLayout(DIR)``."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def spec(self) -> Path:
        return self.root / SPEC

    @property
    def manifest(self) -> Path:
        return self.root / MANIFEST

    @property
    def plan(self) -> Path:
        return self.root / PLAN

    @property
    def throughput(self) -> Path:
        return self.root / THROUGHPUT

    @property
    def scheduler(self) -> Path:
        return self.root / SCHEDULER

    @property
    def lock(self) -> Path:
        return self.root / LOCK

    @property
    def prediction(self) -> Path:
        return self.root / PREDICTION

    def prediction_trace(self, run_id: str) -> Path:
        return self.root / PREDICTIONS / f"{run_id}.csv"

    @property
    def scheduler_lock(self) -> Path:
        """Held while ``campaign submit`` picks runs and records a submission."""
        return self.root / f".{SCHEDULER}.lock"

    @property
    def scheduler_record_lock(self) -> Path:
        """Held for the moment ``scheduler.json`` is read and rewritten (a submit and a cancel may overlap)."""
        return self.root / f".{SCHEDULER}.record.lock"

    @property
    def cluster_profile(self) -> Path:
        return self.root / CLUSTER_PROFILE

    @property
    def ladder_record(self) -> Path:
        return self.root / LADDER_RECORD

    @property
    def ladder_table(self) -> Path:
        return self.root / LADDER_TABLE

    def ladder_chart(self, suffix: str = ".png") -> Path:
        return self.root / f"{LADDER_CHART}{suffix}"

    @property
    def calibration(self) -> CalibrationPaths:
        return CalibrationPaths(self.root / CALIBRATION)

    @property
    def jobs_dir(self) -> Path:
        return self.root / JOBS

    def job_script(self, number: int) -> Path:
        """The job script of the ``number``-th submission (1-based)."""
        return self.jobs_dir / f"submit-{number}.sh"

    @property
    def job_logs_dir(self) -> Path:
        """Stdout and stderr of scheduler tasks: ``<array job id>_<task index>.out`` and ``.err``."""
        return self.jobs_dir / "logs"

    @property
    def runs_dir(self) -> Path:
        return self.root / RUNS

    @property
    def results_dir(self) -> Path:
        return self.root / RESULTS

    def run(self, run_id: str) -> RunPaths:
        return RunPaths(self.runs_dir / run_id)

    def results_folder(self, variant: str | None = None) -> Path:
        """``results/``, or ``results/variants/<variant>/`` for results made with other options."""
        return self.results_dir if variant is None else self.results_dir / VARIANTS / variant

    def results_for(self, run_id: str, variant: str | None = None) -> Path:
        return self.results_folder(variant) / run_id

    def results_for_run(self, run_id: str, variant: str | None = None) -> ResultPaths:
        """The result files of one run (see :class:`ResultPaths`)."""
        return ResultPaths(self.results_for(run_id, variant))

    @property
    def results_table(self) -> Path:
        return self.results_dir / "runs.csv"

    def results_table_for(self, variant: str | None = None) -> Path:
        return self.results_folder(variant) / "runs.csv"

    @property
    def points_table(self) -> Path:
        """Replicates combined per point (every run parameter but the seed)."""
        return self.points_table_for(None)

    def points_table_for(self, variant: str | None = None) -> Path:
        return self.results_folder(variant) / "points.csv"

    @property
    def inner_study_table(self) -> Path:
        """The inner-state study's table: per point mu_eff, mu_b, K and R against H (studies.inner_study)."""
        return self.results_dir / "inner_study.csv"

    @property
    def friction_law(self) -> Path:
        return self.results_dir / "friction_law.json"

    @property
    def law_windows(self) -> Path:
        return self.results_dir / "law_windows.csv"

    @property
    def figures_dir(self) -> Path:
        return self.results_dir / "figures"

    def figure(self, name: str) -> Path:
        """A figure's path without its suffix (``figures/fig2c``: ``.png`` and ``.svg`` are written)."""
        return self.figures_dir / name

    @property
    def report(self) -> Path:
        return self.results_dir / "report.html"

    @property
    def report_fingerprint(self) -> Path:
        """What the last report was made from (runs.csv, each run's summary and state, the options) and the bytes of
        every file it made: it is made again when either changes."""
        return self.results_dir / ".report.fingerprint"

    def require(self) -> "CampaignLayout":
        """Raise :class:`LayoutError` unless this folder holds a planned campaign."""
        if self.root.exists() and not self.root.is_dir():
            raise LayoutError(f"{self.root} is a file, not a campaign folder; give the folder that `campaign plan "
                              f"SPEC.toml --out DIR` wrote")
        if not self.manifest.is_file():
            raise LayoutError(f"{self.root} is not a planned campaign (no {MANIFEST}); "
                              f"run `campaign plan SPEC.toml --out {self.root}` first")
        return self

    def _manifest_rows(self) -> Iterator[tuple[list[str], list[str]]]:
        """(header, row) of every run of the manifest, checked: a run_id column, as many cells in every row as
        in the header, run ids that name a folder in runs/, each once, at least one run."""
        self.require()
        again = (f"it is written by `campaign plan`, so something else changed it: delete it and plan the "
                 f"campaign again (campaign plan SPEC --out {self.root})")
        count = 0
        try:
            with self.manifest.open(newline="", encoding="utf-8") as handle:
                reader = csv.reader(handle)
                header = next(reader, None)
                if not header or "run_id" not in header:
                    raise LayoutError(f"{self.manifest}: the header {','.join(header or [])!r} has no run_id "
                                      f"column; {again}")
                column = header.index("run_id")
                seen: set[str] = set()
                for row in reader:
                    if not row:  # a blank line
                        continue
                    if len(row) != len(header):
                        raise LayoutError(f"{self.manifest} line {reader.line_num}: {len(row)} cells where the "
                                          f"header has {len(header)} (the file is truncated or damaged); {again}")
                    run_id = row[column]
                    if not RUN_ID.fullmatch(run_id) or run_id in (".", ".."):
                        raise LayoutError(f"{self.manifest} line {reader.line_num}: run_id {run_id[:60]!r} is not "
                                          f"a run id (letters, digits and _ . + - only: it names a folder in "
                                          f"runs/); {again}")
                    if run_id in seen:
                        raise LayoutError(f"{self.manifest} line {reader.line_num}: run_id {run_id!r} appears "
                                          f"twice; {again}")
                    seen.add(run_id)
                    count += 1
                    yield header, row
        except (UnicodeDecodeError, csv.Error) as exc:  # binary junk, a NUL byte, a cell of megabytes
            raise LayoutError(f"{self.manifest} is not a readable CSV ({exc}); {again}") from exc
        if not count:
            raise LayoutError(f"{self.manifest} holds a header but no runs (a plan has at least one); {again}")

    def read_manifest(self) -> list[dict[str, str]]:
        """The manifest rows as dictionaries of strings, in plan order.

        Raises :class:`LayoutError` if the header has no ``run_id`` column, or a row has fewer or more
        cells than the header (a truncated or hand-edited file), or a run id is not a folder name of runs/.
        """
        return [dict(zip(header, row)) for header, row in self._manifest_rows()]

    def run_ids(self) -> list[str]:
        """Run ids of the current plan, in manifest order (only that column is kept: cheap for a large plan)."""
        return [row[header.index("run_id")] for header, row in self._manifest_rows()]

    def stale_run_ids(self) -> list[str]:
        """Run folders on disk that the current plan no longer holds (kept, never deleted)."""
        planned = set(self.run_ids())
        if not self.runs_dir.is_dir():
            return []
        return sorted(p.name for p in self.runs_dir.iterdir() if p.is_dir() and p.name not in planned)
