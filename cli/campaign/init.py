"""``campaign init``: write a commented example spec (:func:`campaign.planning.spec.write_example_spec`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.planning.spec import write_example_spec


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("init", help="write a commented example spec")
    p.add_argument("--preset", choices=["smoke", "demo", "production"], default="demo")
    p.add_argument("--out", type=Path, default=Path("campaign.toml"))
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    write_example_spec(args.out, preset=args.preset, force=args.force)
    print(f"wrote {args.out}")
    return 0
