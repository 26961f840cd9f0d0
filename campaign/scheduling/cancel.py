"""``campaign cancel DIR``: cancel every job of the campaign that is still in the queue, across all its arrays.

The arrays are the ones recorded in ``scheduler.json`` (:mod:`campaign.scheduling.submissions`), however many
submissions and chunks queued them; each scheduler named there cancels its own that are still
queued or running (:meth:`campaign.scheduling.backends.base.Scheduler.cancel`: ``scancel`` for SLURM) and
records when. Running tasks get SIGTERM: their runners stop LIGGGHTS and record ``failed``
(``interrupted``); queued tasks never start. ``campaign status`` then shows those runs
``cancelled``, and ``campaign submit --only-failed`` takes them again. Runs already done stay done.

A ``campaign submit`` still waiting for room in the queue stops when it sees the cancel; an array
it queued while the cancel ran is cancelled by a second pass, after the first ones have ended.
A local ``campaign run`` is not a scheduler job: stop it with Ctrl-C.
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from campaign.scheduling.backends import get_backend
from campaign.scheduling.backends.base import Scheduler
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.scheduling.status import collect_status
from campaign.scheduling.submissions import Submission, read_submissions

__all__ = ["CancelResult", "cancel_campaign"]

#: seconds between looks at the queue while the cancelled tasks end
POLL_S = 1.0


@dataclass
class CancelResult:
    """What ``campaign cancel`` did: the arrays it cancelled, those still ending when it stopped waiting,
    and the runs' states afterwards (as ``campaign status`` counts them)."""

    cancelled: list[Submission]
    still_ending: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)

    def summary(self, layout: CampaignLayout) -> str:
        tally = ", ".join(f"{n} {s}" for s, n in sorted(self.counts.items()))
        if not self.cancelled:
            return f"nothing to cancel: no job of this campaign is in the queue ({tally})"
        arrays = list(dict.fromkeys(f"{s.backend} {s.job_id}" for s in self.cancelled))
        tasks = sum(len(s.tasks) for s in self.cancelled)
        ending = (f"; {', '.join(self.still_ending)} still ending: see campaign status {layout.root}"
                  if self.still_ending else "")
        return (f"cancelled {len(arrays)} array job(s) ({', '.join(arrays)}; {tasks} task(s)) of {layout.root}: "
                f"{tally}{ending}; resubmit them with: campaign submit {layout.root} --only-failed")


def cancel_campaign(directory: Path, *, wait_s: float = 60.0) -> CancelResult:
    """Cancel the campaign's jobs still in the queue, wait up to ``wait_s`` seconds for them to end, and
    count the runs' states (see the module docstring)."""
    layout = CampaignLayout(Path(directory).absolute()).require()
    names = sorted({s.backend for s in read_submissions(layout)})
    backends = [get_backend(name) for name in names]
    for name, backend in zip(names, backends):
        if not backend.is_present():
            raise RunError(f"scheduler {name!r} is not available here (its commands are not on PATH); cancel "
                           f"from a login node of the cluster")
    cancelled = [s for backend in backends for s in backend.cancel(layout)]
    ending = _wait_until_ended(backends, cancelled, wait_s)
    if cancelled and not ending:  # an array a running submit queued meanwhile
        more = [s for backend in backends for s in backend.cancel(layout)]
        cancelled += more
        ending = _wait_until_ended(backends, more, wait_s)
    statuses, _notes = collect_status(layout)
    return CancelResult(cancelled, ending, dict(Counter(s.state for s in statuses)))


def _wait_until_ended(backends: list[Scheduler], cancelled: list[Submission], wait_s: float) -> list[str]:
    """Wait until no array of ``cancelled`` is in the queue (at most ``wait_s`` s); return those still there."""
    deadline = time.monotonic() + wait_s
    while True:
        live = []
        for backend in backends:
            ids = [s.job_id for s in cancelled if s.backend == backend.name]
            found = backend.live_jobs(ids) if ids else set()
            live += [f"{backend.name} {job_id}" for job_id in ids if job_id in found]
        if not live or time.monotonic() >= deadline:
            return live
        time.sleep(POLL_S)
