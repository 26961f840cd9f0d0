"""Reporting a campaign's progress: a tqdm bar on a terminal, plain lines when stdout is not a terminal,
JSON lines (``--json-progress``) for machines. All take the same :class:`CampaignSnapshot`. A run's own
progress is read from its screen output by :class:`campaign.running.thermo.ThermoTail`.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, TextIO


@dataclass
class CampaignSnapshot:
    """How far a campaign is, as every reporter shows it."""

    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0
    #: run id -> (step, n_steps) of the runs going on now
    running: dict[str, tuple[int, int]] = field(default_factory=dict)
    #: particle-steps (grains x steps) of the runs this invocation took on, still to compute, and computed
    work_total: float = 0.0
    work_remaining: float = 0.0
    work_computed: float = 0.0
    elapsed_s: float = 0.0

    @property
    def eta_s(self) -> float | None:
        """Seconds left at the throughput measured so far in this invocation (None before any step)."""
        if self.work_computed <= 0 or self.elapsed_s <= 0:
            return None
        return self.work_remaining / (self.work_computed / self.elapsed_s)

    @property
    def fraction(self) -> float:
        """Share of this invocation's work that is behind us (finished runs, and steps of running ones)."""
        return 1.0 if self.work_total <= 0 else min(1.0, max(0.0, 1.0 - self.work_remaining / self.work_total))

    def counts(self) -> str:
        return f"{self.done}/{self.total} done, {self.failed} failed, {len(self.running)} running"

    def running_words(self) -> str:
        return " ".join(f"{rid} {step}/{n}" for rid, (step, n) in sorted(self.running.items()))


def format_seconds(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


def finished_words(snapshot: CampaignSnapshot) -> str:
    return f"finished: {snapshot.counts()}, {snapshot.skipped} skipped, {format_seconds(snapshot.elapsed_s)} wall"


class Reporter(Protocol):
    """What the campaign loop tells: an event per run start/end, a snapshot now and then, the end."""

    def event(self, kind: str, run_id: str, message: str, snapshot: CampaignSnapshot) -> None: ...

    def update(self, snapshot: CampaignSnapshot) -> None: ...

    def close(self, snapshot: CampaignSnapshot) -> None: ...


class PlainReporter:
    """One line per event, and a progress line at most every ``interval_s`` seconds."""

    def __init__(self, stream: TextIO | None = None, interval_s: float = 30.0) -> None:
        self.stream = stream or sys.stdout
        self.interval_s = interval_s
        self._last = time.monotonic()

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def event(self, kind: str, run_id: str, message: str, snapshot: CampaignSnapshot) -> None:
        self._line(f"[{snapshot.counts()}] {run_id} {kind}: {message}")

    def update(self, snapshot: CampaignSnapshot) -> None:
        now = time.monotonic()
        if now - self._last >= self.interval_s and snapshot.running:
            self._last = now
            self._line(f"[{snapshot.counts()}] {snapshot.fraction:.0%} of the work, "
                       f"ETA {format_seconds(snapshot.eta_s)}; {snapshot.running_words()}")

    def close(self, snapshot: CampaignSnapshot) -> None:
        self._line(finished_words(snapshot))


class JsonReporter:
    """One JSON object per line: ``{"event": "start"|"done"|"failed"|"skipped"|"progress"|"end", ...}``."""

    def __init__(self, stream: TextIO | None = None, interval_s: float = 2.0) -> None:
        self.stream = stream or sys.stdout
        self.interval_s = interval_s
        self._last = 0.0

    def _emit(self, obj: dict[str, Any]) -> None:
        print(json.dumps(obj, sort_keys=True), file=self.stream, flush=True)

    @staticmethod
    def _snapshot(snapshot: CampaignSnapshot) -> dict[str, Any]:
        obj = asdict(snapshot)
        obj["running"] = {rid: {"step": step, "n_steps": n} for rid, (step, n) in snapshot.running.items()}
        obj["eta_s"] = snapshot.eta_s
        obj["fraction"] = snapshot.fraction
        return obj

    def event(self, kind: str, run_id: str, message: str, snapshot: CampaignSnapshot) -> None:
        self._emit({"event": kind, "run_id": run_id, "message": message, **self._snapshot(snapshot)})

    def update(self, snapshot: CampaignSnapshot) -> None:
        now = time.monotonic()
        if now - self._last >= self.interval_s:
            self._last = now
            self._emit({"event": "progress", **self._snapshot(snapshot)})

    def close(self, snapshot: CampaignSnapshot) -> None:
        self._emit({"event": "end", **self._snapshot(snapshot)})


class TqdmReporter:
    """One tqdm bar over the campaign's work (particle-steps), with counts, running steps and ETA."""

    def __init__(self, stream: TextIO | None = None) -> None:
        from tqdm import tqdm
        self._bar = tqdm(total=1000, desc="campaign", bar_format="{desc} |{bar}| {percentage:3.0f}%{postfix}",
                         file=stream or sys.stdout, dynamic_ncols=True, leave=True)
        self._stream = stream or sys.stdout

    def _show(self, snapshot: CampaignSnapshot) -> None:
        self._bar.set_description_str(snapshot.counts(), refresh=False)
        self._bar.set_postfix_str(f"ETA {format_seconds(snapshot.eta_s)} {snapshot.running_words()}", refresh=False)
        self._bar.n = int(round(1000 * snapshot.fraction))
        self._bar.refresh()

    def event(self, kind: str, run_id: str, message: str, snapshot: CampaignSnapshot) -> None:
        if kind in ("done", "failed"):
            self._bar.write(f"{run_id} {kind}: {message}", file=self._stream)
        self._show(snapshot)

    def update(self, snapshot: CampaignSnapshot) -> None:
        self._show(snapshot)

    def close(self, snapshot: CampaignSnapshot) -> None:
        self._show(snapshot)
        self._bar.close()
        print(finished_words(snapshot), file=self._stream, flush=True)


def make_reporter(*, json_lines: bool = False, stream: TextIO | None = None) -> Reporter:
    """The reporter for this output: JSON lines if asked, a tqdm bar on a terminal, plain lines otherwise."""
    stream = stream or sys.stdout
    if json_lines:
        return JsonReporter(stream)
    if stream.isatty():
        return TqdmReporter(stream)
    return PlainReporter(stream)
