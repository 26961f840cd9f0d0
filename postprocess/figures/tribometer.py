"""The tribometer's figure: mu against the layer's height H, per driving condition and grain shape, with the paper's
Eq. (9), and the droplet's mu_eff at its mean H beside it (see :mod:`postprocess.figures.base`).

Each series is the tribometer's points of one (a, f, grain shape): mu (the mean of the seed replicates) against the
layer's measured height in grain diameters, the error bar the replicates' error of the mean (or a single run's bar);
its Eq. (9) with ``mu_inf`` fitted and the paper's ``mu_0 = 0.37``, ``N = 7.8`` (solid, where the fit has points
enough), and the paper's Eq. (9) at ``mu_inf = mu_P(I)`` (dashed). The droplet's points are open markers (squares
for spheres, the clumps' markers otherwise): its ``mu_eff`` at its mean height over the fitted frames; its local mu
(the windows of its frames, results/law_windows.csv) can be drawn beside it as small open circles.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from postprocess.figures.base import PAPER_STYLE, label_axes, new_figure, save_figure

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HeightSeries:
    """One condition and shape of the tribometer: points (H in d, mu, its error) and the curves on
    ``curve_height_d``."""

    label: str
    colour: str
    marker: str
    height_d: FloatArray
    mu: FloatArray
    mu_error: FloatArray
    fitted_mu: FloatArray | None
    paper_mu: FloatArray
    curve_height_d: FloatArray


@dataclass(frozen=True)
class DropletPoint:
    """The droplet's mu_eff (mean over its replicates, and its error) at its mean height over the fitted frames (d)."""

    label: str
    colour: str
    height_d: float
    mu: float
    mu_error: float
    marker: str = "s"


def plot_tribometer_heights(stem: Path | str, series: Sequence[HeightSeries], droplet: Sequence[DropletPoint] = (),
                            note: str = "", local: Sequence[DropletPoint] = ()) -> list[Path]:
    """mu(H) of the tribometer beside the droplet's mu_eff and, if given, the droplet's local mu of its windows
    (``local``; module docstring); PNG and SVG at ``stem``."""
    fig, (ax,) = new_figure(5.4, 3.8)
    labelled: set[str] = set()
    for p in local:
        ax.errorbar([p.height_d], [p.mu], yerr=[p.mu_error], fmt="o", mfc="none", ms=2.5, lw=0.4, alpha=0.6,
                    color=p.colour, label=None if p.label in labelled else p.label)
        labelled.add(p.label)
    for s in series:
        ax.errorbar(s.height_d, s.mu, yerr=s.mu_error, fmt=s.marker, ms=4, lw=0.7, color=s.colour, label=s.label)
        if s.fitted_mu is not None:
            ax.plot(s.curve_height_d, s.fitted_mu, "-", lw=1.1, color=s.colour)
        ax.plot(s.curve_height_d, s.paper_mu, color=s.colour, alpha=0.8, **PAPER_STYLE)
    for p in droplet:
        ax.errorbar([p.height_d], [p.mu], yerr=[p.mu_error], fmt=p.marker, mfc="none", ms=6, lw=0.8, color=p.colour,
                    label=p.label)
    ax.plot([], [], "k-", lw=1.1, label="Eq. (9), μ∞ fitted, μ₀ = 0.37, N = 7.8")
    ax.plot([], [], color="k", label="paper: Eq. (9) at μ∞ = μ_P(I)", **PAPER_STYLE)
    ax.set_xlim(left=0.0)
    if note:
        import textwrap
        ax.set_title("\n".join(textwrap.wrap(note, 95)), fontsize=6, color="0.3", loc="left")
    ax.legend(fontsize=5.5, frameon=False, loc="upper right")
    label_axes(fig, ax, "H (d)", "μ (–)")
    return save_figure(fig, stem)


__all__ = ["DropletPoint", "HeightSeries", "plot_tribometer_heights"]
