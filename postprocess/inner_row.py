"""The inner state's columns of one run's row of runs.csv, and the closure of the slice balance beside them.

:func:`inner_row` reads the run's ``inner.txt``, ``inner_depth.txt`` and ``basal.txt`` (:mod:`postprocess.inner_series`,
:mod:`postprocess.basal`), measures them over the basal window (:func:`postprocess.inner.analyse_inner`) with the
floor's friction of that window, and returns the columns of :data:`INNER_COLUMNS` and :data:`CLOSURE_COLUMNS`
(docs/results.md) and what ``results/<run_id>/inner.json`` holds (the profiles the run's figure draws).

The closure (:func:`physics.closure.slice_closure`) takes ``K = stress_ratio_mid`` and ``R = response_factor``: R is
measured against the Coulomb slider under the mid-plane force, whose ratio to the centre's overburden moment is
K_mid, so ``K_mid R`` is the halves' speed over a Coulomb slider's at ``mu_b`` under an isotropic drive, and what is
left is the link between the halves' motion, the profile's shape and the W^3 slope. ``stress_ratio_core`` measures
the same K from the stresses, independently.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from campaign.errors import ReadError
from campaign.layout import RunPaths
from campaign.record import RunParameters
from physics.closure import slice_closure
from postprocess.basal import basal_window_start_s, read_basal_series, sample_times_s
from postprocess.inner import MIN_PERIODS, REPORTED_DEPTH_BINS, InnerData, InnerResult, analyse_inner
from postprocess.inner_series import read_depth_series, read_inner_series

#: The runs.csv columns of the inner state, in order (docs/results.md).
INNER_COLUMNS = ("inner_periods", "stress_ratio_core", "stress_ratio_core_stderr", "stress_ratio_phase_min",
                 "stress_ratio_phase_max", "stress_ratio_mid", "stress_ratio_mid_stderr",
                 *(f"stress_ratio_z{j + 1}" for j in range(REPORTED_DEPTH_BINS)), "response_factor",
                 "response_factor_stderr", "response_factor_phase", "response_factor_phase_stderr",
                 "mid_plane_force_ratio", "half_spreading_velocity", "slip_share_contact", "slip_share_contact_stderr",
                 "slip_share_rolling", "slip_share_shear", "top_velocity_peak", "floor_friction_accelerating",
                 "floor_friction_accelerating_stderr", "floor_friction_decelerating",
                 "floor_friction_decelerating_stderr", "floor_friction_loop_area", "floor_friction_loop_area_stderr",
                 "inner_flag", "inner_reason")
#: The closure's columns (physics.closure), in order.
CLOSURE_COLUMNS = ("closure_basal_slope_m3_s", "closure_slope_m3_s", "closure_slope_stderr", "closure_mu",
                   "closure_mu_stderr", "closure_gap", "closure_leftover", "closure_leftover_stderr",
                   "closure_share_stress", "closure_share_response", "closure_share_leftover",
                   "closure_share_leftover_stderr")
#: The derived numbers of run.json the inner state needs.
DERIVED_KEYS = ("shake_start_step", "timestep_s", "inner_every_steps", "inner_sample_steps",
                "inner_samples_per_period", "basal_every_steps", "basal_sample_steps")


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float, np.number)) and not isinstance(value, bool) else math.nan


def _empty(flag: str, reason: str) -> dict[str, Any]:
    row: dict[str, Any] = {c: math.nan for c in (*INNER_COLUMNS, *CLOSURE_COLUMNS)}
    return row | {"inner_flag": flag, "inner_reason": reason}


def read_inner_data(paths: RunPaths, derived: Mapping[str, Any]) -> InnerData:
    """The three series of one run, with their mid-times (s since the shaking began); :class:`ReadError` for a
    damaged file, ``KeyError`` for a run.json without the inner block's numbers."""
    start, dt = int(derived["shake_start_step"]), float(derived["timestep_s"])
    every, sample = int(derived["inner_every_steps"]), int(derived["inner_sample_steps"])
    inner, depth, basal = read_inner_series(paths.inner), read_depth_series(paths.inner_depth), \
        read_basal_series(paths.basal)
    return InnerData(sample_times_s(inner.step, start, every, sample, dt), inner.columns,
                     sample_times_s(depth.step, start, every, sample, dt), depth.z_m, depth.sums,
                     sample_times_s(basal.step, start, int(derived["basal_every_steps"]),
                                    int(derived["basal_sample_steps"]), dt),
                     basal.fx_n, basal.fz_n, basal.layer_vx_m_s)


