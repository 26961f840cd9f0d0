"""``campaign cancel``: every job of the campaign still queued, in all its arrays
(:func:`campaign.scheduling.cancel.cancel_campaign`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.scheduling.cancel import cancel_campaign


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cancel", help="cancel every job of the campaign still in the queue, in all its arrays")
    p.add_argument("dir", type=Path)
    p.add_argument("--wait", type=float, default=60.0, metavar="S",
                   help="seconds to wait for the cancelled tasks to end (default 60)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.wait < 0:
        raise SpecError(f"--wait = {args.wait} s must be >= 0 (seconds to wait for the tasks to end)")
    print(cancel_campaign(args.dir, wait_s=args.wait).summary(CampaignLayout(args.dir)))
    return 0
