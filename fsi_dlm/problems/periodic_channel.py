# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""An x-periodic channel driven by a mean pressure gradient, optionally with a row of bars.

Channel ``[0, L] x [0, H]``, no-slip walls ``y = 0`` and ``y = H``, the outlet
``x = L`` the periodic image of the inlet ``x = 0``
(:class:`fsi_dlm.spec.problem.Periodic`). The flow is driven by the body force
``(G, 0)`` (``--pressure-gradient``: ``G = -dp/dx`` of the mean pressure; the
periodic pressure carries no mean gradient and its constant is fixed by a
zero mean). Without solids the solution is plane Poiseuille,
``u = G y (H - y) / (2 eta)``, which Q2 holds exactly. With ``--bars 1`` the
paper's bar (section 5.1: ``[x_c - w/2, x_c + w/2] x [0, h_b]``, pinned at its
base) stands in each period: a periodic row of bars at spacing ``L``.
"""

import numpy as np

from fsi_dlm.problems import (
    SETS,
    Boundary,
    ConfigError,
    NoSlip,
    Paired,
    Param,
    Periodic,
    Setup,
    Solid,
    rectangle_fluid,
    side,
)

__all__ = ["DESCRIPTION", "NAME", "PARAMETERS", "bar_box", "build", "poiseuille", "validate"]

NAME = "periodic-channel"
DESCRIPTION = "an x-periodic channel driven by a pressure gradient; optionally a row of bars"

PARAMETERS = [
    Param("fluid", "32x32", "fluid mesh NXxNY", kind="mesh"),
    Param("pressure_gradient", 1.0, "mean pressure gradient G = -dp/dx (the body force)", "float"),
    Param("eta", 1.0, "fluid viscosity"),
    Param("length", 1.0, "period (channel length)"),
    Param("height", 1.0, "channel height"),
    Param("bars", 0, "bars per period (0: none, 1: the paper's bar, a periodic row)", "int"),
    Param("solid", "5x25", "bar mesh MXxMY", kind="mesh"),
    Param("E", 1.0e5, "the bar's Young's modulus (nu = 0.5, mu = E/3)"),
    Param("bar_center", 0.5, "x of the bar's bottom centre", kind="float"),
    Param("bar_width", 0.2, "bar width"),
    Param("bar_height", 0.5, "bar height"),
]


def bar_box(p) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lower-left and upper-right corners of the undeformed bar."""
    x0 = p.bar_center - 0.5 * p.bar_width
    return (x0, 0.0), (x0 + p.bar_width, p.bar_height)


def validate(p) -> None:
    """At most one bar per period, inside the period and below the top wall."""
    if p.bars not in (0, 1):
        raise ConfigError(f"bars = {p.bars!r}: must be 0 or 1 (one bar per period)")
    if p.bars:
        (x0, _), (x1, y1) = bar_box(p)
        if x0 <= 0.0 or x1 >= p.length:
            raise ConfigError(
                f"bar_center = {p.bar_center}, bar_width = {p.bar_width}: the bar "
                f"[{x0:g}, {x1:g}] must lie strictly inside the period (0, {p.length:g})"
            )
        if y1 >= p.height:
            raise ConfigError(
                f"bar_height = {p.bar_height}: must be below the channel height {p.height:g}"
            )


def poiseuille(p):
    """The exact velocity ``(G y (H - y) / (2 eta), 0)`` as a function of points ``x``."""
    G, H, eta = p.pressure_gradient, p.height, p.eta
    return lambda x: np.vstack([G / (2 * eta) * x[1] * (H - x[1]), np.zeros_like(x[1])])


def build(p, comm) -> Setup:
    """The periodic channel (and the bar)."""
    from fsi_dlm.problems import shapes

    L, H = p.length, p.height
    s = max(L, H)
    bottom, top = side(1, 0.0, s), side(1, H, s)
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (L, H)),
        p.fluid,
        [
            Boundary("wall", NoSlip(), lambda x: bottom(x) | top(x)),
            Boundary("inlet", Paired(), side(0, 0.0, s)),
            Boundary("outlet", Periodic("inlet"), side(0, L, s)),
        ],
        eta=p.eta,
        body_force=(p.pressure_gradient, 0.0),
    )
    solids = []
    if p.bars:
        shape = shapes.Rectangle(bar_box(p), p.solid, name="bar")
        sm = shape.mesh(comm)
        distributed, fluid_stress = SETS[p.set]
        solids.append(
            Solid(
                name="bar",
                mesh=sm.mesh,
                mu=p.E / 3.0,
                facet_tags=sm.facet_tags,
                parts=sm.parts,
                pinned="base",
                distributed=distributed,
                fluid_stress=fluid_stress,
                profile=(0, bar_box(p)[0][0]),
                shape=shape,
            )
        )
    return Setup(fluid, solids)
