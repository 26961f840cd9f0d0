"""The ``campaign`` command line: parses arguments and calls library functions, nothing more.

``main(argv)`` is callable from tests and returns the exit code: 0 success, 1 a run failed,
2 bad input (a :class:`~campaign.errors.SpecError` or :class:`~campaign.errors.LayoutError`).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from campaign.errors import CampaignError, SpecError
from campaign.exits import exit_with


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="campaign", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("init", help="write a commented example spec")
    p.add_argument("--preset", choices=["smoke", "demo", "production"], default="demo")
    p.add_argument("--out", type=Path, default=Path("campaign.toml"))
    p.add_argument("--force", action="store_true", help="overwrite an existing file")

    p = sub.add_parser("plan", help="expand a spec into runs and render their decks")
    p.add_argument("spec", type=Path)
    p.add_argument("--out", type=Path, required=True, help="campaign folder")
    p.add_argument("--yes", action="store_true",
                   help="plan even above the limits of files, bytes and core-hours (docs/reliability.md)")

    # --- run / status: campaign.runner, campaign.status ---------------------------------------
    p = sub.add_parser("run", help="run the planned runs locally (resumable)")
    p.add_argument("dir", type=Path)
    p.add_argument("--jobs", type=int, default=None, help="runs at a time (default: cores / ranks)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per run")
    p.add_argument("--only", nargs="+", metavar="RUN_ID", default=None)
    p.add_argument("--task-index", type=int, default=None,
                   help="run the manifest row with this 0-based index (used by job arrays)")
    p.add_argument("--expect-run-id", default=None, metavar="RUN_ID",
                   help="with --task-index: the run the task was submitted for (found by id if rows moved)")
    p.add_argument("--retry-failed", action="store_true")
    p.add_argument("--rerun", nargs="+", metavar="RUN_ID", default=[],
                   help="discard these runs' outputs (done, damaged or failed) and run them again")
    p.add_argument("--timeout", type=float, default=None, help="seconds per run")
    p.add_argument("--allow-edited", action="store_true",
                   help="run decks edited since they were planned (each such run records deck_edited)")
    p.add_argument("--json-progress", action="store_true")

    p = sub.add_parser("status", help="the state of every run")
    p.add_argument("dir", type=Path)
    p.add_argument("--json", action="store_true")

    # --- submit: campaign.backends.slurm --------------------------------------------------------
    p = sub.add_parser("submit", help="submit the unfinished runs as job arrays (as many as the site's limits need)")
    p.add_argument("dir", type=Path)
    p.add_argument("--scheduler", default=None, help="backend (default: the profile's, else slurm)")
    p.add_argument("--partition", default=None)
    p.add_argument("--time", dest="time_limit", default=None, metavar="HH:MM:SS", help="time limit per run")
    p.add_argument("--ranks", type=int, default=None, help="MPI ranks per run (default: the profile's, else 1)")
    p.add_argument("--throttle", type=int, default=None, metavar="M",
                   help="at most M runs at a time, over every job array of the campaign")
    p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                   help="at most N runs per job array (default: as many as the site's limits allow)")
    p.add_argument("--max-submit-jobs", type=int, default=None, metavar="N",
                   help="your jobs in the queue at once, where SLURM does not show MaxSubmitJobs; "
                        "arrays that would pass it wait in campaign submit")
    p.add_argument("--no-wait", action="store_true",
                   help="queue only the arrays that fit in your queue now; the others stay planned")
    p.add_argument("--account", default=None)
    p.add_argument("--sbatch-arg", dest="sbatch_args", action="append", default=[], metavar="ARG",
                   help="an extra sbatch option, repeatable: --sbatch-arg=--qos=high")
    p.add_argument("--dry-run", action="store_true",
                   help="print every job script with its boundaries (rows, indices), submit nothing")
    p.add_argument("--only-failed", action="store_true", help="resubmit only failed, cancelled, timed-out runs")
    p.add_argument("--profile", type=Path, default=None,
                   help="cluster profile (default: DIR/cluster.toml, else ~/.config/campaign/cluster.toml)")

    p = sub.add_parser("cancel", help="cancel every job of the campaign still in the queue, in all its arrays")
    p.add_argument("dir", type=Path)
    p.add_argument("--wait", type=float, default=60.0, metavar="S",
                   help="seconds to wait for the cancelled tasks to end (default 60)")

    # --- ladder: studies.ladder -------------------------------------------------------------------
    p = sub.add_parser("ladder", help="one driving point over a ladder of fidelity settings: cost against error",
                       description="Plan, run and analyse one driving point over a ladder of fidelity settings, "
                                   "each rung one knob changed, seed replicates on every rung; the continuum model "
                                   "is the cheapest rung. Writes DIR/ladder.csv and DIR/ladder.png.")
    p.add_argument("spec", type=Path, help="the base spec: its scalars are the base rung")
    p.add_argument("--point", required=True, metavar="A_MM,F_HZ,S_MM2", help="the driving point, e.g. 0.39,28,24")
    p.add_argument("--knob", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="a knob and its rung values, repeatable (spec keys youngs_modulus_pa, "
                        "timestep_rayleigh_fraction, slice_width_d, size_bins, frames_per_period, shake_s, settle_s, "
                        "frame; analysis options bin_width_d, transient_tolerance, fit_window)")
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
    p.add_argument("--jobs", type=int, default=None, help="runs at a time (default: cores / ranks)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per run")

    # --- predict: campaign.predict ----------------------------------------------------------------
    p = sub.add_parser("predict", help="continuum-model W(t) and W^3 slope for every planned run")
    p.add_argument("dir", type=Path)
    p.add_argument("--mu", type=float, default=None,
                   help="assumed basal friction mu_eff for every run (default: the spec's expected_mu, else the "
                        "campaign's measured mu_eff, else 0.70)")
    p.add_argument("--budget-s", type=float, default=None, metavar="S",
                   help="seconds of computing each run may take (default 10); runs over it are skipped and named")
    return parser


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "init":
        from campaign.spec import write_example_spec
        write_example_spec(args.out, preset=args.preset, force=args.force)
        print(f"wrote {args.out}")
        return 0
    if args.command == "plan":
        from campaign.plan import plan_campaign, print_plan_summary
        summary = plan_campaign(args.spec, args.out, yes=args.yes)
        print_plan_summary(summary)
        return 0
    if args.command == "run":
        from campaign.pool import run_campaign
        from campaign.layout import CampaignLayout
        from campaign.progress import make_reporter
        from campaign.runner import run_task
        layout = CampaignLayout(args.dir).require()
        if args.expect_run_id is not None and args.task_index is None:
            raise SpecError("--expect-run-id goes with --task-index (job arrays); to run one run use --only RUN_ID")
        if args.task_index is not None and args.rerun:
            raise SpecError("--rerun goes with a campaign run, not with --task-index (job arrays); "
                            "run `campaign run DIR --rerun RUN_ID` on the login node")
        if args.task_index is not None:
            outcome = run_task(layout, args.task_index, ranks=args.ranks, timeout_s=args.timeout,
                               retry_failed=args.retry_failed, expect_run_id=args.expect_run_id,
                               allow_edited=args.allow_edited)
            print(f"{outcome.run_id}: {outcome.state.state}"
                  f"{': ' + (outcome.state.reason or '') if outcome.ran else ' (' + outcome.note + ')'}")
            return 1 if outcome.ran and outcome.state.state != "done" else 0
        result = run_campaign(layout, jobs=args.jobs, ranks=args.ranks, only=args.only,
                              retry_failed=args.retry_failed, timeout_s=args.timeout, rerun=args.rerun,
                              allow_edited=args.allow_edited, reporter=make_reporter(json_lines=args.json_progress))
        return 1 if result.ran("failed") or result.damaged else 0
    if args.command == "status":
        from campaign.layout import CampaignLayout
        from campaign.status import collect_status, format_table, status_json
        statuses, notes = collect_status(CampaignLayout(args.dir).require())
        print(status_json(statuses) if args.json else format_table(statuses, notes))
        for note in notes if args.json else []:
            print(f"campaign status: note: {note}", file=sys.stderr)
        return 0
    if args.command == "submit":
        from campaign.layout import CampaignLayout
        from campaign.submit import submit_campaign
        result = submit_campaign(args.dir, scheduler=args.scheduler, profile_path=args.profile, ranks=args.ranks,
                                 partition=args.partition, time_limit=args.time_limit, throttle=args.throttle,
                                 account=args.account, extra_args=args.sbatch_args, dry_run=args.dry_run,
                                 only_failed=args.only_failed, chunk_size=args.chunk_size,
                                 max_submit_jobs=args.max_submit_jobs, wait=not args.no_wait,
                                 report=lambda line: print(f"campaign submit: {line}", file=sys.stderr, flush=True))
        if result.dry_run and result.script:
            print(result.script, end="")
        print(result.summary(CampaignLayout(args.dir), args.only_failed),
              file=sys.stderr if result.dry_run else sys.stdout)
        return 0
    if args.command == "cancel":
        from campaign.cancel import cancel_campaign
        from campaign.layout import CampaignLayout
        if args.wait < 0:
            raise SpecError(f"--wait = {args.wait} s must be >= 0 (seconds to wait for the tasks to end)")
        cancelled = cancel_campaign(args.dir, wait_s=args.wait)
        print(cancelled.summary(CampaignLayout(args.dir)))
        return 0
    if args.command == "ladder":
        return _ladder(args)
    if args.command == "predict":
        from campaign.predict import DEFAULT_BUDGET_S, predict_campaign, print_prediction_summary
        budget = DEFAULT_BUDGET_S if args.budget_s is None else args.budget_s
        predictions = predict_campaign(args.dir, mu=args.mu, budget_s=budget)
        print_prediction_summary(predictions, args.dir)
        return 1 if any(p.skipped for p in predictions) else 0
    raise SpecError(f"command {args.command!r} is not implemented yet")


def _ladder(args: argparse.Namespace) -> int:
    from campaign.layout import CampaignLayout
    from campaign.plan import print_plan_summary
    from campaign.pool import run_campaign
    from campaign.progress import make_reporter
    from studies.ladder import make_request, plan_ladder
    from studies.ladder_analysis import analyse_ladder, format_ladder
    request = make_request(args.point, args.knob, replicates=args.replicates, beyond_limits=args.beyond_limits,
                           mu=args.mu, tolerance=args.tolerance)
    summary = plan_ladder(args.spec, request, args.out)
    print_plan_summary(summary)
    layout = CampaignLayout(args.out)
    if args.plan_only:
        print(f"planned the ladder in {args.out}: submit it with `campaign submit {args.out}`, then run this "
              f"command again (without --plan-only) to analyse it")
        return 0
    if layout.scheduler.is_file():
        print(f"{args.out} was submitted to a scheduler (scheduler.json): nothing is run here; "
              f"`campaign status {args.out}` shows the runs, and what is done is analysed now")
    else:
        run_campaign(layout, jobs=args.jobs, ranks=args.ranks, reporter=make_reporter())
    result = analyse_ladder(layout, progress=None)
    print(format_ladder(result.table))
    print(f"wrote {result.table_path} and {', '.join(str(p) for p in result.chart_paths)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        code = _dispatch(args)
        sys.stdout.flush()  # a closed pipe shows here, where it is handled, not at interpreter exit
        return code
    except (CampaignError, OSError) as exc:  # OSError: `campaign status DIR | head`, a path that cannot be used
        return exit_with(f"campaign {args.command}", exc)


if __name__ == "__main__":
    sys.exit(main())
