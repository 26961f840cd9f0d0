"""``campaign submit``: the unfinished runs as job arrays (:func:`campaign.scheduling.submit.submit_campaign`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from campaign.layout import CampaignLayout
from campaign.scheduling.submit import submit_campaign


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("submit", help="submit the unfinished runs as job arrays (as many as the site's limits need)")
    p.add_argument("dir", type=Path)
    p.add_argument("--scheduler", default=None, help="backend (default: the profile's, else slurm)")
    p.add_argument("--partition", default=None)
    p.add_argument("--time", dest="time_limit", default=None, metavar="HH:MM:SS", help="time limit per run")
    p.add_argument("--ranks", type=int, default=None, help="MPI ranks per run (default: the profile's, else 1)")
    p.add_argument("--throttle", type=int, default=None, metavar="M",
                   help="at most M runs at a time, over every job array of the campaign")
    p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                   help="at most N runs per job array (default: as many as the site's limits allow)")
    p.add_argument("--max-submit-jobs", type=int, default=None, metavar="N",
                   help="your jobs in the queue at once, where SLURM does not show MaxSubmitJobs; "
                        "arrays that would pass it wait in campaign submit")
    p.add_argument("--no-wait", action="store_true",
                   help="queue only the arrays that fit in your queue now; the others stay planned")
    p.add_argument("--account", default=None)
    p.add_argument("--sbatch-arg", dest="sbatch_args", action="append", default=[], metavar="ARG",
                   help="an extra sbatch option, repeatable: --sbatch-arg=--qos=high")
    p.add_argument("--dry-run", action="store_true",
                   help="print every job script with its boundaries (rows, indices), submit nothing")
    p.add_argument("--only-failed", action="store_true", help="resubmit only failed, cancelled, timed-out runs")
    p.add_argument("--profile", type=Path, default=None,
                   help="cluster profile (default: DIR/cluster.toml, else ~/.config/campaign/cluster.toml)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    result = submit_campaign(args.dir, scheduler=args.scheduler, profile_path=args.profile, ranks=args.ranks,
                             partition=args.partition, time_limit=args.time_limit, throttle=args.throttle,
                             account=args.account, extra_args=args.sbatch_args, dry_run=args.dry_run,
                             only_failed=args.only_failed, chunk_size=args.chunk_size,
                             max_submit_jobs=args.max_submit_jobs, wait=not args.no_wait,
                             report=lambda line: print(f"campaign submit: {line}", file=sys.stderr, flush=True))
    if result.dry_run and result.script:
        print(result.script, end="")
    print(result.summary(CampaignLayout(args.dir), args.only_failed),
          file=sys.stderr if result.dry_run else sys.stdout)
    return 0
