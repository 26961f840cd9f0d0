"""Per-frame measures of one DEM run: from grains to W, h(x), the parabola, S(t) and the core packing.

For every frame (grains of type 1):

* the second-moment width and flatness from the grains' volume moments (no binning);
* ``h(x)`` in bins of ``bin_width_d`` diameters and the paper's polynomial fit (width, ``H``, residuals);
* the profile's deviation from the parabola of its own section, centre and width
  (:func:`physics.measures.parabola_deviation`), which decides where the transient ends;
* the packing fraction of the layer's core (:func:`physics.grains.core_packing_fraction`), NaN when
  the layer is too thin to have a core (about 3.5 d).

The packing changes while the layer shakes (a poured layer compacts from about 0.566 to 0.58-0.61 in
the demo), so heights and sections use each frame's own packing ``phi(t)``: the core values smoothed
by a running median over :data:`PACKING_SMOOTHING_FRAMES` frames; a frame without a core takes the
value of the nearest frame that has one (a thinning layer keeps the packing it had when it was last
thick enough), and a run without any core the planned ``packing_fraction``. Then
``S(t) = V(t) / (L_y phi(t))``, which moves when grains are lost (``V``) or when the layer compacts
(``phi``); the spreading analysis tells the two apart.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign.errors import CampaignError
from campaign.record import RunParameters
from physics.clumps import volume_equivalent_radius
from physics.errors import DomainError
from physics.grains import (BIN_WIDTH_DIAMETERS, core_packing_fraction, grain_volumes_m3, height_profile,
                            volume_moments)
from physics.measures import fit_parabola, parabola_deviation, shape_deviation, width_from_variance
from postprocess.dumps import TruncatedFrameWarning, iter_frames
from postprocess.frame_checks import (CLUMP_SIZES_SOURCE, SIZES_SOURCE, RunExpectation, RunFrames,
                                     check_clump_shares, check_grains, planned_sphere_diameters)

GRAIN_TYPE = 1
DUMP_COLUMNS = ["id", "type", "x", "y", "z", "radius"]
#: what a clump run's dumps add: the clump of each sphere, its mass (every sphere carries its whole clump's) and its
#: share of the clump's volume (fix multisphere's volume weight)
CLUMP_COLUMNS = ["mol", "mass", "f_volumeweight_ms"]
#: Frames of the running median that smooths the core packing fraction phi(t).
PACKING_SMOOTHING_FRAMES = 5
#: Where phi(t) came from (``packing_source`` in runs.csv), judged on the fitted frames.
PACKING_SOURCES = ("fitted_frames", "other_frames", "planned")
FRAME_COLUMNS = ["t_s", "width_m", "width_fit_m", "height_m", "section_m2", "residual_rms", "step", "section_fit_m2",
                 "grain_volume_m3", "residual_centre", "residual_edge", "shape_deviation", "profile_deviation",
                 "packing_fraction", "packing_fraction_core", "n_grains"]

Progress = Callable[[str], None]
#: the fewest bins of h(x) across the layer the profile's fit takes (physics.grid: 3 cell centres)
MIN_PROFILE_BINS = 3


class NotMeasurable(CampaignError):
    """Whole frames that cannot be measured with the options asked (h(x) in fewer than :data:`MIN_PROFILE_BINS` bins
    across the layer, or a bin narrower than a grain): the run is flagged ``not_measurable``, the others go on."""


def _too_few_bins(path: Path, step: int, profile: Any, x: np.ndarray, r: np.ndarray, diameter_m: float,
                  bin_width_d: float) -> NotMeasurable:
    if not x.size:
        return NotMeasurable(f"dump {path} step {step} holds no grain (type {GRAIN_TYPE}): there is no layer to "
                             f"measure; leave the file out")
    span = float((x + r).max() - (x - r).min())
    widest = math.floor(span / (MIN_PROFILE_BINS * diameter_m) * 10) / 10
    fix = (f"use --bin-width-d {widest:g} or less for this run" if widest >= 1 else
           "the layer is narrower than 3 grains: check the run")
    return NotMeasurable(f"dump {path} step {step}: h(x) in bins of --bin-width-d {bin_width_d:g} "
                         f"({bin_width_d * diameter_m * 1e3:.3g} mm) has {profile.x_m.size} bin(s) across the layer "
                         f"({span * 1e3:.3g} mm wide); the profile's fit needs at least {MIN_PROFILE_BINS}: {fix}")


def clump_share_radius(grains: pd.DataFrame, density_kg_m3: float) -> np.ndarray:
    """The radius (m) of a sphere of each clump sphere's share of its clump's volume: its clump's mass (the dump's
    ``mass``: each sphere carries the whole clump's) times its volume weight over the density. The measures of
    spheres (:mod:`physics.grains`) then count each clump's volume once, not its spheres' overlapping sum."""
    share = grains["mass"].to_numpy(dtype=float) * grains["f_volumeweight_ms"].to_numpy(dtype=float) / density_kg_m3
    return np.asarray(volume_equivalent_radius(share), dtype=float)


@dataclass
class FrameTable:
    """Per-frame results of one run (``frames``: one row per frame, :data:`FRAME_COLUMNS`) and the profiles."""

    frames: pd.DataFrame
    profiles: list[pd.DataFrame] = field(default_factory=list)
    planned_packing_fraction: float = math.nan

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The frames as one dict per frame (columns of :data:`FRAME_COLUMNS`)."""
        return self.frames.to_dict("records")

    def packing_source(self, fitted: pd.Series) -> str:
        """Where the packing of the fitted frames came from (one of :data:`PACKING_SOURCES`)."""
        core = self.frames["packing_fraction_core"]
        if np.isfinite(core[fitted]).sum() >= 3:
            return "fitted_frames"
        return "other_frames" if np.isfinite(core).any() else "planned"


