"""The floor's force on the layer, per run: does the paper's analogy hold at the base?

The paper infers mu from the spreading (Eq. (8)) because the friction at the base of the layer cannot be
measured in the experiment. The DEM records it: every deck writes ``basal.txt`` (:data:`campaign.layout.BASAL`,
docs/run-json.md), about 32 samples per period, each the average over every 10th step of its interval of the
floor's summed force on the grains ``F_x, F_z``, the layer's mean velocity along x relative to the tray ``V``
and the layer's mass ``M``. Per run, over the fitted window of the spreading law, widened back to hold at least
:data:`MIN_WINDOW_PERIODS` periods but never reaching into the first :data:`RELEASE_PERIODS` after the release
(:func:`basal_window_start_s`), :func:`analyse_basal` gives:

- ``basal_friction``: the work-weighted ratio ``-sum(F_x V) / sum(F_z |V|)``. For a Coulomb base it is exactly
  the friction coefficient (friction's power over the normal force times the sliding speed). Its error
  ``basal_friction_stderr`` is the scatter of the per-period values over the root of their number.
- ``basal_ratio_sliding``: ``sum |F_x| / sum F_z`` over the samples where the layer slides.
- ``sliding_fraction``: the fraction of the time the layer slides, ``|V| > 0.05 a omega`` (``V`` interpolated
  linearly between samples). ``V`` is the
  slider's ``v``: the layer's momentum balance ``M dV/dt = F_x + M a omega^2 cos(omega t)`` (plus ``s M g`` under
  the tribometer's tilt ``s``) is the slider's equation of motion with ``F_x`` in place of Coulomb's force. (The
  contact slip of the grains touching the
  floor is not: the base rolls, and its slip is near zero most of the period; notes/issue11-findings.md.)
- ``slider_sliding_fraction``: the slider's at ``Gamma/mu_eff``, by the same threshold
  (:func:`physics.slider.sliding_fraction`).
- ``basal_fz_over_weight`` (mean ``F_z/(M g)``, 1 for a whole series) and ``basal_balance_rms`` (the rms
  residual of the momentum balance between neighbouring samples over the rms of ``F_x``: 2% on a smoke run,
  where ``F_x`` is the whole horizontal force, as much as 32 averaged samples a period resolve): the checks that the series means what it says. In the lab frame the floor and the end walls are one
  wall fix, so ``F_x`` holds the end walls too (zero unless the layer reaches them).

``basal_flag`` says plainly whether the basal friction and mu_eff agree: ``disagrees`` when they differ by more
than three times the larger of mu_eff's error and the seed scatter of mu_eff (:data:`MU_SEED_SCATTER`): the mu of
the spreading is then not the floor's, the closure from the floor's friction to the spreading fails. Whether the
layer moves as the paper's slider is the other question: at the floor's own friction mu_b, the reason gives the
slider's sliding fraction at ``Gamma/mu_b`` beside the layer's (and the report compares them,
:mod:`postprocess.comparison`). Other
flags: ``no_series`` (a run planned before the force was recorded), ``read_error``, ``too_short``,
``unbalanced`` (the series does not close the momentum balance: something else pushes the layer) and
``no_mu_eff``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from campaign.errors import ReadError
from campaign.layout import RunPaths
from campaign.record import RunParameters
from physics.errors import DomainError
from physics.slider import sliding_fraction
from physics.theory import gamma

G = 9.81  # m/s^2, as in the decks
#: The layer slides when its velocity relative to the tray exceeds this fraction of a omega (the fractions
#: change little between 0.02 and 0.1: notes/issue11-findings.md section 3).
SLIDING_THRESHOLD = 0.05
#: The basal window holds at least this many periods, and leaves out this many after the release (its slump).
MIN_WINDOW_PERIODS = 4
RELEASE_PERIODS = 2
#: Seed-to-seed scatter of mu_eff at one driving point of the demo scene (0.02-0.03: issue11-findings.md).
MU_SEED_SCATTER = 0.03
#: The series checks: |mean F_z/(M g) - 1| and the momentum balance's rms residual over rms F_x above these
#: say that something other than the floor pushes the layer. Measured on whole series: 2e-3 and 2% (smoke runs);
#: a Coulomb block sampled so gives 2-4% (its force jumps at each reversal, within a sample).
WEIGHT_TOLERANCE = 0.02
BALANCE_TOLERANCE = 0.1
#: The columns of fix ave/time in the decks (templates/decks/base.liggghts.j2, block basal).
SERIES_COLUMNS = ("TimeStep", "v_basal_fx", "v_basal_fz", "v_layer_vx", "v_layer_mass")
#: The runs.csv columns of this module, in order.
BASAL_COLUMNS = ("basal_friction", "basal_friction_stderr", "basal_ratio_sliding", "sliding_fraction",
                 "slider_sliding_fraction", "basal_fz_over_weight", "basal_balance_rms", "basal_flag",
                 "basal_reason")

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BasalSeries:
    """One run's ``basal.txt``: per sample the time step it ends on, the floor's force (N), the layer's velocity
    relative to the tray (m/s) and its mass (kg)."""

    step: NDArray[np.int64]
    fx_n: FloatArray
    fz_n: FloatArray
    layer_vx_m_s: FloatArray
    mass_kg: FloatArray


def read_basal_series(path: Path) -> BasalSeries:
    """Read a ``fix ave/time`` file of the decks' basal block.

    A last line cut short (a run killed while writing) is left out; anything else that is not the columns of
    :data:`SERIES_COLUMNS` raises :class:`~campaign.errors.ReadError` naming the file and the line.
    """
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ReadError(f"{path}: cannot be read ({exc}); run the run again (campaign run DIR --rerun RUN_ID)") from exc
    header = [line[1:].split() for line in lines if line.startswith("#")]
    if not header or tuple(header[-1]) != SERIES_COLUMNS:
        raise ReadError(f"{path}: the header {' '.join(header[-1]) if header else '(none)'!r} is not "
                        f"{' '.join(SERIES_COLUMNS)!r}: not the basal series of a campaign deck")
    rows: list[list[float]] = []
    data = [(number, line) for number, line in enumerate(lines, start=1) if line.strip() and not line.startswith("#")]
    for position, (number, line) in enumerate(data):
        words = line.split()
        try:
            values = [float(w) for w in words]
        except ValueError:
            values = []
        if len(values) != len(SERIES_COLUMNS) or not all(math.isfinite(v) for v in values):
            if position == len(data) - 1 and len(values) < len(SERIES_COLUMNS):
                break  # the last line, cut short
            raise ReadError(f"{path} line {number}: {line[:80]!r} is not {len(SERIES_COLUMNS)} finite numbers; the "
                            f"file is damaged: run the run again (campaign run DIR --rerun RUN_ID)")
        rows.append(values)
    table = np.array(rows, dtype=float).reshape(-1, len(SERIES_COLUMNS))
    return BasalSeries(table[:, 0].astype(np.int64), table[:, 1], table[:, 2], table[:, 3], table[:, 4])


@dataclass(frozen=True)
class BasalResult:
    """What :func:`analyse_basal` measures (dimensionless; see the module docstring)."""

    friction: float
    friction_stderr: float
    ratio_sliding: float
    sliding_fraction: float
    fz_over_weight: float
    balance_rms: float
    n_periods: int


def sample_times_s(step: ArrayLike, start_step: int, every_steps: int, sample_steps: int,
                   timestep_s: float) -> FloatArray:
    """Mid-time (s since shaking began) of the steps each sample averages: ``step - sample_steps + every_steps``
    to ``step``, ``every_steps`` apart."""
    first = np.asarray(step, dtype=float) - sample_steps + every_steps
    return ((first + np.asarray(step, dtype=float)) / 2.0 - start_step) * timestep_s


def sampled_cos(step: ArrayLike, start_step: int, every_steps: int, sample_steps: int, omega_dt: float) -> FloatArray:
    """The mean of ``cos(omega t)`` over the steps each sample averages (t from ``start_step``, ``omega_dt`` =
    omega times the time step): the pseudo-force's average, exactly as the sample took it."""
    offsets = np.arange(every_steps - sample_steps, 1, every_steps, dtype=float)
    k = np.asarray(step, dtype=float)[:, None] + offsets[None, :] - start_step
    return np.cos(omega_dt * k).mean(axis=1)


