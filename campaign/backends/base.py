"""The one small interface every execution backend fills in (local now, SLURM, later PBS).

A backend only decides *where and when* a run executes. What a run does, and how its state is
recorded, is the same code everywhere: :func:`campaign.runner.run_one` (the SLURM job script
calls ``campaign run DIR --task-index I``, which ends in the same function).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from campaign.layout import CampaignLayout


@dataclass(frozen=True)
class SchedulerView:
    """What a scheduler says of one run: ``queued``, ``running``, ``done``, ``failed``,
    ``cancelled``, ``timeout`` or ``unknown``, with the scheduler's own words in ``detail``."""

    run_id: str
    state: str
    job_id: str = ""
    detail: str = ""


@dataclass
class SubmitOptions:
    """Options shared by backends that queue work (unused fields are ignored by a backend)."""

    ranks: int = 1
    partition: str | None = None
    time_limit: str | None = None
    throttle: int | None = None
    account: str | None = None
    extra_args: list[str] = field(default_factory=list)
    dry_run: bool = False


class Backend(Protocol):
    """A place where runs execute."""

    name: str

    def is_present(self) -> bool:
        """Whether this backend can be used on this machine now."""

    def submit(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions) -> str:
        """Start or queue ``run_ids``; return an identifier of the submission (job id)."""

    def views(self, layout: CampaignLayout) -> dict[str, SchedulerView]:
        """The backend's view of the campaign's runs, by run id (empty if it knows of none)."""
