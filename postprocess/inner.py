"""The layer's inner state, per run: the stress ratio K, the response factor R, slip and shear, the friction loop.

The deck's inner block (docs/run-json.md) writes ``inner.txt`` and ``inner_depth.txt``, 24 rows a period at fixed
tray phases; ``basal.txt`` holds the floor's force. Over the basal window (:func:`postprocess.basal.basal_window_start_s`:
the spreading fit's start, widened back to at least 4 periods, never into the 2 after the release), in whole periods
counted back from the last row, binned by the tray's phase ``phi = omega t`` (t from the release; the pseudo-force is
``+M a omega^2 cos phi``), :func:`analyse_inner` measures (docs/results.md, "The layer's inner state", defines each):

- ``K_core``: the core's (``|x - x_c| < W/4``) ratio of depth-integrated stresses, sum(-S_xx) / sum(-S_zz + z F_z of
  the floor), phase-averaged and per phase bin; ``K(z)`` per depth bin of one grain diameter;
- ``K_mid``: the contact force one half of the layer exerts on the other over the centre's overburden moment
  ``g sum m z / w`` (the centre band, ``w = W/8``), i.e. ``int sigma_xx dz / int sigma_zz dz`` at the centre;
- ``R``: the halves' spreading velocity ``(V_right - V_left)/2`` over that of a Coulomb slider at the floor's friction
  ``mu_b`` under the halves' mean mid-plane force (``R_phase``: under their phase-resolved forces);
- slip and shear: the top of the core's velocity split into the contact slip at the floor, the rolling of the grains
  touching it and the shear through the bulk (projections on the top's phase profile, summing to 1);
- the friction loop: the floor's friction ``-F_x/F_z`` against ``V`` in 32 phase bins, its branches at
  ``V = +-0.25 a omega`` and its area.

Errors are a jackknife over whole periods; those of K_core, K_mid and R add in quadrature the run-to-run scatter
that one run cannot show (:data:`RUN_SCATTER`, measured on seed replicates). Everything is measured in both frames
(velocities relative to the tray).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.errors import ConvergenceError, DomainError
from physics.periodic_slider import PeriodicForce, periodic_mean_velocity

G = 9.81  # m/s^2, as in the decks
#: The friction loop's phase bins, and the speeds (in a omega) where its branches are read.
LOOP_BINS = 32
LOOP_VELOCITY = 0.25
#: K(z) is reported in runs.csv for this many depth bins of one grain diameter from the floor.
REPORTED_DEPTH_BINS = 4
#: A depth bin holding less than this share of the core's mass has no K(z) (NaN).
MIN_DEPTH_MASS_SHARE = 0.02
#: The phases (degrees) of the velocity profiles v_x(z) kept for the report.
PROFILE_PHASES_DEG = (0, 90, 180, 270)
#: The fewest whole periods the window must hold (the jackknife needs two).
MIN_PERIODS = 2
#: The run-to-run scatter that one run's periods cannot show, relative to the value: a run's layer keeps a structure
#: of its own for the whole run, its mid-plane force above all (K_mid and R scatter between seeds, anticorrelated,
#: while their product does not). Measured on the 8 seed replicates of tests/test_replicates.py (smoke scene, 4
#: periods a window: sd between seeds^2 - rms of the jackknife bars^2, docs/inner/replicates.csv) and combined in
#: quadrature with the jackknife over periods (``*_stderr_periods`` in inner.json) into the reported ``*_stderr``.
RUN_SCATTER = {"stress_ratio_core": 0.02, "stress_ratio_mid": 0.09, "response_factor": 0.08}

FloatArray = NDArray[np.float64]
Estimate = Callable[[NDArray[np.bool_]], Any]


@dataclass(frozen=True)
class PeriodWindow:
    """Samples in the window: ``inside``; the window's period of each sample (-1 outside); how many periods."""

    inside: NDArray[np.bool_]
    period: NDArray[np.int64]
    n_periods: int


def period_window(t_s: ArrayLike, start_s: float, period_s: float) -> PeriodWindow:
    """The whole periods from ``start_s`` on, counted back from the last sample (which ends the last period)."""
    t = np.asarray(t_s, dtype=float)
    after = t >= start_s
    if not after.any():
        return PeriodWindow(np.zeros(t.shape, bool), np.full(t.shape, -1, np.int64), 0)
    last = float(t[after].max())
    n = int(math.floor((last - start_s) / period_s + 1e-9))
    begin = last - n * period_s
    inside = after & (t > begin + 1e-12 * period_s)
    period = np.where(inside, np.floor((t - begin) / period_s - 1e-9).astype(np.int64), -1)
    return PeriodWindow(inside, np.clip(period, -1, max(n - 1, 0)), n)


