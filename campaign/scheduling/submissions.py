"""The record of submissions: ``DIR/scheduler.json``, which job array holds which runs.

Every job array a ``campaign submit`` queues is one :class:`Submission` (a submit that splits its
runs into several arrays records several, one per array, each as soon as it is queued): which runs
it holds (manifest row -> run id), its ``offset`` (task index = row - offset, see
:mod:`campaign.scheduling.chunks`), the arrays it was queued to start after (``after``: the throttle across
the campaign), and when ``campaign cancel`` cancelled it: the time, and the number of that cancel in the
file's own sequence (``cancel_sequence``, one more at each cancel), which a submit compares to tell a cancel
made while it queued arrays from one made before it started, even in the same second. The file is rewritten
atomically, under a short lock, on every change; ``campaign status`` reads it to ask each scheduler about its
jobs (:meth:`campaign.scheduling.backends.base.Scheduler.views`).
"""
from __future__ import annotations

import json
from collections.abc import Collection, Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from filelock import FileLock

from campaign import atomic
from campaign.errors import LayoutError
from campaign.layout import CampaignLayout

__all__ = ["SCHEMA", "Submission", "cancel_sequence", "mark_cancelled", "next_submission_number",
           "read_submissions", "record_submission"]

#: 2 added ``offset``, ``after`` and ``cancelled_at``; 3 ``cancelled_seq`` and the file's ``cancel_sequence`` (a
#: record of an older schema reads with their defaults: cancels before it count as made before any submit)
SCHEMA = 3


@dataclass(frozen=True)
class Submission:
    """One recorded job array: which scheduler job holds which runs (task index -> run id)."""

    backend: str
    job_id: str
    number: int
    script: str
    submitted_at: str
    tasks: dict[int, str]
    options: dict[str, Any]
    offset: int = 0
    after: list[str] = field(default_factory=list)
    cancelled_at: str = ""
    #: which cancel of the file's sequence cancelled it (0: not cancelled, or before schema 3)
    cancelled_seq: int = 0

    def task_index(self, row: int) -> int:
        """The scheduler's task index of manifest ``row`` in this array."""
        return row - self.offset

    def to_json(self) -> dict[str, Any]:
        obj = asdict(self)
        obj["tasks"] = {str(k): v for k, v in sorted(self.tasks.items())}
        return obj

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> "Submission":
        return cls(backend=str(obj["backend"]), job_id=str(obj["job_id"]), number=int(obj["number"]),
                   script=str(obj.get("script", "")), submitted_at=str(obj.get("submitted_at", "")),
                   tasks={int(k): str(v) for k, v in obj["tasks"].items()}, options=dict(obj.get("options", {})),
                   offset=int(obj.get("offset", 0)), after=[str(a) for a in obj.get("after", [])],
                   cancelled_at=str(obj.get("cancelled_at", "")), cancelled_seq=int(obj.get("cancelled_seq", 0)))


def _read(layout: CampaignLayout) -> tuple[list[Submission], int]:
    """The recorded submissions, oldest first, and the number of cancels recorded (none if no ``scheduler.json``)."""
    try:
        doc = json.loads(layout.scheduler.read_text(encoding="utf-8"))
        submissions = [Submission.from_json(s) for s in doc["submissions"]]
        return submissions, int(doc.get("cancel_sequence", max((s.cancelled_seq for s in submissions), default=0)))
    except FileNotFoundError:
        return [], 0
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise LayoutError(f"{layout.scheduler} is not a record of submissions ({exc}); it is written atomically, "
                          f"so something else changed it: restore it or delete it (the scheduler's view of "
                          f"those jobs is then lost)") from exc


def read_submissions(layout: CampaignLayout) -> list[Submission]:
    """The recorded submissions, oldest first (none if ``scheduler.json`` does not exist)."""
    return _read(layout)[0]


def cancel_sequence(layout: CampaignLayout) -> int:
    """How many cancels ``scheduler.json`` records: a submit notes it when it starts, and a cancel recorded later
    has a larger ``cancelled_seq`` (a sequence, not the clock: two commands in one second are told apart)."""
    return _read(layout)[1]


def _write(layout: CampaignLayout, submissions: list[Submission], sequence: int) -> None:
    atomic.write_json(layout.scheduler, {"schema": SCHEMA, "cancel_sequence": sequence,
                                         "submissions": [s.to_json() for s in submissions]})


def _record_lock(layout: CampaignLayout) -> FileLock:
    """Held for the moment of reading and rewriting ``scheduler.json`` (a submit and a cancel may overlap)."""
    return FileLock(str(layout.scheduler_record_lock), timeout=60)


def record_submission(layout: CampaignLayout, submission: Submission) -> None:
    """Append ``submission`` to ``scheduler.json`` (rewritten atomically)."""
    with _record_lock(layout):
        submissions, sequence = _read(layout)
        _write(layout, [*submissions, submission], sequence)


def mark_cancelled(layout: CampaignLayout, job_ids: Collection[str], at: str) -> list[Submission]:
    """Record that the arrays ``job_ids`` were cancelled at ``at`` (UTC ISO time), as the next cancel of the file's
    sequence; return the updated records."""
    with _record_lock(layout):
        submissions, sequence = _read(layout)
        sequence += 1
        submissions = [replace(s, cancelled_at=at, cancelled_seq=sequence) if s.job_id in job_ids else s
                       for s in submissions]
        _write(layout, submissions, sequence)
    return [s for s in submissions if s.job_id in job_ids]


def next_submission_number(layout: CampaignLayout) -> int:
    """The number of the next job script, ``DIR/jobs/submit-<n>.sh`` (1 for the first)."""
    return max((s.number for s in read_submissions(layout)), default=0) + 1
