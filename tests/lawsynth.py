"""Synthetic runs for the friction-law tests: frames drawn from Eq. (9) through Eq. (8), with correlated noise.

A run's width follows dW^3/dt = slope(mu(H)) of Eq. (8), H = 3S/(2W) of the parabola, with mu(H) of
Eq. (9) plus the run's own offset (the seed's); the observed W wobbles with AR(1) noise between frames
(the DEM's width residuals have lag-1 autocorrelation 0.86-0.92 at 4 frames per period), H carries
independent noise. Nothing here is fitted: the numbers are the truth the fit must find. Seed replicates of one
point (same amplitude and start height) share a ``point``. :func:`law_and_findings` takes runs through the
campaign's law (friction_law.json) and the report's comparison with the paper.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from physics.frictionlaws import height_friction
from physics.theory import gamma, inertial_number, slope_from_mu
from postprocess.comparison import Finding, compare
from postprocess.law.campaign_law import Condition, law_document, law_of_runs
from postprocess.law.height import RunWindows, independent_windows

D = 300e-6


@dataclass(frozen=True)
class Truth:
    mu_0: float = 0.37
    n_grains: float = 7.8
    peak: float = 0.67
    curvature: float = 0.22
    peak_inertial_number: float = 1.5

    def mu_inf(self, amplitude_m: float, frequency_hz: float) -> float:
        i = float(inertial_number(amplitude_m, frequency_hz, D))
        return self.peak - self.curvature * (i - self.peak_inertial_number) ** 2


def frames(amplitude_m: float, frequency_hz: float, section_m2: float, start_height_d: float, mu_inf: float,
           truth: Truth, rng: np.random.Generator, n_frames: int = 60, duration_s: float = 0.5,
           width_noise: float = 0.002, width_rho: float = 0.9, height_noise: float = 0.003,
           run_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s), observed W (m) and H (m) of one run."""
    start_w = 3 * section_m2 / (2 * start_height_d * D)
    times = np.linspace(0.0, duration_s, n_frames)
    # t(W) = integral of dW^3 / rate(W), on a fine grid of W^3 (vectorized), then W at the frame times
    cubes = start_w**3 * np.linspace(1.0, 40.0, 20001)
    widths = np.cbrt(cubes)
    mu = height_friction(3 * section_m2 / (2 * widths), mu_inf, truth.mu_0, truth.n_grains, D) + run_offset
    rate = slope_from_mu(mu, section_m2, frequency_hz, amplitude_m)
    inverse = 1.0 / rate
    elapsed = np.concatenate([[0.0], np.cumsum(0.5 * (inverse[1:] + inverse[:-1]) * np.diff(cubes))])
    if elapsed[-1] < duration_s:
        raise ValueError("the synthetic run spreads past 40 W0^3: shorten it")
    width = np.cbrt(np.interp(times, elapsed, cubes))
    eps = np.empty(n_frames)
    eps[0] = rng.standard_normal()
    for k in range(1, n_frames):
        eps[k] = width_rho * eps[k - 1] + np.sqrt(1 - width_rho**2) * rng.standard_normal()
    observed_w = width * (1 + width_noise * eps)
    observed_h = 3 * section_m2 / (2 * width) * (1 + height_noise * rng.standard_normal(n_frames))
    return times, observed_w, observed_h


def campaign(truth: Truth, rng: np.random.Generator, amplitudes_mm=(0.25, 0.39, 0.55, 0.75),
             frequency_hz: float = 28.0, starts_d=(6.0, 16.0), replicates: int = 1, run_scatter: float = 0.0,
             **noise: float) -> list[RunWindows]:
    """Windows of every run of a synthetic campaign: amplitudes x start heights (sections) x replicates."""
    runs = []
    for a_mm in amplitudes_mm:
        a = a_mm * 1e-3
        mu_inf = truth.mu_inf(a, frequency_hz)
        for start in starts_d:
            section = 24e-6 * (start / 5.0) ** 2
            for rep in range(replicates):
                t, w, h = frames(a, frequency_hz, section, start, mu_inf, truth, rng,
                                 run_offset=run_scatter * rng.standard_normal(), **noise)
                windows = independent_windows(t, w, h, section, a, frequency_hz)
                runs.append(RunWindows(f"a{a_mm}_H{start}_r{rep}", f"a{a_mm}", D, windows, f"a{a_mm}_H{start}"))
    return runs


def conditions_of(runs: list[RunWindows], frequency_hz: float = 28.0) -> dict[str, Condition]:
    """The driving conditions of synthetic runs (condition ``a<mm>``, one frequency, d = :data:`D`)."""
    out: dict[str, Condition] = {}
    for run in runs:
        a = float(run.condition[1:]) * 1e-3
        members = tuple(r.run_id for r in runs if r.condition == run.condition)
        out.setdefault(run.condition, Condition(run.condition, a, frequency_hz, D, float(gamma(a, frequency_hz)),
                                                float(inertial_number(a, frequency_hz, D)), members))
    return out


def law_and_findings(runs: list[RunWindows], frequency_hz: float = 28.0) -> tuple[dict, dict[str, Finding]]:
    """friction_law.json of synthetic runs and the report's findings on it, by topic (the runs.csv rows hold only
    what the law's findings need: the profile, level and floor findings then cannot tell)."""
    result = law_of_runs(runs, conditions_of(runs, frequency_hz), {}, {r.run_id: r.windows.frames_per_window
                                                                         for r in runs})
    document = law_document(result)
    table = pd.DataFrame({"run_id": [r.run_id for r in runs], "flag": "ok",
                          "mu_eff": [float(np.mean(r.windows.mu)) for r in runs]})
    return document, {f.topic.split(" (")[0]: f for f in compare(table, document, None)}
