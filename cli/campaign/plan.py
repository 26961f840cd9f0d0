"""``campaign plan``: expand a spec into runs and render their decks (:func:`campaign.planning.plan.plan_campaign`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.planning.plan import plan_campaign, print_plan_summary


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="expand a spec into runs and render their decks")
    p.add_argument("spec", type=Path)
    p.add_argument("--out", type=Path, required=True, help="campaign folder")
    p.add_argument("--yes", action="store_true",
                   help="plan even above the limits of files, bytes and core-hours (docs/reliability.md)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    print_plan_summary(plan_campaign(args.spec, args.out, yes=args.yes))
    return 0
