"""The state of one run, kept in ``runs/<run_id>/state.json`` and always written atomically.

States: ``planned`` (also when there is no state file), ``running``, ``done``, ``failed``.
A state file that cannot be trusted (not JSON, a key of the wrong type, another run's id) is never
taken as ``planned``, since a planned run is started afresh and its outputs cleared: the run is rebuilt
as ``done`` from its screen output and dumps when they show a finished run
(:mod:`campaign.running.recovery`), else it shows as ``damaged`` and is left alone until it is named
(``campaign run DIR --rerun RUN_ID``). The same holds for a run with outputs but no state file.
The file is the run's own record, written by the process that ran it (on this machine or on
a compute node), so it is the most trustworthy account of what happened; schedulers only add
their view of queued runs and of runners that died before they could write anything.

Schema (``schema`` 1; keys absent when they do not apply)::

    run_id, state, schema, attempt          attempt counts starts of this run, 1 for the first
    host, runner_pid, runner_started        the process running the run (psutil create time, s since epoch)
    child_pid, child_started                the LIGGGHTS (or mpirun) process; its process group id is child_pid
    ranks, command                          MPI ranks and the argv that was started
    started_at, finished_at                 UTC ISO 8601
    wall_s, core_s                          wall seconds and wall x ranks
    cpu_s                                   CPU seconds (user + system) of LIGGGHTS, its MPI ranks included:
                                            what the run cost, far less sensitive to a loaded machine
    steps, grains_end                       time steps run ("Loop time ... for N steps") and grains at the end
    particle_steps_per_core_s               sum(steps x grains) / core_s, start-up included
    exit_code                               LIGGGHTS's exit code (negative: killed by that signal)
    cause, reason, error_line               failed only: a word (error, exit_code, grains_lost, timeout,
                                            insertion_incomplete, interrupted, incomplete, runner_error,
                                            missing_deck, missing_program, edited_deck), a sentence,
                                            the ERROR line
    grains_expected, grains_lost            run.json's derived.n_particles; grains lost after insertion (thermo)
    warnings                                LIGGGHTS warnings worth a look (fewer insertions, lost atoms)
    deck_edited, deck_sha256                the deck differed from the one planned and ran with --allow-edited
    rebuilt                                 why the state was rebuilt from the run's outputs (its file was damaged)
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, fields
from typing import Any, get_args, get_origin, get_type_hints

from campaign import atomic
from campaign.layout import RunPaths

SCHEMA = 1
PLANNED, RUNNING, DONE, FAILED = "planned", "running", "done", "failed"
STATES = (PLANNED, RUNNING, DONE, FAILED)
#: what ``campaign status`` shows for a run whose folder is gone (never written: there is no folder to hold it)
MISSING = "missing"
#: what ``campaign status`` shows for a run whose state file cannot be trusted and whose outputs do not show
#: a finished run (never written: the damaged file stays as it is, for the user to look at)
DAMAGED = "damaged"
#: the cause of a run that could not start because its deck, run.json or whole folder is missing
MISSING_DECK = "missing_deck"
#: the cause of a run whose program (liggghts, mpirun) was missing when it was to start
MISSING_PROGRAM = "missing_program"
#: the cause of a run whose deck differs from the one planned (refused without --allow-edited)
EDITED_DECK = "edited_deck"
#: causes of failed runs that were not at fault, so they are run again without --retry-failed (an edited deck
#: is taken up again once it is as planned, or with --allow-edited: campaign.running.runner.kept_finished)
RETAKEN_CAUSES = ("interrupted", MISSING_DECK, MISSING_PROGRAM)


@dataclass
class RunState:
    """What ``state.json`` holds; see the module docstring for every key."""

    run_id: str
    state: str = PLANNED
    schema: int = SCHEMA
    attempt: int = 0
    host: str | None = None
    runner_pid: int | None = None
    runner_started: float | None = None
    child_pid: int | None = None
    child_started: float | None = None
    ranks: int | None = None
    command: list[str] | None = None
    started_at: str | None = None
    finished_at: str | None = None
    wall_s: float | None = None
    core_s: float | None = None
    cpu_s: float | None = None
    steps: int | None = None
    grains_end: int | None = None
    particle_steps_per_core_s: float | None = None
    exit_code: int | None = None
    cause: str | None = None
    reason: str | None = None
    error_line: str | None = None
    grains_expected: int | None = None
    grains_lost: int | None = None
    warnings: list[str] | None = None
    deck_edited: bool | None = None
    deck_sha256: str | None = None
    rebuilt: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The JSON object written to disk: ``None`` fields and an empty ``extra`` are left out."""
        return {k: v for k, v in asdict(self).items() if v is not None and not (k == "extra" and not v)}

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> "RunState":
        known = {f.name for f in fields(cls)}
        state = cls(**{k: v for k, v in obj.items() if k in known})
        state.extra.update({k: v for k, v in obj.items() if k not in known})
        return state

    @property
    def finished(self) -> bool:
        return self.state in (DONE, FAILED)

    @property
    def damaged(self) -> bool:
        return self.state == DAMAGED


