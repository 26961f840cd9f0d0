"""How a study runs its runs and waits for them: on this machine in the foreground (the pool of ``campaign
run``), or through a backend's execution handle (:func:`campaign.scheduling.execution.execute`: ``local``, a
detached job here; ``slurm``, job arrays), then waits until every run has ended.

Every study (the ladder, a calibration's batches) calls :func:`run_and_wait` between planning and analysing,
so that the same study runs on a laptop and on a cluster with one word changed.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from campaign.layout import CampaignLayout
from campaign.running.pool import run_campaign
from campaign.running.progress import Reporter
from campaign.running.recovery import read_state
from campaign.scheduling.execution import execute, follow

Say = Callable[[str], None]


@dataclass(frozen=True)
class Waited:
    """How the study's runs ended: run id -> state (done, failed, cancelled, timeout, stalled, ...)."""

    states: dict[str, str] = field(default_factory=dict)

    @property
    def done(self) -> list[str]:
        return [run_id for run_id, state in self.states.items() if state == "done"]

    @property
    def not_done(self) -> dict[str, str]:
        return {run_id: state for run_id, state in self.states.items() if state != "done"}


def run_and_wait(layout: CampaignLayout, *, backend: str | None = None, run_ids: Sequence[str] | None = None,
                 jobs: int | None = None, ranks: int = 1, reporter: Reporter | None = None, say: Say = print,
                 **options: Any) -> Waited:
    """Run the study's unfinished runs (``run_ids``, default every planned run) and wait until they have ended.

    ``backend`` None runs them here in the foreground, ``jobs`` at a time (Ctrl-C stops them, as in ``campaign
    run``); a backend name sends them through its execution handle (``jobs`` is then the throttle) and waits,
    a signal stopping the wait but not the runs (:class:`campaign.scheduling.execution.WaitStopped`). A folder
    already submitted to a scheduler (``scheduler.json``) is never run here behind its back: its runs are
    followed through the backends that hold them.
    """
    wanted = list(run_ids) if run_ids is not None else layout.run_ids()
    if backend is None and layout.scheduler.is_file():
        say(f"{layout.root} was submitted to a scheduler (scheduler.json): its runs are followed there, not run "
            f"here (`campaign status {layout.root}` shows them)")
        return Waited(follow(layout.root, wanted).wait(reporter=reporter))
    if backend is None:
        result = run_campaign(layout, jobs=jobs, ranks=ranks, only=run_ids, reporter=reporter)
        outcomes = {o.run_id: o.state.state for o in result.outcomes}
        return Waited({run_id: outcomes.get(run_id) or read_state(layout.run(run_id)).state for run_id in wanted})
    execution = execute(layout.root, backend=backend, run_ids=wanted, ranks=ranks, throttle=jobs, report=say,
                        **options)
    return Waited(execution.wait(reporter=reporter))


__all__ = ["Waited", "run_and_wait"]
