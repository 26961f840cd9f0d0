"""Reading a run's progress from its screen output, and reporting a campaign's progress.

:class:`ThermoTail` reads ``screen.txt`` incrementally (only the bytes added since the last call),
so following a run costs a few small reads per second however long the file grows. It picks up
the thermo columns (``Step Atoms KinEng``), the ``Loop time ... for N steps with M atoms`` lines
that close each ``run`` command, the grains inserted so far, the first LIGGGHTS ``ERROR`` line,
and the warnings that change the grain count.

Three reporters show a campaign: a tqdm bar on a terminal, plain lines when stdout is not a
terminal, JSON lines (``--json-progress``) for machines. All take the same
:class:`CampaignSnapshot`.
"""
from __future__ import annotations

import json
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol, TextIO

#: thermo columns the decks print (docs/run-json.md), used until a header line is seen
DEFAULT_COLUMNS = ("step", "atoms", "kineng")
#: warnings kept in the run's state: they change the number of grains
NOTABLE_WARNINGS = ("Lost atoms", "Less insertions than requested")
_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_SOURCE_SUFFIX = re.compile(r"\s*\(\S+\.(?:cpp|h):\d+\)\s*$")


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def clean_error_line(line: str) -> str:
    """An ``ERROR`` line without the trailing source location ``(./src/input.cpp:259)``."""
    return _SOURCE_SUFFIX.sub("", line.strip())


class ThermoTail:
    """Follows one LIGGGHTS screen file; call :meth:`poll` as often as you like."""

    def __init__(self, path: Path, *, start_offset: int = 0) -> None:
        self.path = Path(path)
        self._offset = start_offset
        self._partial = b""
        self._skip_first_line = start_offset > 0
        self._columns: tuple[str, ...] = DEFAULT_COLUMNS
        self.step: int | None = None
        self.atoms: int | None = None
        self.peak_atoms = 0
        self.inserted: int | None = None
        self.loop_steps = 0
        self.loop_seconds = 0.0
        self.loop_particle_steps = 0
        self.loop_atoms: int | None = None
        self.error_line: str | None = None
        self.warnings: list[str] = []
        #: (step, total kinetic energy in J) of every thermo line with a KinEng column
        self.kinetic_energy: list[tuple[int, float]] = []
        #: LIGGGHTS caught SIGINT/SIGTERM: it then writes restart_forced_liggghts_<step>.data, ends the run
        #: early, still prints "Loop time ... for <planned> steps", and exits with code 0
        self.signal_caught = False

    @classmethod
    def last_bytes(cls, path: Path, nbytes: int = 65536) -> "ThermoTail":
        """A tail that has read only the last ``nbytes`` of ``path`` (for a quick look, e.g. ``status``)."""
        try:
            size = Path(path).stat().st_size
        except FileNotFoundError:
            size = 0
        tail = cls(path, start_offset=max(0, size - nbytes))
        tail.poll()
        return tail

    def poll(self) -> bool:
        """Read what was added since the last call; return whether a complete line arrived."""
        try:
            with self.path.open("rb") as handle:
                handle.seek(self._offset)
                chunk = handle.read()
        except FileNotFoundError:
            return False
        if not chunk:
            return False
        self._offset += len(chunk)
        data = self._partial + chunk
        lines = data.split(b"\n")
        self._partial = lines.pop()
        if self._skip_first_line and lines:
            lines.pop(0)  # started mid-file: the first piece is part of a line
            self._skip_first_line = False
        for raw in lines:
            self._parse(raw.decode("utf-8", errors="replace"))
        return bool(lines)

    def _parse(self, line: str) -> None:
        tokens = line.split()
        if not tokens:
            return
        if tokens[0] == "Step":
            self._columns = tuple(t.lower() for t in tokens)
            return
        if len(tokens) == len(self._columns) and all(_is_number(t) for t in tokens):
            row = dict(zip(self._columns, tokens))
            if "step" in row:
                self.step = int(float(row["step"]))
            if "atoms" in row:
                self.atoms = int(float(row["atoms"]))
                self.peak_atoms = max(self.peak_atoms, self.atoms)
            if "kineng" in row and self.step is not None:
                self.kinetic_energy.append((self.step, float(row["kineng"])))
            return
        if tokens[0] == "Loop":
            match = _LOOP.match(line.strip())
            if match:
                seconds, _procs, steps, atoms = match.groups()
                self.loop_seconds += float(seconds)
                self.loop_steps += int(steps)
                self.loop_atoms = int(atoms)
                self.loop_particle_steps += int(steps) * int(atoms)
                self.peak_atoms = max(self.peak_atoms, int(atoms))
            return
        if tokens[:4] == ["-", "a", "total", "of"] and len(tokens) > 4 and tokens[4].isdigit():  # N inserted
            self.inserted = int(tokens[4])
            self.peak_atoms = max(self.peak_atoms, self.inserted)
            return
        if tokens[0] == "SIGINT/SIGTERM" and "caught" in tokens:
            self.signal_caught = True
            return
        if tokens[0].startswith("ERROR") and self.error_line is None:
            self.error_line = clean_error_line(line)
        elif tokens[0].startswith("WARNING") and any(w in line for w in NOTABLE_WARNINGS):
            words = clean_error_line(line)
            if words not in self.warnings:
                self.warnings.append(words)

    @property
    def grains_end(self) -> int | None:
        """Grains at the last report: the last ``Loop time`` line, else the last thermo line."""
        return self.loop_atoms if self.loop_atoms is not None else self.atoms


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
