"""The figure of one run's inner state (results/<run_id>/inner.png and .svg), from :func:`postprocess.inner.analyse_inner`:

(a) the stress ratio K against the tray's phase (the core's, with its jackknife bars, and the mid-plane's), with the
phase average; (b) the floor's friction -F_x/F_z against the layer's velocity relative to the tray, the loop in
time order, with the Coulomb base at the floor's friction mu_b dashed; (c) the core's velocity v_x(z) at four
phases, relative to the tray.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from postprocess.figures.base import PAPER_STYLE, label_axes, new_figure, save_figure

__all__ = ["draw_inner_state"]


def draw_inner_state(values: dict[str, float], profiles: dict[str, Any], stem: Path | str, title: str = "") -> list[Path]:
    """Draw the three panels (module docstring) from ``values`` and ``profiles`` of an
    :class:`~postprocess.inner.InnerResult`; return the PNG and SVG paths."""
    fig = new_figure(12.0, 3.8)[0]
    fig.clear()
    axes = fig.subplots(1, 3)
    phase = np.asarray(profiles.get("phase_deg", []), float)
    k_core = np.asarray(profiles.get("stress_ratio_core", []), float)
    k_err = np.asarray(profiles.get("stress_ratio_core_stderr", []), float)
    ax = axes[0]
    if phase.size:
        order = np.argsort(phase)
        ax.errorbar(phase[order], k_core[order], yerr=k_err[order], fmt="o-", ms=3, lw=1, label="K core")
        ax.plot(phase[order], np.asarray(profiles.get("stress_ratio_mid", []), float)[order], "s--", ms=3, lw=0.8,
                label="K mid-plane")
        ax.axhline(values.get("stress_ratio_core", np.nan), color="C0", lw=0.8, ls=":", label="K core, phase average")
        ax.axhline(1.0, color="0.5", lw=0.8, label="isotropic")
    ax.set_xlim(0.0, 360.0)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("(a) stress ratio against phase", fontsize=9)
    label_axes(fig, ax, "tray phase ωt (deg)", "K = Σσxx / Σσzz (–)")
    ax = axes[1]
    loop = profiles.get("loop") or {}
    velocity, friction = np.asarray(loop.get("velocity", []), float), np.asarray(loop.get("friction", []), float)
    if velocity.size:
        ax.plot(np.append(velocity, velocity[0]), np.append(friction, friction[0]), "o-", ms=3, lw=1,
                label="floor, in time order")
        ax.annotate("", xy=(velocity[1], friction[1]), xytext=(velocity[0], friction[0]),
                    arrowprops={"arrowstyle": "->", "color": "C0"})
    mu_b = float(profiles.get("floor_friction", np.nan))
    if np.isfinite(mu_b):
        span = max(float(np.nanmax(np.abs(velocity))) if velocity.size else 1.0, 0.1)
        ax.plot([-span, 0.0, 0.0, span], [-mu_b, -mu_b, mu_b, mu_b], color="k", label=f"Coulomb at μ_b = {mu_b:.3f}",
                **PAPER_STYLE)
    ax.axhline(0.0, color="0.7", lw=0.5)
    ax.axvline(0.0, color="0.7", lw=0.5)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("(b) floor friction against velocity", fontsize=9)
    label_axes(fig, ax, "V / aω (–)", "−F_x / F_z (–)")
    ax = axes[2]
    depth = profiles.get("depth") or {}
    z = np.asarray(depth.get("z_over_d", []), float)
    for index, (deg, v) in enumerate((depth.get("velocity_at_phase") or {}).items()):
        ax.plot(np.asarray(v, float), z, "o-", ms=3, lw=1, color=f"C{index}", label=f"ωt = {deg}°")
    ax.axvline(0.0, color="0.7", lw=0.5)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("(c) core velocity profile", fontsize=9)
    label_axes(fig, ax, "v_x / aω relative to the tray (–)", "height of the bin's centre z / d (–)")
    if title:
        fig.suptitle(title, fontsize=8)
    return save_figure(fig, stem)
