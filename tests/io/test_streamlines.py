# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Sampling a mesh field on a grid, and evenly spaced streamlines, against exact answers."""

import numpy as np
import pytest

from fsi_dlm.io import picture, streamlines


def test_raster_samples_linear_fields_exactly():
    """Grid points inside the triangles get the linear interpolant; outside, NaN."""
    # an L-shaped domain of distorted quadrilaterals: [0, 2] x [0, 1] without [1, 2] x [0.5, 1]
    gx, gy = np.meshgrid(np.linspace(0, 2, 9), np.linspace(0, 1, 5))
    xy = np.c_[gx.ravel(), gy.ravel()]
    xy[:, 0] += 0.04 * np.sin(3 * xy[:, 1]) * (xy[:, 0] > 0) * (xy[:, 0] < 2)
    quads = np.array(
        [
            [j * 9 + i, j * 9 + i + 1, (j + 1) * 9 + i + 1, (j + 1) * 9 + i]
            for j in range(4)
            for i in range(8)
            if not (i >= 4 and j >= 2)
        ]
    )
    tris = picture._triangles(quads)
    assert tris.shape == (2 * len(quads), 3)
    x, y = np.linspace(-0.1, 2.1, 45), np.linspace(-0.05, 1.05, 23)
    owner, lam = streamlines._raster(xy, tris, x, y)
    f = 2.0 * xy[:, 0] - 3.0 * xy[:, 1] + 0.5
    got = streamlines._sample(owner, lam, tris, f).reshape(y.size, x.size)
    px, py = np.meshgrid(x, y)
    inside = (px >= 0) & (py >= 0) & (py <= 1) & ((px <= 1) | (py <= 0.5))
    edge = (np.abs(px - 1) < 0.1) & (py > 0.45)  # near the distorted edges of the notch
    edge |= (px < 0.1) | (px > 1.9) | (py < 0.01) | (py > 0.99)
    assert np.all(np.isnan(got[~inside & ~edge]))
    ok = inside & ~edge
    assert np.allclose(got[ok], (2.0 * px - 3.0 * py + 0.5)[ok], rtol=0, atol=1e-12)
    # vector values too
    g2 = streamlines._sample(owner, lam, tris, np.c_[f, -f]).reshape(y.size, x.size, 2)
    assert np.allclose(g2[ok, 1], -got[ok], rtol=0, atol=1e-12)


def _grid_velocity(fn, n=60):
    x, y = np.linspace(0, 1, n), np.linspace(0, 1, n)
    X, Y = np.meshgrid(x, y)
    return x, y, fn(X, Y)


def test_streamlines_of_uniform_flow():
    """A uniform flow: straight lines across the box, evenly spaced, one per cell row."""
    x, y, v = _grid_velocity(lambda X, Y: np.ones_like(X) + 0j)
    lines = streamlines._streamlines(x, y, v, density=1.0)
    heights = []
    for line in lines:
        assert np.ptp(line[:, 1]) < 1e-12  # straight, horizontal
        assert line[0, 0] == pytest.approx(0.0, abs=1e-12)
        assert line[-1, 0] == pytest.approx(1.0, abs=1e-12)  # ends on the box
        heights.append(line[0, 1])
    assert np.allclose(np.sort(heights), (np.arange(30) + 0.5) / 30)
    # no flow in the left half: the lines start at its edge
    v[:, x < 0.5] = np.nan
    for line in streamlines._streamlines(x, y, v, density=1.0):
        assert line[:, 0].min() >= 0.5 - 1e-12


def test_streamlines_of_a_vortex_close_once():
    """A rigid rotation: every line stays on its circle and ends after one turn at most."""
    x, y, v = _grid_velocity(lambda X, Y: -(Y - 0.5) + 1j * (X - 0.5), n=81)
    lines = streamlines._streamlines(x, y, v, density=0.8)
    full = 0
    for line in lines:
        r = np.hypot(line[:, 0] - 0.5, line[:, 1] - 0.5)
        if r.max() > 0.48 or r.mean() < 0.07:  # cut by the box; or a few steps round
            continue
        assert np.ptp(r) < 0.02 * r.mean()
        turn = np.ptp(np.unwrap(np.arctan2(line[:, 1] - 0.5, line[:, 0] - 0.5)))
        assert turn < 2 * np.pi + 0.5  # no circle drawn twice
        full += turn > 1.5 * np.pi
    assert full >= 4  # the first lines are whole circles
