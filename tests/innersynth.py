"""A synthetic inner state with a known answer, for tests/test_inner.py (and its replicate checks).

Rows at 24 phases a period (offset -3.75 degrees, as the decks' rows are), the basal series at 320 phases a period.
The answer, by construction (exact sums over equally spaced phases):

- K_core = 0.5 (K(phi) = 0.5 + 0.1 cos 2 phi under a stress that varies as 1 + 0.2 sin phi);
- K_mid = F0 / moment; the halves' mean mid-plane force over their weight is FORCE_RATIO;
- the halves' spreading velocity is RESPONSE times a Coulomb slider's at MU_B under that force: R = RESPONSE;
- K(z) = DEPTH_K in the first bins; the base moves at 0.5 V with a contact slip 0.06 V, the core's bins at
  DEPTH_SPEED V: the shares of the top's velocity follow;
- the floor's friction mu = C1 V/(a omega) + C2 cos phi with V = LOOP_AMPLITUDE a omega sin phi: branches at
  V = 0.25 a omega of 0.25 C1 +- C2 sqrt(1 - (0.25/LOOP_AMPLITUDE)^2), area pi C2 LOOP_AMPLITUDE.
"""
from __future__ import annotations

import math

import numpy as np

from postprocess.inner import InnerData, coulomb_spreading_velocity

A, F, D, G = 0.39e-3, 28.0, 3.0e-4, 9.81
OMEGA = 2 * math.pi * F
PERIOD = 1.0 / F
A_OMEGA = A * OMEGA
GAMMA = A_OMEGA * OMEGA / G
MASS = 1.0e-5
MU_B = 0.37
FORCE_RATIO = 0.025
RESPONSE = 0.62
MOMENT = 4.0e-4
DEPTH_MASS = np.array([0.3, 0.3, 0.25, 0.15, 0.0])
DEPTH_K = np.array([0.2, 0.65, 0.8, 0.85, 0.0])
DEPTH_SPEED = np.array([0.5, 0.9, 1.0, 1.1, 1.1])
BASE_SPEED, BASE_SLIP = 0.5, 0.06
C1, C2, LOOP_AMPLITUDE = 0.3, 0.1, 0.8
PERIODS = 10


def top_speed() -> float:
    """The core's top half (bins above the mass median) moves at this times V."""
    top = np.cumsum(DEPTH_MASS) / DEPTH_MASS.sum() > 0.5
    top &= DEPTH_MASS > 0
    return float((DEPTH_MASS[top] * DEPTH_SPEED[top]).sum() / DEPTH_MASS[top].sum())


def synthetic(noise: float = 0.0, seed: int = 0) -> InnerData:
    """The synthetic series; ``noise`` adds period-to-period scatter (relative) to K, the stresses and the
    mid-plane force."""
    rng = np.random.default_rng(seed)
    rows = np.arange(1, 24 * PERIODS + 1)
    t = (rows - 0.25) * PERIOD / 24
    phi = OMEGA * t
    period = np.floor(t / PERIOD).astype(int)
    jitter = 1.0 + noise * rng.standard_normal(PERIODS + 1)[period]
    szz = 1e-7 * (1 + 0.2 * np.sin(phi)) * jitter
    k_phase = 0.5 + 0.1 * np.cos(2 * phi) + 0.5 * noise * rng.standard_normal(PERIODS + 1)[period]
    half = MASS / 2
    mid = FORCE_RATIO * half * G * (1.0 + noise * rng.standard_normal(PERIODS + 1)[period])
    spread = RESPONSE * coulomb_spreading_velocity(GAMMA, MU_B, FORCE_RATIO) * A_OMEGA
    layer_v = LOOP_AMPLITUDE * A_OMEGA * np.sin(phi)
    width = 0.02
    base_mass = 0.2 * MASS
    columns = {
        "floor_fx_left": -MU_B * half * G * np.sign(layer_v), "floor_fz_left": np.full(t.shape, half * G),
        "mass_left": np.full(t.shape, half), "momentum_left": half * (layer_v - spread), "cross_fx_left": -mid,
        "floor_fx_right": -MU_B * half * G * np.sign(layer_v), "floor_fz_right": np.full(t.shape, half * G),
        "mass_right": np.full(t.shape, half), "momentum_right": half * (layer_v + spread), "cross_fx_right": mid,
        "core_sxx": k_phase * szz, "core_szz": 0.6 * szz, "core_floor_zfz": 0.4 * szz, "core_mz": szz / G,
        "centre_mz": MOMENT * (width / 8) / G * np.ones(t.shape), "base_mass": np.full(t.shape, base_mass),
        "base_momentum": base_mass * BASE_SPEED * layer_v, "base_slip": base_mass * BASE_SLIP * layer_v,
        "centre_x": np.zeros(t.shape), "width": np.full(t.shape, width)}
    mass = DEPTH_MASS * MASS / 2
    depth_szz = 1e-8 * np.array([3.0, 2.0, 1.2, 0.5, 0.0])
    sums = np.zeros((t.size, DEPTH_MASS.size, 5))
    sums[:, :, 0] = mass
    sums[:, :, 1] = mass * DEPTH_SPEED * layer_v[:, None]
    sums[:, :, 2] = DEPTH_K * depth_szz * jitter[:, None]
    sums[:, :, 3] = 0.7 * depth_szz * jitter[:, None]
    sums[:, :, 4] = 0.3 * depth_szz * jitter[:, None]
    z = (np.arange(DEPTH_MASS.size) + 0.5) * D
    basal_t = (np.arange(1, 320 * PERIODS + 1) - 0.5) * PERIOD / 320
    basal_phi = OMEGA * basal_t
    basal_v = LOOP_AMPLITUDE * A_OMEGA * np.sin(basal_phi)
    friction = C1 * basal_v / A_OMEGA + C2 * np.cos(basal_phi)
    fz = np.full(basal_t.shape, MASS * G)
    return InnerData(t, columns, t.copy(), z, sums, basal_t, -friction * fz, fz, basal_v)
