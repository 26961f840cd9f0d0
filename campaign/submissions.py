"""The record of submissions: ``DIR/scheduler.json``, which job array holds which runs.

Every job array a ``campaign submit`` queues is one :class:`Submission` (a submit that splits its
runs into several arrays records several, one per array, each as soon as it is queued). The file is
rewritten atomically on every record; ``campaign status`` reads it to ask each scheduler about its
jobs (:meth:`campaign.backends.base.Scheduler.views`).
"""
from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from campaign import atomic
from campaign.errors import LayoutError
from campaign.layout import CampaignLayout

__all__ = ["SCHEMA", "Submission", "next_submission_number", "read_submissions", "record_submission"]

SCHEMA = 1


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

    def to_json(self) -> dict[str, Any]:
        obj = asdict(self)
        obj["tasks"] = {str(k): v for k, v in sorted(self.tasks.items())}
        return obj

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> "Submission":
        return cls(backend=str(obj["backend"]), job_id=str(obj["job_id"]), number=int(obj["number"]),
                   script=str(obj.get("script", "")), submitted_at=str(obj.get("submitted_at", "")),
                   tasks={int(k): str(v) for k, v in obj["tasks"].items()}, options=dict(obj.get("options", {})))


def read_submissions(layout: CampaignLayout) -> list[Submission]:
    """The recorded submissions, oldest first (none if ``scheduler.json`` does not exist)."""
    try:
        doc = json.loads(layout.scheduler.read_text(encoding="utf-8"))
        return [Submission.from_json(s) for s in doc["submissions"]]
    except FileNotFoundError:
        return []
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise LayoutError(f"{layout.scheduler} is not a record of submissions ({exc}); it is written atomically, "
                          f"so something else changed it: restore it or delete it (the scheduler's view of "
                          f"those jobs is then lost)") from exc


def record_submission(layout: CampaignLayout, submission: Submission) -> None:
    """Append ``submission`` to ``scheduler.json`` (rewritten atomically)."""
    submissions = [*read_submissions(layout), submission]
    atomic.write_json(layout.scheduler, {"schema": SCHEMA, "submissions": [s.to_json() for s in submissions]})


def next_submission_number(layout: CampaignLayout) -> int:
    """The number of the next job script, ``DIR/jobs/submit-<n>.sh`` (1 for the first)."""
    return max((s.number for s in read_submissions(layout)), default=0) + 1
