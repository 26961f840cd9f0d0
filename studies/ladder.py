"""``campaign ladder``: one driving point over a ladder of fidelity settings, seed replicates on every rung.

    campaign ladder SPEC.toml --point A_MM,F_HZ,S_MM2 --knob NAME=v1,v2,... [--knob ...]
                    [--replicates K] [--beyond-limits] [--plan-only] [--mu MU] [--tolerance 0.05] --out DIR

1. **Plan** (:func:`plan_ladder`). The spec's scalars are the base rung; its grid becomes the point
   (``a``, ``f``, ``S``) and ``seed = [0 .. K-1]``; the DEM knobs become the spec's ``[ladder]`` table,
   so that every rung repeats the point's replicates with one key changed, and the ordinary planner
   (``campaign plan``) writes an ordinary campaign folder: ``campaign run``, ``campaign submit``,
   ``campaign status`` and ``postprocess`` work on it as on any other. ``DIR/ladder.json`` records the
   analysis knobs, the continuum model's friction and the tolerance. ``--plan-only`` stops here (for a
   cluster: ``campaign submit DIR``, then ``campaign ladder`` again with the same arguments).
2. **Run** the runs that are not done, on this machine (:func:`campaign.running.pool.run_campaign`).
3. **Analyse** (:func:`studies.ladder_analysis.analyse_ladder`): postprocess every done run, each analysis knob's
   value re-analysing the base rung's runs; the continuum model at the point; one row per rung in
   ``DIR/ladder.csv``, and the chart ``DIR/ladder.png``.

Running the command again on a finished folder plans nothing new, runs nothing and only analyses.
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from campaign import atomic
from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY
from campaign.planning.plan import PlanSummary, plan_spec
from campaign.planning.assumed_friction import DEFAULT_EXPECTED_MU
from campaign.planning.predict import MU_MAX, MU_MIN
from campaign.planning.scene import size_distribution
from campaign.planning.spec import parse_spec, read_toml
from studies.knobs import DEM, KNOBS, parse_knob

#: the error in mu_eff a default may make, relative to the most faithful rung of its knob
DEFAULT_TOLERANCE = 0.05
DEFAULT_REPLICATES = 3
POINT_KEYS = ("amplitude_mm", "frequency_hz", "section_mm2")
#: a tribometer spec's point: its layer height in grain diameters instead of the section
TRIBOMETER_POINT_KEYS = ("amplitude_mm", "frequency_hz", "layer_height_d")


def point_keys(scene: str) -> tuple[str, str, str]:
    """The spec keys of ``--point``'s three numbers in a spec of ``scene``."""
    return TRIBOMETER_POINT_KEYS if scene == "tribometer" else POINT_KEYS


@dataclass(frozen=True)
class LadderRequest:
    """What ``campaign ladder`` was asked: the point, the knobs, replicates, and the analysis settings."""

    point: tuple[float, float, float]
    dem_knobs: dict[str, list[Any]] = field(default_factory=dict)
    analysis_knobs: dict[str, list[float]] = field(default_factory=dict)
    replicates: int = DEFAULT_REPLICATES
    beyond_limits: bool = False
    mu_continuum: float = DEFAULT_EXPECTED_MU
    tolerance: float = DEFAULT_TOLERANCE
    #: the spec's scene: a tribometer's point is (a, f, H), its third number the layer height in d
    scene: str = "droplet"

    def record(self) -> dict[str, Any]:
        """``DIR/ladder.json``."""
        return {"point": dict(zip(point_keys(self.scene), self.point)), "replicates": self.replicates,
                "dem_knobs": self.dem_knobs, "analysis_knobs": self.analysis_knobs,
                "beyond_limits": self.beyond_limits, "mu_continuum": self.mu_continuum, "tolerance": self.tolerance}

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> "LadderRequest":
        point = record["point"]
        scene = "tribometer" if "layer_height_d" in point else "droplet"
        return cls(point=tuple(float(point[k]) for k in point_keys(scene)),  # type: ignore[arg-type]
                   scene=scene,
                   dem_knobs=dict(record.get("dem_knobs", {})), analysis_knobs=dict(record.get("analysis_knobs", {})),
                   replicates=int(record["replicates"]), beyond_limits=bool(record.get("beyond_limits", False)),
                   mu_continuum=float(record.get("mu_continuum", DEFAULT_EXPECTED_MU)),
                   tolerance=float(record.get("tolerance", DEFAULT_TOLERANCE)))


