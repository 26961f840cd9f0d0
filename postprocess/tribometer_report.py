"""The tribometer's part of a campaign's results: its points, mu(H) with the paper's Eq. (9), the droplet beside it.

From the rows of runs.csv (:mod:`postprocess.pipeline`): the tribometer runs with a mu (flags ok, not_linear) are
combined per point (a, f, layer height, grain shape, tilt) over their seeds; per driving condition and shape, Eq. (9)
is fitted with ``mu_inf`` free and the paper's ``mu_0``, ``N`` (:func:`physics.frictionlaws.fit_height_law`, on the
points' measured heights), and drawn beside the paper's Eq. (9) at ``mu_inf = mu_P(I)``; where the campaign ran
the droplet at the same (a, f), its ``mu_eff`` is placed at its mean height over the fitted frames. The figure
(:func:`postprocess.figures.tribometer.plot_tribometer_heights`) goes to ``results/figures/tribometer_mu_h``, the
section of report.html is :func:`tribometer_section`.
"""
from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import pandas as pd

from physics.frictionlaws import deep_layer_friction, fit_height_law, height_friction
from physics.theory import inertial_number
from postprocess.figures.base import condition_colour
from postprocess.figures.tribometer import DropletPoint, HeightSeries, plot_tribometer_heights
from postprocess.spreading import USABLE_FLAGS

#: What makes a tribometer point besides the seed (runs.csv columns).
POINT_COLUMNS = ["amplitude_m", "frequency_hz", "layer_height_m", "grain_shape", "tilt"]
MARKERS = {"sphere": "o", "clump2": "^", "clump3": "D", "clump4": "v"}
FIGURE = "tribometer_mu_h"


def _scene(table: pd.DataFrame) -> pd.Series:
    return table["scene"].fillna("droplet") if "scene" in table else pd.Series("droplet", index=table.index)


def droplet_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of runs.csv that are not the tribometer's (the droplet's law, figures and comparison read these)."""
    return table[_scene(table) != "tribometer"]


def _usable(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["flag"].isin(USABLE_FLAGS) & np.isfinite(pd.to_numeric(table["mu_eff"], errors="coerce"))]


def _error_of_mean(mu: np.ndarray, bars: np.ndarray) -> float:
    """The replicates' sd over sqrt(n); a single run's own bar."""
    return float(np.std(mu, ddof=1) / math.sqrt(mu.size)) if mu.size > 1 else float(bars[0])


def tribometer_points(table: pd.DataFrame) -> pd.DataFrame:
    """One row per tribometer point: its parameters, n, mu mean, sd and error of the mean, the per-period error's rms,
    the floor's friction, the measured height (m and d)."""
    runs = _usable(table[_scene(table) == "tribometer"])
    rows = []
    for key, part in runs.groupby(POINT_COLUMNS, sort=True, dropna=False):
        mu, bars = part["mu_eff"].to_numpy(float), part["mu_eff_stderr"].to_numpy(float)
        d = float(part["grain_diameter_m"].iloc[0])
        rows.append({**dict(zip(POINT_COLUMNS, key)), "n": int(mu.size), "mu_mean": float(mu.mean()),
                     "mu_sd": float(np.std(mu, ddof=1)) if mu.size > 1 else math.nan,
                     "mu_sem": _error_of_mean(mu, bars),
                     "mu_stat_stderr_rms": float(np.sqrt(np.mean(part["mu_stat_stderr"].to_numpy(float) ** 2))),
                     "basal_friction_mean": float(part["basal_friction"].astype(float).mean()),
                     "height_m": float(part["height_kept_m"].astype(float).mean()), "grain_diameter_m": d,
                     "height_d": float(part["height_kept_m"].astype(float).mean()) / d})
    return pd.DataFrame(rows)


def droplet_points(table: pd.DataFrame) -> pd.DataFrame:
    """One row per droplet point with a mu_eff: (a, f, grain shape, planned section), n, mu_eff's mean and error of
    the mean, and its mean height over the fitted frames (the mean of H at the first and the last fitted frame)."""
    runs = _usable(droplet_rows(table)).copy()
    if runs.empty:
        return pd.DataFrame(columns=["amplitude_m", "frequency_hz", "grain_shape", "n", "mu_mean", "mu_sem",
                                     "height_d"])
    runs["grain_shape"] = runs["grain_shape"].fillna("sphere") if "grain_shape" in runs else "sphere"
    runs["height_mean_m"] = (runs["height_start_m"].astype(float) + runs["height_end_m"].astype(float)) / 2.0
    rows = []
    for key, part in runs.groupby(["amplitude_m", "frequency_hz", "grain_shape", "planned_section_m2"], sort=True):
        mu, bars = part["mu_eff"].to_numpy(float), part["mu_eff_stderr"].to_numpy(float)
        d = float(part["grain_diameter_m"].iloc[0])
        rows.append({"amplitude_m": key[0], "frequency_hz": key[1], "grain_shape": key[2],
                     "planned_section_m2": key[3], "n": int(mu.size), "mu_mean": float(mu.mean()),
                     "mu_sem": _error_of_mean(mu, bars), "height_d": float(part["height_mean_m"].mean()) / d})
    return pd.DataFrame(rows)


def _condition_label(a: float, f: float) -> str:
    return f"a = {a * 1e3:g} mm, f = {f:g} Hz"


