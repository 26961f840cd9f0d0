"""The ``campaign`` command line: one module per subcommand, each parsing its arguments and calling one
library function, nothing more.

``main(argv)`` is callable from tests and returns the exit code: 0 success, 1 a run failed,
2 bad input (a :class:`~campaign.errors.SpecError` or :class:`~campaign.errors.LayoutError`), 130 stopped
by Ctrl-C (one line, no traceback).
"""
from __future__ import annotations

import os

# Before numpy loads: one BLAS thread. The commands' own linear algebra is on small matrices (a calibration's
# response surface, its sampler), and this machine's cores belong to the DEM runs: with OpenBLAS's default threads
# on a busy 2-core machine the calibration loop ran 10x slower (docs/calibration.md). A value the user set is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from campaign.errors import CampaignError  # noqa: E402
from campaign.exits import exit_with, stopped  # noqa: E402
from cli.campaign import calibrate, cancel, init, ladder, plan, predict, run, status, submit  # noqa: E402

#: the subcommands, in the order ``campaign --help`` lists them; each module has ``register(sub)``
SUBCOMMANDS = (init, plan, run, status, submit, cancel, ladder, calibrate, predict)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="campaign", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        code = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, where it is handled, not at interpreter exit
        return code
    except (CampaignError, OSError) as exc:  # OSError: `campaign status DIR | head`, a path that cannot be used
        return exit_with(f"campaign {args.command}", exc)
    except KeyboardInterrupt:  # `campaign run` stops its runs itself; any other command ends here, in one line
        return stopped(f"campaign {args.command}")


__all__ = ["main"]
