"""The fidelity knobs a ladder may turn, and which value of each is the most faithful.

Three kinds:

* **DEM knobs** are spec keys (:mod:`campaign.planning.parameters`). Each value is a rung of its own runs,
  planned as a ``[ladder]`` table of the spec (:mod:`campaign.planning.spec`), so their run ids name the rung.
* **Analysis knobs** are options of ``postprocess``: they re-analyse the base rung's runs, start no DEM
  run and never enter a run id; their results go to ``results/variants/<options>/``.
* **The model knob** ``model`` has two rungs: ``continuum`` (the PDE of Eq. (5), milliseconds, but it
  needs the friction it would measure: it is given one) and ``dem`` (the base rung). It is always there.

``mu_error`` of a rung is measured against the most faithful rung of its knob (:attr:`Knob.faithful`):
the stiffest grains, the shortest timestep, the widest slice, the most sizes and frames, the longest
shaking and settling, the lab frame (the experiment moves the tray), the tribometer's longest box and smallest
tilt, the 4-sphere clump; the finest bins, the strictest
transient cut, the whole fit window; the DEM over the continuum model.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from campaign.errors import SpecError
from campaign.planning.parameters import BY_KEY
from campaign.planning.spec import check_value

DEM, ANALYSIS, MODEL = "dem", "analysis", "model"
MODEL_KNOB = "model"
CONTINUUM, DEM_MODEL = "continuum", "dem"


HIGH, LOW = "high", "low"


@dataclass(frozen=True)
class Knob:
    """A knob of the ladder: its kind, which way fidelity grows (``HIGH``, ``LOW``, or a preferred value), why."""

    name: str
    kind: str
    faithful: Any
    why: str
    unit: str = ""

    def fidelity_order(self, values: Sequence[Any]) -> list[Any]:
        """``values`` from the most faithful to the least."""
        values = list(dict.fromkeys(values))
        if self.faithful == HIGH:
            return sorted(values, reverse=True)
        if self.faithful == LOW:
            return sorted(values)
        return sorted(values, key=lambda v: v != self.faithful)

    def most_faithful(self, values: Sequence[Any]) -> Any:
        """The most faithful of ``values`` (the reference of every rung's error)."""
        return self.fidelity_order(values)[0]


KNOBS: dict[str, Knob] = {k.name: k for k in (
    Knob("youngs_modulus_pa", DEM, HIGH, "stiffer grains are nearer quartz (about 1e11 Pa)", "Pa"),
    Knob("timestep_rayleigh_fraction", DEM, LOW, "a shorter timestep resolves the contacts better", "t_R"),
    Knob("slice_width_d", DEM, HIGH, "a wider slice is nearer the experiment's 150 mm (500 d) cell", "d"),
    Knob("size_bins", DEM, HIGH, "more sizes are nearer the continuous size distribution"),
    Knob("frames_per_period", DEM, HIGH, "more frames sample the spreading more finely"),
    Knob("shake_s", DEM, HIGH, "longer shaking fits the W^3 law over more of it", "s"),
    Knob("settle_s", DEM, HIGH, "longer settling leaves a bed nearer rest", "s"),
    Knob("frame", DEM, "lab", "the experiment moves the tray (lab frame)"),
    Knob("tribometer_length_d", DEM, HIGH, "a longer periodic box holds more of the layer's structure", "d"),
    Knob("tribometer_settle_periods", DEM, HIGH, "longer settling leaves the poured layer nearer rest", "periods"),
    Knob("tribometer_shake_periods", DEM, HIGH, "longer shaking averages the drift over more periods", "periods"),
    Knob("tilt", DEM, LOW, "a smaller tilt keeps the drift nearer the linear response the inversion assumes"),
    Knob("grain_shape", DEM, "clump4", "more spheres per clump come nearer an angular grain"),
    Knob("bin_width_d", ANALYSIS, LOW, "finer bins resolve the profile better", "d"),
    Knob("transient_tolerance", ANALYSIS, LOW, "a stricter cut leaves the transient out more surely"),
    Knob("fit_window", ANALYSIS, HIGH, "the whole window after the transient uses every frame"),
    Knob(MODEL_KNOB, MODEL, DEM_MODEL, "the DEM measures the friction; the continuum model assumes it"),
)}

#: Allowed values of the analysis knobs: (low, high, low_open) and what they mean.
ANALYSIS_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "bin_width_d": (1.0, 20.0, False, "bin width of h(x) in grain diameters"),
    "transient_tolerance": (0.0, 0.5, True, "largest deviation of the profile from the parabola at the fit's start"),
    "fit_window": (0.0, 1.0, True, "share of the frames after the transient that the W^3 line is fitted to, "
                                   "from the transient on"),
}


def knob_names_text() -> str:
    return ", ".join(name for name in KNOBS if name != MODEL_KNOB)


def parse_knob(text: str) -> tuple[str, list[Any]]:
    """``NAME=v1,v2,...`` (``--knob``) into the knob's name and its values, each checked against its range.

    Raises :class:`SpecError` naming the option, the value and the allowed range.
    """
    name, sep, values_text = text.partition("=")
    name = name.strip()
    if not sep or not values_text.strip():
        raise SpecError(f"--knob {text!r} must be NAME=v1,v2,... (e.g. --knob youngs_modulus_pa=2e6,2e7); "
                        f"knobs: {knob_names_text()}")
    if name == MODEL_KNOB:
        raise SpecError(f"--knob {name}: the continuum model is always a rung of the ladder (knob {MODEL_KNOB}); "
                        f"give --mu for the friction it assumes")
    knob = KNOBS.get(name)
    if knob is None:
        hint = f"; {name} is a spec key but not a fidelity knob (its value is physics, not resolution)" \
            if name in BY_KEY else ""
        raise SpecError(f"--knob {name}: not a knob of the ladder{hint}; knobs: {knob_names_text()}")
    words = [w.strip() for w in values_text.split(",")]
    if any(not w for w in words):
        raise SpecError(f"--knob {text!r} has an empty value; give NAME=v1,v2,... without empty entries")
    values = [_value(knob, w) for w in words]
    if len(set(values)) != len(values):
        raise SpecError(f"--knob {name} lists a value twice ({values_text}); each value is a rung, list it once")
    return name, values


def _value(knob: Knob, word: str) -> Any:
    if knob.kind == DEM:
        param = BY_KEY[knob.name]
        if param.kind is str:
            value: Any = word
        else:
            try:
                value = float(word)
            except ValueError:
                raise SpecError(f"--knob {knob.name}={word}: {word!r} is not a number; allowed "
                                f"{param.range_text()}") from None
        # the study range is checked by the spec's [ladder] table (beyond_limits); here only the kind
        checked = check_value(param, value, f"--knob {knob.name}", beyond_limits=True)
        return checked
    try:
        value = float(word)
    except ValueError:
        raise SpecError(f"--knob {knob.name}={word}: {word!r} is not a number") from None
    low, high, low_open, meaning = ANALYSIS_RANGES[knob.name]
    below = value <= low if low_open else value < low
    if below or value > high or value != value:
        raise SpecError(f"--knob {knob.name}={word} is out of range: allowed {low:g} {'<' if low_open else '<='} "
                        f"{knob.name} <= {high:g} ({meaning})")
    return value
