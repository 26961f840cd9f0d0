"""The ``postprocess`` command line: one module per subcommand, each calling :mod:`postprocess`, nothing more.

    postprocess campaign DIR [--include-unfinished] [--force] [--bin-width-d 2] [--every 1]
                             [--transient-tolerance 0.02] [--fit-window 1] [--no-3d]
    postprocess profiles FILE.csv --amplitude-mm A --frequency-hz F --out OUT [--grain-diameter-um 300]
    postprocess DIR ...            (the same as ``postprocess campaign DIR ...``: campaign is the default)

``main(argv)`` is callable from tests and returns the exit code: 0 success, 1 a result could not be
written (a full disk), 2 bad input (one line on stderr naming what is wrong and what to do), 130 stopped
by Ctrl-C (one line, no traceback).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from campaign.errors import CampaignError
from campaign.exits import exit_with, stopped
from cli.postprocess import campaign, profiles

#: The subcommand an argument list that names none runs (``postprocess DIR``).
DEFAULT_COMMAND = "campaign"
#: the subcommands; each module has ``register(sub)``
SUBCOMMANDS = (campaign, profiles)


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
    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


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
    except KeyboardInterrupt:
        return stopped(prog, "every result file written so far is whole (each write is atomic) and runs.csv is as "
                             "the last finished postprocess left it")


__all__ = ["DEFAULT_COMMAND", "main"]
