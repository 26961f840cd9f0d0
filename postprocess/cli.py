"""The ``postprocess`` command line: parses arguments and calls :mod:`postprocess.pipeline`, nothing more.

    postprocess DIR [--include-unfinished] [--force] [--bin-width-d 2] [--every 1]
    postprocess profiles FILE.csv --amplitude-mm A --frequency-hz F --out OUT [--grain-diameter-um 300]

``main(argv)`` is callable from tests and returns the exit code: 0 success, 2 bad input (one line
on stderr naming what is wrong and what to do).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from campaign.pipes import reader_went_away
from campaign.errors import CampaignError
from campaign.layout import CampaignLayout
from physics.grains import BIN_WIDTH_DIAMETERS


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so that ``main`` returns 2 with one line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{message} (see `{self.prog} --help`)")


class _UsageError(Exception):
    pass


def _campaign_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="postprocess", description="h(x,t), W^3 fits and mu_eff for every finished run of a "
                     "campaign; or `postprocess profiles FILE.csv ...` for measured profiles")
    parser.add_argument("dir", type=Path, help="campaign folder (written by `campaign plan`)")
    parser.add_argument("--include-unfinished", action="store_true",
                        help="also read runs that are not done (running, failed, or without a state file)")
    parser.add_argument("--force", action="store_true", help="read every run again, changed or not")
    parser.add_argument("--bin-width-d", type=float, default=BIN_WIDTH_DIAMETERS,
                        help=f"bin width of h(x) in grain diameters (default {BIN_WIDTH_DIAMETERS:g})")
    parser.add_argument("--every", type=int, default=1, help="read every N-th frame only (default 1)")
    return parser


def _profiles_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="postprocess profiles", description="W^3 law, mu_eff and mu(H) of measured profiles "
                     "(a CSV with columns t_s, x_m, h_m)")
    parser.add_argument("file", type=Path)
    parser.add_argument("--amplitude-mm", type=float, required=True, help="tray amplitude a (mm)")
    parser.add_argument("--frequency-hz", type=float, required=True, help="tray frequency f (Hz)")
    parser.add_argument("--out", type=Path, required=True, help="folder for spreading.csv, local_friction.csv, "
                        "summary.json")
    parser.add_argument("--grain-diameter-um", type=float, default=300.0, help="grain diameter d (um), default 300")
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
    from postprocess.pipeline import process_campaign

    result = process_campaign(args.dir, include_unfinished=args.include_unfinished, force=args.force,
                              bin_width_d=args.bin_width_d, every=args.every, progress=_Progress())
    if not len(result.table):
        print(f"postprocess: no run of {args.dir} is done yet; run `campaign run {args.dir}` first "
              f"(or pass --include-unfinished)")
    else:
        print(f"wrote {CampaignLayout(args.dir).results_table} ({len(result.processed)} read, "
              f"{len(result.reused)} unchanged)")
    return 0


def _run_profiles(args: argparse.Namespace) -> int:
    from postprocess.pipeline import process_profiles

    summary = process_profiles(args.file, args.amplitude_mm * 1e-3, args.frequency_hz, args.out,
                               args.grain_diameter_um * 1e-6)
    mu = summary.get("mu_eff")
    print(f"{summary['flag']}: dW^3/dt = {summary['w3_slope_m3_s']} m^3/s, mu_eff = {mu}; wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    profiles = bool(words) and words[0] == "profiles" and not (len(words) == 1 and Path("profiles").is_dir())
    prog = "postprocess profiles" if profiles else "postprocess"
    try:
        if profiles:
            code = _run_profiles(_profiles_parser().parse_args(words[1:]))
        else:
            code = _run_campaign(_campaign_parser().parse_args(words))
        sys.stdout.flush()  # a closed pipe shows here, where it is handled, not at interpreter exit
        return code
    except (_UsageError, CampaignError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return reader_went_away()
    except OSError as exc:  # a path that is a folder, a file, unwritable, a full disk...
        where = f" {exc.filename}" if exc.filename else ""
        print(f"{prog}: error: cannot use{where}: {exc.strerror or exc}; check the path and its permissions",
              file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
