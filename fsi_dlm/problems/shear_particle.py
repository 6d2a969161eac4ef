# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A freely suspended elastic particle in simple shear between two moving walls.

The box ``[-L/2, L/2] x [-H/2, H/2]`` (``--box LxH``): the walls ``y = -+H/2``
move at ``-+gamma H / 2`` (``--shear-rate``), the sides ``x = -+L/2`` carry
the Couette profile ``u = (gamma y, 0)``; the velocity is prescribed on the
whole boundary, so the pressure is fixed by its zero mean. One particle at
the origin, a disk of radius ``--radius`` or an ellipse of semi-major axis
``--radius`` and aspect ratio ``--aspect`` (semi-major over semi-minor),
its major axis at ``--angle`` from the x axis, meshed by gmsh with
quadrilaterals of size ``--solid-h`` (default: 1.5 fluid cells), an ellipse's
boundary nodes evenly spaced in its eccentric angle (``--solid-nodes``: the
polygon has the ellipse's exact second-moment axes ratio; ``arc``: evenly in arc
length, a blunter polygon; docs/particles-record.md, *Other aspect ratios with the same
defaults*). It is free:
no node is pinned, the multipliers carry its rigid motion. Capillary number
``Ca = eta gamma / mu``, ``mu = E / 3``.
"""

import math

import numpy as np

from fsi_dlm.problems import (
    Boundary,
    ConfigError,
    Param,
    Setup,
    Velocity,
    rectangle_fluid,
    side,
    solid,
)

__all__ = [
    "DESCRIPTION",
    "ENGINE_DEFAULTS",
    "NAME",
    "PARAMETERS",
    "SOLID_NODES",
    "build",
    "capillary",
    "couette",
    "fluid_cell",
    "jeffery_period",
    "shape",
    "validate",
    "viscoelastic_scales",
]

NAME = "shear-particle"
DESCRIPTION = "a free elastic disk or ellipse in simple shear between moving walls"

#: The engine's defaults for this problem: physical time, a step of 1/50 of the shear time.
ENGINE_DEFAULTS = {"dt": 0.02, "t_end": 5.0}

#: How an ellipse's boundary nodes are spaced (shared with ``shear-frame``).
SOLID_NODES = Param(
    "solid_nodes",
    "eccentric",
    "ellipse: its boundary nodes evenly spaced in the eccentric angle (the affine image "
    "of a regular polygon: the exact second moments' aspect) or in arc length",
    kind="choice",
    choices=("eccentric", "arc"),
)

PARAMETERS = [
    Param("box", "2x1", "box size LxH, centred at the origin", kind="size"),
    Param("fluid", "64x32", "fluid mesh NXxNY", kind="mesh"),
    Param("shear_rate", 1.0, "shear rate gamma (walls at -+gamma H/2)"),
    Param("shape", "disk", "particle shape", kind="choice", choices=("disk", "ellipse")),
    Param("radius", 0.1, "disk radius, or the ellipse's semi-major axis"),
    Param("aspect", 2.0, "ellipse: semi-major over semi-minor axis (>= 1)"),
    Param("angle", 0.0, "initial angle of the major axis from the x axis (radians)", kind="float"),
    Param("solid_h", None, "solid mesh size (default 1.5 fluid cells)"),
    SOLID_NODES,
    Param("E", 3.0e3, "Young's modulus (mu = E/3; Ca = eta gamma / mu)"),
    Param("eta", 1.0, "fluid viscosity"),
    Param(
        "solid_model",
        "neo-hookean",
        "solid material",
        kind="choice",
        choices=("linear", "neo-hookean"),
    ),
]


def fluid_cell(p) -> float:
    """The larger side of a fluid cell."""
    (L, H), (nx, ny) = p.box, p.fluid
    return max(L / nx, H / ny)


def shape(p):
    """The particle's :mod:`fsi_dlm.geometry.shapes` shape."""
    from fsi_dlm.problems import shapes

    h = p.solid_h if p.solid_h is not None else 1.5 * fluid_cell(p)
    if p.shape == "disk":
        return shapes.Disk((0.0, 0.0), p.radius, h, name="particle")
    a, b = p.radius, p.radius / p.aspect
    return shapes.Ellipse((0.0, 0.0), a, b, p.angle, h, name="particle", nodes=p.solid_nodes)


def validate(p) -> None:
    """The particle fits in the box without touching a wall; the aspect ratio is >= 1."""
    if p.aspect < 1.0:
        raise ConfigError(f"aspect = {p.aspect!r}: must be at least 1 (semi-major over minor)")
    (L, H) = p.box
    (x0, y0), (x1, y1) = shape(p).bounds()
    gap = fluid_cell(p)
    if x0 <= -L / 2 + gap or x1 >= L / 2 - gap or y0 <= -H / 2 + gap or y1 >= H / 2 - gap:
        raise ConfigError(
            f"radius = {p.radius!r}: the particle (bounds x {x0:.3g}..{x1:.3g}, y {y0:.3g}.."
            f"{y1:.3g}) must fit in the box {L:g}x{H:g} at least a fluid cell from its walls"
        )


def couette(gamma: float):
    """The velocity ``(gamma y, 0)`` as a function of points ``x`` (shape ``(3, n)``)."""
    return lambda x: np.vstack([gamma * x[1], np.zeros_like(x[1])])


def build(p, comm) -> Setup:
    """The sheared box and the particle."""
    (L, H), g = p.box, p.shear_rate
    s = max(L, H)
    left, right = side(0, -L / 2, s), side(0, L / 2, s)
    fluid = rectangle_fluid(
        comm,
        ((-L / 2, -H / 2), (L / 2, H / 2)),
        p.fluid,
        [
            Boundary("bottom", Velocity((-g * H / 2, 0.0)), side(1, -H / 2, s)),
            Boundary("top", Velocity((g * H / 2, 0.0)), side(1, H / 2, s)),
            Boundary(
                "sides",
                Velocity(couette(g)),
                lambda x: left(x) | right(x),
            ),
        ],
        eta=p.eta,
    )
    particle = solid(comm, shape(p), p.E / 3.0, p.set, material=p.solid_model)  # free
    return Setup(fluid, [particle])


def viscoelastic_scales(p) -> tuple[float, float]:
    """``(U, L)`` of ``Wi = lambda U / L``: ``gamma R`` and ``R`` (``Wi = lambda gamma``).

    The Oldroyd-B fluid (``--fluid-model oldroyd-b``) needs a run in pseudo-time or
    steady; this problem runs in physical time, which it refuses (exit 2).
    """
    return p.shear_rate * p.radius, p.radius


def capillary(p) -> float:
    """``Ca = eta gamma / mu``."""
    return p.eta * p.shear_rate / (p.E / 3.0)


def jeffery_period(p) -> float:
    """Jeffery's (1922) unbounded 2D period ``2 pi (r + 1/r) / gamma`` of a rigid ellipse."""
    r = p.aspect if p.shape == "ellipse" else 1.0
    return 2 * math.pi * (r + 1 / r) / p.shear_rate
