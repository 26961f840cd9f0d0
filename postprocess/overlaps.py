"""How far a run's grains overlap (:mod:`physics.contacts`): the check of a soft Young's modulus.

A Hertz contact is soft by choice (the timestep grows as ``E^-1/2``), and the choice holds while the
grains overlap by a small fraction of their diameter. Measured on the smoke scene (docs/fidelity.md):
the 99th percentile of the overlaps is 0.14% of d at the default 5e6 Pa, 1.2% at 1e5 Pa (the floor of
the production range), 4.1% at 1e4 Pa and 7.9% at 3e3 Pa. Above :data:`OVERLAP_LIMIT_D` the run is
reported: its grains are squashed, and its packing, height and friction those of a softer material.

A few frames are read (:data:`OVERLAP_FRAMES`, spread over the shaking), with ``y`` besides the
columns the spreading analysis reads.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from campaign.record import RunParameters
from physics.contacts import overlap_statistics
from postprocess.dumps import TruncatedFrameWarning, iter_frames

#: the 99th percentile of the overlaps, in grain diameters, above which a run is reported (soft contacts)
OVERLAP_LIMIT_D = 0.02
#: frames read, evenly spread over the run's dumps (first and last included)
OVERLAP_FRAMES = 5
COLUMNS = ["type", "x", "y", "z", "radius"]
GRAIN_TYPE = 1


@dataclass(frozen=True)
class RunOverlaps:
    """The overlaps of a run's frames, in grain diameters: the largest mean, 99th percentile and maximum over
    the frames read, and how many frames."""

    mean_d: float
    p99_d: float
    max_d: float
    frames: int

    @property
    def soft(self) -> bool:
        return self.p99_d > OVERLAP_LIMIT_D

    def words(self) -> str:
        """The report of soft contacts, or an empty string."""
        if not self.soft:
            return ""
        return (f"soft contacts: 1% of the grain contacts overlap by more than {100 * self.p99_d:.1f}% of d (largest "
                f"{100 * self.max_d:.1f}%; limit {100 * OVERLAP_LIMIT_D:g}%): raise youngs_modulus_pa")

    def as_dict(self) -> dict[str, Any]:
        return {"overlap_mean_d": self.mean_d, "overlap_p99_d": self.p99_d, "overlap_max_d": self.max_d,
                "overlap_frames": self.frames}


def chosen_frames(files: Sequence[Path], count: int = OVERLAP_FRAMES) -> list[Path]:
    """``count`` of ``files`` evenly spread, first and last included (all of them if there are fewer)."""
    if len(files) <= count:
        return list(files)
    picks = np.unique(np.round(np.linspace(0, len(files) - 1, count)).astype(int))
    return [files[i] for i in picks]


def run_overlaps(files: Sequence[Path], si: RunParameters, count: int = OVERLAP_FRAMES) -> RunOverlaps:
    """The overlaps of a run from ``count`` of its dump ``files`` (time order) and its parameters (clumps: the spheres
    of one clump overlap by construction, and only contacts between clumps count)."""
    slice_width, diameter = si.slice_width_m, si.grain_diameter_m
    clumps = si.grain_shape != "sphere"
    stats = []
    with warnings.catch_warnings():  # a cut-short last frame: the spreading analysis has said so already
        warnings.simplefilter("ignore", TruncatedFrameWarning)
        for frame in iter_frames([str(p) for p in chosen_frames(files, count)], COLUMNS + ["mol"] * clumps):
            grains = frame.data[frame.data["type"] == GRAIN_TYPE]
            x, y, z, r = (grains[c].to_numpy(dtype=float) for c in ("x", "y", "z", "radius"))
            body = grains["mol"].to_numpy() if clumps else None
            stats.append(overlap_statistics(x, y, z, r, slice_width, diameter, body_id=body))
    if not stats:
        return RunOverlaps(math.nan, math.nan, math.nan, 0)
    return RunOverlaps(max(s.mean_d for s in stats), max(s.p99_d for s in stats), max(s.max_d for s in stats),
                       len(stats))


__all__ = ["OVERLAP_FRAMES", "OVERLAP_LIMIT_D", "RunOverlaps", "chosen_frames", "run_overlaps"]
