"""``campaign calibrate``: contact parameters from a target, with their posterior (:func:`studies.calibration_study.run_calibration`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.running.progress import make_reporter
from studies.calibration_output import format_result
from studies.calibration_study import CalibrationWords, default_runner, run_calibration


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="choose contact parameters that reproduce a target, with their posterior",
                       description="Calibrate spec keys against a target: batches of runs placed by CMA-ES, each "
                                   "point at every target condition and seed, until the posterior (a response "
                                   "surface fitted to the runs) is stable or the budget is spent; the same command "
                                   "resumes a killed calibration. Writes DIR/calibration/ (posterior.json, "
                                   "fragment.toml, calibration.png, batches.csv) and a calibration section in the "
                                   "report (docs/calibration.md).")
    p.add_argument("spec", type=Path, help="the base spec: its scalars hold for every run")
    p.add_argument("--target", required=True, metavar="TARGET",
                   help="paper (Eq. (10) at --at and --heights), law:FILE (a friction_law.json), runs:DIR (another "
                        "campaign's measured points), profiles:FILE (measured profiles t_s,x_m,h_m)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=LO:HI", required=True,
                   help="a spec key and its range, repeatable (with --model continuum: mu_inf, mu_0, n_grains, "
                        "mu_p_peak, mu_p_curvature)")
    p.add_argument("--budget", type=float, required=True, metavar="CORE_HOURS",
                   help="core-hours the calibration may spend (a larger one on the same DIR continues)")
    p.add_argument("--out", type=Path, required=True, help="the calibration's campaign folder")
    p.add_argument("--at", action="append", default=[], metavar="A_MM,F_HZ",
                   help="a driving point of a paper or profiles target, repeatable (default: the spec's grid)")
    p.add_argument("--heights", default=None, metavar="H1,H2,...",
                   help="layer heights of a law target, in grain diameters (default 2,4,6,8,12)")
    p.add_argument("--target-sd", type=float, default=0.01,
                   help="the sd of a paper target's points, the floor of a measured target's (default 0.01)")
    p.add_argument("--seeds", type=int, default=2, help="seed replicates per point and condition (default 2)")
    p.add_argument("--batch", type=int, default=8, help="points per batch, cma's population (default 8)")
    p.add_argument("--max-batches", type=int, default=10, help="batches at most (default 10)")
    p.add_argument("--tolerance", type=float, default=0.2,
                   help="stable when the centre moves by less than this many sds (and the sds by less than half "
                        "of it) between batches (default 0.2)")
    p.add_argument("--model", default="dem", choices=("dem", "continuum"),
                   help="dem (LIGGGHTS), or continuum: the zero-cost rung that tests the loop, never the answer")
    p.add_argument("--continuum-noise", type=float, default=0.0,
                   help="with --model continuum: a seed's scatter to draw (default 0)")
    p.add_argument("--sampler-seed", type=int, default=1, help="the sampler's seed (default 1)")
    p.add_argument("--reuse", action="append", default=[], type=Path, metavar="DIR",
                   help="another campaign whose done runs with the same run id are copied in, repeatable")
    p.add_argument("--yes", action="store_true", help="plan batches beyond the planner's file and disk limits")
    p.add_argument("--jobs", type=int, default=None,
                   help="runs at a time (default: cores / ranks; with --backend, the throttle)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per run")
    p.add_argument("--backend", default=None, metavar="NAME",
                   help="send each batch to a backend (slurm, local) and wait for it; default: run here")
    p.add_argument("--partition", default=None, help="with --backend slurm: the partition")
    p.add_argument("--time", dest="time_limit", default=None, metavar="HH:MM:SS",
                   help="with --backend slurm: the time limit per run")
    p.add_argument("--profile", dest="profile_path", type=Path, default=None,
                   help="with --backend: the cluster profile")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    words = CalibrationWords(spec=args.spec, target=args.target, params=tuple(args.param),
                             budget_core_hours=args.budget, out=args.out, at=tuple(args.at), heights=args.heights,
                             target_sd=args.target_sd, seeds=args.seeds, batch=args.batch,
                             max_batches=args.max_batches, tolerance=args.tolerance, model=args.model,
                             sampler_seed=args.sampler_seed, continuum_noise=args.continuum_noise,
                             reuse=tuple(args.reuse))
    options = {"partition": args.partition, "time_limit": args.time_limit, "profile_path": args.profile_path}
    runner = default_runner(backend=args.backend, jobs=args.jobs, ranks=args.ranks, reporter=make_reporter(),
                            say=print, **({k: v for k, v in options.items() if v is not None} if args.backend else {}))
    study = run_calibration(words, say=print, run=runner, yes=args.yes)
    print(format_result(study.result, study.verdict))
    print(f"wrote {study.result.paths.root} (posterior.json, fragment.toml, batches.csv) and "
          f"{', '.join(str(p) for p in study.figure)}" + (f"; report {study.report}" if study.report else ""))
    return 0
