# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The picture's drawing primitives: matplotlib's turbo bands and ticks, the PNG writer."""

import io

import numpy as np
import pytest

from fsi_dlm.io import drawing


def test_band_colours_are_matplotlib_turbo():
    """The embedded scale is matplotlib's turbo at the 25 levels of the picture."""
    import matplotlib

    turbo = matplotlib.colormaps["turbo"](np.linspace(0.0, 1.0, 25))[:, :3]
    assert np.array_equal(drawing.band_colours(), (turbo * 255).astype(np.uint8))


def test_ticks_as_matplotlib():
    """Tick positions are those of matplotlib's default locator (MaxNLocator, 1-2-2.5-5-10)."""
    from matplotlib.ticker import MaxNLocator

    for a, b, n in ((0, 1, 9), (-1, 1, 9), (-0.5, 0.5, 9), (0, 2.5, 7), (-1.2, 3.7, 9)):
        want = MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10]).tick_values(a, b)
        want = want[(want >= a - 1e-12) & (want <= b + 1e-12)]
        ticks, labels = drawing.ticks(a, b, n)
        assert np.allclose(ticks, want, rtol=0, atol=1e-12)
        assert [float(s) for s in labels] == pytest.approx(list(want), abs=1e-12)
        assert len({len(s.partition(".")[2]) for s in labels}) == 1  # all with the same decimals
    assert drawing.ticks(-1, 1, 9)[1][:2] == ["-1.00", "-0.75"]


def test_png_writer_round_trip():
    """The PNG writer's bytes decode (Pillow) to the same pixels."""
    from PIL import Image

    rgb = np.random.default_rng(0).integers(0, 256, (37, 53, 3), dtype=np.uint8)
    rgb[:10] = 255
    data = drawing.png_bytes(rgb)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(io.BytesIO(data)) as im:
        assert im.size == (53, 37) and im.mode == "RGB"
        assert np.array_equal(np.asarray(im), rgb)
