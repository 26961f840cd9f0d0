"""``results/points.csv``: the seed replicates of each driving point combined.

A point is every run parameter except ``seed``: runs that differ only in their seed are replicates
of one measurement. Per point (columns of :data:`POINT_COLUMNS`):

* ``n_runs`` runs were processed, ``n`` of them have a ``mu_eff`` (flag in
  :data:`postprocess.spreading.USABLE_FLAGS`), with ``seeds`` and ``flags`` listed;
* ``mu_eff_mean``, ``mu_eff_sd`` (the sample standard deviation between the replicates, ``n - 1`` in
  the denominator; NaN for fewer than 2) and ``mu_eff_sem = mu_eff_sd / sqrt(n)``, the error of the
  mean;
* ``mu_eff_stderr_mean`` and ``mu_eff_stderr_rms``: the mean and root-mean-square of the per-run
  bars, and ``scatter_ratio = mu_eff_sd / mu_eff_stderr_rms``: about 1 when the per-run bars are
  honest (with ``n`` replicates the sample sd alone fluctuates by about ``1/sqrt(2 (n - 1))``);
* ``w3_slope_mean``, ``w3_slope_sd``, ``mu_drift_mean``; the systematic shifts averaged
  (``mu_sys_*_mean``: they do not average out between replicates, so the mean is their estimate);
* the floor's friction ``basal_friction_mean`` and ``basal_friction_sd`` (both scenes); for tribometer points the
  drift ``drift_mean_m_s``, ``drift_sd_m_s``, the rms of the runs' per-period errors of mu ``mu_stat_stderr_rms``
  and ``height_mean_m``, the layer's measured height (twice its centre of mass's height) over the kept periods.

The point's parameters are the run's (:class:`campaign.record.RunParameters`, run.json's ``si`` block):
``amplitude_m``, ``frequency_hz``, ``planned_section_m2`` and ``gamma``, then every other parameter that
varies between the points.
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from campaign.planning.parameters import PARAMETERS
from campaign.record import RunParameters
from postprocess.spreading import USABLE_FLAGS

#: The run parameters (SI names) that make a point: all that enter the run id, except the seed.
POINT_PARAMETERS = tuple(p.si_name for p in PARAMETERS if p.in_run_id and p.key != "seed")
SUMMARY_COLUMNS = ["n_runs", "n", "seeds", "flags", "mu_eff_mean", "mu_eff_sd", "mu_eff_sem", "mu_eff_stderr_mean",
                   "mu_eff_stderr_rms", "scatter_ratio", "w3_slope_mean", "w3_slope_sd", "mu_drift_mean",
                   "mu_sys_section_mean", "mu_sys_width_mean", "mu_sys_start_mean", "basal_friction_mean",
                   "basal_friction_sd", "drift_mean_m_s", "drift_sd_m_s", "mu_stat_stderr_rms", "height_mean_m",
                   "run_ids"]
#: Leading columns; the point's parameters follow them, then :data:`SUMMARY_COLUMNS`.
POINT_COLUMNS = ["point_id", "amplitude_m", "frequency_hz", "planned_section_m2", "gamma"]


def point_key(si: RunParameters) -> tuple[tuple[str, Any], ...]:
    """The parameters of a run that define its driving point (SI names sorted, seed left out)."""
    si_block = si.as_si()
    return tuple((name, si_block[name]) for name in sorted(POINT_PARAMETERS))


def point_id(key: tuple[tuple[str, Any], ...]) -> str:
    """A short, stable name for a point: a hash of its parameters."""
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:8]


def _sd(values: np.ndarray) -> float:
    return float(np.std(values, ddof=1)) if values.size >= 2 else math.nan


def _mean(values: pd.Series) -> float:
    finite = values.to_numpy(dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite.mean()) if finite.size else math.nan


def _finite(values: pd.Series | None) -> np.ndarray:
    """The finite values of a column (none when the table lacks it)."""
    if values is None:
        return np.empty(0)
    array = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    return array[np.isfinite(array)]


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def combine_points(runs: pd.DataFrame, si_by_run: Mapping[str, RunParameters]) -> pd.DataFrame:
    """One row per driving point from the rows of runs.csv and each run's parameters (run.json's ``si`` block).

    Parameters
    ----------
    runs : pandas.DataFrame
        Rows of runs.csv (at least ``run_id, flag, mu_eff, mu_eff_stderr, w3_slope_m3_s, gamma``).
    si_by_run : mapping
        ``run_id -> parameters`` for the runs of ``runs`` whose run.json could be read; a run missing here (its run.json
        damaged) joins no point.
    """
    groups: dict[tuple[tuple[str, Any], ...], list[int]] = {}
    for position, run_id in enumerate(runs["run_id"]):
        if run_id not in si_by_run:
            continue
        groups.setdefault(point_key(si_by_run[run_id]), []).append(position)
    varying = [name for name in sorted(POINT_PARAMETERS)
               if len({dict(key).get(name) for key in groups}) > 1
               and name not in ("amplitude_m", "frequency_hz", "section_m2")]
    rows = []
    for key, positions in groups.items():
        part = runs.iloc[positions]
        params = dict(key)
        usable = part[part["flag"].isin(USABLE_FLAGS) & np.isfinite(part["mu_eff"].astype(float))]
        mu = usable["mu_eff"].to_numpy(dtype=float)
        bars = usable["mu_eff_stderr"].to_numpy(dtype=float)
        sd = _sd(mu)
        rms_bar = float(np.sqrt(np.mean(bars**2))) if bars.size else math.nan
        seeds = [str(si_by_run[r].seed) for r in part["run_id"]]
        flags = part["flag"].value_counts()
        tribometer = params.get("scene") == "tribometer"
        row = {"point_id": point_id(key), "amplitude_m": params.get("amplitude_m"),
               "frequency_hz": params.get("frequency_hz"),
               "planned_section_m2": math.nan if tribometer else params.get("section_m2"),
               "gamma": _mean(part["gamma"])}
        row.update({name: params.get(name) for name in varying})
        row.update({
            "n_runs": len(part), "n": int(mu.size), "seeds": " ".join(seeds),
            "flags": " ".join(f"{flag}:{count}" for flag, count in flags.items()),
            "mu_eff_mean": float(mu.mean()) if mu.size else math.nan, "mu_eff_sd": sd,
            "mu_eff_sem": sd / math.sqrt(mu.size) if mu.size >= 2 else math.nan,
            "mu_eff_stderr_mean": float(bars.mean()) if bars.size else math.nan, "mu_eff_stderr_rms": rms_bar,
            "scatter_ratio": sd / rms_bar if rms_bar > 0 else math.nan,
            "w3_slope_mean": _mean(usable["w3_slope_m3_s"]),
            "w3_slope_sd": _sd(usable["w3_slope_m3_s"].to_numpy(dtype=float)),
            "mu_drift_mean": _mean(usable.get("mu_drift", pd.Series(dtype=float))),
            "mu_sys_section_mean": _mean(usable.get("mu_sys_section", pd.Series(dtype=float))),
            "mu_sys_width_mean": _mean(usable.get("mu_sys_width", pd.Series(dtype=float))),
            "mu_sys_start_mean": _mean(usable.get("mu_sys_start", pd.Series(dtype=float))),
            "basal_friction_mean": _mean(usable.get("basal_friction", pd.Series(dtype=float))),
            "basal_friction_sd": _sd(_finite(usable.get("basal_friction"))),
            "drift_mean_m_s": _mean(usable.get("drift_m_s", pd.Series(dtype=float))),
            "drift_sd_m_s": _sd(_finite(usable.get("drift_m_s"))),
            "mu_stat_stderr_rms": _rms(_finite(usable.get("mu_stat_stderr"))),
            "height_mean_m": _mean(usable.get("height_kept_m", pd.Series(dtype=float))),
            "run_ids": " ".join(part["run_id"])})
        rows.append(row)
    return pd.DataFrame(rows, columns=POINT_COLUMNS + varying + SUMMARY_COLUMNS)