def analyse_basal(t_s: ArrayLike, fx_n: ArrayLike, fz_n: ArrayLike, layer_vx_m_s: ArrayLike, mass_kg: float,
                  amplitude_m: float, frequency_hz: float, window_start_s: float,
                  pseudo_cos: ArrayLike | None = None, g: float = G, tilt: float = 0.0) -> BasalResult:
    """The basal friction, sliding fraction and the series checks of one run (module docstring).

    Parameters
    ----------
    t_s, fx_n, fz_n, layer_vx_m_s : array_like
        Per sample: mid-time (s since shaking began), the floor's force on the layer along x and z (N), the
        layer's mean velocity along x relative to the tray (m/s); samples equally spaced in time.
    mass_kg : float
        The layer's mass (kg).
    amplitude_m, frequency_hz : float
        The tray's driving a (m) and f (Hz).
    window_start_s : float
        The friction, ratio and fraction are measured on the samples from here on (s); the checks on all.
    pseudo_cos : array_like, optional
        Per sample, the mean of ``cos(omega t)`` over the steps it averages (:func:`sampled_cos`); by default
        ``cos(omega t_s)``.
    g : float
        Gravity (m/s^2).
    tilt : float
        A body force ``tilt M g`` along x besides the pseudo-force (the tribometer's; 0 for the droplet).
    """
    t, fx, fz, v = (np.asarray(x, dtype=float) for x in (t_s, fx_n, fz_n, layer_vx_m_s))
    if not (t.shape == fx.shape == fz.shape == v.shape and t.ndim == 1):
        raise DomainError("t_s, fx_n, fz_n and layer_vx_m_s must be 1-d arrays of one length")
    omega = 2.0 * math.pi * frequency_hz
    period = 1.0 / frequency_hz
    weight = mass_kg * g
    cosine = np.cos(omega * t) if pseudo_cos is None else np.asarray(pseudo_cos, dtype=float)
    fz_over_weight = float(fz.mean() / weight) if t.size else math.nan
    balance = math.nan
    if t.size >= 3:
        # M (V[k+1] - V[k-1]) is the impulse over [t[k] - h, t[k] + h] averaged over the sample's steps: exactly
        # 2 M a w sin(w h) mean(cos) for the pseudo-force, and about 2 h (F[k-1] + 2 F[k] + F[k+1]) / 4 for F_x
        h = float(np.median(np.diff(t)))
        impulse = mass_kg * (v[2:] - v[:-2]) / (2.0 * h)
        pseudo = mass_kg * amplitude_m * omega * math.sin(omega * h) / h * cosine[1:-1] + tilt * mass_kg * g
        floor = (fx[:-2] + 2.0 * fx[1:-1] + fx[2:]) / 4.0
        balance = float(np.sqrt(np.mean((impulse - pseudo - floor) ** 2) / np.mean(fx[1:-1] ** 2)))
    inside = t >= window_start_s
    # whole periods of the window, counted back from its last sample
    n_periods = int(math.floor((t[inside].max() - window_start_s) / period + 1e-9)) if inside.any() else 0
    if n_periods < 1:
        return BasalResult(math.nan, math.nan, math.nan, math.nan, fz_over_weight, balance, 0)
    window = inside & (t > t[inside].max() - n_periods * period)
    tw, fxw, fzw, vw = t[window], fx[window], fz[window], v[window]
    sliding = np.abs(vw) > SLIDING_THRESHOLD * amplitude_m * omega
    friction = float(-(fxw * vw).sum() / (fzw * np.abs(vw)).sum())
    blocks = np.floor((tw - tw.min()) / period + 1e-9).astype(int)
    per_period = np.array([-(fxw[b] * vw[b]).sum() / (fzw[b] * np.abs(vw[b])).sum()
                           for b in (blocks == k for k in range(n_periods)) if b.any()])
    stderr = float(per_period.std(ddof=1) / math.sqrt(per_period.size)) if per_period.size > 1 else math.nan
    ratio = float(np.abs(fxw[sliding]).sum() / fzw[sliding].sum()) if sliding.any() else math.nan
    fraction = time_above(tw, vw, SLIDING_THRESHOLD * amplitude_m * omega)
    return BasalResult(friction, stderr, ratio, fraction, fz_over_weight, balance, n_periods)


