"""The tribometer function beta(Gamma/mu) of the paper's Fig. 3a, with the slider's points and the runs on it
(the helpers of :mod:`postprocess.figures.base`)."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physics.slider import measure_beta
from physics.theory import GAMMA_OVER_MU_REGIME_BOUNDARY, beta
from postprocess.figures.base import label_axes, new_figure, save_figure

__all__ = ["RunOnBeta", "plot_beta"]


@dataclass(frozen=True)
class RunOnBeta:
    """A run placed on beta: its label, Gamma/mu_eff and that ratio's error (dimensionless)."""

    label: str
    gamma_over_mu: float
    gamma_over_mu_stderr: float
    colour: str = "k"


def plot_beta(path: Path | str, slider_points: int = 14, gamma_over_mu_max: float = 6.0,
              runs: Sequence[RunOnBeta] = ()) -> Path:
    """The tribometer function beta(Gamma/mu) of the paper's Fig. 3a, with the slider's points and the runs.

    Draws the stop/start regime (Eq. (4)) up to ``sqrt(1 + pi^2/4)``, the continuous-sliding regime
    (Eq. (3)) above, the continuous formula's invalid extension below the boundary (dashed), the
    threshold asymptote ``(9/pi)(1 - mu/Gamma)``, ``beta`` measured on the event-accurate slider
    (:func:`physics.slider.measure_beta`), and each run at its ``Gamma/mu_eff`` (on the curve by
    construction: mu_eff is found by inverting Eq. (8); the error bar is mu_eff's).

    Parameters
    ----------
    path : path-like
        Where to write the PNG (an SVG is written beside it).
    slider_points : int
        Number of slider measurements, spread over ``(1, gamma_over_mu_max]``.
    gamma_over_mu_max : float
        Right end of the ``Gamma/mu`` axis (dimensionless); widened to hold every run.
    runs : sequence of RunOnBeta
        Runs to place on the curve.

    Returns
    -------
    Path
        ``path`` (the PNG).
    """
    q_b = GAMMA_OVER_MU_REGIME_BOUNDARY
    finite = [r.gamma_over_mu for r in runs if np.isfinite(r.gamma_over_mu)]
    gamma_over_mu_max = max([gamma_over_mu_max, *(1.15 * q for q in finite)])
    fig, (ax,) = new_figure()
    q_low = np.linspace(0.5, q_b, 400)
    q_high = np.linspace(q_b, gamma_over_mu_max, 400)
    ax.plot(q_low, beta(q_low), color="C0", label="stop/start, Eq. (4)")
    ax.plot(q_high, beta(q_high), color="C1", label="continuous sliding, Eq. (3)")
    q_invalid = np.linspace(np.pi / 2, q_b, 200)
    ax.plot(q_invalid, 0.5 * np.pi * np.sqrt(1 - (0.5 * np.pi / q_invalid) ** 2), color="C1", ls="--", lw=0.8,
            label="Eq. (3) below its range")
    q_near = np.linspace(1.0, 1.35, 50)
    ax.plot(q_near, 9 / np.pi * (1 - 1 / q_near), color="0.4", ls=":", lw=1.0, label="(9/π)(1 − μ/Γ)")
    if slider_points:
        q_slider = np.concatenate([np.geomspace(1.02, q_b - 0.02, slider_points // 2),
                                   np.geomspace(q_b + 0.05, gamma_over_mu_max, slider_points - slider_points // 2)])
        ax.plot(q_slider, [measure_beta(float(q)) for q in q_slider], "ko", ms=3.5, mfc="none",
                label="slider (event-accurate)")
    for run in runs:
        if np.isfinite(run.gamma_over_mu):
            ax.errorbar([run.gamma_over_mu], [float(beta(run.gamma_over_mu))],
                        xerr=[run.gamma_over_mu_stderr if np.isfinite(run.gamma_over_mu_stderr) else 0.0],
                        fmt="s", ms=4.5, color=run.colour, label=run.label)
    ax.axvline(q_b, color="0.7", lw=0.8)
    ax.text(q_b, 0.05, " √(1+π²/4)", color="0.4", fontsize=8)
    ax.set_xlim(0.5, gamma_over_mu_max)
    ax.set_ylim(0.0, 1.65)
    label_axes(fig, ax, "Γ/μ (–)", "β(Γ/μ) (–)")
    ax.legend(fontsize=6, loc="lower right", frameon=False, ncol=2 if len(runs) > 4 else 1)
    return save_figure(fig, Path(path).with_suffix(""))[0]