def jackknife(estimate: Estimate, n_periods: int) -> tuple[Any, Any]:
    """``estimate(keep)`` on every period and its jackknife error over periods (``keep``: a boolean per period).

    err^2 = (n - 1)/n sum_k (theta_(k) - mean theta_(.))^2, theta_(k) with period k left out. Works for a number or
    an array; NaN errors with fewer than two periods."""
    full = np.asarray(estimate(np.ones(n_periods, bool)), dtype=float)
    if n_periods < 2:
        return full, np.full(full.shape, math.nan)
    replicas = []
    for k in range(n_periods):
        keep = np.ones(n_periods, bool)
        keep[k] = False
        replicas.append(np.asarray(estimate(keep), dtype=float))
    stack = np.stack(replicas)
    with np.errstate(invalid="ignore"):
        err = np.sqrt((n_periods - 1) / n_periods * ((stack - stack.mean(axis=0)) ** 2).sum(axis=0))
    return (float(full) if full.ndim == 0 else full), (float(err) if err.ndim == 0 else err)


def phase_bins(phase_rad: ArrayLike, n_bins: int) -> NDArray[np.int64]:
    """The bin of each phase: the nearest of ``2 pi k / n_bins``."""
    phase = np.mod(np.asarray(phase_rad, dtype=float), 2.0 * math.pi)
    return np.rint(phase / (2.0 * math.pi) * n_bins).astype(np.int64) % n_bins


@dataclass
class PhaseTable:
    """Sums of per-row quantities per (period, phase bin) of a window: ``sums[name]`` of shape (periods, bins, ...)."""

    counts: FloatArray
    sums: dict[str, FloatArray] = field(default_factory=dict)

    @classmethod
    def build(cls, window: PeriodWindow, bins: NDArray[np.int64], n_bins: int,
              quantities: dict[str, FloatArray]) -> "PhaseTable":
        rows = window.inside
        index = (window.period[rows], bins[rows])
        counts = np.zeros((window.n_periods, n_bins))
        np.add.at(counts, index, 1.0)
        table = cls(counts)
        for name, values in quantities.items():
            values = np.asarray(values, dtype=float)
            out = np.zeros((window.n_periods, n_bins) + values.shape[1:])
            np.add.at(out, index, values[rows])
            table.sums[name] = out
        return table

    def total(self, name: str, keep: NDArray[np.bool_]) -> FloatArray:
        """The sum over the kept periods and every bin."""
        return self.sums[name][keep].sum(axis=(0, 1))

    def by_bin(self, name: str, keep: NDArray[np.bool_]) -> FloatArray:
        """The sum over the kept periods, per bin."""
        return self.sums[name][keep].sum(axis=0)

    def mean(self, name: str, keep: NDArray[np.bool_]) -> FloatArray:
        return self.total(name, keep) / self.counts[keep].sum()

    def bin_mean(self, name: str, keep: NDArray[np.bool_]) -> FloatArray:
        counts = self.counts[keep].sum(axis=0)
        values = self.by_bin(name, keep)
        return values / counts.reshape(counts.shape + (1,) * (values.ndim - 1))