def time_above(t: FloatArray, v: FloatArray, threshold: float) -> float:
    """The fraction of the time from ``t[0]`` to ``t[-1]`` where ``|v| > threshold``, ``v`` interpolated linearly
    between samples (so that 32 samples a period resolve the moments around a reversal)."""
    if t.size < 2:
        return math.nan
    v0, v1, span = v[:-1], v[1:], np.diff(t)
    change = v1 - v0
    flat = change == 0.0
    safe = np.where(flat, 1.0, change)
    ends = np.sort(np.stack([(-threshold - v0) / safe, (threshold - v0) / safe]), axis=0)
    inside = np.clip(np.minimum(ends[1], 1.0) - np.maximum(ends[0], 0.0), 0.0, 1.0)
    inside = np.where(flat, (np.abs(v0) <= threshold).astype(float), inside)
    return float(1.0 - (inside * span).sum() / span.sum())


def compare_with_mu_eff(result: BasalResult, mu_eff: float, mu_eff_stderr: float, gamma_: float,
                        measured: str = "mu_eff from the spreading") -> dict[str, Any]:
    """The slider's sliding fraction at Gamma/mu_eff, and the flag and reason of the comparison (``measured`` names
    where mu_eff came from: the spreading, or the tribometer's drift)."""
    out: dict[str, Any] = {"slider_sliding_fraction": math.nan}
    numbers = (f"floor's friction {result.friction:.3f} +/- {result.friction_stderr:.3f} (work-weighted), "
               f"|F_x|/F_z {result.ratio_sliding:.3f} while sliding, sliding {result.sliding_fraction:.0%} of the "
               f"period")
    if abs(result.fz_over_weight - 1.0) > WEIGHT_TOLERANCE or not result.balance_rms <= BALANCE_TOLERANCE:
        return out | {"basal_flag": "unbalanced",
                      "basal_reason": f"the force series does not close the layer's momentum balance (mean F_z = "
                                      f"{result.fz_over_weight:.4f} M g, residual {result.balance_rms:.1%} of F_x "
                                      f"rms): something other than the floor pushes the layer (an end wall?); "
                                      f"{numbers}"}
    if not math.isfinite(mu_eff):
        return out | {"basal_flag": "no_mu_eff", "basal_reason": f"no mu_eff to compare with; {numbers}"}
    slider = sliding_fraction(gamma_, mu_eff, SLIDING_THRESHOLD)
    out["slider_sliding_fraction"] = slider
    spread = max(mu_eff_stderr if math.isfinite(mu_eff_stderr) else 0.0, MU_SEED_SCATTER)
    both = math.hypot(spread, result.friction_stderr if math.isfinite(result.friction_stderr) else 0.0)
    at_mu_b = sliding_fraction(gamma_, result.friction, SLIDING_THRESHOLD) if result.friction > 0 else math.nan
    slider_text = (f"the layer slides {result.sliding_fraction:.0%} of the period, the slider at Gamma/mu_b = "
                   f"{gamma_ / result.friction:.2f} {at_mu_b:.0%}, at Gamma/mu_eff = {gamma_ / mu_eff:.2f} {slider:.0%}")
    if abs(result.friction - mu_eff) > 3.0 * both:
        closure = (", the closure from the floor's friction to the spreading fails"
                   if measured == "mu_eff from the spreading" else "")
        return out | {"basal_flag": "disagrees",
                      "basal_reason": f"the floor's friction {result.friction:.3f} +/- {result.friction_stderr:.3f} "
                                      f"is {result.friction / mu_eff:.2f} x mu_eff = {mu_eff:.3f} +/- {spread:.3f} "
                                      f"(more than 3 x their error): {measured} is not the basal friction here"
                                      f"{closure}; {slider_text}"}
    return out | {"basal_flag": "ok",
                  "basal_reason": f"the floor's friction {result.friction:.3f} +/- {result.friction_stderr:.3f} "
                                  f"agrees with mu_eff = {mu_eff:.3f} +/- {spread:.3f}; {slider_text}"}


