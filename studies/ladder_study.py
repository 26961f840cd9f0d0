"""``campaign ladder`` as one study: plan the ladder, run what is not done and wait for it, analyse it.

The command line (:mod:`cli.campaign.ladder`) parses the words into a
:class:`~studies.ladder.LadderRequest` and calls :func:`run_ladder`; the steps are
:func:`studies.ladder.plan_ladder`, :func:`studies.waiting.run_and_wait` (here in the foreground, or through a
backend: ``--backend slurm`` submits, waits and analyses in one command) and
:func:`studies.ladder_analysis.analyse_ladder`.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from campaign.layout import CampaignLayout
from campaign.planning.plan import PlanSummary
from campaign.running.progress import Reporter
from studies.ladder import LadderRequest, plan_ladder
from studies.ladder_analysis import LadderResult, analyse_ladder
from studies.waiting import run_and_wait

Say = Callable[[str], None]


@dataclass(frozen=True)
class LadderStudy:
    """What one ``campaign ladder`` did: the plan, and the analysis (None when only planned)."""

    plan: PlanSummary
    result: LadderResult | None


def run_ladder(spec_path: Path, request: LadderRequest, out_dir: Path, *, plan_only: bool = False,
               jobs: int | None = None, ranks: int = 1, reporter: Reporter | None = None,
               say: Say = print, planned: Callable[[PlanSummary], None] | None = None,
               backend: str | None = None, **submit_options: Any) -> LadderStudy:
    """Plan the ladder into ``out_dir`` (``planned`` is shown the plan at once); unless ``plan_only``, run its
    unfinished runs (here, or through ``backend`` with ``submit_options``: :func:`studies.waiting.run_and_wait`),
    wait until they have ended, and analyse what is done."""
    summary = plan_ladder(spec_path, request, out_dir)
    if planned is not None:
        planned(summary)
    layout = CampaignLayout(out_dir)
    if plan_only:
        return LadderStudy(summary, None)
    run_and_wait(layout, backend=backend, jobs=jobs, ranks=ranks, reporter=reporter, say=say, **submit_options)
    return LadderStudy(summary, analyse_ladder(layout, progress=None))


__all__ = ["LadderStudy", "run_ladder"]
