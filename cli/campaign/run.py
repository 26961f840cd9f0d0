"""``campaign run``: the planned runs on this machine, resumable (:func:`campaign.running.pool.run_campaign`), or
one job-array task (:func:`campaign.running.runner.run_task`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.running.pool import run_campaign
from campaign.running.progress import make_reporter
from campaign.running.runner import run_task


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the planned runs locally (resumable)")
    p.add_argument("dir", type=Path)
    p.add_argument("--jobs", type=int, default=None, help="runs at a time (default: cores / ranks)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per run")
    p.add_argument("--only", nargs="+", metavar="RUN_ID", default=None)
    p.add_argument("--task-index", type=int, default=None,
                   help="run the manifest row with this 0-based index (used by job arrays)")
    p.add_argument("--expect-run-id", default=None, metavar="RUN_ID",
                   help="with --task-index: the run the task was submitted for (found by id if rows moved)")
    p.add_argument("--retry-failed", action="store_true")
    p.add_argument("--rerun", nargs="+", metavar="RUN_ID", default=[],
                   help="discard these runs' outputs (done, damaged or failed) and run them again")
    p.add_argument("--timeout", type=float, default=None, help="seconds per run")
    p.add_argument("--allow-edited", action="store_true",
                   help="run decks edited since they were planned (each such run records deck_edited)")
    p.add_argument("--json-progress", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    layout = CampaignLayout(args.dir).require()
    if args.expect_run_id is not None and args.task_index is None:
        raise SpecError("--expect-run-id goes with --task-index (job arrays); to run one run use --only RUN_ID")
    if args.task_index is not None and args.rerun:
        raise SpecError("--rerun goes with a campaign run, not with --task-index (job arrays); "
                        "run `campaign run DIR --rerun RUN_ID` on the login node")
    if args.task_index is not None:
        outcome = run_task(layout, args.task_index, ranks=args.ranks, timeout_s=args.timeout,
                           retry_failed=args.retry_failed, expect_run_id=args.expect_run_id,
                           allow_edited=args.allow_edited)
        print(f"{outcome.run_id}: {outcome.state.state}"
              f"{': ' + (outcome.state.reason or '') if outcome.ran else ' (' + outcome.note + ')'}")
        return 1 if outcome.ran and outcome.state.state != "done" else 0
    result = run_campaign(layout, jobs=args.jobs, ranks=args.ranks, only=args.only,
                          retry_failed=args.retry_failed, timeout_s=args.timeout, rerun=args.rerun,
                          allow_edited=args.allow_edited, reporter=make_reporter(json_lines=args.json_progress))
    return 1 if result.ran("failed") or result.damaged else 0
