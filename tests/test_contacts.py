"""Grain overlaps (physics.contacts): pairs across the periodic y boundary, the floor, and their statistics."""
from __future__ import annotations

import numpy as np
import pytest

from physics.contacts import contact_overlaps, overlap_statistics
from physics.errors import DomainError

R = 150e-6


def test_overlaps_are_measured_across_the_periodic_slice_and_on_the_floor():
    ly = 1.2e-3
    # grains 0 and 1 touch across y = 0 / y = ly with an overlap of 3 um; grain 2 sinks 2 um into the floor;
    # grain 3 is far from everything
    x = np.array([0.0, 0.0, 2e-3, 5e-3])
    y = np.array([0.1e-3, ly - (2 * R - 3e-6 - 0.1e-3), 0.6e-3, 0.6e-3])
    z = np.array([1e-3, 1e-3, R - 2e-6, 3e-3])
    r = np.full(4, R)
    pairs, floor = contact_overlaps(x, y, z, r, ly)
    assert pairs == pytest.approx([3e-6], rel=1e-6)
    assert floor == pytest.approx([2e-6], rel=1e-6)
    stats = overlap_statistics(x, y, z, r, ly, 2 * R)
    assert stats.contacts == 2 and stats.max_d == pytest.approx(3e-6 / (2 * R))
    assert stats.mean_d == pytest.approx(2.5e-6 / (2 * R))


def test_a_lattice_of_touching_spheres_has_no_overlap_and_a_squeezed_one_has_the_squeeze():
    ix, iy, iz = np.meshgrid(np.arange(5), np.arange(4), np.arange(3), indexing="ij")
    for spacing in (2 * R, 2 * R * 0.99):
        x, y, z = (spacing * v.ravel().astype(float) for v in (ix, iy, iz))
        pairs, floor = contact_overlaps(x, y, z + R, np.full(x.size, R), 4 * spacing)
        if spacing == 2 * R:
            assert pairs.size == 0 or pairs.max() < 1e-15
        else:
            # bonds along x (4 x 4 x 3), along the periodic ring of 4 in y (5 x 4 x 3) and along z (5 x 4 x 2)
            assert pairs.size == 48 + 60 + 40
            assert pairs == pytest.approx(np.full(pairs.size, 2 * R * 0.01), rel=1e-9)
        assert floor.size == 0 or floor.max() < 1e-15


def test_bad_arrays_are_refused():
    with pytest.raises(DomainError, match="one value per grain"):
        contact_overlaps([0.0], [0.0, 1.0], [0.0], [R], 1e-3)
    with pytest.raises(DomainError, match="slice_width_m = 0.0 must be positive"):
        contact_overlaps([0.0], [0.0], [0.0], [R], 0.0)


def test_a_grain_a_hair_below_y_0_wraps_into_the_slice():
    # np.mod(-1e-20, ly) == ly exactly: the periodic tree refused it ("greater than the size of the periodic box")
    ly = 1.2e-3
    x, z, r = np.array([0.0, 0.0]), np.array([1e-3, 1e-3]), np.full(2, R)
    y = np.array([-1e-20, 2 * R - 3e-6])  # overlapping by 3 um
    pairs, _ = contact_overlaps(x, y, z, r, ly)
    assert pairs == pytest.approx([3e-6], rel=1e-6)
