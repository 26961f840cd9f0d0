"""GrainLearning 2.0.5 against CMA-ES on surrogates whose truth is known: which sampler `campaign calibrate` uses.

    make calibration-samplers       # its own venv (.venv-gl: grainlearning installed --no-deps), then this script

Each repetition draws a noisy target from a surrogate (bench/calibration/surrogates.py: a kinked floor friction of
rolling_friction and tray_friction, an unidentifiable one, a target out of reach, a one-sided posterior) and runs:

* GrainLearning's own loop (its Halton batch, tempered SMC and GMM resampling, its own stop), estimated
  (a) by its own posterior, the weighted ensemble of its last batch, and (b) by the project's response surface
  fitted to its runs (studies.calibration_posterior);
* the project's loop: CMA-ES in the unit box (studies.calibration_sampler), stopped by the stability rule after at
  least 3 batches, one refinement batch drawn from the posterior, the response surface over every run.

Against the exact posterior on a fine grid it measures the 2-sigma coverage of the truth, the stated sd over the
exact sd, the evaluations spent, whether an out-of-reach target is flagged (p < 1e-3), what is said of an
unidentified parameter, and the sampler's CPU. Writes docs/calibration/samplers.csv (one row per case and
method); :func:`choose` applies the rule docs/calibration.md states. OPENBLAS_NUM_THREADS=1, niced: about
5 CPU-minutes.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from surrogates import CASES, HI, LO, S_OBS, exact_posterior, inside  # noqa: E402

from studies.calibration_posterior import (is_stable, refinement_points,  # noqa: E402
                                           response_surface_posterior)
from studies.calibration_sampler import CmaSampler, to_physical  # noqa: E402

PRIOR_SD = (HI - LO) / math.sqrt(12)
NAMES = ("rolling_friction", "tray_friction")
#: (case, batch size, repetitions)
RUNS = (("A_kink", 20, 20), ("A_kink", 10, 10), ("A_kink_noisy_sim", 20, 10), ("B_unident", 20, 10),
        ("C_out_of_reach", 20, 10), ("D_slip_limited", 20, 10))
MAX_BATCHES = 10
COLUMNS = ["case", "batch", "method", "sampler", "repetitions", "evaluations", "coverage_2sigma", "exact_coverage",
           "coverage_r", "coverage_t", "sd_ratio_r", "sd_ratio_t", "t_sd_over_prior", "flagged_out_of_reach",
           "crashes", "sampler_cpu_s"]
GL_NATIVE, GL_RS, CMA_RS = "GrainLearning, its own posterior", "GrainLearning's runs + response surface", \
    "CMA-ES + response surface + refinement (campaign calibrate)"


def _summary(mean, cov, truth, exact_sd):
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    out = {"sd_ratio": sd / exact_sd, "sd": sd}
    if truth is not None:
        ellipse, marginal, _ = inside(truth, np.asarray(mean), np.asarray(cov))
        out.update({"ellipse": bool(ellipse), "marginal": marginal})
    return out


def _rs(theta, mu, y, s_sel):
    return response_surface_posterior(NAMES, np.array(theta), np.array(mu), y, np.full(y.size, S_OBS),
                                      np.full(y.size, s_sel), LO, HI)


def run_grainlearning(case, y, n, rep):
    from surrogates import GlDriver
    np.random.seed(rep)  # GL's GMM draws from numpy's global generator
    rng = np.random.default_rng(10_000 + rep)
    driver = GlDriver(y, n, rep, case.s_eff, num_iter=MAX_BATCHES)
    theta, mu, cpu = [], [], 0.0
    try:
        for _ in range(MAX_BATCHES):
            start = time.process_time()
            batch = driver.ask()
            cpu += time.process_time() - start
            values = case.simulate(batch, rng)
            start = time.process_time()
            stop = bool(np.squeeze(driver.tell(values)))
            cpu += time.process_time() - start
            theta.extend(batch)
            mu.extend(values)
            if stop:
                break
    except ValueError:  # GrainLearning 2.0.5's negative num_samples_max, when its clamp is not enough
        return None
    native = driver.native()
    return {"native": native, "rs": _rs(theta, mu, y, case.s_eff), "evals": len(theta), "cpu": cpu,
            "crashes_clamped": driver.neg_root_events}


def run_cma(case, y, n, rep):
    rng = np.random.default_rng(20_000 + rep)
    sampler = CmaSampler(2, n, rep)
    theta, mu, cpu, history = [], [], 0.0, []
    for number in range(MAX_BATCHES):
        start = time.process_time()
        asked = sampler.ask()
        batch = to_physical(np.array(asked.unit), LO, HI)
        cpu += time.process_time() - start
        values = case.simulate(batch, rng)
        start = time.process_time()
        sampler.tell(asked, list((((values - y) / case.s_eff) ** 2).sum(1)))
        theta.extend(batch)
        mu.extend(values)
        history.append(_rs(theta, mu, y, case.s_eff))
        cpu += time.process_time() - start
        if number >= 2 and history[-1] is not None and history[-2] is not None \
                and is_stable(history[-2], history[-1]):
            break
    start = time.process_time()
    extra = refinement_points(history[-1], n, LO, HI, np.random.default_rng([1, 30_000 + rep]))
    cpu += time.process_time() - start
    theta.extend(extra)
    mu.extend(case.simulate(extra, rng))
    return {"rs": _rs(theta, mu, y, case.s_eff), "evals": len(theta), "cpu": cpu}


def measure(name: str, n: int, reps: int) -> list[dict]:
    case = CASES[name]
    rows = {GL_NATIVE: [], GL_RS: [], CMA_RS: []}
    crashes = 0
    exact_cover = []
    for rep in range(reps):
        y = case.target(np.random.default_rng(rep))
        exact_m, exact_cov, _ = exact_posterior(case, y)
        exact_sd = np.sqrt(np.diag(exact_cov))
        if case.truth is not None:
            exact_cover.append(bool(inside(case.truth, exact_m, exact_cov)[0]))
        gl = run_grainlearning(case, y, n, rep)
        cma = run_cma(case, y, n, rep)
        if gl is None:
            crashes += 1
        else:
            m, c = gl["native"]
            rows[GL_NATIVE].append({**_summary(m, c, case.truth, exact_sd), "evals": gl["evals"], "cpu": gl["cpu"],
                                    "flag": False})
            post = gl["rs"]
            rows[GL_RS].append({**_summary(post.mean, post.cov, case.truth, exact_sd), "evals": gl["evals"],
                                "cpu": gl["cpu"], "flag": post.out_of_reach})
        post = cma["rs"]
        rows[CMA_RS].append({**_summary(post.mean, post.cov, case.truth, exact_sd), "evals": cma["evals"],
                             "cpu": cma["cpu"], "flag": post.out_of_reach})
    out = []
    for method, results in rows.items():
        sampler = "cma" if method == CMA_RS else "grainlearning"

        def median(key, i=None):
            values = [r[key] if i is None else r[key][i] for r in results]
            return float(np.median(values)) if values else math.nan
        truth = case.truth is not None
        out.append({"case": name, "batch": n, "method": method, "sampler": sampler, "repetitions": len(results),
                    "evaluations": median("evals"),
                    "coverage_2sigma": float(np.mean([r["ellipse"] for r in results])) if truth else math.nan,
                    "exact_coverage": float(np.mean(exact_cover)) if truth else math.nan,
                    "coverage_r": float(np.mean([r["marginal"][0] for r in results])) if truth else math.nan,
                    "coverage_t": float(np.mean([r["marginal"][1] for r in results])) if truth else math.nan,
                    "sd_ratio_r": median("sd_ratio", 0), "sd_ratio_t": median("sd_ratio", 1),
                    "t_sd_over_prior": float(np.median([r["sd"][1] for r in results]) / PRIOR_SD[1]),
                    "flagged_out_of_reach": float(np.mean([r["flag"] for r in results])),
                    "crashes": crashes if sampler == "grainlearning" else 0,
                    "sampler_cpu_s": median("cpu")})
    return out


# --- the rule ---------------------------------------------------------------------------------------------------

#: a posterior is honest on case A (batch 20) when its 2-sigma coverage is within this of the exact posterior's ...
COVERAGE_SLACK = 0.10
#: ... and its sd is within these factors of the exact sd, in both parameters
SD_RATIO_RANGE = (0.8, 1.25)
#: it reports an unidentified parameter (case B's tray_friction) with at least this fraction of the prior's sd
UNIDENTIFIED_FRACTION = 0.8
#: and flags the out-of-reach target (case C) in at least this fraction of the repetitions
FLAGGED_FRACTION = 0.9


def passes(table: pd.DataFrame, method: str) -> bool:
    """Whether ``method``'s posterior is honest on A, says B's tray_friction is unidentified, and flags C."""
    rows = table[table["method"] == method].set_index(["case", "batch"])
    a, b, c = rows.loc[("A_kink", 20)], rows.loc[("B_unident", 20)], rows.loc[("C_out_of_reach", 20)]
    low, high = SD_RATIO_RANGE
    return bool(a["coverage_2sigma"] >= a["exact_coverage"] - COVERAGE_SLACK
                and low <= a["sd_ratio_r"] <= high and low <= a["sd_ratio_t"] <= high
                and b["t_sd_over_prior"] >= UNIDENTIFIED_FRACTION and c["flagged_out_of_reach"] >= FLAGGED_FRACTION)


def choose(table: pd.DataFrame) -> str:
    """The sampler docs/calibration.md's rule picks: GrainLearning if its own posterior passes (it is made for
    this: its posterior is what it offers); otherwise it would only place runs, which CMA-ES does with a
    dependency of numpy alone, so cma if the project's scheme passes; else none."""
    if passes(table, GL_NATIVE):
        return "grainlearning"
    if passes(table, CMA_RS):
        return "cma"
    return "none"


