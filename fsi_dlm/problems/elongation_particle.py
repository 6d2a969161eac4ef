# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A freely suspended elastic disk in planar elongation: a static deformed shape.

The box ``[-L/2, L/2] x [-H/2, H/2]`` with ``u = rate (x, -y)`` on all four
sides (``--strain-rate``); the pressure is fixed by its zero mean. The disk
of radius ``--radius`` at the origin stretches along x to a steady ellipse;
to leading order in ``Ca_e = eta rate / mu`` its Taylor deformation is
``D = 2 Ca_e`` in unbounded flow (background in ``docs/particles-record.md``).
"""

import numpy as np

from fsi_dlm.problems import Boundary, ConfigError, Param, Setup, Velocity, rectangle_fluid, solid
from fsi_dlm.problems.shear_particle import fluid_cell

__all__ = [
    "DESCRIPTION",
    "ENGINE_DEFAULTS",
    "NAME",
    "PARAMETERS",
    "build",
    "capillary",
    "elongation",
    "shape",
    "validate",
    "viscoelastic_scales",
]

NAME = "elongation-particle"
DESCRIPTION = "a free elastic disk in planar elongation u = rate (x, -y): a static shape"

#: The engine's defaults for this problem: physical time until the shape is steady.
ENGINE_DEFAULTS = {"dt": 0.02, "t_end": 2.0, "steady_tol": 1e-2}

PARAMETERS = [
    Param("box", "2x2", "box size LxH, centred at the origin", kind="size"),
    Param("fluid", "48x48", "fluid mesh NXxNY", kind="mesh"),
    Param("strain_rate", 1.0, "elongation rate (u = rate (x, -y) on the sides)"),
    Param("radius", 0.2, "disk radius"),
    Param("solid_h", None, "solid mesh size (default 1.5 fluid cells)"),
    Param("E", 300.0, "Young's modulus (mu = E/3; Ca_e = eta rate / mu)"),
    Param("eta", 1.0, "fluid viscosity"),
    Param(
        "solid_model",
        "neo-hookean",
        "solid material",
        kind="choice",
        choices=("linear", "neo-hookean"),
    ),
]


def shape(p):
    """The disk's :mod:`fsi_dlm.geometry.shapes` shape."""
    from fsi_dlm.problems import shapes

    h = p.solid_h if p.solid_h is not None else 1.5 * fluid_cell(p)
    return shapes.Disk((0.0, 0.0), p.radius, h, name="particle")


def validate(p) -> None:
    """The disk fits in the box at least a fluid cell from its sides."""
    (L, H) = p.box
    if p.radius >= min(L, H) / 2 - fluid_cell(p):
        raise ConfigError(
            f"radius = {p.radius!r}: the disk must fit in the box {L:g}x{H:g} at least a fluid "
            "cell from its sides"
        )


def elongation(rate: float):
    """The velocity ``rate (x, -y)`` as a function of points ``x`` (shape ``(3, n)``)."""
    return lambda x: np.vstack([rate * x[0], -rate * x[1]])


def viscoelastic_scales(p) -> tuple[float, float]:
    """``(U, L)`` of ``Wi = lambda U / L``: ``rate R`` and ``R`` (``Wi = lambda rate``).

    The Oldroyd-B fluid (``--fluid-model oldroyd-b``) needs a run in pseudo-time or
    steady; this problem runs in physical time, which it refuses (exit 2).
    """
    return p.strain_rate * p.radius, p.radius


def build(p, comm) -> Setup:
    """The box in planar elongation and the disk."""
    (L, H) = p.box
    fluid = rectangle_fluid(
        comm,
        ((-L / 2, -H / 2), (L / 2, H / 2)),
        p.fluid,
        [
            Boundary(
                "sides", Velocity(elongation(p.strain_rate)), lambda x: np.ones(x.shape[1], bool)
            )
        ],
        eta=p.eta,
    )
    particle = solid(comm, shape(p), p.E / 3.0, p.set, material=p.solid_model)  # free
    return Setup(fluid, [particle])


def capillary(p) -> float:
    """``Ca_e = eta rate / mu``."""
    return p.eta * p.strain_rate / (p.E / 3.0)
