"""``campaign predict``: the continuum model's W(t) for every planned run
(:func:`campaign.planning.predict.predict_campaign`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from campaign.planning.predict import DEFAULT_BUDGET_S, predict_campaign, print_prediction_summary


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("predict", help="continuum-model W(t) and W^3 slope for every planned run")
    p.add_argument("dir", type=Path)
    p.add_argument("--mu", type=float, default=None,
                   help="assumed basal friction mu_eff for every run (default: the spec's expected_mu, else the "
                        "campaign's measured mu_eff, else 0.70)")
    p.add_argument("--budget-s", type=float, default=None, metavar="S",
                   help="seconds of computing each run may take (default 10); runs over it are skipped and named")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    budget = DEFAULT_BUDGET_S if args.budget_s is None else args.budget_s
    predictions = predict_campaign(args.dir, mu=args.mu, budget_s=budget)
    print_prediction_summary(predictions, args.dir)
    return 1 if any(p.skipped for p in predictions) else 0
