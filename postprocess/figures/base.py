"""Figures: matplotlib through the Agg canvas only (no pyplot, no global backend), PNG and SVG.

Every figure is a function that takes numbers already computed (by :mod:`physics` or
:mod:`postprocess`) and a path stem, puts a unit on every axis (``(–)`` for a dimensionless one) and
writes ``stem.png`` and ``stem.svg``; the SVG keeps its text as text, and each axis label carries an
id (``xlabel-0``, ``ylabel-0``, ... per axes) so that a test can read it. The paper's published laws
are dashed. This module holds the helpers every figure shares; the figures are one module per family:
:mod:`postprocess.figures.beta` (Fig. 3a), :mod:`postprocess.figures.spreading` (Fig. 2),
:mod:`postprocess.figures.laws` (Fig. 3b-d).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from campaign import atomic

__all__ = ["PAPER_STYLE", "condition_colour", "label_axes", "new_figure", "save_figure"]

#: Line style of the paper's published laws.
PAPER_STYLE = {"ls": "--", "lw": 1.2}


def new_figure(width_in: float = 5.0, height_in: float = 3.6, rows: int = 1, height_ratios: Sequence[float] | None
               = None) -> tuple[Figure, list[Axes]]:
    """A figure on its own Agg canvas, with ``rows`` axes stacked (sharing x)."""
    fig = Figure(figsize=(width_in, height_in), dpi=150)
    FigureCanvasAgg(fig)
    if rows == 1:
        return fig, [fig.add_subplot()]
    axes = fig.subplots(rows, 1, sharex=True, gridspec_kw={"height_ratios": list(height_ratios or [1] * rows)})
    return fig, list(axes)


def label_axes(fig: Figure, ax: Axes, xlabel: str, ylabel: str) -> None:
    """Set both labels (each must end with its unit in parentheses) and their SVG ids."""
    for label in (xlabel, ylabel):
        if not (label.endswith(")") and "(" in label):
            raise ValueError(f"axis label {label!r} has no unit in parentheses")
    index = fig.axes.index(ax)
    ax.set_xlabel(xlabel, gid=f"xlabel-{index}")
    ax.set_ylabel(ylabel, gid=f"ylabel-{index}")


def save_figure(fig: Figure, stem: Path | str) -> list[Path]:
    """Write ``stem.png`` and ``stem.svg`` (text kept as text), each atomically; return both paths."""
    stem = Path(stem)
    fig.tight_layout()
    png, svg = stem.with_suffix(".png"), stem.with_suffix(".svg")
    atomic.write_with(png, lambda tmp: fig.savefig(tmp, format="png"))
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "campaign"}):
        atomic.write_with(svg, lambda tmp: fig.savefig(tmp, format="svg", metadata={"Date": None}))
    return [png, svg]


def condition_colour(index: int) -> str:
    """The colour of the ``index``-th driving condition, the same in every figure."""
    return f"C{index % 10}"