def basal_window_start_s(fit_start_s: float, last_sample_s: float, period_s: float) -> float:
    """Where the basal window begins (s since shaking began): the spreading fit's start (``fit_start_s``, NaN
    for none), earlier if that leaves fewer than :data:`MIN_WINDOW_PERIODS` periods before ``last_sample_s``,
    never before :data:`RELEASE_PERIODS` periods."""
    start = fit_start_s if math.isfinite(fit_start_s) else RELEASE_PERIODS * period_s
    start = min(start, last_sample_s - MIN_WINDOW_PERIODS * period_s)
    return max(start, RELEASE_PERIODS * period_s)


def _number(value: Any) -> float:
    """A finite or NaN float of a runs.csv cell (None and non-numbers are NaN)."""
    return float(value) if isinstance(value, (int, float, np.number)) and not isinstance(value, bool) else math.nan


def basal_row(paths: RunPaths, si: RunParameters, derived: Mapping[str, Any], row: dict[str, Any],
              measured: str = "mu_eff from the spreading") -> dict[str, Any]:
    """The basal columns of one run's runs.csv row (:data:`BASAL_COLUMNS`), from its ``basal.txt`` and the
    spreading law's ``row`` (``mu_eff``, ``mu_eff_stderr``, ``transient_end_s``)."""
    empty: dict[str, Any] = {c: math.nan for c in BASAL_COLUMNS}
    if not paths.basal.is_file():
        return empty | {"basal_flag": "no_series",
                        "basal_reason": f"no {paths.basal.name}: the run was planned before the floor's force was "
                                        f"recorded; plan and run it again to measure it"}
    try:
        series = read_basal_series(paths.basal)
        start, every, sample = (int(derived[k]) for k in ("shake_start_step", "basal_every_steps",
                                                          "basal_sample_steps"))
    except (ReadError, KeyError, TypeError, ValueError) as exc:
        reason = str(exc) if isinstance(exc, ReadError) else f"run.json has no derived.{exc} for {paths.basal.name}"
        return empty | {"basal_flag": "read_error", "basal_reason": reason}
    a, f, dt = si.amplitude_m, si.frequency_hz, float(derived["timestep_s"])
    mass = float(np.median(series.mass_kg)) if series.mass_kg.size else math.nan
    t = sample_times_s(series.step, start, every, sample, dt)
    window = basal_window_start_s(_number(row.get("transient_end_s")), float(t.max()) if t.size else 0.0, 1.0 / f)
    cosine = sampled_cos(series.step, start, every, sample, 2.0 * math.pi * f * dt)
    result = analyse_basal(t, series.fx_n, series.fz_n, series.layer_vx_m_s, mass, a, f, window, cosine,
                           tilt=si.tilt if si.scene == "tribometer" else 0.0)
    out = empty | {"basal_friction": result.friction, "basal_friction_stderr": result.friction_stderr,
                   "basal_ratio_sliding": result.ratio_sliding, "sliding_fraction": result.sliding_fraction,
                   "basal_fz_over_weight": result.fz_over_weight, "basal_balance_rms": result.balance_rms}
    if result.n_periods < 2:  # a run shorter than 4 periods
        return out | {"basal_flag": "too_short",
                      "basal_reason": f"{result.n_periods} whole period(s) of force samples from t = {window:.3g} s: "
                                      f"too few to measure the basal friction; shake longer"}
    mu_eff, mu_err = (_number(row.get(k)) for k in ("mu_eff", "mu_eff_stderr"))
    return out | compare_with_mu_eff(result, mu_eff, mu_err, float(gamma(a, f)), measured)
