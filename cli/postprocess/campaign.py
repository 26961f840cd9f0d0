"""``postprocess campaign DIR`` (the default): every finished run of a campaign, then the report
(:func:`postprocess.pipeline.process_campaign`, :func:`postprocess.report.build_results`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.layout import CampaignLayout
from cli.postprocess.progress import Progress
from physics.grains import BIN_WIDTH_DIAMETERS
from postprocess.pipeline import process_campaign
from postprocess.report import build_results
from postprocess.spreading import TRANSIENT_TOLERANCE


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("campaign", help="every finished run of a campaign (the default: postprocess DIR)",
                       description="h(x,t), W^3 fits and mu_eff for every finished run of a campaign")
    p.add_argument("dir", type=Path, help="campaign folder (written by `campaign plan`)")
    p.add_argument("--include-unfinished", action="store_true",
                   help="also read runs that are not done (running, failed, or without a state file)")
    p.add_argument("--force", action="store_true", help="read every run again, changed or not")
    p.add_argument("--bin-width-d", type=float, default=BIN_WIDTH_DIAMETERS,
                   help=f"bin width of h(x) in grain diameters (default {BIN_WIDTH_DIAMETERS:g})")
    p.add_argument("--every", type=int, default=1, help="read every N-th frame only (default 1)")
    p.add_argument("--transient-tolerance", type=float, default=TRANSIENT_TOLERANCE,
                   help=f"the fit starts where the profile is within this of the parabola (default "
                        f"{TRANSIENT_TOLERANCE:g})")
    p.add_argument("--fit-window", type=float, default=1.0,
                   help="share of the frames after the transient the W^3 line is fitted to (default 1)")
    p.add_argument("--no-3d", dest="snapshots", action="store_false",
                   help="skip the 3D snapshots of each run (the slow part of the report; the ParaView series "
                        "and everything else are still written)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    result = process_campaign(args.dir, include_unfinished=args.include_unfinished, force=args.force,
                              bin_width_d=args.bin_width_d, every=args.every, progress=Progress(),
                              transient_tolerance=args.transient_tolerance, fit_window=args.fit_window)
    if not len(result.table):
        print(f"postprocess: no run of {args.dir} is done yet; run `campaign run {args.dir}` first "
              f"(or pass --include-unfinished)")
    else:
        beside = (f"; options other than the defaults write beside, so {CampaignLayout(args.dir).results_table} "
                  f"is left as it was" if result.variant else "")
        gone = f", {len(result.kept)} kept whose dumps are gone" if result.kept else ""
        print(f"wrote {result.table_path} ({len(result.processed)} read, {len(result.reused)} unchanged{gone}) and "
              f"points.csv beside it (seed replicates combined){beside}")
        if result.variant:
            print(f"no report for non-default options: the report shows {CampaignLayout(args.dir).results_table}")
        else:
            report = build_results(args.dir, snapshots=args.snapshots, progress=Progress(), force=args.force)
            print(f"report: {report.resolve()}")
    return 0