def parse_point(text: str) -> tuple[float, float, float]:
    """``A_MM,F_HZ,S_MM2`` (``--point``) into floats, each checked against its spec range (a tribometer spec's third
    number is its layer height in d, checked against layer_height_d's range when the spec is read)."""
    words = [w.strip() for w in text.split(",")]
    if len(words) != 3:
        raise SpecError(f"--point {text!r} must be three numbers A_MM,F_HZ,S_MM2 (amplitude in mm, frequency in Hz, "
                        f"section in mm2; for a tribometer spec A_MM,F_HZ,H_D, the layer height in d), e.g. --point "
                        f"0.39,28,24")
    values = []
    for key, word in zip(POINT_KEYS, words):
        try:
            value = float(word)
        except ValueError:
            raise SpecError(f"--point {text!r}: {word!r} is not a number ({key})") from None
        from campaign.planning.spec import check_value
        values.append(check_value(BY_KEY[key], value, f"--point {key}"))
    return values[0], values[1], values[2]


def make_request(point: str, knobs: Sequence[str], *, replicates: int = DEFAULT_REPLICATES,
                 beyond_limits: bool = False, mu: float | None = None,
                 tolerance: float = DEFAULT_TOLERANCE) -> LadderRequest:
    """The request of the command-line words; :class:`SpecError` naming the option for bad input."""
    if isinstance(replicates, bool) or not isinstance(replicates, int) or not 1 <= replicates <= 100:
        raise SpecError(f"--replicates {replicates!r} must be a whole number from 1 to 100 (seed replicates per "
                        f"rung; 3 or more give each rung a spread)")
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and 0 < tolerance < 1):
        raise SpecError(f"--tolerance {tolerance!r} must be between 0 and 1 (relative error in mu_eff a default may "
                        f"make), e.g. 0.05")
    mu_continuum = DEFAULT_EXPECTED_MU if mu is None else mu
    if not (math.isfinite(mu_continuum) and MU_MIN <= mu_continuum <= MU_MAX):
        raise SpecError(f"--mu {mu_continuum!r} must be in [{MU_MIN:g}, {MU_MAX:g}] (the friction the continuum "
                        f"model assumes), e.g. --mu {DEFAULT_EXPECTED_MU:g}")
    dem: dict[str, list[Any]] = {}
    analysis: dict[str, list[float]] = {}
    for text in knobs:
        name, values = parse_knob(text)
        if name in dem or name in analysis:
            raise SpecError(f"--knob {name} is given twice; list all its values in one --knob {name}=v1,v2,...")
        (dem if KNOBS[name].kind == DEM else analysis)[name] = values
    return LadderRequest(point=parse_point(point), dem_knobs=dem, analysis_knobs=analysis, replicates=replicates,
                         beyond_limits=beyond_limits, mu_continuum=mu_continuum, tolerance=tolerance)


