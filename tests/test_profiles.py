"""h(x) from grains: packed-equivalent heights, grain volume conserved, core packing fraction."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics.errors import DomainError
from physics.grains import (BIN_WIDTH_DIAMETERS, core_packing_fraction, fraction_below, grain_volumes_m3,
                            height_profile, section_from_grains, volume_moments)
from physics.measures import fit_parabola, parabola_profile, second_moment_width, shape_deviation, width_from_variance

D = 300e-6
R = D / 2
SLICE = 4 * D
PHI = 0.6


def parabola_grains(width_m: float, section_m2: float, centre_m: float = 0.0) -> np.ndarray:
    """Grain centres along x whose packed-equivalent profile is the parabola (inverse CDF, evenly drawn)."""
    n = int(round(section_m2 * SLICE * PHI / grain_volumes_m3(R)))
    u = (np.arange(n) + 0.5) / n  # CDF of 1 - s^2 on [-1, 1]: (3s - s^3 + 2)/4
    s = 2.0 * np.cos((np.arccos(1.0 - 2.0 * u) + 4.0 * math.pi) / 3.0)  # root of s^3 - 3s + 4u - 2 = 0 in [-1, 1]
    return centre_m + s * width_m / 2.0


def test_the_cubic_root_gives_the_parabola_cdf():
    u = np.linspace(0.01, 0.99, 7)
    s = 2.0 * np.cos((np.arccos(1.0 - 2.0 * u) + 4.0 * math.pi) / 3.0)
    assert (3 * s - s**3 + 2) / 4 == pytest.approx(u)


@pytest.mark.parametrize("width_mm, section_mm2, centre_mm", [(20.0, 20.0, 0.0), (40.0, 90.0, 1.3), (12.0, 6.0, -2.0)])
def test_a_parabola_layer_gives_back_w_h_and_s(width_mm, section_mm2, centre_mm):
    width, section, centre = width_mm * 1e-3, section_mm2 * 1e-6, centre_mm * 1e-3
    x = parabola_grains(width, section, centre)
    profile = height_profile(x, R, SLICE, PHI, BIN_WIDTH_DIAMETERS * D)
    grains_section = section_from_grains(np.full(x.size, R), SLICE, PHI)
    assert profile.section_m2 == pytest.approx(grains_section, rel=1e-12)  # volume conserved by the binning
    assert grains_section == pytest.approx(section, rel=0.5 / x.size * 4)  # whole grains
    moment_width, moment_centre = second_moment_width(profile.x_m, profile.h_m)
    # binning adds bin^2/12 (+ r^2/5 of the spheres) to the variance: W within that of the truth
    assert moment_width == pytest.approx(width, rel=0.6 * (2 * D / width) ** 2 + 1e-3)
    assert moment_centre == pytest.approx(centre, abs=0.01 * D)  # bin centres stand for the bins
    cm, variance, fourth = volume_moments(x, R)
    assert cm == pytest.approx(centre, abs=1e-12)
    assert width_from_variance(variance) == pytest.approx(width, rel=(D / width) ** 2 + 1e-3)
    assert abs(shape_deviation(variance, fourth)) < 0.01
    fit = fit_parabola(profile.x_m, profile.h_m)
    assert fit.ok
    assert fit.width_m == pytest.approx(width, rel=0.02)
    assert fit.height_m == pytest.approx(1.5 * section / width, rel=0.02)
    assert fit.centre_m == pytest.approx(centre, abs=0.1 * D)
    assert fit.section_m2 == pytest.approx(section, rel=0.02)
    assert fit.residual_centre < 0.02


def test_bins_share_each_sphere_exactly():
    x = np.array([0.0, D * 0.3, -D * 0.45, 5 * D])
    profile = height_profile(x, R, SLICE, PHI, 2 * D)
    assert profile.section_m2 == pytest.approx(4 * grain_volumes_m3(R) / (SLICE * PHI), rel=1e-12)
    # a sphere centred on a bin edge is split half and half
    one = height_profile(np.array([0.0]), R, SLICE, PHI, 2 * D)
    assert one.h_m.max() == pytest.approx(one.h_m.sum() / 2)


def test_cap_fractions():
    assert fraction_below(0.0, 0.0, 1.0) == pytest.approx(0.5)
    assert fraction_below(-1.0, 0.0, 1.0) == pytest.approx(0.0)
    assert fraction_below(2.0, 0.0, 1.0) == pytest.approx(1.0)
    assert fraction_below(0.5, 0.0, 1.0) == pytest.approx(1 - math.pi * 0.5**2 * (3 - 0.5) / 3 / (4 * math.pi / 3))


def test_core_packing_fraction_of_a_simple_cubic_lattice():
    spacing = D  # touching spheres: pi/6
    ix, iy, iz = np.meshgrid(np.arange(-20, 21), np.arange(4), np.arange(10), indexing="ij")
    x, z = (ix * spacing).ravel(), ((iz + 0.5) * spacing).ravel()
    phi = core_packing_fraction(x, z, np.full(x.size, R), slice_width_m=4 * spacing)
    assert phi == pytest.approx(math.pi / 6, rel=0.02)


def test_core_packing_fraction_is_nan_for_a_monolayer():
    x = np.arange(-20, 21) * D
    assert math.isnan(core_packing_fraction(x, np.full(x.size, R), np.full(x.size, R), SLICE))


def test_bins_narrower_than_a_grain_are_refused():
    with pytest.raises(DomainError, match=r"bin_width_m = 0.0001 is not allowed; it must be at least the largest "
                                        r"grain diameter, 0.0003 m"):
        height_profile(np.zeros(3), R, SLICE, PHI, 1e-4)


def test_a_packing_fraction_out_of_range_is_refused():
    with pytest.raises(DomainError, match=r"packing_fraction = 0.9 is not allowed; it must be in \(0, 0.75\)"):
        section_from_grains([R], SLICE, 0.9)


def test_parabola_profile_holds_the_section():
    x = np.linspace(-0.03, 0.03, 6001)
    h = parabola_profile(x, 0.04, 90e-6)
    assert h.sum() * (x[1] - x[0]) == pytest.approx(90e-6, rel=1e-4)
    assert h.max() == pytest.approx(1.5 * 90e-6 / 0.04, rel=1e-6)
