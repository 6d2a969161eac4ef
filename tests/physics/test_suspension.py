# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Particle placement, sheared-periodic image distances and the collision force.

References: brute force over the 3 x 3 neighbouring images of the Lees-Edwards
frame (an image ``k`` frames up is shifted by ``k s`` in x), the area of ``n``
disks, and the properties of Glowinski et al.'s force (pairwise, equal and
opposite, zero beyond ``R_i + R_j + rho``, its closed form). Pure numpy: every
rank computes the same, so the file runs unchanged under ``mpirun -n 2``.
"""

import math

import numpy as np
import pytest

from fsi_dlm.errors import ConfigError
from fsi_dlm.physics.suspension import place, radius_for, repulsion, separation

FRAME = (1.0, 1.5)


def _brute(a, b, frame, shift):
    L, H = frame
    best = None
    for k in (-1, 0, 1):  # images in y carry the shift
        for m in (-2, -1, 0, 1, 2):
            img = np.array([b[0] + k * shift + m * L, b[1] + k * H])
            d = np.asarray(a) - img
            if best is None or np.linalg.norm(d) < np.linalg.norm(best):
                best = d
    return best


@pytest.mark.parametrize("shift", [0.0, 0.3, 0.77, 1.3])
def test_separation_is_the_nearest_sheared_image(shift):
    rng = np.random.default_rng(1)
    for _ in range(200):
        a, b = (rng.random((2, 2)) - 0.5) * np.array(FRAME)
        d = separation(a, b, FRAME, shift)
        assert np.linalg.norm(d) == pytest.approx(np.linalg.norm(_brute(a, b, FRAME, shift)))


def test_radius_gives_the_area_fraction():
    a = radius_for(16, 0.2, FRAME)
    assert 16 * math.pi * a**2 == pytest.approx(0.2 * FRAME[0] * FRAME[1], rel=1e-14)


def test_place_keeps_the_gap_across_the_periodic_boundaries():
    a, gap = radius_for(16, 0.3, FRAME), 0.01
    x = place(16, a, FRAME, seed=3, gap=gap)
    assert x.shape == (16, 2)
    assert np.all(np.abs(x) <= np.array(FRAME) / 2)
    for i in range(16):
        for j in range(i):
            assert np.linalg.norm(_brute(x[i], x[j], FRAME, 0.0)) >= 2 * a + gap
    assert np.array_equal(x, place(16, a, FRAME, seed=3, gap=gap))  # reproducible
    assert not np.array_equal(x, place(16, a, FRAME, seed=4, gap=gap))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: radius_for(4, 0.0, FRAME), "area_fraction = 0.0: must be in (0, 0.6]"),
        (lambda: radius_for(4, 0.7, FRAME), "area_fraction = 0.7"),
        (lambda: place(1, 0.6, FRAME, seed=0), "frame = 1x1.5: smaller than a particle"),
        (lambda: place(40, 0.12, FRAME, 0, tries=2000), "could be placed"),
    ],
)
def test_bad_suspensions_are_refused(call, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call()


def test_repulsion_is_pairwise_short_range_and_closed_form():
    R, rho, eps = np.array([0.1, 0.1, 0.05]), 0.02, 1e-4
    # particle 1 just across the right boundary from particle 0, particle 2 far away
    x = np.array([[0.48, 0.0], [-0.31, 0.0], [0.0, 0.5]])
    F = repulsion(x, R, FRAME, 0.0, rho, eps)
    assert np.allclose(F.sum(axis=0), 0.0, atol=1e-14)
    assert np.allclose(F[2], 0.0)  # out of range of both
    d = 1.0 - 0.48 - 0.31  # the image distance across x = +-L/2
    expected = (0.2 + rho - d) ** 2 / eps
    assert F[0][0] == pytest.approx(-expected)  # pushed left, away from 1's image on its right
    assert F[1][0] == pytest.approx(expected) and abs(F[0][1]) < 1e-14
    x[1, 0] = -0.21  # now 0.31 apart through the boundary: beyond R_0 + R_1 + rho = 0.22
    assert np.allclose(repulsion(x, R, FRAME, 0.0, rho, eps), 0.0)


def test_repulsion_across_the_sliding_boundary_uses_the_shifted_image():
    R, rho, eps, shift = np.array([0.1, 0.1]), 0.02, 1e-4, 0.3
    # 1's image one frame up (shifted by +shift in x) sits at (0, 0.8), just above 0
    x = np.array([[0.0, 0.7], [-0.3, -0.7]])
    F = repulsion(x, R, FRAME, shift, rho, eps)
    d = separation(x[0], x[1], FRAME, shift)
    assert np.allclose(d, [0.0, -0.1])
    assert F[0] == pytest.approx([0.0, -((0.22 - 0.1) ** 2) / eps])
    assert np.allclose(repulsion(x, R, FRAME, 0.0, rho, eps), 0.0)  # unsheared: far apart
