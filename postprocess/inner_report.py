"""The report's section on the layer's inner state: per run K, the response factor, slip and shear, the friction loop
and the closure of the slice balance (from runs.csv), and the run's figure (results/<run_id>/inner.png).

:func:`inner_section` returns the HTML; :mod:`postprocess.report` puts it after the runs. Numbers come from runs.csv
only (postprocess.inner_row wrote them); a run without them (planned before the inner state was recorded, too short)
shows its ``inner_flag`` and reason.
"""
from __future__ import annotations

import html
import math
from typing import Any

import pandas as pd

from campaign.layout import CampaignLayout

__all__ = ["closure_words", "inner_section"]


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _value(row: pd.Series, name: str) -> float:
    value = row.get(name, math.nan)
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _pm(row: pd.Series, name: str, digits: int = 3) -> str:
    value, err = _value(row, name), _value(row, f"{name}_stderr")
    if not math.isfinite(value):
        return "–"
    return f"{value:.{digits}f}" + (f" ± {err:.{digits}f}" if math.isfinite(err) else "")


def _plain(row: pd.Series, name: str, digits: int = 2) -> str:
    value = _value(row, name)
    return f"{value:.{digits}f}" if math.isfinite(value) else "–"


def closure_words(row: pd.Series) -> str:
    """One sentence: the slope the closure predicts from mu_b against the measured one, and what it leaves out."""
    predicted, measured = _value(row, "closure_slope_m3_s"), _value(row, "w3_slope_m3_s")
    left, left_err = _value(row, "closure_leftover"), _value(row, "closure_leftover_stderr")
    if not (math.isfinite(predicted) and math.isfinite(measured) and math.isfinite(left)):
        return "cannot be stated here (no floor friction, no response factor or no measured slope)"
    verdict = ("within its error" if math.isfinite(left_err) and abs(left - 1.0) <= 2.0 * left_err else
               f"{abs(left - 1.0) / left_err:.1f} errors off" if math.isfinite(left_err) and left_err > 0 else "")
    return (f"predicts dW³/dt = {predicted * 1e9:.0f} mm³/s from μ_b against {measured * 1e9:.0f} measured: the "
            f"measured slope is {left:.3f} ± {left_err:.3f} of the prediction ({verdict}); of ln(slope/slope at "
            f"μ_b) K closes {_value(row, 'closure_share_stress'):.0%}, R {_value(row, 'closure_share_response'):.0%}, "
            f"{_value(row, 'closure_share_leftover'):.0%} is left")


def inner_section(layout: CampaignLayout, table: pd.DataFrame) -> str:
    """The section's HTML (module docstring); images are linked relative to results/."""
    if "inner_flag" not in table.columns or table.empty:
        return "<p>No run carries the inner-state columns (runs.csv of an older analysis).</p>"
    columns = ["run", "K core (–)", "K(φ) range (–)", "K mid (–)", "K(z) 1–4 d (–)", "R (–)", "R phase (–)",
               "slip / roll / shear (–)", "μ floor accel. / decel. at 0.25 aω (–)", "μ_b (–)", "μ predicted (–)",
               "μ_eff (–)", "leftover (–)", "flag"]
    rows = []
    for _, r in table.iterrows():
        depth = " / ".join(_plain(r, f"stress_ratio_z{j}") for j in (1, 2, 3, 4))
        rows.append([_e(r["run_id"]), _pm(r, "stress_ratio_core"),
                     f"{_plain(r, 'stress_ratio_phase_min')}–{_plain(r, 'stress_ratio_phase_max')}",
                     _pm(r, "stress_ratio_mid"), depth, _pm(r, "response_factor"), _pm(r, "response_factor_phase"),
                     " / ".join(_plain(r, k) for k in ("slip_share_contact", "slip_share_rolling", "slip_share_shear")),
                     f"{_pm(r, 'floor_friction_accelerating')} / {_pm(r, 'floor_friction_decelerating')}",
                     _pm(r, "basal_friction"), _pm(r, "closure_mu"), _pm(r, "mu_eff"), _pm(r, "closure_leftover"),
                     f"{_e(r.get('inner_flag', ''))}: {_e(r.get('inner_reason', ''))}"])
    head = "".join(f"<th>{_e(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{cell}</td>" for cell in row) + "</tr>" for row in rows)
    parts = ["<p>Measured over each run's basal window (docs/results.md, \"The layer's inner state\"): K, the ratio "
             "of depth-integrated horizontal to vertical stress (1 for the paper's isotropic layer); R, a half "
             "layer's speed over a Coulomb slider's at the floor's friction μ_b under its mid-plane force (1 for "
             "the paper's base); the closure dW³/dt = R K slope(μ_b).</p>",
             f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"]
    for _, r in table.iterrows():
        run_id = str(r["run_id"])
        figure = layout.results_for_run(run_id).inner_figure
        words = _e(closure_words(r))
        if figure.with_suffix(".png").is_file():
            png = figure.with_suffix(".png").relative_to(layout.results_dir).as_posix()
            svg = figure.with_suffix(".svg").relative_to(layout.results_dir).as_posix()
            parts.append(f"<figure id=\"inner-{_e(run_id)}\"><img src=\"{_e(png)}\" alt=\"inner state of "
                         f"{_e(run_id)}\"><figcaption>{_e(run_id)}: (a) K against the tray's phase, (b) the floor's "
                         f"friction against the layer's velocity, (c) the core's velocity profile. The closure "
                         f"{words}. <a href=\"{_e(svg)}\">SVG</a></figcaption></figure>")
        else:
            parts.append(f"<p>{_e(run_id)}: no inner-state figure ({_e(r.get('inner_flag', ''))}). The closure "
                         f"{words}.</p>")
    return "".join(parts)
