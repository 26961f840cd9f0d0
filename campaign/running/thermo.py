"""A run's screen output, read as LIGGGHTS writes it: what the verdicts (:mod:`campaign.running.verdict`) and
the progress of a run are judged from.

:class:`ThermoTail` reads ``screen.txt`` incrementally (only the bytes added since the last call),
so following a run costs a few small reads per second however long the file grows. It picks up
the thermo columns (``Step Atoms KinEng``), the ``Loop time ... for N steps with M atoms`` lines
that close each ``run`` command, the grains inserted so far, the first LIGGGHTS ``ERROR`` line,
and the warnings that change the grain count.
"""
from __future__ import annotations

import re
from pathlib import Path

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