def _cell(value: object, digits: int = 2) -> str:
    if isinstance(value, float):
        return "–" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def markdown_table(table: pd.DataFrame) -> str:
    """The comparison as docs/calibration.md shows it (one row per case and method)."""
    lines = ["| case | batch | method | reps | evaluations | 2σ coverage (exact's) | ±2 sd coverage r, t | "
             "sd / exact sd r, t | t sd / prior sd | out of reach flagged | GL crashes | sampler CPU (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in table.itertuples(index=False):
        lines.append(f"| {row.case} | {row.batch} | {row.method} | {row.repetitions} | {row.evaluations:.0f} | "
                     f"{_cell(row.coverage_2sigma)} ({_cell(row.exact_coverage)}) | {_cell(row.coverage_r)}, "
                     f"{_cell(row.coverage_t)} | {_cell(row.sd_ratio_r)}, {_cell(row.sd_ratio_t)} | "
                     f"{_cell(row.t_sd_over_prior)} | {_cell(row.flagged_out_of_reach)} | {row.crashes} | "
                     f"{_cell(row.sampler_cpu_s, 3)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "calibration" / "samplers.csv")
    args = parser.parse_args(argv)
    rows = []
    for name, n, reps in RUNS:
        start = time.time()
        rows.extend(measure(name, n, reps))
        print(f"{name} N={n}: {reps} repetitions in {time.time() - start:.0f} s", flush=True)
    table = pd.DataFrame(rows, columns=COLUMNS)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.4g")
    print(f"wrote {args.out}; the rule chooses {choose(table)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