def ladder_document(spec_doc: dict[str, Any], request: LadderRequest, source: str) -> dict[str, Any]:
    """The spec of the ladder's campaign: ``spec_doc``'s scalars, the point and its replicates as the grid, and
    the DEM knobs as its ``[ladder]`` table. Raises :class:`SpecError` for a grid that is not one point."""
    doc = {k: v for k, v in spec_doc.items() if k not in ("grid", "ladder")}
    grid = spec_doc.get("grid") if isinstance(spec_doc.get("grid"), dict) else {}
    keys = point_keys(str(doc.get("scene", "droplet")))
    for key, values in grid.items():
        if key in keys or key == "seed":
            continue
        many = isinstance(values, list) and len(values) > 1
        if many:
            raise SpecError(f"{source}: grid.{key} has {len(values)} values; a ladder is one driving point: give "
                            f"{key} one value, or vary it as a rung with --knob {key}=...")
        doc[key] = values[0] if isinstance(values, list) else values
    for key in (*keys, "seed"):
        doc.pop(key, None)
    doc["grid"] = {**dict(zip(keys, ([v] for v in request.point))), "seed": list(range(request.replicates))}
    if request.dem_knobs:
        ladder: dict[str, Any] = {k: list(v) for k, v in request.dem_knobs.items()}
        if request.beyond_limits:
            studied = [k for k in request.dem_knobs if BY_KEY[k].has_study_range
                       and any(BY_KEY[k].beyond_production(v) for v in request.dem_knobs[k])]
            if studied:
                ladder["beyond_limits"] = studied
        doc["ladder"] = ladder
    return doc


def plan_ladder(spec_path: Path, request: LadderRequest, out_dir: Path) -> PlanSummary:
    """Plan the ladder into ``out_dir`` with the ordinary planner, and write ``ladder.json``.

    Everything is checked before anything is written: the spec, the point, every rung's scene.
    """
    spec_path = Path(spec_path)
    doc = ladder_document(read_toml(spec_path, "spec file", "write one with `campaign init`"), request,
                          str(spec_path))
    spec = parse_spec(doc, source=f"{spec_path} (as a ladder)")  # the knobs' study limits, before any file
    check_bin_widths(request, spec.fixed)
    request = replace(request, scene=str(spec.fixed.get("scene", "droplet")))
    summary = plan_spec(spec, out_dir, source=f"{spec_path} (as a ladder)")
    layout = CampaignLayout(out_dir)
    record = json.dumps(request.record(), indent=2) + "\n"  # knobs in the order given
    atomic.write_if_changed(layout.ladder_record, record)
    return summary


def check_bin_widths(request: LadderRequest, fixed: dict[str, Any]) -> None:
    """Refuse a ``bin_width_d`` rung narrower than the base rung's largest grain (the runs it re-analyses), before
    any run: postprocess would refuse it only after every run is done."""
    diameters_m, _ = size_distribution(float(fixed["grain_diameter_um"]) * 1e-6,
                                       float(fixed["grain_diameter_rel_spread"]), int(fixed["size_bins"]))
    largest_d = max(diameters_m) / (float(fixed["grain_diameter_um"]) * 1e-6)
    for value in request.analysis_knobs.get("bin_width_d", []):
        if value < largest_d - 1e-12:
            raise SpecError(f"--knob bin_width_d={value:g} is narrower than the largest grain of the ladder's base "
                            f"rung ({largest_d:.3g} d with size_bins = {fixed['size_bins']} and "
                            f"grain_diameter_rel_spread = {fixed['grain_diameter_rel_spread']:g}): postprocess "
                            f"cannot bin at it; give bin widths of {largest_d:.3g} d or more")


def read_request(layout: CampaignLayout) -> LadderRequest:
    """The request recorded in ``ladder.json`` (a LayoutError-free default when the folder has none: a campaign
    planned with a [ladder] table by hand is a ladder of its DEM knobs at the spec's one point)."""
    try:
        record = json.loads(layout.ladder_record.read_text(encoding="utf-8"))
        return LadderRequest.from_record(record)
    except FileNotFoundError:
        raise SpecError(f"{layout.root} holds no {layout.ladder_record.name}: plan it with `campaign ladder SPEC "
                        f"--point ... --out {layout.root} --plan-only` first") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise SpecError(f"{layout.ladder_record} is damaged ({exc}); plan the ladder again with the same "
                        f"`campaign ladder` command") from exc


__all__ = ["DEFAULT_REPLICATES", "DEFAULT_TOLERANCE", "LadderRequest", "ladder_document", "make_request",
           "parse_point", "plan_ladder", "read_request"]
