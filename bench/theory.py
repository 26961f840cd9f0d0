"""Benchmark the theory: beta(Gamma/mu) per million evaluations and one continuum prediction.

    .venv/bin/python bench/theory.py [--repeats 5]

Times (best of ``--repeats``), each also as a ratio against baselines measured here, on this
machine, in this run (the machine is shared; absolute times vary from run to run):

- ``beta`` on 1e6 values of Gamma/mu uniform in (1, 10), and on 1e6 values in the stop/start range
  (1, 1.862], where the phi equation is solved by Newton's method; baseline ``numpy.sin`` on the
  same array.
- the continuum prediction of the demo run (a = 0.39 mm, f = 28 Hz, S = 90 mm^2, box 40 mm,
  shaken 1 s, mu = 0.6, 64 cells across the box, 201 frames); baselines ``numpy.sin`` on 1e6
  values, and the bare update ``h -= c * diff(h * h)`` repeated as many times as the model takes
  steps (the floor of a Python loop of numpy calls on that grid).
- ``measure_beta`` of the event-accurate slider at one Gamma/mu in each regime.
"""
from __future__ import annotations

import argparse
import functools
import time
from collections.abc import Callable

import numpy as np

from campaign.planning.predict import predict_box_release
from physics.continuum import SpreadingPrediction
from physics.slider import measure_beta
from physics.theory import GAMMA_OVER_MU_REGIME_BOUNDARY, beta



def demo_prediction() -> SpreadingPrediction:
    """The demo run: a = 0.39 mm, f = 28 Hz, S = 90 mm^2, box 40 mm, shaken 1 s, mu = 0.6."""
    return predict_box_release(0.39e-3, 28.0, 90e-6, 0.04, 1.0, friction=0.6)


def best_of(repeats: int, work: Callable[[], object]) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(2718281828)
    q_all = rng.uniform(1.0, 10.0, 1_000_000)
    q_low = rng.uniform(1.0, GAMMA_OVER_MU_REGIME_BOUNDARY, 1_000_000)

    sine = best_of(args.repeats, lambda: np.sin(q_all))
    beta_all = best_of(args.repeats, lambda: beta(q_all))
    beta_low = best_of(args.repeats, lambda: beta(q_low))
    print(f"numpy.sin, 1e6 values:                  {sine * 1e3:8.2f} ms  (baseline)")
    print(f"beta, 1e6 values in (1, 10):            {beta_all * 1e3:8.2f} ms  = {beta_all / sine:6.1f} x sin")
    print(f"beta, 1e6 values in (1, 1.862]:         {beta_low * 1e3:8.2f} ms  = {beta_low / sine:6.1f} x sin")

    prediction = demo_prediction()  # warm up, and count the steps
    model = best_of(args.repeats, demo_prediction)
    cells = prediction.x_m.size
    h = np.linspace(0.0, 1.0, cells)

    def bare_loop() -> None:
        g = h.copy()
        for _ in range(prediction.steps):
            g -= 1e-9 * np.diff(g * g)[: cells - 1].sum()

    floor = best_of(args.repeats, bare_loop)
    print(f"continuum, demo run (1 s shaking, {cells} cells, {prediction.steps} steps): {model * 1e3:8.2f} ms"
          f"  = {model / sine:6.1f} x sin(1e6), {model / floor:5.2f} x bare loop ({floor * 1e3:.2f} ms)")
    print(f"  per time step: {model / prediction.steps * 1e6:.1f} us;"
          f" W^3 slope {prediction.w3_slope_m3_s(start_s=0.3):.4e} m^3/s")

    for q in (1.5, 3.0):
        slider = best_of(args.repeats, functools.partial(measure_beta, q))
        print(f"slider measure_beta({q:g}):               {slider * 1e3:8.2f} ms  = {slider / sine:6.1f} x sin(1e6)")


if __name__ == "__main__":
    main()
