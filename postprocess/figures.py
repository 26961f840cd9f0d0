"""Figures of the theory. Matplotlib through the Agg canvas only (no pyplot, no global backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from physics.slider import measure_beta
from physics.theory import GAMMA_OVER_MU_REGIME_BOUNDARY, beta

__all__ = ["plot_beta"]


def plot_beta(path: Path | str, slider_points: int = 14, gamma_over_mu_max: float = 6.0) -> Path:
    """The tribometer function beta(Gamma/mu) of the paper's Fig. 3a, with the slider's numeric points.

    Draws the stop/start regime (Eq. (4)) up to ``sqrt(1 + pi^2/4)``, the continuous-sliding regime
    (Eq. (3)) above, the continuous formula's invalid extension below the boundary (dashed), the
    threshold asymptote ``(9/pi)(1 - mu/Gamma)``, and ``beta`` measured on the event-accurate slider
    (:func:`physics.slider.measure_beta`).

    Parameters
    ----------
    path : path-like
        Where to write the PNG.
    slider_points : int
        Number of slider measurements, spread over ``(1, gamma_over_mu_max]``.
    gamma_over_mu_max : float
        Right end of the ``Gamma/mu`` axis (dimensionless).

    Returns
    -------
    Path
        ``path``.
    """
    q_b = GAMMA_OVER_MU_REGIME_BOUNDARY
    fig = Figure(figsize=(5.0, 3.6), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    q_low = np.linspace(0.5, q_b, 400)
    q_high = np.linspace(q_b, gamma_over_mu_max, 400)
    ax.plot(q_low, beta(q_low), color="C0", label="stop/start, Eq. (4)")
    ax.plot(q_high, beta(q_high), color="C1", label="continuous sliding, Eq. (3)")
    q_invalid = np.linspace(np.pi / 2, q_b, 200)
    ax.plot(q_invalid, 0.5 * np.pi * np.sqrt(1 - (0.5 * np.pi / q_invalid) ** 2), color="C1", ls="--", lw=0.8,
            label="Eq. (3) below its range")
    q_near = np.linspace(1.0, 1.35, 50)
    ax.plot(q_near, 9 / np.pi * (1 - 1 / q_near), color="0.4", ls=":", lw=1.0, label=r"$(9/\pi)(1-\mu/\Gamma)$")
    q_slider = np.concatenate([np.geomspace(1.02, q_b - 0.02, slider_points // 2),
                               np.geomspace(q_b + 0.05, gamma_over_mu_max, slider_points - slider_points // 2)])
    ax.plot(q_slider, [measure_beta(float(q)) for q in q_slider], "ko", ms=3.5, mfc="none",
            label="slider (event-accurate)")
    ax.axvline(q_b, color="0.7", lw=0.8)
    ax.text(q_b, 0.05, r" $\sqrt{1+\pi^2/4}$", color="0.4", fontsize=8)
    ax.set_xlim(0.5, gamma_over_mu_max)
    ax.set_ylim(0.0, 1.65)
    ax.set_xlabel(r"$\Gamma/\mu$")
    ax.set_ylabel(r"$\beta(\Gamma/\mu)$")
    ax.legend(fontsize=7, loc="lower right", frameon=False)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path
