# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The picture of a results folder: its layout, colours and the solids drawn over the fluid.

Runs in serial and under ``mpirun -n 2`` (rank 0 draws); the point-in-polygon
test of the solids is checked against matplotlib's.
"""

import fsi_dlm  # noqa: F401  (first: the wheel stack loads before dolfinx, petsc4py, h5py)

# isort: split

import numpy as np
import pytest

from fsi_dlm.io import picture
from fsi_dlm.io.picture import render_png
from tests.io.common import ROOT, png_pixels, shared_dir


def test_render_png(written, tmp_path_factory):
    """The picture's size is the fixed layout's; the bar is grey, the fluid coloured."""
    outdir, _ = written
    png = render_png(outdir, outdir / "fig9.png")
    if not ROOT:
        return
    img = png_pixels(png).astype(int)
    # the layout for the unit square (drawing.py, layout): 7.1 in x (0.7 + 5 + 0.65) in at
    # 120 dpi, the axes 5 in x 5 in (600 px) at (0.5 (7.1 - 5 - 1.3 + 0.8) in, 0.7 in)
    assert img.shape == (762, 852, 3)
    x0, y0, n = 96, 84, 600

    def px(x, y):  # the pixel of a point of the domain [0, 1]^2
        return img[y0 + round((1 - y) * n), x0 + round(x * n)]

    # the bar (x 0.4..0.6, y 0..0.5; displacement exaggerated to 5 % of its width):
    # its inner part is uniformly the solids' grey
    inner = img[
        y0 + round(0.6 * n) : y0 + round(0.9 * n), x0 + round(0.45 * n) : x0 + round(0.55 * n)
    ]
    assert np.all(inner == 191)
    # the fluid: far from the bar, the pixels are saturated colours of the turbo scale
    # (at most a few are white streamlines and arrowheads, or their smoothed edges)
    fluid = img[y0 + 5 : y0 + round(0.3 * n), x0 + 5 : x0 + n - 5].reshape(-1, 3)
    colourful = fluid.max(axis=1) - fluid.min(axis=1) > 60
    assert colourful.mean() > 0.75
    assert (fluid.min(axis=1) > 230).mean() > 0.02  # but streamlines there are
    # the colour bar's lowest band is turbo's first colour, its top (the colour above
    # the last level) the last: 0x30123b and 0x7a0402
    cx = x0 + n + round(0.15 * 120) + 13
    assert list(img[y0 + n - 10, cx]) == [0x30, 0x12, 0x3B]
    assert list(img[y0 + 20, cx]) == [0x7A, 0x04, 0x02]
    # around the picture: white margins with black text (title, labels, ticks)
    margin = img[: y0 - 40, :]
    assert (margin.min(axis=2) > 250).mean() > 0.8 and (margin.max(axis=2) < 60).any()
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    assert not list(outdir.glob(".fig9.png.*"))  # no temporary left
    assert px(0.5, 0.25).tolist() == [191, 191, 191]


def test_inside_polygon_as_matplotlib():
    """The point-in-polygon test agrees with matplotlib's Path on a non-convex polygon."""
    from matplotlib.path import Path as MplPath

    t = np.linspace(0, 2 * np.pi, 11)[:-1]
    r = np.where(np.arange(10) % 2, 0.4, 1.0)  # a five-pointed star
    star = np.c_[r * np.cos(t), r * np.sin(t)]
    star = np.vstack([star, star[:1]])
    pts = np.random.default_rng(3).uniform(-1.1, 1.1, (4000, 2))
    got = picture._inside(pts, star)
    assert np.array_equal(got, MplPath(star).contains_points(pts))
    assert 0.1 < got.mean() < 0.5
    # with a margin, the points close to an edge are outside: the vertices, edge midpoints
    mids = 0.5 * (star[:-1] + star[1:])
    assert not picture._inside(np.vstack([star, mids]), star, 1e-9).any()
    assert np.array_equal(picture._inside(pts, star, 1e-9), got)  # none of these is that close


def test_render_missing_files(tmp_path_factory):
    empty = shared_dir(tmp_path_factory, "empty")
    with pytest.raises(RuntimeError, match=r"fluid\.h5"):
        render_png(empty, empty / "x.png")
