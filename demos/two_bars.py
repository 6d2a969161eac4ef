# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Two elastic bars pinned in the channel: a problem written by a user, in one file.

Run it with::

    python -m fsi_dlm run --problem demos/two_bars.py --output results/two_bars
    python -m fsi_dlm run --problem demos/two_bars.py --help   # its options

The channel of the paper (``[0, 1] x [0, 1]``, pressure drop ``dp`` from the
inlet ``x = 0`` to the free outlet ``x = 1``, no-slip walls) holds two bars of
width 0.1 pinned on the bottom wall: one of height 0.5 at ``x = 0.3``, one of
height 0.3 at ``x = 0.7``. The walkthrough is in ``docs/problems.md``.
"""

import numpy as np

from fsi_dlm.problems import (
    Boundary,
    Free,
    NoSlip,
    Param,
    Pressure,
    Rectangle,
    Setup,
    rectangle_fluid,
    solid,
)

NAME = "two-bars"
DESCRIPTION = "two elastic bars pinned on the bottom wall of the channel"

PARAMETERS = [
    Param("fluid", "50x50", "fluid mesh NXxNY", kind="mesh"),
    Param("solid_h", 0.02, "solid cell size (at least the fluid cell size)"),
    Param("dp", 1.0, "pressure drop from inlet to outlet"),
    Param("E", 1.0e5, "Young's modulus of both bars (nu = 0.5, mu = E/3)"),
    Param("eta", 1.0, "fluid viscosity"),
]

#: (name, centre x, height) of each bar; all are 0.1 wide
BARS = [("upstream", 0.3, 0.5), ("downstream", 0.7, 0.3)]
WIDTH = 0.1


def build(p, comm) -> Setup:
    """The channel and the two bars."""
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (1.0, 1.0)),
        p.fluid,
        [
            Boundary("inlet", Pressure(p.dp), lambda x: np.isclose(x[0], 0.0)),
            Boundary("outlet", Free(), lambda x: np.isclose(x[0], 1.0)),
            Boundary("wall", NoSlip(), lambda x: np.isclose(x[1], 0.0) | np.isclose(x[1], 1.0)),
        ],
        eta=p.eta,
    )
    solids = []
    for name, xc, height in BARS:
        x0 = xc - WIDTH / 2
        cells = (max(1, round(WIDTH / p.solid_h)), max(1, round(height / p.solid_h)))
        shape = Rectangle(((x0, 0.0), (x0 + WIDTH, height)), cells, name=name)
        # meshed, pinned on its part "base"; the run's --set says where the multipliers sit;
        # the profile is the left side x = x0, as in the paper's figures
        solids.append(solid(comm, shape, p.E / 3.0, p.set, pinned="base", profile=(0, x0)))
    return Setup(fluid, solids)
