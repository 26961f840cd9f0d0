"""``campaign status``: the state of every run, merged with the scheduler's view
(:func:`campaign.scheduling.status.collect_status`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from campaign.layout import CampaignLayout
from campaign.scheduling.status import collect_status, format_table, status_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("status", help="the state of every run")
    p.add_argument("dir", type=Path)
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    statuses, notes = collect_status(CampaignLayout(args.dir).require())
    print(status_json(statuses) if args.json else format_table(statuses, notes))
    for note in notes if args.json else []:
        print(f"campaign status: note: {note}", file=sys.stderr)
    return 0
