"""The spreading figures of the paper's Fig. 2, from a campaign's numbers (see :mod:`postprocess.figures.base`).

* Fig. 2a-b (:func:`plot_rescaled_profiles`): profiles ``h/H`` against ``2(x - x_c)/W`` collapsing on
  the parabola ``1 - (2x/W)^2`` of Eq. (6) (dashed), and below them the residuals with the paper's
  4% (centre) and 10% (edges) dashed.
* Fig. 2c (:func:`plot_spreading`): ``W^3 - W0^3`` against ``t`` for each run, coloured by amplitude,
  with its fitted line, and dashed the spreading Eq. (8) predicts at the paper's ``mu_P(I)``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from postprocess.figures.base import PAPER_STYLE, label_axes, new_figure, save_figure

FloatArray = NDArray[np.float64]

#: The paper's profile residuals: below 4% in the centre, about 10% at the edges (of H).
PAPER_RESIDUAL_CENTRE = 0.04
PAPER_RESIDUAL_EDGE = 0.10


@dataclass(frozen=True)
class RescaledProfiles:
    """One run's profiles in the parabola's units: ``u = 2(x - x_c)/W`` and ``h/H``, all frames pooled."""

    label: str
    colour: str
    u: FloatArray
    h_over_h: FloatArray


def plot_rescaled_profiles(stem: Path | str, runs: Sequence[RescaledProfiles], bins: int = 24) -> list[Path]:
    """Fig. 2a-b: the collapse on the parabola, and the residuals (binned mean per run)."""
    fig, (top, bottom) = new_figure(5.0, 5.2, rows=2, height_ratios=[2.2, 1.0])
    u = np.linspace(-1.0, 1.0, 201)
    edges = np.linspace(-1.0, 1.0, bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    for run in runs:
        inside = np.abs(run.u) <= 1.2
        top.plot(run.u[inside], run.h_over_h[inside], ".", ms=1.5, alpha=0.35, color=run.colour)
        residual = run.h_over_h - (1.0 - run.u**2)
        which = np.digitize(run.u, edges) - 1
        mean = np.array([np.mean(residual[which == k]) if np.any(which == k) else np.nan for k in range(bins)])
        bottom.plot(centres, mean, "o-", ms=2.5, lw=0.8, color=run.colour, label=run.label)
    top.plot(u, 1.0 - u**2, color="k", label="parabola, Eq. (6)", **PAPER_STYLE)
    top.set_ylim(-0.05, 1.3)
    top.set_xlim(-1.25, 1.25)
    top.legend(fontsize=7, frameon=False, loc="upper right")
    for level, style in ((PAPER_RESIDUAL_CENTRE, "k"), (PAPER_RESIDUAL_EDGE, "0.5")):
        for sign in (1, -1):
            bottom.axhline(sign * level, color=style, **{**PAPER_STYLE, "lw": 0.8})
    bottom.axhline(0.0, color="0.8", lw=0.6)
    bottom.text(1.22, PAPER_RESIDUAL_EDGE, "paper: 10% edges", fontsize=6, ha="right", va="bottom", color="0.4")
    bottom.text(1.22, PAPER_RESIDUAL_CENTRE, "4% centre", fontsize=6, ha="right", va="bottom")
    bottom.legend(fontsize=5.5, frameon=False, ncol=2, loc="lower center")
    label_axes(fig, top, "2(x − x_c)/W (–)", "h/H (–)")
    label_axes(fig, bottom, "2(x − x_c)/W (–)", "h/H − (1 − (2x/W)²) (–)")
    return save_figure(fig, stem)


@dataclass(frozen=True)
class SpreadingSeries:
    """One run's ``W^3 - W0^3`` series (mm^3 against s), its fitted line and the paper's slope (mm^3/s)."""

    label: str
    colour: str
    marker: str
    t_s: FloatArray
    w3_minus_w03_mm3: FloatArray
    in_fit: NDArray[np.bool_]
    slope_mm3_s: float
    intercept_mm3: float
    paper_slope_mm3_s: float


def plot_spreading(stem: Path | str, runs: Sequence[SpreadingSeries]) -> list[Path]:
    """Fig. 2c: ``W^3 - W0^3`` against ``t``, fitted lines solid, Eq. (8) at the paper's mu_P(I) dashed."""
    fig, (ax,) = new_figure(5.2, 3.8)
    for run in runs:
        ax.plot(run.t_s, run.w3_minus_w03_mm3, run.marker, ms=2.5, mfc="none", color=run.colour, label=run.label)
        fitted = run.t_s[run.in_fit]
        if fitted.size and np.isfinite(run.slope_mm3_s):
            ax.plot(fitted, run.intercept_mm3 + run.slope_mm3_s * fitted, "-", lw=1.0, color=run.colour)
            if np.isfinite(run.paper_slope_mm3_s):
                centre_t = float(fitted.mean())
                centre = run.intercept_mm3 + run.slope_mm3_s * centre_t
                ax.plot(fitted, centre + run.paper_slope_mm3_s * (fitted - centre_t), color=run.colour,
                        alpha=0.7, **PAPER_STYLE)
    ax.plot([], [], "k-", lw=1.0, label="fitted line")
    ax.plot([], [], color="k", label="Eq. (8) at the paper's μ_P(I)", **PAPER_STYLE)
    label_axes(fig, ax, "t (s)", "W³ − W₀³ (mm³)")
    ax.legend(fontsize=6, frameon=False, loc="upper left", ncol=2)
    return save_figure(fig, stem)
