"""The ladder's chart: cost against error in mu_eff, with the Pareto front and the chosen defaults.

Matplotlib through the Agg canvas only, with the helpers of :mod:`postprocess.figures.base` (PNG and SVG, text
kept as text, a unit on every axis).
It draws numbers already computed (``ladder.csv``, :mod:`studies.rungs`), the Pareto front
included (its ``pareto`` column).
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

from postprocess.figures.base import label_axes, new_figure, save_figure

__all__ = ["plot_ladder"]


def _label(value: object) -> str:
    try:
        return f"{float(value):g}"  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(value)


def _is(value: object, default: object) -> bool:
    try:
        return float(value) == float(default)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(value) == str(default)


def plot_ladder(table: pd.DataFrame, stem: Path | str, tolerance: float = 0.05, title: str = "",
                defaults: dict[str, object] | None = None) -> list[Path]:
    """Cost per run (CPU seconds, log scale) against the relative error in mu_eff of every rung of ``table``.

    Each rung is a point with a horizontal bar of twice its error's standard error (the replicates' spread);
    a filled marker is an error beyond that spread (``significant``), a hollow one is not told apart from the
    seeds' scatter. The Pareto front (``pareto``) is the stepped line, the chosen rung of every knob
    (the cheapest within ``tolerance``) a star, the tolerance a dashed line; the table of the rungs stands
    beside the chart.

    Parameters
    ----------
    table : pandas.DataFrame
        ``ladder.csv``'s rows (:data:`studies.rungs.LADDER_COLUMNS`).
    stem : path-like
        Where to write: ``stem.png`` and ``stem.svg`` (:func:`postprocess.figures.base.save_figure`).
    tolerance : float
        The relative error a default may make (dimensionless).
    title : str
        What the ladder measured (point, scene, replicates).
    defaults : dict, optional
        Knob -> the value its preset has now (the defaults chosen, docs/fidelity.md): that rung gets a square
        and a ``default`` mark in the table.

    Returns
    -------
    list of Path
        The PNG and the SVG.
    """
    rows = table.reset_index(drop=True)
    n = len(rows)
    fig, _ = new_figure(15.0, max(5.5, 0.24 * n + 1.8))
    fig.clear()
    ax, side = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.15]})
    error = 100 * rows["relative_error"].to_numpy(dtype=float)
    spread = 100 * 2 * rows["relative_error_sd"].to_numpy(dtype=float)
    cost = rows["core_s"].to_numpy(dtype=float)
    knobs = list(dict.fromkeys(rows["knob"]))
    # ten knobs and more (a full ladder has twelve) take the 20 colours of tab20, so that no two share one
    palette = [f"C{i}" for i in range(10)] if len(knobs) <= 10 else \
        [matplotlib.colormaps["tab20"](i) for i in (0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19)]
    colours = {k: palette[i % len(palette)] for i, k in enumerate(knobs)}
    labelled: list[float] = []  # costs of the chosen rungs labelled so far: near ones are stacked, not overlaid
    for i, row in rows.iterrows():
        x, y = abs(error[i]), cost[i]
        if not (math.isfinite(x) and math.isfinite(y) and y > 0):
            continue
        colour = colours[row["knob"]]
        xerr = spread[i] if math.isfinite(spread[i]) else None
        ax.errorbar([x], [y], xerr=None if xerr is None else [[min(xerr, x)], [xerr]], fmt="none", ecolor=colour,
                    elinewidth=0.8, capsize=2, alpha=0.7)
        ax.plot([x], [y], "o", ms=6, color=colour, mfc=colour if row["significant"] else "white", mew=1.2)
        if defaults is not None and row["knob"] in defaults and _is(row["value"], defaults[row["knob"]]):
            ax.plot([x], [y], "s", ms=13, mfc="none", mec="black", mew=1.0, zorder=6)
        if row["chosen"]:
            ax.plot([x], [y], "*", ms=16, color=colour, mec="black", mew=0.8, zorder=5)
            near = sum(1 for other in labelled if abs(math.log10(other / y)) < 0.08)
            labelled.append(y)
            ax.annotate(f"{row['knob']} = {_label(row['value'])}", (x, y), textcoords="offset points",
                        xytext=(10, 4 + 9 * near), fontsize=7,
                        arrowprops={"arrowstyle": "-", "lw": 0.4, "color": "0.5"} if near else None)
    front = [i for i in np.flatnonzero(rows["pareto"].to_numpy(dtype=bool)) if math.isfinite(error[i])]
    front.sort(key=lambda i: (cost[i], abs(error[i])))
    if front:
        # the best error for any cost from one front point to the next: up from each point, then across
        xs, ys = [abs(error[front[0]])], [cost[front[0]]]
        for here, there in zip(front, front[1:]):
            xs += [abs(error[here]), abs(error[there])]
            ys += [cost[there], cost[there]]
        xs.append(abs(error[front[-1]]))
        ys.append(ax.get_ylim()[1] if len(front) == 1 else cost[front[-1]] * 3)
        ax.plot(xs, ys, color="0.3", lw=1.0, zorder=1, label="Pareto front")
    ax.axvline(100 * tolerance, color="0.4", ls="--", lw=1.0, label=f"tolerance {100 * tolerance:g}%")
    for knob in knobs:
        ax.plot([], [], "o", color=colours[knob], label=knob)
    ax.plot([], [], "*", ms=12, color="0.5", mec="black", label="chosen: cheapest within tolerance")
    if defaults is not None:
        ax.plot([], [], "s", ms=9, mfc="none", mec="black", label="the preset's default now")
    ax.set_yscale("log")
    ax.set_xlim(left=0)
    label_axes(fig, ax, r"|error in $\mu_{eff}$| against the knob's most faithful rung (%)",
               "cost per run, log scale (CPU core-seconds)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right", frameon=False)
    side.axis("off")
    side.text(0.0, 0.0, "Bars: 2 standard errors of each error (the replicates' spread). Filled: an error beyond it "
              "(significant);\nhollow: not told apart from the seeds' scatter. An error counts only beyond the "
              "replicate spread.\nThe chosen rung of each knob (star) is the cheapest within the tolerance, reached "
              "from the most\nfaithful one without a failed or unstable run; the continuum model assumes its friction. "
              "A square:\nthe value the preset has now (the defaults chosen over the ladders, docs/fidelity.md).", transform=side.transAxes, fontsize=7.5, va="bottom", color="0.15")
    cells = [[row["knob"], _label(row["value"]), f"{int(row['replicates'])}", f"{row['core_s']:.3g}",
              f"{row['mu_eff']:.3f} ± {row['mu_eff_sd']:.3f}" if math.isfinite(row["mu_eff_sd"]) else
              f"{row['mu_eff']:.3f}", f"{100 * row['relative_error']:+.1f}%", "yes" if row["significant"] else "no",
              ("ref" if row["faithful"] else "") + (" *" if row["chosen"] else "")
              + (" default" if defaults is not None and row["knob"] in defaults
                 and _is(row["value"], defaults[row["knob"]]) else "")]
             for _, row in rows.iterrows()]
    shown = side.table(cellText=cells, colLabels=["knob", "value", "n", "core-s", "mu_eff ± sd", "error", "signif.",
                                                  ""], loc="upper center", cellLoc="right", colLoc="right",
                       colWidths=[0.28, 0.10, 0.04, 0.08, 0.16, 0.08, 0.07, 0.13])
    shown.auto_set_font_size(False)
    shown.set_fontsize(7)
    shown.scale(1.0, 1.15)
    return save_figure(fig, stem)