def _ratio(top: FloatArray, bottom: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(bottom != 0.0, top / np.where(bottom != 0.0, bottom, 1.0), np.nan)


def coulomb_spreading_velocity(gamma_: float, mu: float, force_ratio: float) -> float:
    """(v(F/N) - v(-F/N)) / 2 of the constant-force Coulomb slider, in a omega: the halves' spreading velocity a
    Coulomb base at ``mu`` gives under a mid-plane force ``force_ratio``. It is the slider of
    :func:`physics.slider.mean_sliding_velocity` (they agree to 1e-7, tests/test_periodic_slider.py), integrated by
    :func:`physics.periodic_slider.periodic_mean_velocity`, whose steady state is found for every force (the
    secant search of the former stalls for some: Gamma 1.2305, mu 0.37038, F/N -0.024433)."""
    if not (math.isfinite(force_ratio) and math.isfinite(mu) and abs(force_ratio) < mu < gamma_):
        return math.nan
    try:
        return 0.5 * (periodic_mean_velocity(gamma_, mu, force_ratio) - periodic_mean_velocity(gamma_, mu, -force_ratio))
    except (ConvergenceError, DomainError):
        return math.nan


def phase_spreading_velocity(gamma_: float, mu: float, right_force: FloatArray, right_normal: FloatArray,
                             left_force: FloatArray, left_normal: FloatArray, offset_rad: float = 0.0) -> float:
    """(v_right - v_left)/2 of two Coulomb sliders at ``mu`` under the halves' phase-resolved mid-plane and normal
    forces over their weights (equally spaced phase bins from ``offset_rad``), in a omega."""
    try:
        right = periodic_mean_velocity(gamma_, mu, PeriodicForce(right_force, offset=offset_rad),
                                       PeriodicForce(right_normal, offset=offset_rad))
        left = periodic_mean_velocity(gamma_, mu, PeriodicForce(left_force, offset=offset_rad),
                                      PeriodicForce(left_normal, offset=offset_rad))
    except (ConvergenceError, DomainError):
        return math.nan
    return 0.5 * (right - left)


def loop_branches(velocity: FloatArray, friction: FloatArray, at: float = LOOP_VELOCITY) -> tuple[float, float]:
    """The friction on the accelerating and the decelerating branch of a closed loop, at ``|V| = at`` (V in a omega,
    bins in time order, cyclic), averaged over the two signs of V with the sign of the friction turned (an
    accelerating branch: |V| rises through ``at``). NaN for a branch the loop does not reach."""
    v, mu = np.asarray(velocity, float), np.asarray(friction, float)
    found: dict[bool, list[float]] = {True: [], False: []}
    for sign in (1.0, -1.0):
        target = sign * at
        for k in range(v.size):
            v0, v1 = v[k], v[(k + 1) % v.size]
            if v0 == v1 or (v0 - target) * (v1 - target) > 0:
                continue
            w = (target - v0) / (v1 - v0)
            value = mu[k] + w * (mu[(k + 1) % v.size] - mu[k])
            found[bool(abs(v1) > abs(v0))].append(sign * value)
    return tuple(float(np.mean(found[b])) if found[b] else math.nan for b in (True, False))  # type: ignore[return-value]


def loop_area(velocity: FloatArray, friction: FloatArray) -> float:
    """The area of the loop ``closed integral mu dV`` (V in a omega, bins in time order, cyclic, trapezoids): 0 for a
    friction that is a single-valued function of V (Coulomb), positive when it is higher while |V| rises."""
    v, mu = np.asarray(velocity, float), np.asarray(friction, float)
    return float(np.sum(0.5 * (mu + np.roll(mu, -1)) * (np.roll(v, -1) - v)))


def velocity_shares(top: FloatArray, base: FloatArray, slip: FloatArray) -> FloatArray:
    """The top's velocity profile over phase split into contact slip, rolling at the floor and shear through the
    bulk: the projections of ``slip``, ``base - slip`` and ``top - base`` on ``top`` (summing to 1)."""
    top, base, slip = (np.asarray(x, float) for x in (top, base, slip))
    norm = float(np.dot(top, top))
    if not norm > 0:
        return np.full(3, math.nan)
    return np.array([np.dot(slip, top), np.dot(base - slip, top), np.dot(top - base, top)]) / norm


@dataclass(frozen=True)
class InnerData:
    """One run's inner-state series: the rows of inner.txt (mid-times, columns named as
    :data:`postprocess.inner_series.INNER_COLUMNS`), of inner_depth.txt (mid-times, bin centres, bin sums of mass,
    momentum, -S_xx, -S_zz and z F_z), and of basal.txt (mid-times, F_x, F_z, V)."""

    t_s: FloatArray
    rows: dict[str, FloatArray]
    depth_t_s: FloatArray
    depth_z_m: FloatArray
    depth_sums: FloatArray
    basal_t_s: FloatArray
    basal_fx_n: FloatArray
    basal_fz_n: FloatArray
    basal_v_m_s: FloatArray


@dataclass(frozen=True)
class InnerResult:
    """What :func:`analyse_inner` measured: ``values`` (numbers, with ``*_stderr`` errors) and ``profiles`` (per
    phase bin, per depth bin, the loop), for runs.csv, inner.json and the run's figure."""

    n_periods: int
    values: dict[str, float]
    profiles: dict[str, Any]


def _circular_bin_phases(phase: FloatArray, bins: NDArray[np.int64], n_bins: int) -> FloatArray:
    """The mean phase (rad, in [0, 2 pi)) of each bin's samples; the bin's nominal phase where it is empty."""
    out = 2.0 * math.pi * np.arange(n_bins) / n_bins
    for b in range(n_bins):
        chosen = phase[bins == b]
        if chosen.size:
            out[b] = math.atan2(np.sin(chosen).mean(), np.cos(chosen).mean()) % (2.0 * math.pi)
    return out


def _stress_and_response(data: InnerData, a_omega: float, gamma_: float, mu_b: float, window: PeriodWindow,
                         bins: NDArray[np.int64], n_bins: int, offset: float, g: float
                         ) -> tuple[dict[str, float], dict[str, Any]]:
    r = data.rows
    left_m, right_m = r["mass_left"], r["mass_right"]
    quantities = {
        "sxx": r["core_sxx"], "szz": r["core_szz"] + r["core_floor_zfz"], "core_mz": r["core_mz"],
        "mid_force": 0.5 * (r["cross_fx_right"] - r["cross_fx_left"]),
        "moment": g * r["centre_mz"] / (r["width"] / 8.0),
        "spread_v": 0.5 * (r["momentum_right"] / right_m - r["momentum_left"] / left_m) / a_omega,
        "f_left": r["cross_fx_left"] / (left_m * g), "f_right": r["cross_fx_right"] / (right_m * g),
        "n_left": r["floor_fz_left"] / (left_m * g), "n_right": r["floor_fz_right"] / (right_m * g),
        "layer_v": (r["momentum_left"] + r["momentum_right"]) / (left_m + right_m) / a_omega,
        "base_m": r["base_mass"], "base_p": r["base_momentum"] / a_omega, "base_s": r["base_slip"] / a_omega,
        "fz": r["floor_fz_left"] + r["floor_fz_right"], "mass": left_m + right_m,
        "floor_fx_half": 0.5 * (r["floor_fx_left"] - r["floor_fx_right"]),
    }
    table = PhaseTable.build(window, bins, n_bins, quantities)
    n = window.n_periods
    values: dict[str, float] = {}

    def k_core(keep):
        return table.total("sxx", keep) / table.total("szz", keep)

    def k_mid(keep):
        return table.total("mid_force", keep) / table.total("moment", keep)

    def force_ratio(keep):  # the mean mid-plane force over a half's weight, (f_right - f_left)/2
        return 0.5 * (table.mean("f_right", keep) - table.mean("f_left", keep))

    def response(keep):
        return table.mean("spread_v", keep) / coulomb_spreading_velocity(gamma_, mu_b, float(force_ratio(keep)))

    def response_phase(keep):
        slider = phase_spreading_velocity(gamma_, mu_b, table.bin_mean("f_right", keep), table.bin_mean("n_right", keep),
                                          table.bin_mean("f_left", keep), table.bin_mean("n_left", keep), offset)
        return table.mean("spread_v", keep) / slider

    for name, estimate in (("stress_ratio_core", k_core), ("stress_ratio_mid", k_mid), ("response_factor", response),
                           ("response_factor_phase", response_phase)):
        values[name], values[f"{name}_stderr_periods"] = jackknife(estimate, n)
        values[f"{name}_stderr"] = math.hypot(values[f"{name}_stderr_periods"],
                                              RUN_SCATTER.get(name, 0.0) * values[name])
    values["log_product_stderr"] = jackknife(lambda keep: np.log(k_mid(keep) * response(keep)), n)[1]
    every = np.ones(n, bool)
    k_phase, k_phase_err = jackknife(lambda keep: _ratio(table.by_bin("sxx", keep), table.by_bin("szz", keep)), n)
    k_mid_phase = _ratio(table.by_bin("mid_force", every), table.by_bin("moment", every))
    values.update(stress_ratio_phase_min=float(np.nanmin(k_phase)), stress_ratio_phase_max=float(np.nanmax(k_phase)),
                  mid_plane_force_ratio=float(force_ratio(every)), half_spreading_velocity=float(
                      table.mean("spread_v", every)),
                  stress_ratio_floor=float(table.total("floor_fx_half", every) / table.total("moment", every)),
                  check_fz_over_weight=float(table.total("fz", every) / (g * table.total("mass", every))),
                  check_szz_over_overburden=float(table.total("szz", every) / (g * table.total("core_mz", every))),
                  check_mid_force_balance=float(np.max(np.abs(r["cross_fx_left"] + r["cross_fx_right"]))
                                                / max(float(np.max(np.abs(r["cross_fx_left"]))), 1e-300)))
    values["force_phase_factor"] = values["response_factor"] / values["response_factor_phase"]
    profiles = {"stress_ratio_core": k_phase.tolist(), "stress_ratio_core_stderr": k_phase_err.tolist(),
                "stress_ratio_mid": k_mid_phase.tolist(),
                "layer_velocity": table.bin_mean("layer_v", every).tolist(),
                "mid_force_right": table.bin_mean("f_right", every).tolist(),
                "mid_force_left": table.bin_mean("f_left", every).tolist(),
                "base_velocity": _ratio(table.by_bin("base_p", every), table.by_bin("base_m", every)).tolist(),
                "base_slip": _ratio(table.by_bin("base_s", every), table.by_bin("base_m", every)).tolist()}
    return values, {"phase": profiles, "table": table}


def _depth(data: InnerData, a_omega: float, start_s: float, period_s: float, n_bins: int, omega: float,
           grain_diameter_m: float, base: PhaseTable) -> tuple[dict[str, float], dict[str, Any]]:
    """K(z), the velocity profiles at four phases and the slip/rolling/shear shares (inner_depth.txt)."""
    window = period_window(data.depth_t_s, start_s, period_s)
    values: dict[str, float] = {f"stress_ratio_z{j + 1}": math.nan for j in range(REPORTED_DEPTH_BINS)}
    values.update(slip_share_contact=math.nan, slip_share_contact_stderr=math.nan, slip_share_rolling=math.nan,
                  slip_share_shear=math.nan, top_velocity_peak=math.nan)
    if window.n_periods < MIN_PERIODS or data.depth_sums.size == 0:
        return values, {}
    bins = phase_bins(omega * data.depth_t_s, n_bins)
    sums = data.depth_sums
    table = PhaseTable.build(window, bins, n_bins, {"m": sums[:, :, 0], "p": sums[:, :, 1] / a_omega,
                                                    "sxx": sums[:, :, 2], "szz": sums[:, :, 3] + sums[:, :, 4]})
    every = np.ones(window.n_periods, bool)
    mass = table.total("m", every)
    held = mass > MIN_DEPTH_MASS_SHARE * mass.max() if mass.size and mass.max() > 0 else np.zeros(mass.shape, bool)
    k_z, k_z_err = jackknife(lambda keep: _ratio(table.total("sxx", keep), table.total("szz", keep)),
                             window.n_periods)
    k_z = np.where(held, k_z, np.nan)
    for j in range(min(REPORTED_DEPTH_BINS, k_z.size)):
        values[f"stress_ratio_z{j + 1}"] = float(k_z[j])
    cumulative = np.cumsum(mass) / mass.sum() if mass.sum() > 0 else np.zeros(mass.shape)
    top = held & (cumulative > 0.5)

    def top_velocity(keep):
        return _ratio(table.by_bin("p", keep)[:, top].sum(axis=1), table.by_bin("m", keep)[:, top].sum(axis=1))

    def shares(keep):  # the base from inner.txt, whose window holds the same periods (its rows are at the same steps)
        v_base = _ratio(base.by_bin("base_p", keep), base.by_bin("base_m", keep))
        v_slip = _ratio(base.by_bin("base_s", keep), base.by_bin("base_m", keep))
        return velocity_shares(top_velocity(keep), v_base, v_slip)

    if top.any() and base.counts.shape[0] == window.n_periods:
        share, share_err = jackknife(shares, window.n_periods)
        values.update(slip_share_contact=float(share[0]), slip_share_contact_stderr=float(share_err[0]),
                      slip_share_rolling=float(share[1]), slip_share_shear=float(share[2]),
                      top_velocity_peak=float(np.nanmax(np.abs(top_velocity(every)))))
    profile_v = _ratio(table.by_bin("p", every), table.by_bin("m", every))  # (phase bins, depth bins)
    chosen = {deg: int(round(deg / 360.0 * n_bins)) % n_bins for deg in PROFILE_PHASES_DEG}
    profiles = {"z_over_d": (data.depth_z_m[held] / grain_diameter_m).tolist(), "stress_ratio": k_z[held].tolist(),
                "stress_ratio_stderr": np.asarray(k_z_err)[held].tolist(),
                "mass_share": (mass[held] / mass.sum()).tolist(),
                "velocity_at_phase": {str(deg): profile_v[b, held].tolist() for deg, b in chosen.items()},
                "top_velocity": top_velocity(every).tolist()}
    return values, profiles


def _loop(data: InnerData, a_omega: float, start_s: float, period_s: float, omega: float
          ) -> tuple[dict[str, float], dict[str, Any]]:
    """The floor's friction against V (basal.txt) in :data:`LOOP_BINS` phase bins."""
    values = {k: math.nan for k in ("floor_friction_accelerating", "floor_friction_accelerating_stderr",
                                    "floor_friction_decelerating", "floor_friction_decelerating_stderr",
                                    "floor_friction_loop_area", "floor_friction_loop_area_stderr")}
    window = period_window(data.basal_t_s, start_s, period_s)
    if window.n_periods < MIN_PERIODS:
        return values, {}
    phase = np.mod(omega * data.basal_t_s, 2.0 * math.pi)
    bins = np.minimum((phase / (2.0 * math.pi) * LOOP_BINS).astype(np.int64), LOOP_BINS - 1)
    table = PhaseTable.build(window, bins, LOOP_BINS, {"fx": data.basal_fx_n, "fz": data.basal_fz_n,
                                                       "v": data.basal_v_m_s / a_omega})

    def loop(keep):
        return (_ratio(-table.by_bin("fx", keep), table.by_bin("fz", keep)), table.bin_mean("v", keep))

    def numbers(keep):
        mu, v = loop(keep)
        return np.array([*loop_branches(v, mu), loop_area(v, mu)])

    found, err = jackknife(numbers, window.n_periods)
    for k, name in enumerate(("floor_friction_accelerating", "floor_friction_decelerating",
                              "floor_friction_loop_area")):
        values[name], values[f"{name}_stderr"] = float(found[k]), float(err[k])
    mu, v = loop(np.ones(window.n_periods, bool))
    return values, {"friction": mu.tolist(), "velocity": v.tolist(),
                    "phase_deg": (360.0 * (np.arange(LOOP_BINS) + 0.5) / LOOP_BINS).tolist()}


def analyse_inner(data: InnerData, amplitude_m: float, frequency_hz: float, grain_diameter_m: float, mu_b: float,
                  window_start_s: float, n_phase_bins: int, g: float = G) -> InnerResult:
    """The layer's inner state over the window from ``window_start_s`` (module docstring).

    ``mu_b`` is the floor's work-weighted friction of the same window (:mod:`postprocess.basal`); without it (NaN)
    the response factors are NaN. Returns ``n_periods`` = 0 and no values when the window holds fewer than
    :data:`MIN_PERIODS` whole periods.
    """
    omega = 2.0 * math.pi * frequency_hz
    period = 1.0 / frequency_hz
    a_omega = amplitude_m * omega
    gamma_ = a_omega * omega / g
    window = period_window(data.t_s, window_start_s, period)
    if window.n_periods < MIN_PERIODS:
        return InnerResult(window.n_periods, {}, {})
    phase = np.mod(omega * data.t_s, 2.0 * math.pi)
    bins = phase_bins(phase, n_phase_bins)
    bin_phase = _circular_bin_phases(phase[window.inside], bins[window.inside], n_phase_bins)
    offset = float(np.angle(np.exp(1j * (bin_phase - 2.0 * math.pi * np.arange(n_phase_bins) / n_phase_bins)).mean()))
    mu = float(mu_b) if isinstance(mu_b, (int, float)) and math.isfinite(mu_b) else math.nan
    values, found = _stress_and_response(data, a_omega, gamma_, mu, window, bins, n_phase_bins, offset, g)
    depth_values, depth = _depth(data, a_omega, window_start_s, period, n_phase_bins, omega, grain_diameter_m,
                                 found["table"])
    loop_values, loop = _loop(data, a_omega, window_start_s, period, omega)
    values.update(depth_values)
    values.update(loop_values)
    profiles = {"phase_deg": np.degrees(bin_phase).tolist(), **found["phase"], "depth": depth, "loop": loop,
                "floor_friction": mu}
    return InnerResult(window.n_periods, values, profiles)
