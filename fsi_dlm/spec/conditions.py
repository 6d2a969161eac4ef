# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The conditions on the fluid's boundary, and ``Boundary``: a named part and its condition.

Dirichlet conditions (:class:`NoSlip`, :class:`Velocity`), natural ones
(:class:`Traction`, :class:`Pressure`, :class:`Free`) and periodic pairs
(:class:`Periodic` and its partner :class:`Paired`). A :class:`Boundary`
selects its part by a marker function of the coordinates (as
``dolfinx.mesh.locate_entities_boundary`` takes) or by the tag of a gmsh
physical group, so that the body-fitted references (:mod:`fsi_dlm.reference`)
can find the same parts on their own meshes.
"""

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from fsi_dlm.geometry.meshes import Marker

__all__ = [
    "Boundary",
    "Condition",
    "Free",
    "NoSlip",
    "Paired",
    "Periodic",
    "Pressure",
    "Traction",
    "Velocity",
]


@dataclasses.dataclass(frozen=True)
class NoSlip:
    """A fixed wall: ``v = 0``."""


@dataclasses.dataclass(frozen=True)
class Velocity:
    """A prescribed velocity: a constant vector (a moving wall) or a profile ``f(x)``.

    Attributes:
        value: ``(vx, vy)``, or a function of the points ``x`` (shape
            ``(3, n)``) returning the velocity there, shape ``(2, n)`` (as
            ``dolfinx.fem.Function.interpolate`` takes).
    """

    value: Sequence[float] | Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]


@dataclasses.dataclass(frozen=True)
class Traction:
    """A prescribed traction ``sigma_f n = t`` (a constant vector)."""

    value: Sequence[float]


@dataclasses.dataclass(frozen=True)
class Pressure:
    """A prescribed normal stress ``sigma_f n = -p n``: a pressure (drop) on an inlet."""

    value: float


@dataclasses.dataclass(frozen=True)
class Free:
    """Free outflow: zero traction, the natural condition of the Stokes form."""


@dataclasses.dataclass(frozen=True)
class Periodic:
    """This part is the periodic image of ``partner``: ``v(x) = v(x - d - s(t) e_t) + jump``.

    The two parts are opposite sides of a rectangular fluid domain, each a
    whole side: this one at the larger coordinate along their normal axis
    (``d`` the distance between them), the partner (condition
    :class:`Paired`) at the smaller. A sliding pair (Lees-Edwards: the image
    moves past its partner) has the tangential shift ``s(t) = shift + rate
    t`` (modulo the side's length, the other pair's period); the engine then
    pairs the sides by L2 projection (``pairing = "mortar"``,
    :mod:`fsi_dlm.fem.periodic`), which is exact for the linear shear at any
    shift and conserves the flux, or nodally (``"nodal"``: each image node
    takes the partner's trace at its shifted point, so the two traces agree
    exactly at the image's nodes, but not between them, and the linear shear
    is not exact unless the shift is a multiple of the cell size).
    The discontinuous pressure needs no condition; with no natural boundary
    left its constant is fixed by a zero mean (as in a closed box).

    Attributes:
        partner: The name of the :class:`Paired` part opposite.
        shift: Tangential shift at ``t = 0``.
        rate: Its rate of change (``gamma H`` for a sliding frame), 0 for none.
        jump: Velocity added across the pair (``(gamma H, 0)``), or None.
        pairing: How a sliding pair is paired: ``"mortar"`` (L2 projection)
            or ``"nodal"`` (interpolation at the shifted nodes); a pair that
            does not slide is paired nodally either way (the two coincide).
    """

    partner: str
    shift: float = 0.0
    rate: float = 0.0
    jump: Sequence[float] | None = None
    pairing: str = "mortar"

    @property
    def sliding(self) -> bool:
        """Whether the image slides (a shift or a rate)."""
        return self.shift != 0.0 or self.rate != 0.0


@dataclasses.dataclass(frozen=True)
class Paired:
    """The partner of a :class:`Periodic` part: its values are copied to the image side."""


Condition = NoSlip | Velocity | Traction | Pressure | Free | Periodic | Paired


@dataclasses.dataclass(frozen=True)
class Boundary:
    """A named part of the fluid boundary and its condition.

    Attributes:
        name: The part's name (``inlet``, ``wall``, ...).
        condition: What holds there.
        marker: ``marker(x) -> bool`` over points ``x`` of shape ``(3, n)``:
            which boundary facets belong to the part (all their vertices).
        tag: Or the facet tag (gmsh physical group) of the part.
    """

    name: str
    condition: Condition
    marker: Marker | None = None
    tag: int | None = None
