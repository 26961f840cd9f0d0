"""The friction-law figures of the paper's Fig. 3b-d, from a campaign's law (see :mod:`postprocess.figures.base`).

* Fig. 3b (:func:`plot_mu_against_height`): the independent windows' ``mu`` against ``H``, per
  driving condition, with the fitted Eq. (9) (solid, where a height law is pinned) and the paper's
  Eq. (9) (``mu_0 = 0.37``, ``N = 7.8``, ``mu_inf = mu_P(I)``) dashed.
* Fig. 3c (:func:`plot_mu_inf_against_i`): ``mu_inf`` of each condition against ``I = a omega/sqrt(g d)``
  with the fitted parabola (solid) and the paper's ``0.67 - 0.22 (I - 1.5)^2`` dashed.
* Fig. 3d (:func:`plot_zeta`): ``zeta`` against ``H/d`` with ``1 - exp(-H/(N d))`` at the fitted (or
  held) ``N`` solid and at the paper's ``N = 7.8`` dashed.

A figure whose points the runs do not give still has its axes and the paper's law, and says why on it.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from physics.frictionlaws import height_factor
from postprocess.figures.base import PAPER_STYLE, label_axes, new_figure, save_figure

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ConditionPoints:
    """One driving condition's windows and curves for Fig. 3b (heights in mm)."""

    label: str
    colour: str
    height_mm: FloatArray
    mu: FloatArray
    mu_stderr: FloatArray
    fitted_mu: FloatArray | None  # on ``curve_height_mm``, or None when no height law is pinned
    paper_mu: FloatArray  # the paper's Eq. (9) at this condition's I, on ``curve_height_mm``
    curve_height_mm: FloatArray


def _note(ax, text: str) -> None:
    """Why points or a fit are missing, above the axes (clear of the points and the legend)."""
    if text:
        import textwrap
        ax.set_title("\n".join(textwrap.wrap(text, 95)), fontsize=6, color="0.3", loc="left")


def plot_mu_against_height(stem: Path | str, conditions: Sequence[ConditionPoints], note: str = "") -> list[Path]:
    """Fig. 3b."""
    fig, (ax,) = new_figure(5.2, 3.8)
    for c in conditions:
        ax.errorbar(c.height_mm, c.mu, yerr=c.mu_stderr, fmt="o", ms=3, lw=0.6, color=c.colour, label=c.label)
        if c.fitted_mu is not None:
            ax.plot(c.curve_height_mm, c.fitted_mu, "-", lw=1.2, color=c.colour)
        ax.plot(c.curve_height_mm, c.paper_mu, color=c.colour, alpha=0.8, **PAPER_STYLE)
    ax.plot([], [], "k-", lw=1.2, label="Eq. (9) fitted")
    ax.plot([], [], color="k", label="paper: μ₀ = 0.37, N = 7.8, μ∞ = μ_P(I)", **PAPER_STYLE)
    ax.set_xlim(left=0.0)
    label_axes(fig, ax, "H (mm)", "μ (–)")
    ax.legend(fontsize=6, frameon=False, loc="best", ncol=2)
    _note(ax, note)
    return save_figure(fig, stem)


@dataclass(frozen=True)
class DeepPoint:
    """One condition's ``mu_inf`` and its error at its ``I``."""

    label: str
    colour: str
    inertial_number: float
    mu_inf: float
    stderr: float


def plot_mu_inf_against_i(stem: Path | str, points: Sequence[DeepPoint], curve_i: FloatArray,
                          fitted: FloatArray | None, paper: FloatArray, note: str = "") -> list[Path]:
    """Fig. 3c."""
    fig, (ax,) = new_figure()
    for p in points:
        ax.errorbar([p.inertial_number], [p.mu_inf], yerr=[p.stderr], fmt="o", ms=4, color=p.colour, label=p.label)
    if fitted is not None:
        ax.plot(curve_i, fitted, "k-", lw=1.2, label="μ_P(I) fitted")
    ax.plot(curve_i, paper, color="k", label="paper: 0.67 − 0.22 (I − 1.5)²", **PAPER_STYLE)
    label_axes(fig, ax, "I = aω/√(gd) (–)", "μ∞ (–)")
    ax.legend(fontsize=6, frameon=False, loc="best")
    _note(ax, note)
    return save_figure(fig, stem)


@dataclass(frozen=True)
class ZetaSeries:
    """One condition's ``zeta`` points against ``H/d``."""

    label: str
    colour: str
    height_d: FloatArray
    zeta: FloatArray
    stderr: FloatArray


def plot_zeta(stem: Path | str, series: Sequence[ZetaSeries], n_grains: float | None, n_label: str,
              paper_n_grains: float, height_d_max: float, note: str = "") -> list[Path]:
    """Fig. 3d."""
    fig, (ax,) = new_figure()
    for s in series:
        ax.errorbar(s.height_d, s.zeta, yerr=s.stderr, fmt="o", ms=3, lw=0.6, color=s.colour, label=s.label)
    x = np.linspace(0.0, max(height_d_max, 3 * paper_n_grains), 300)
    if n_grains is not None:
        ax.plot(x, height_factor(x, n_grains), "k-", lw=1.2, label=f"1 − exp(−H/(N d)), {n_label}")
    ax.plot(x, height_factor(x, paper_n_grains), color="k", label=f"paper: N = {paper_n_grains:g}", **PAPER_STYLE)
    label_axes(fig, ax, "H/d (–)", "ζ (–)")
    ax.legend(fontsize=6, frameon=False, loc="upper left")
    _note(ax, note)
    return save_figure(fig, stem)