def smoothed_packing(core: np.ndarray, planned: float, window: int = PACKING_SMOOTHING_FRAMES) -> np.ndarray:
    """phi(t) from per-frame core values (NaN where there is no core): see the module docstring."""
    core = np.asarray(core, dtype=float)
    good = np.flatnonzero(np.isfinite(core))
    if good.size == 0:
        return np.full(core.size, planned)
    half = window // 2
    smooth = np.full(core.size, math.nan)
    for i in good:
        near = core[max(0, i - half): i + half + 1]
        smooth[i] = float(np.median(near[np.isfinite(near)]))
    index = np.arange(core.size)
    right = np.clip(np.searchsorted(good, index), 0, good.size - 1)
    left = np.clip(right - 1, 0, good.size - 1)
    nearest = np.where(np.abs(good[left] - index) <= np.abs(good[right] - index), good[left], good[right])
    return smooth[nearest]


def measure_frames(files: list[Path], si: RunParameters, derived: Mapping[str, Any],
                   bin_width_d: float = BIN_WIDTH_DIAMETERS, every: int = 1,
                   progress: Progress | None = None, expect: RunExpectation | None = None) -> FrameTable:
    """Read one run's dump files and measure every frame (see the module docstring).

    Raises :class:`DamagedDump` for a frame LIGGGHTS cannot have written (:func:`check_grains`, or a
    step that does not follow the previous one) or, with ``expect`` (a campaign run's run.json), that is not
    one of the run's frames (:class:`~postprocess.frame_checks.RunFrames`); :class:`~campaign.errors.ReadError`
    for one that cannot be read; :class:`NotMeasurable` for frames these options cannot measure.
    """
    slice_width, diameter, planned = si.slice_width_m, si.grain_diameter_m, si.packing_fraction
    domain = derived.get("domain_m") if isinstance(derived.get("domain_m"), dict) else None
    clumps = si.grain_shape != "sphere"
    sizes = planned_sphere_diameters(derived) if expect is not None else None
    run_frames = RunFrames(expect if expect is not None else RunExpectation(steps_in_names=False))
    rows: list[dict[str, float]] = []
    profiles: list[pd.DataFrame] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedFrameWarning)
        columns = DUMP_COLUMNS + CLUMP_COLUMNS * clumps
        for frame in iter_frames(files, columns, timestep_s=float(derived["timestep_s"]),
                                 time_origin_step=int(derived["shake_start_step"]), every=every):
            grains = frame.data[frame.data["type"] == GRAIN_TYPE]
            run_frames.check(frame.path, frame.timestep, grains["id"].to_numpy() if expect is not None else None)
            x, y, z, r = (grains[c].to_numpy(dtype=float) for c in ("x", "y", "z", "radius"))
            check_grains(frame.path, frame.timestep, {"x": x, "y": y, "z": z, "radius": r}, domain, diameter, sizes,
                         CLUMP_SIZES_SOURCE if clumps else SIZES_SOURCE)
            if not x.size:
                raise _too_few_bins(frame.path, frame.timestep, None, x, r, diameter, bin_width_d)
            if clumps:  # each sphere as its share of its clump's volume (the spheres of a clump overlap)
                r = clump_share_radius(grains, si.grain_density_kg_m3)
                check_clump_shares(frame.path, frame.timestep, r)
            centre, variance, fourth = volume_moments(x, r)
            width = width_from_variance(variance)
            # Binned with the planned packing; rescaled below to each frame's own (h is linear in 1/phi).
            try:
                profile = height_profile(x, r, slice_width, planned, bin_width_d * diameter)
            except DomainError as exc:  # a bin narrower than this frame's largest grain
                raise NotMeasurable(f"dump {frame.path} step {frame.timestep}: {exc}") from exc
            if profile.x_m.size < MIN_PROFILE_BINS:
                raise _too_few_bins(frame.path, frame.timestep, profile, x, r, diameter, bin_width_d)
            fit = fit_parabola(profile.x_m, profile.h_m)
            rows.append({
                "t_s": frame.time_s, "step": frame.timestep, "width_m": width, "width_fit_m": fit.width_m,
                "height_m": fit.height_m, "section_fit_m2": fit.section_m2,
                "grain_volume_m3": float(grain_volumes_m3(r).sum()),
                "residual_rms": fit.residual_rms, "residual_centre": fit.residual_centre,
                "residual_edge": fit.residual_edge, "shape_deviation": shape_deviation(variance, fourth),
                "profile_deviation": parabola_deviation(profile.x_m, profile.h_m, float(width), profile.section_m2,
                                                        centre),
                "packing_fraction_core": core_packing_fraction(x, z, r, slice_width, diameter),
                "n_grains": int(grains["mol"].nunique()) if clumps else int(x.size)})
            profiles.append(pd.DataFrame({"t_s": frame.time_s, "x_m": profile.x_m, "h_m": profile.h_m}))
            if progress is not None:
                progress(f"frame {len(rows)} (step {frame.timestep})")
    for warning in caught:
        if progress is not None:
            progress(f"warning: {warning.message}")
    frames = pd.DataFrame(rows, columns=[c for c in FRAME_COLUMNS if c not in ("section_m2", "packing_fraction")])
    phi = smoothed_packing(frames["packing_fraction_core"].to_numpy(), planned)
    scale = planned / phi
    frames["packing_fraction"] = phi
    frames["height_m"] = frames["height_m"] * scale
    frames["section_fit_m2"] = frames["section_fit_m2"] * scale
    frames["section_m2"] = frames["grain_volume_m3"] / (slice_width * phi)
    for profile, factor in zip(profiles, scale):
        profile["h_m"] = profile["h_m"] * factor
    return FrameTable(frames[FRAME_COLUMNS], profiles, planned)
