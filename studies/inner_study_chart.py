"""The inner-state study's figure: mu_eff, mu_b, K and R against the layer's height H/d, one colour per amplitude,
with the paper's law Eq. (9) (mu_0 = 0.37, N = 7.8, mu_inf = mu_P(I) of each amplitude) dashed on the two friction
panels, and K = 1, R = 1 (the paper's isotropic layer and Coulomb base) on theirs.

Matplotlib through the Agg canvas, with the helpers of :mod:`postprocess.figures.base`; it draws the table of
:func:`studies.inner_study.point_table`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from physics.frictionlaws import MU_0, N_GRAINS, deep_layer_friction, height_friction
from postprocess.figures.base import PAPER_STYLE, condition_colour, label_axes, new_figure, save_figure

__all__ = ["paper_law", "plot_inner_study"]

PANELS = (("mu_eff", "μ_eff, the spreading (–)"), ("mu_b", "μ_b, the floor's friction (–)"),
          ("K", "K, core stress ratio (–)"), ("R", "R, response factor (–)"))


def paper_law(height_over_d: np.ndarray, inertial_number: float) -> np.ndarray:
    """Eq. (9) with the paper's mu_0 and N and mu_inf = mu_P(I) (dimensionless), at heights in grain diameters."""
    mu_inf = float(deep_layer_friction(inertial_number))
    return height_friction(np.asarray(height_over_d, float), mu_inf, MU_0, N_GRAINS, grain_diameter_m=1.0)


def plot_inner_study(table: pd.DataFrame, stem: Path | str) -> list[Path]:
    """The four panels (module docstring) of ``table``; return the PNG and SVG paths."""
    fig, _ = new_figure(10.0, 7.0)
    fig.clear()
    axes = fig.subplots(2, 2, sharex=True).ravel()
    amplitudes = sorted(table["amplitude_m"].unique()) if len(table) else []
    finite = table["height_over_d"].to_numpy(float) if len(table) else np.array([1.0])
    top = max(float(np.nanmax(finite)) if np.isfinite(finite).any() else 1.0, 1.0) * 1.15
    heights = np.linspace(0.0, top, 200)
    for ax, (name, label) in zip(axes, PANELS):
        for index, amplitude in enumerate(amplitudes):
            rows = table[table["amplitude_m"] == amplitude]
            colour = condition_colour(index)
            ax.errorbar(rows["height_over_d"], rows[name], yerr=rows[f"{name}_err"], fmt="o-", ms=4, lw=1,
                        color=colour, capsize=2, label=f"a = {amplitude * 1e3:g} mm")
            if name in ("mu_eff", "mu_b"):
                ax.plot(heights, paper_law(heights, float(rows["inertial_number"].iloc[0])), color=colour,
                        label=f"paper Eq. (9), a = {amplitude * 1e3:g} mm", **PAPER_STYLE)
        if name in ("K", "R"):
            ax.axhline(1.0, color="0.5", lw=0.8, label="paper (isotropic, Coulomb)")
        ax.set_xlim(0.0, top)
        ax.legend(fontsize=7, loc="best")
        label_axes(fig, ax, "layer height H / d (–)", label)
    return save_figure(fig, stem)
