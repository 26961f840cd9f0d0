"""The basal friction the planner and ``campaign predict`` assume, and where it comes from.

The threshold of spreading is ``Gamma = mu_eff``, not the contact coefficient ``tray_friction``:
with the default contacts the DEM gives mu_eff 0.64-0.75 (demo, a = 0.30-0.50 mm at 28 Hz), above
``tray_friction = 0.6``. So the assumed ``mu`` is, in this order:

1. ``expected_mu`` of the spec, when it is set (it changes no deck and no run id);
2. measured: the median ``mu_eff`` of the campaign's runs that have one (``results/runs.csv``, rows
   with a finite ``mu_eff``, i.e. flags ok, not_linear, compacting) at this run's driving point
   (every parameter but the seed), else at the nearest measured point in ``Gamma``;
3. :data:`DEFAULT_EXPECTED_MU` = 0.70, the DEM's mu_eff with the default contacts (demo: 0.64,
   0.68, 0.75 at Gamma = 0.95, 1.23, 1.58; 24 seed replicates at Gamma = 1.23: 0.68 +/- 0.02); for the
   tribometer scene :data:`DEFAULT_TRIBOMETER_MU` = 0.57, the drift's mu with the default contacts.

Measured runs count only for runs of their own scene (a tribometer's mu is not a droplet's mu_eff).

:class:`ExpectedFriction` carries the value and a sentence saying which of these it is; every
message that uses it quotes that sentence.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from typing import Any

from campaign.errors import CampaignError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import PARAMETERS
from campaign.record import RunParameters, RunRecord

#: The friction assumed when the spec sets none and no run of the campaign measured one.
DEFAULT_EXPECTED_MU = 0.70
#: The same for the tribometer scene: mu from the drift at a = 0.39 mm, f = 28 Hz, 0.55-0.61 over heights of 3-6 d
#: and tilts of 0.03-0.10 (notes/tribometer.md; docs/scene.md)
DEFAULT_TRIBOMETER_MU = 0.57
#: The parameters that make a driving point: all that enter the run id, except the seed.
_POINT_KEYS = tuple(p.si_name for p in PARAMETERS if p.in_run_id and p.key != "seed")


@dataclass(frozen=True)
class ExpectedFriction:
    """An assumed basal friction ``mu`` (dimensionless) and, in words, where it comes from."""

    mu: float
    source: str

    def describe(self) -> str:
        """``mu = 0.684 (median of 10 measured runs at this point, results/runs.csv)``."""
        return f"mu = {self.mu:.3g} ({self.source})"


@dataclass(frozen=True)
class _Measured:
    mu: float
    gamma: float
    point: tuple[Any, ...]
    si: RunParameters


def _point(si: RunParameters) -> tuple[Any, ...]:
    si_block = si.as_si()
    return tuple(si_block[k] for k in _POINT_KEYS)


def measured_runs(layout: CampaignLayout | None) -> list[_Measured]:
    """The runs of results/runs.csv with a finite mu_eff (and a readable run.json); none without a table."""
    if layout is None or not layout.results_table.is_file():
        return []
    try:
        with layout.results_table.open(encoding="utf-8", newline="") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, csv.Error, UnicodeDecodeError):
        return []
    out = []
    for row in rows:
        try:
            mu, gamma = float(row.get("mu_eff") or "nan"), float(row.get("gamma") or "nan")
        except ValueError:
            continue
        if not (math.isfinite(mu) and math.isfinite(gamma)):
            continue
        try:
            si = RunRecord.read(layout.run(row["run_id"])).parameters
        except (CampaignError, KeyError, OSError, ValueError):
            continue
        out.append(_Measured(mu, gamma, _point(si), si))
    return out


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    middle = len(ordered) // 2
    return ordered[middle] if len(ordered) % 2 else 0.5 * (ordered[middle - 1] + ordered[middle])


def _runs(n: int) -> str:
    return f"{n} measured run{'s' if n != 1 else ''}"


def expected_friction(si: RunParameters, gamma: float, measured: list[_Measured]) -> ExpectedFriction:
    """The friction to assume for one run (``si``: its parameters in SI; ``gamma``: its Gamma).

    See the module docstring for the order; ``measured`` is :func:`measured_runs` of the campaign.
    """
    if si.expected_mu is not None:
        return ExpectedFriction(float(si.expected_mu), "expected_mu in the spec")
    measured = [m for m in measured if m.si.scene == si.scene]
    if measured:
        here = [m.mu for m in measured if m.point == _point(si)]
        if here:
            return ExpectedFriction(_median(here), f"median of {_runs(len(here))} at this point, results/runs.csv")
        nearest = min(measured, key=lambda m: abs(math.log(m.gamma / gamma)) if gamma > 0 else 0.0)
        there = [m.mu for m in measured if m.point == nearest.point]
        layer = (f"H = {nearest.si.layer_height_m / nearest.si.grain_diameter_m:g} d" if si.scene == "tribometer"
                 else f"S = {nearest.si.section_m2 * 1e6:g} mm2")
        where = (f"Gamma = {nearest.gamma:.3g}, a = {nearest.si.amplitude_m * 1e3:g} mm, "
                 f"f = {nearest.si.frequency_hz:g} Hz, {layer}")
        return ExpectedFriction(_median(there), f"median of {_runs(len(there))} at the nearest measured point, "
                                                f"{where}, results/runs.csv")
    if si.scene == "tribometer":
        return ExpectedFriction(DEFAULT_TRIBOMETER_MU, "the tribometer's default; no tribometer run of this "
                                                       "campaign has a mu yet")
    return ExpectedFriction(DEFAULT_EXPECTED_MU, "the default; no run of this campaign has a mu_eff yet")
