"""The ``postprocess`` command line: parses arguments and calls :mod:`postprocess.pipeline`, nothing more.

    postprocess campaign DIR [--include-unfinished] [--force] [--bin-width-d 2] [--every 1]
                             [--transient-tolerance 0.02] [--fit-window 1] [--no-3d]
    postprocess profiles FILE.csv --amplitude-mm A --frequency-hz F --out OUT [--grain-diameter-um 300]
    postprocess DIR ...            (the same as ``postprocess campaign DIR ...``: campaign is the default)

``main(argv)`` is callable from tests and returns the exit code: 0 success, 2 bad input (one line
on stderr naming what is wrong and what to do).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from campaign.errors import CampaignError
from campaign.exits import exit_with
from campaign.layout import CampaignLayout
from physics.grains import BIN_WIDTH_DIAMETERS
from postprocess.pipeline import process_campaign, process_profiles
from postprocess.spreading import TRANSIENT_TOLERANCE
from postprocess.report import build_results

#: The subcommand an argument list that names none runs (``postprocess DIR``).
DEFAULT_COMMAND = "campaign"


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting (so that ``main`` returns 2 with one line), and that runs
    ``default_command`` when the arguments do not start with a subcommand or a help option."""

    default_command: str | None = None

    def parse_known_args(self, args: Sequence[str] | None = None,  # type: ignore[override]
                         namespace: argparse.Namespace | None = None) -> tuple[argparse.Namespace, list[str]]:
        words = list(sys.argv[1:] if args is None else args)
        commands = self._subcommands()
        if self.default_command and not (words and (words[0] in commands or words[0] in ("-h", "--help"))):
            words.insert(0, self.default_command)
        return super().parse_known_args(words, namespace)

    def _subcommands(self) -> set[str]:
        return {name for action in self._actions if isinstance(action, argparse._SubParsersAction)
                for name in action.choices}

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(self.prog, f"{message} (see `{self.prog} --help`)")


class _UsageError(Exception):
    def __init__(self, prog: str, message: str) -> None:
        super().__init__(message)
        self.prog = prog


def _parser() -> _Parser:
    parser = _Parser(prog="postprocess", description="From a campaign's dumps (or measured profiles) to h(x,t), "
                     "W^3 fits and mu_eff.", epilog="A campaign folder named like a subcommand is given as "
                     "`postprocess campaign ./profiles`.")
    parser.default_command = DEFAULT_COMMAND
    sub = parser.add_subparsers(dest="command", metavar="{campaign,profiles}")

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
    p.set_defaults(run=_run_campaign)

    p = sub.add_parser("profiles", help="measured profiles: a CSV with columns t_s, x_m, h_m",
                       description="W^3 law, mu_eff and mu(H) of measured profiles (a CSV with columns t_s, x_m, h_m)")
    p.add_argument("file", type=Path)
    p.add_argument("--amplitude-mm", type=float, required=True, help="tray amplitude a (mm)")
    p.add_argument("--frequency-hz", type=float, required=True, help="tray frequency f (Hz)")
    p.add_argument("--out", type=Path, required=True, help="folder for spreading.csv, local_friction.csv, "
                   "summary.json")
    p.add_argument("--grain-diameter-um", type=float, default=300.0, help="grain diameter d (um), default 300")
    p.set_defaults(run=_run_profiles)
    return parser


class _Progress:
    """Run lines always; frame lines as a tqdm bar on a terminal, every 25th frame otherwise."""

    def __init__(self) -> None:
        self.tty = sys.stdout.isatty()
        self.bar = None
        self.frames = 0

    def __call__(self, message: str) -> None:
        is_frame = ": frame " in message
        if self.tty:
            from tqdm import tqdm
            if is_frame:
                if self.bar is None:
                    self.bar = tqdm(unit="frame", leave=False)
                self.bar.set_description(message.split(": frame")[0])
                self.bar.update(1)
                return
            if self.bar is not None:
                self.bar.close()
                self.bar = None
            print(message, flush=True)
            return
        if is_frame:
            self.frames += 1
            if self.frames % 25:
                return
        else:
            self.frames = 0
        print(message, flush=True)


def _run_campaign(args: argparse.Namespace) -> int:
    result = process_campaign(args.dir, include_unfinished=args.include_unfinished, force=args.force,
                              bin_width_d=args.bin_width_d, every=args.every, progress=_Progress(),
                              transient_tolerance=args.transient_tolerance, fit_window=args.fit_window)
    if not len(result.table):
        print(f"postprocess: no run of {args.dir} is done yet; run `campaign run {args.dir}` first "
              f"(or pass --include-unfinished)")
    else:
        beside = (f"; options other than the defaults write beside, so {CampaignLayout(args.dir).results_table} "
                  f"is left as it was" if result.variant else "")
        print(f"wrote {result.table_path} ({len(result.processed)} read, {len(result.reused)} unchanged) and "
              f"points.csv beside it (seed replicates combined){beside}")
        if result.variant:
            print(f"no report for non-default options: the report shows {CampaignLayout(args.dir).results_table}")
        else:
            report = build_results(args.dir, snapshots=args.snapshots, progress=_Progress(), force=args.force)
            print(f"report: {report.resolve()}")
    return 0


def _run_profiles(args: argparse.Namespace) -> int:
    summary = process_profiles(args.file, args.amplitude_mm * 1e-3, args.frequency_hz, args.out,
                               args.grain_diameter_um * 1e-6)
    mu = summary.get("mu_eff")
    print(f"{summary['flag']}: dW^3/dt = {summary['w3_slope_m3_s']} m^3/s, mu_eff = {mu}; wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    prog = "postprocess"
    try:
        args = _parser().parse_args(argv)
        prog = "postprocess profiles" if args.command == "profiles" else "postprocess"
        code = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, where it is handled, not at interpreter exit
        return code
    except _UsageError as exc:
        print(f"{exc.prog}: error: {exc}", file=sys.stderr)
        return 2
    except (CampaignError, OSError) as exc:  # OSError: a closed pipe, a path that cannot be used
        return exit_with(prog, exc)


if __name__ == "__main__":
    sys.exit(main())
