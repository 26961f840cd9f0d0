"""What postprocess's options may be: each checked before anything is read, and the folder of non-defaults.

:func:`check_frame_options` (``--bin-width-d``, ``--every``, ``--transient-tolerance``, ``--fit-window``),
:func:`check_bin_holds_grains` (a bin against a run's planned grain sizes), :func:`check_profile_options`
(``postprocess profiles``' driving and grain size) raise :class:`~campaign.errors.SpecError` naming the option
as typed, its value, the allowed range and the default; :func:`options_variant` names the results folder of
options other than the defaults.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from campaign.errors import SpecError
from campaign.planning.parameters import BY_KEY
from physics.grains import BIN_WIDTH_DIAMETERS
from postprocess.spreading import TRANSIENT_TOLERANCE

#: ``postprocess profiles`` options: (option, spec key); values and ranges come from campaign.planning.parameters.
PROFILE_OPTIONS = (("--amplitude-mm", "amplitude_mm"), ("--frequency-hz", "frequency_hz"),
                   ("--grain-diameter-um", "grain_diameter_um"))


def _shown(value: Any) -> str:
    return f"{value:g}" if isinstance(value, (int, float, np.number)) and not isinstance(value, bool) else repr(value)


def check_frame_options(bin_width_d: Any, every: Any, transient_tolerance: Any = TRANSIENT_TOLERANCE,
                        fit_window: Any = 1.0) -> None:
    """Raise :class:`SpecError` unless ``bin_width_d >= 1`` (grain diameters), ``every`` is a whole number >= 1,
    ``0 < transient_tolerance <= 0.5`` and ``0 < fit_window <= 1``."""
    for option, value, high, meaning, default in (
            ("--transient-tolerance", transient_tolerance, 0.5, "the largest deviation of the profile from the "
             "parabola where the fit starts", TRANSIENT_TOLERANCE),
            ("--fit-window", fit_window, 1.0, "the share of the frames after the transient that the W^3 line is "
             "fitted to", 1.0)):
        if not (isinstance(value, (int, float, np.number)) and not isinstance(value, bool) and math.isfinite(value)
                and 0 < value <= high):
            raise SpecError(f"{option} {_shown(value)} is not allowed; it must be in (0, {high:g}] ({meaning}); "
                            f"the default is {default:g}")
    if not (isinstance(bin_width_d, (int, float, np.number)) and not isinstance(bin_width_d, bool)
            and math.isfinite(bin_width_d) and bin_width_d >= 1.0):
        raise SpecError(f"--bin-width-d {_shown(bin_width_d)} is not allowed; it must be >= 1 grain diameter "
                        f"(a bin must hold a whole grain); the default is {BIN_WIDTH_DIAMETERS:g}")
    if not (isinstance(every, (int, np.integer)) and not isinstance(every, bool) and every >= 1):
        raise SpecError(f"--every {_shown(every)} is not allowed; it must be a whole number >= 1 (read every N-th "
                        f"frame); the default is 1")


def check_profile_options(amplitude_m: float, frequency_hz: float, grain_diameter_m: float) -> None:
    """Raise :class:`SpecError` naming the option as typed (``--amplitude-mm -1``) and its range in its unit."""
    for (option, key), value_si in zip(PROFILE_OPTIONS, (amplitude_m, frequency_hz, grain_diameter_m)):
        param = BY_KEY[key]
        value = float(value_si) / param.to_si
        below = param.low is not None and (value <= param.low if param.low_open else value < param.low)
        above = param.high is not None and (value >= param.high if param.high_open else value > param.high)
        if not math.isfinite(value) or below or above:
            why = f" ({param.why_range})" if param.why_range else ""
            raise SpecError(f"{option} {value:g} is not allowed: allowed {param.range_text().replace(key, option)}"
                            f"{why}; e.g. {option} {param.default:g}")


def check_bin_holds_grains(bin_width_d: float, run_id: str, diameter_m: float, sizes_m: list[float] | None) -> None:
    """Raise :class:`SpecError` if a bin of ``bin_width_d`` grain diameters ``diameter_m`` is narrower than the largest
    of the run's planned sizes ``sizes_m`` (run.json ``derived.grain_diameters_m``; none: nothing to check)."""
    largest = max(sizes_m or [0.0]) / diameter_m
    if bin_width_d < largest * (1.0 - 1e-9):
        raise SpecError(f"--bin-width-d {bin_width_d:g} is narrower than the largest grain of {run_id}, "
                        f"{largest:.3g} d ({largest * diameter_m * 1e3:.3g} mm, run.json derived.grain_diameters_m): a "
                        f"bin must hold a whole grain; use --bin-width-d {math.ceil(largest * 10 - 1e-9) / 10:g} or "
                        f"more (the default is {BIN_WIDTH_DIAMETERS:g}); nothing was read or written")


def options_variant(bin_width_d: float, every: int, transient_tolerance: float = TRANSIENT_TOLERANCE,
                    fit_window: float = 1.0) -> str | None:
    """The name of the results folder of non-default options (``every4_bin3d_tol0.05_window0.5``), or None for
    the defaults."""
    parts = ([f"every{every}"] if every != 1 else []) + \
        ([f"bin{bin_width_d:g}d"] if bin_width_d != BIN_WIDTH_DIAMETERS else []) + \
        ([f"tol{transient_tolerance:g}"] if transient_tolerance != TRANSIENT_TOLERANCE else []) + \
        ([f"window{fit_window:g}"] if fit_window != 1.0 else [])
    return "_".join(parts) or None


__all__ = ["PROFILE_OPTIONS", "check_bin_holds_grains", "check_frame_options", "check_profile_options",
           "options_variant"]
