"""The report's calibration section: what ``campaign calibrate`` left in ``DIR/calibration/summary.json``.

The study writes the numbers and the verdict in words (:mod:`studies.calibration_output`); this module only shows
them (the report is postprocess's, and postprocess imports no study): the verdict, the parameters with their
errors, correlations and checks, the target against the calibrated values, the core-hours per batch, the figure.
"""
from __future__ import annotations

import html
import json
import math
from typing import Any

from campaign.layout import CampaignLayout


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _n(value: Any, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}" if isinstance(value, (int, float)) else _e(value)


def read_summary(layout: CampaignLayout) -> dict[str, Any] | None:
    """The calibration's summary.json, or None when the folder holds no finished calibration."""
    try:
        return json.loads(layout.calibration.summary.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def _rows(head: list[str], rows: list[list[str]]) -> str:
    return ("<table><thead><tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr></thead><tbody>"
            + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows) + "</tbody></table>")


def calibration_section(summary: dict[str, Any]) -> str:
    """The section's HTML (the figure is linked relative to results/, where the report lives)."""
    colour = "agrees" if summary.get("reproduced") else "disagrees"
    parts = [f"<p>Target: {_e(summary['target'])} ({_e(summary['scene'])} scene, model {_e(summary['model'])}).</p>",
             f"<p class=\"{colour}\">{_e(summary['headline'])}</p>"]
    parts.append("<ul>" + "".join(f"<li>{_e(line)}</li>" for line in summary.get("lines", [])) + "</ul>")
    if summary.get("trend"):
        parts.append(f"<p>Trend: {_e(summary['trend'])}</p>")
    parts.append(_rows(["condition", "target", "sd", "calibrated", "sd", "best compromise", "residual"],
                       [[_e(r["condition"]), _n(r["target"]), _n(r["target_sd"], 2), _n(r.get("calibrated")),
                         _n(r.get("calibrated_sd"), 2), _n(r.get("best")), _n(r.get("residual"), 2)]
                        for r in summary.get("conditions", [])]))
    parts.append(_rows(["batch", "kind", "points", "runs", "reused", "failed", "core-hours", "cumulative", "chi2_min"],
                       [[_n(b["batch"]), _e(b["kind"]), _n(b["points"]), _n(b["runs"]), _n(b["reused_runs"]),
                         _n(b["failed_runs"]), _n(b["core_hours"], 3), _n(b["cumulative_core_hours"], 3),
                         _n(b.get("chi2_min"), 3)] for b in summary.get("batches", [])]))
    parts.append(f"<p>Spent {_n(summary['spent_core_hours'], 3)} of {_n(summary['budget_core_hours'], 3)} "
                 f"core-hours; stopped: {_e(summary['stop_reason'])}. Files: "
                 f"<a href=\"../calibration/posterior.json\">posterior.json</a>, "
                 f"<a href=\"../calibration/fragment.toml\">fragment.toml</a>, "
                 f"<a href=\"../calibration/evaluations.csv\">evaluations.csv</a>.</p>")
    if summary.get("figure"):
        parts.append(f"<figure id=\"calibration-figure\"><img src=\"../{_e(summary['figure'])}\" alt=\"calibration\">"
                     f"<figcaption>The calibrated μ against the target.</figcaption></figure>")
    return "".join(parts)


__all__ = ["calibration_section", "read_summary"]
