"""``postprocess profiles FILE.csv``: measured laser profiles through the same measures
(:func:`postprocess.measured.process_profiles`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from postprocess.measured import process_profiles


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("profiles", help="measured profiles: a CSV with columns t_s, x_m, h_m",
                       description="W^3 law, mu_eff and mu(H) of measured profiles (a CSV with columns t_s, x_m, h_m)")
    p.add_argument("file", type=Path)
    p.add_argument("--amplitude-mm", type=float, required=True, help="tray amplitude a (mm)")
    p.add_argument("--frequency-hz", type=float, required=True, help="tray frequency f (Hz)")
    p.add_argument("--out", type=Path, required=True, help="folder for spreading.csv, local_friction.csv, "
                   "summary.json")
    p.add_argument("--grain-diameter-um", type=float, default=300.0, help="grain diameter d (um), default 300")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    summary = process_profiles(args.file, args.amplitude_mm * 1e-3, args.frequency_hz, args.out,
                               args.grain_diameter_um * 1e-6)
    mu = summary.get("mu_eff")
    print(f"{summary['flag']}: dW^3/dt = {summary['w3_slope_m3_s']} m^3/s, mu_eff = {mu}; wrote {args.out}")
    return 0