def closure_columns(row: dict[str, Any], si: RunParameters) -> dict[str, float]:
    """:data:`CLOSURE_COLUMNS` from a row holding the spreading, basal and inner columns."""
    result = slice_closure(_number(row.get("basal_friction")), _number(row.get("stress_ratio_mid")),
                           _number(row.get("response_factor")), _number(row.get("section_m2")),
                           si.frequency_hz, si.amplitude_m, _number(row.get("w3_slope_m3_s")),
                           mu_b_stderr=_number(row.get("basal_friction_stderr")),
                           log_product_stderr=_number(row.get("inner_log_product_stderr")),
                           measured_slope_stderr=_number(row.get("w3_slope_stderr")))
    return dict(zip(CLOSURE_COLUMNS, (result.basal_slope_m3_s, result.predicted_slope_m3_s,
                                      result.predicted_slope_stderr, result.predicted_mu, result.predicted_mu_stderr,
                                      result.gap, result.leftover, result.leftover_stderr, result.share_stress,
                                      result.share_response, result.share_leftover, result.share_leftover_stderr)))


def inner_row(paths: RunPaths, si: RunParameters, derived: Mapping[str, Any], row: dict[str, Any]
              ) -> tuple[dict[str, Any], dict[str, Any], InnerResult | None]:
    """The inner and closure columns of one run (``row``: its spreading and basal columns), what inner.json holds,
    and the measured result for the run's figure (None when nothing was measured)."""
    if not paths.inner.is_file():
        out = _empty("no_series", f"no {paths.inner.name}: the run was planned before the inner state was recorded; "
                                  f"plan and run it again to measure it")
        return out, {"flag": out["inner_flag"], "reason": out["inner_reason"]}, None
    try:
        data = read_inner_data(paths, derived)
    except (ReadError, KeyError, TypeError, ValueError) as exc:
        reason = str(exc) if isinstance(exc, ReadError) else f"run.json has no derived.{exc} for {paths.inner.name}"
        out = _empty("read_error", reason)
        return out, {"flag": "read_error", "reason": reason}, None
    a, f, d = si.amplitude_m, si.frequency_hz, si.grain_diameter_m
    last = float(data.t_s.max()) if data.t_s.size else 0.0
    start = basal_window_start_s(_number(row.get("transient_end_s")), last, 1.0 / f)
    mu_b = _number(row.get("basal_friction"))
    result = analyse_inner(data, a, f, d, mu_b, start, int(derived["inner_samples_per_period"]))
    if result.n_periods < MIN_PERIODS:
        out = _empty("too_short", f"{result.n_periods} whole period(s) of inner-state rows from t = {start:.3g} s: "
                                  f"too few to measure it; shake longer")
        return out, {"flag": "too_short", "reason": out["inner_reason"], "window_start_s": start}, None
    out = {c: result.values.get(c, math.nan) for c in INNER_COLUMNS} | {"inner_periods": result.n_periods}
    if math.isfinite(mu_b):
        out |= {"inner_flag": "ok", "inner_reason": f"{result.n_periods} periods from t = {start:.3g} s"}
    else:
        out |= {"inner_flag": "no_basal_friction",
                "inner_reason": f"{result.n_periods} periods from t = {start:.3g} s; no floor friction "
                                f"({row.get('basal_flag')}): no response factor and no closure"}
    out |= closure_columns(row | out | {"inner_log_product_stderr": result.values.get("log_product_stderr")}, si)
    details = {"flag": out["inner_flag"], "reason": out["inner_reason"], "window_start_s": start,
               "n_periods": result.n_periods, "frame": si.frame, "values": result.values,
               "closure": {c: out[c] for c in CLOSURE_COLUMNS}, "profiles": result.profiles}
    return out, details, result