def height_series(points: pd.DataFrame, droplets: pd.DataFrame) -> tuple[list[HeightSeries], list[DropletPoint]]:
    """The figure's series: per (a, f, shape) of the tribometer, and the droplet's points at the same (a, f)."""
    series: list[HeightSeries] = []
    marks: list[DropletPoint] = []
    conditions = sorted({(float(a), float(f)) for a, f in zip(points["amplitude_m"], points["frequency_hz"])})
    for index, (a, f) in enumerate(conditions):
        colour = condition_colour(index)
        here = points[(points["amplitude_m"] == a) & (points["frequency_hz"] == f)]
        for shape, part in here.groupby("grain_shape", sort=True):
            part = part.sort_values("height_d")
            d = float(part["grain_diameter_m"].iloc[0])
            curve = np.linspace(0.5, max(14.0, float(part["height_d"].max()) * 1.1), 120)
            fit = fit_height_law(part["height_m"], part["mu_mean"], d)
            mu_p = float(deep_layer_friction(inertial_number(a, f, d)))
            series.append(HeightSeries(f"tribometer, {_condition_label(a, f)}, {shape}", colour,
                                       MARKERS.get(str(shape), "o"), part["height_d"].to_numpy(float),
                                       part["mu_mean"].to_numpy(float), part["mu_sem"].to_numpy(float),
                                       height_friction(curve * d, fit.mu_inf, grain_diameter_m=d) if fit.ok else None,
                                       height_friction(curve * d, mu_p, grain_diameter_m=d), curve))
        for _, drop in droplets[(droplets["amplitude_m"] == a) & (droplets["frequency_hz"] == f)].iterrows():
            marks.append(DropletPoint(f"droplet μ_eff, {_condition_label(a, f)}, S = {drop['planned_section_m2'] * 1e6:g} "
                                      f"mm², {drop['grain_shape']}", colour,
                                      float(drop["height_d"]), float(drop["mu_mean"]), float(drop["mu_sem"]),
                                      "s" if drop["grain_shape"] == "sphere" else MARKERS.get(str(drop["grain_shape"]),
                                                                                           "s")))
    return series, marks


def write_tribometer_figure(figures_dir: Path, table: pd.DataFrame) -> list[Path]:
    """The tribometer's mu(H) figure of a campaign's runs (none when it ran no tribometer run with a mu)."""
    points = tribometer_points(table)
    if points.empty:
        return []
    series, marks = height_series(points, droplet_points(table))
    return plot_tribometer_heights(Path(figures_dir) / FIGURE, series, marks)


def _cell(value: object, digits: int = 4) -> str:
    if isinstance(value, (float, np.floating)):
        return "–" if not math.isfinite(value) else f"{value:.{digits}g}"
    return html.escape(str(value))


def tribometer_section(table: pd.DataFrame, figure: list[str]) -> str:
    """The tribometer's section of report.html: its points, the droplet's beside them, the figure (``figure``: its
    PNG and SVG paths relative to results/)."""
    points = tribometer_points(table)
    runs = table[_scene(table) == "tribometer"]
    if runs.empty:
        return "<p>No tribometer run in this campaign.</p>"
    flags = ", ".join(f"{k}: {v}" for k, v in runs["flag"].value_counts().items())
    head = ["a (mm)", "f (Hz)", "H planned (d)", "H measured (d)", "shape", "tilt", "n", "μ ± error of the mean",
            "per-period error (rms)", "floor's friction μ_b"]
    body = "".join(
        "<tr>" + "".join(f"<td>{c}</td>" for c in (
            _cell(p.amplitude_m * 1e3), _cell(p.frequency_hz), _cell(p.layer_height_m / p.grain_diameter_m, 3),
            _cell(p.height_d, 3), _cell(p.grain_shape), _cell(p.tilt), _cell(p.n),
            f"{p.mu_mean:.3f} ± {p.mu_sem:.3f}", _cell(p.mu_stat_stderr_rms, 2), _cell(p.basal_friction_mean, 3)))
        + "</tr>" for p in points.itertuples())
    table_html = (f"<table><thead><tr>{''.join(f'<th>{html.escape(h)}</th>' for h in head)}</tr></thead>"
                  f"<tbody>{body}</tbody></table>")
    picture = (f"<figure id=\"{FIGURE}\"><img src=\"{html.escape(figure[0])}\" alt=\"{FIGURE}\"><figcaption>mu from "
               f"the tribometer's drift against the layer's height, with Eq. (9) (mu_inf fitted, the paper's mu_0 "
               f"and N) and the paper's Eq. (9) dashed; the droplet's mu_eff at its mean height (open markers). "
               f"<a href=\"{html.escape(figure[1])}\">SVG</a></figcaption></figure>") if figure else ""
    return (f"<p>{len(runs)} tribometer runs ({html.escape(flags)}): mu from the drift of a tilted periodic layer, "
            f"v = a ω β(Γ/μ) s/μ, beside the floor's friction μ_b from the floor's force. The two are different "
            f"quantities: μ is the layer's response, μ_b the floor's force over the weight.</p>"
            + table_html + picture)


__all__ = ["FIGURE", "droplet_points", "droplet_rows", "height_series", "tribometer_points", "tribometer_section",
           "write_tribometer_figure"]