def _kind(hint: Any) -> str:
    """The JSON kind a field of type ``hint`` holds: ``strings``, ``bool``, ``number``, ``whole``, ``string``."""
    args = [a for a in (get_args(hint) or (hint,)) if a is not type(None)]
    if any(get_origin(a) is list for a in args):
        return "strings"
    for kind, word in ((bool, "bool"), (float, "number"), (int, "whole"), (str, "string")):
        if kind in args:
            return word
    return "any"


_WORDS = {"strings": "a list of strings", "bool": "true or false", "number": "a finite number",
          "whole": "a whole number", "string": "a string"}


def _type_problem(name: str, value: Any, kind: str) -> str | None:
    """Why ``value`` cannot be the field ``name`` of JSON kind ``kind`` (see :func:`_kind`), or None."""
    if value is None or kind == "any":
        return None
    ok = {"strings": lambda v: isinstance(v, list) and all(isinstance(w, str) for w in v),
          "bool": lambda v: isinstance(v, bool),
          "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
          "whole": lambda v: isinstance(v, int) and not isinstance(v, bool),
          "string": lambda v: isinstance(v, str)}[kind](value)
    return None if ok else f"{name} = {json.dumps(value)[:60]} is not {_WORDS[kind]}"


def state_problem(obj: Any, run_id: str) -> str | None:
    """Why the JSON value ``obj`` is not a trustworthy state of run ``run_id``, or None."""
    if not isinstance(obj, dict):
        return f"it holds a JSON {type(obj).__name__}, not the object of a run's state"
    if obj.get("state") not in STATES:
        return f"state {obj.get('state')!r} is not one of {', '.join(STATES)}"
    if obj.get("run_id") != run_id:
        return f"run_id {obj.get('run_id')!r} is not this run's ({run_id})"
    hints = get_type_hints(RunState)
    for name in (f.name for f in fields(RunState) if f.name != "extra"):
        problem = _type_problem(name, obj.get(name), _kind(hints[name]))
        if problem:
            return problem
    for name in ("attempt", "schema"):
        if isinstance(obj.get(name), int) and obj[name] < 0:
            return f"{name} = {obj[name]} is negative"
    return None


def has_outputs(paths: RunPaths) -> bool:
    """Whether LIGGGHTS wrote anything in the run folder (its screen output, log or a dump)."""
    if paths.screen.exists() or paths.log.exists():
        return True
    try:
        with os.scandir(paths.dumps) as entries:
            return any(entry.name.startswith("dump.") for entry in entries)
    except (FileNotFoundError, NotADirectoryError, PermissionError):
        return False


def recorded_state(paths: RunPaths) -> tuple[RunState | None, str | None]:
    """What the state file of ``paths`` says: (the state, None), or (None, why it cannot be trusted), or
    (None, None) when there is neither a state file nor any output (a planned run)."""
    try:
        text = paths.state.read_text(encoding="utf-8")
    except FileNotFoundError:
        if not has_outputs(paths):
            return None, None
        return None, f"{paths.state} is missing although the run folder holds LIGGGHTS output"
    except (UnicodeDecodeError, IsADirectoryError, NotADirectoryError) as exc:
        return None, f"{paths.state} cannot be read ({exc})"
    try:
        obj = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        return None, f"{paths.state} is not valid JSON ({exc})"
    problem = state_problem(obj, paths.run_id)
    if problem:
        return None, f"{paths.state}: {problem}"
    return RunState.from_json(obj), None


def missing_input(paths: RunPaths) -> str | None:
    """Why the run in ``paths`` cannot start (its folder, deck or run.json is missing), or None."""
    again = "plan the campaign again (campaign plan SPEC --out DIR)"
    if not paths.root.is_dir():
        return f"its folder {paths.root} is missing (with its {paths.deck.name} and {paths.run_json.name}); {again}"
    gone = [path for path in (paths.deck, paths.run_json) if not path.is_file()]
    if gone:
        return f"{' and '.join(str(path) for path in gone)} {'is' if len(gone) == 1 else 'are'} missing; {again}"
    return None


def write_state(paths: RunPaths, state: RunState) -> None:
    """Write ``state`` atomically (a reader sees the old state or the new one, never half)."""
    atomic.write_json(paths.state, state.to_json())
