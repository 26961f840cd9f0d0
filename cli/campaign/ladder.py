"""``campaign ladder``: one driving point over a ladder of fidelity settings (:func:`studies.ladder_study.run_ladder`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.planning.plan import print_plan_summary
from campaign.running.progress import make_reporter
from studies.ladder import make_request
from studies.ladder_analysis import format_ladder
from studies.ladder_study import run_ladder


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ladder", help="one driving point over a ladder of fidelity settings: cost against error",
                       description="Plan, run and analyse one driving point over a ladder of fidelity settings, "
                                   "each rung one knob changed, seed replicates on every rung; the continuum model "
                                   "is the cheapest rung. Writes DIR/ladder.csv and DIR/ladder.png.")
    p.add_argument("spec", type=Path, help="the base spec: its scalars are the base rung")
    p.add_argument("--point", required=True, metavar="A_MM,F_HZ,S_MM2",
                   help="the driving point, e.g. 0.39,28,24 (a tribometer spec: A_MM,F_HZ,H_D, the layer height in d)")
    p.add_argument("--knob", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="a knob and its rung values, repeatable (spec keys youngs_modulus_pa, "
                        "timestep_rayleigh_fraction, slice_width_d, size_bins, frames_per_period, shake_s, settle_s, "
                        "frame, grain_shape; the tribometer's tribometer_length_d, tribometer_settle_periods, "
                        "tribometer_shake_periods, tilt; analysis options bin_width_d, transient_tolerance, "
                        "fit_window)")
    p.add_argument("--replicates", type=int, default=3, help="seed replicates per rung (default 3)")
    p.add_argument("--out", type=Path, required=True, help="the ladder's campaign folder")
    p.add_argument("--plan-only", action="store_true",
                   help="plan only (then campaign submit DIR; the same command again analyses)")
    p.add_argument("--beyond-limits", action="store_true",
                   help="a stability study: knob values beyond the production range, up to the study limits")
    p.add_argument("--mu", type=float, default=None,
                   help="the friction the continuum rung assumes (default: campaign predict's, 0.7)")
    p.add_argument("--tolerance", type=float, default=0.05,
                   help="relative error in mu_eff a chosen default may make (default 0.05)")
    p.add_argument("--jobs", type=int, default=None,
                   help="runs at a time (default: cores / ranks; with --backend, the throttle)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per run")
    p.add_argument("--backend", default=None, metavar="NAME",
                   help="send the runs to a backend (slurm, local: a detached job here), wait for them and analyse, "
                        "in one command; default: run them here in the foreground")
    p.add_argument("--partition", default=None, help="with --backend slurm: the partition")
    p.add_argument("--time", dest="time_limit", default=None, metavar="HH:MM:SS",
                   help="with --backend slurm: the time limit per run")
    p.add_argument("--profile", dest="profile_path", type=Path, default=None,
                   help="with --backend: the cluster profile (default: DIR/cluster.toml, else "
                        "~/.config/campaign/cluster.toml)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    request = make_request(args.point, args.knob, replicates=args.replicates, beyond_limits=args.beyond_limits,
                           mu=args.mu, tolerance=args.tolerance)
    backend_options = {"partition": args.partition, "time_limit": args.time_limit, "profile_path": args.profile_path}
    study = run_ladder(args.spec, request, args.out, plan_only=args.plan_only, jobs=args.jobs, ranks=args.ranks,
                       reporter=make_reporter(), say=print, planned=print_plan_summary, backend=args.backend,
                       **({k: v for k, v in backend_options.items() if v is not None} if args.backend else {}))
    if study.result is None:
        print(f"planned the ladder in {args.out}: submit it with `campaign submit {args.out}`, then run this "
              f"command again (without --plan-only) to analyse it")
        return 0
    print(format_ladder(study.result.table))
    print(f"wrote {study.result.table_path} and {', '.join(str(p) for p in study.result.chart_paths)}")
    return 0
