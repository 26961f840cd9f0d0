"""The calibration's figure: the calibrated mu against the target, with the verdict written on it.

The first panel is mu against the layer (H in grain diameters for a friction law, S in mm2 for a droplet's
mu_eff), one colour per driving point: the target with its 2-sigma bars, the calibrated band (the posterior's
prediction +- 2 sd), and the best compromise. Where the target has several driving points (several I), a second
panel shows mu_inf(I), Eq. (9) fitted to the target's points and to the best compromise's. The verdict (reproduced,
or out of the scene's reach with the best compromise and its residual, and the trend) is printed beneath.
Matplotlib through the helpers of :mod:`postprocess.figures.base`.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from physics.frictionlaws import fit_height_law
from physics.theory import inertial_number
from postprocess.figures.base import condition_colour, label_axes, new_figure
from studies.calibration_output import Verdict
from studies.calibration_posterior import Posterior
from studies.calibration_target import FRICTION, Target

__all__ = ["plot_calibration"]


def _mu_inf(heights_d: np.ndarray, mu: np.ndarray, d_m: float) -> float:
    free = len(heights_d) >= 5
    fit = fit_height_law(heights_d * d_m, mu, d_m, mu_0=None if free else 0.37, n_grains=None if free else 7.8)
    return fit.mu_inf if fit.ok else float("nan")


def plot_calibration(target: Target, posterior: Posterior | None, words: Verdict, stem: Path | str) -> list[Path]:
    """Draw the figure (see the module docstring) to ``stem.png`` and ``stem.svg``."""
    points = target.driving_points()
    several = target.quantity == FRICTION and len(points) > 1
    fig, axes = new_figure(6.4, 6.2 if several else 4.8, rows=1)
    ax = axes[0]
    if several:
        ax.set_position([0.11, 0.36, 0.52, 0.58])
        side = fig.add_axes([0.73, 0.36, 0.24, 0.58])
    d_m = target.grain_diameter_um * 1e-6
    mu_inf_target, mu_inf_best, inertial = [], [], []
    for k, (a, f) in enumerate(points):
        index = np.array([i for i, c in enumerate(target.conditions) if (c.amplitude_mm, c.frequency_hz) == (a, f)])
        layer = np.array([target.conditions[i].layer for i in index])
        order = np.argsort(layer)
        index, layer = index[order], layer[order]
        colour = condition_colour(k)
        label = f"a = {a:g} mm, f = {f:g} Hz"
        ax.errorbar(layer, target.value_array[index], yerr=2 * target.sd_array[index], fmt="o", color=colour,
                    capsize=3, label=f"target, {label} (2 sd)")
        if posterior is not None:
            centre, spread = posterior.prediction[index], 2 * posterior.prediction_sd[index]
            ax.fill_between(layer, centre - spread, centre + spread, color=colour, alpha=0.25,
                            label="calibrated (posterior, 2 sd)" if k == 0 else None)
            ax.plot(layer, posterior.best_prediction[index], "s--", color=colour, ms=4,
                    label="best compromise" if k == 0 else None)
            if several:
                inertial.append(float(inertial_number(a * 1e-3, f, d_m)))
                mu_inf_target.append(_mu_inf(layer, target.value_array[index], d_m))
                mu_inf_best.append(_mu_inf(layer, posterior.best_prediction[index], d_m))
    friction = target.quantity == FRICTION
    label_axes(fig, ax, "layer height H (grain diameters)" if friction else "section S (mm²)",
               "friction μ (–)" if friction else "effective friction μ_eff (–)")
    ax.legend(fontsize=6.5, loc="best")
    if several and inertial:
        side.plot(inertial, mu_inf_target, "o", color="k", label="target")
        side.plot(inertial, mu_inf_best, "s", mfc="none", color="C3", label="best compromise")
        label_axes(fig, side, "I (–)", "μ∞ (–)")
        side.legend(fontsize=6.5)
    text = "\n".join(textwrap.wrap(words.headline, 100))
    text += "".join("\n" + line for line in words.lines if not line.startswith("correlation"))
    if words.trend:
        text += "\n" + "\n".join(textwrap.wrap("Trend: " + words.trend, 100))
    colour = "#075" if words.reproduced else "#b00"
    if not several:
        ax.set_position([0.11, 0.36, 0.86, 0.58])
    fig.text(0.03, 0.02, text, fontsize=6.8, color=colour, va="bottom", ha="left", wrap=True)
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    png, svg = stem.with_suffix(".png"), stem.with_suffix(".svg")
    import matplotlib
    fig.savefig(png, format="png")
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "campaign"}):
        fig.savefig(svg, format="svg", metadata={"Date": None})
    return [png, svg]
