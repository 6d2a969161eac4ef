# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Solid shapes: each meshes itself (quadrilaterals) and adds itself to a gmsh OCC model.

Each shape implements :class:`~fsi_dlm.geometry.shape.Shape`: ``mesh()`` gives the
undeformed solid mesh of the DLM/FD engine, a degree-1 quadrilateral dolfinx mesh
(gdim 2) with named boundary parts (:class:`~fsi_dlm.geometry.shape.SolidMesh`);
``occ()`` adds the same geometry to the current gmsh OpenCASCADE model, for the
body-fitted reference (the fluid minus the shapes, fragmented so interfaces conform).

* :class:`Rectangle` (the paper's bar) is ``dolfinx.mesh.create_rectangle``, the very
  call the paper's bar was meshed with before there were shapes, so results do not change.
* Curved shapes are meshed by gmsh, whose OCC curves are exact circles and ellipses:
  the nodes lie on the exact boundary, so the area and perimeter of the straight-sided
  mesh converge like ``h^2``. The quadrilaterals: Frontal-Delaunay triangles
  (``Mesh.Algorithm = 6``) and the *simple full-quad* recombination
  (``Mesh.RecombinationAlgorithm = 2``), which meshes with size ``2 h``, recombines and
  splits every cell into quadrilaterals of size ``h`` (new boundary nodes on the curve);
  of the combinations tried, the best worst cell. A triangle left over is refused.
  :class:`Ellipse` ``nodes="eccentric"`` spaces the boundary nodes evenly in the
  eccentric angle instead of arc length (a size callback on the curve): the polygon is
  then the affine image of a regular polygon, with the ellipse's exact axes ratio of
  the second moments.
* :class:`~fsi_dlm.geometry.msh_file.MshFile` reads a user's ``.msh`` (physical curves:
  facet parts by name; the physical surface(s): the solid); its ``occ()`` adds the
  polygon of its boundary. It is defined in :mod:`fsi_dlm.geometry.msh_file` and
  re-exported here, with the interface ``Shape`` and ``SolidMesh``
  (:mod:`fsi_dlm.geometry.shape`), so that a problem finds every shape in
  ``fsi_dlm.problems.shapes``.
* :func:`write_rectangle_msh` writes a :class:`Rectangle` as a ``.msh`` file.

gmsh runs on rank 0 only (:mod:`fsi_dlm.geometry.gmsh_mesh`): a fresh model, removed
afterwards; ``model_to_mesh`` distributes the mesh, and an error on rank 0 is raised on
every rank.
"""

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mpi4py import MPI

import gmsh
import numpy as np

from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.gmsh_mesh import QUAD_OPTIONS, check_quads, gmsh_model, mesh_on_root
from fsi_dlm.geometry.meshes import side, tag_boundaries
from fsi_dlm.geometry.msh_file import MshFile
from fsi_dlm.geometry.shape import Bools, Box, Points, Shape, SolidMesh

__all__ = ["Disk", "Ellipse", "HalfDisk", "MshFile", "Rectangle", "Shape", "SolidMesh"]
__all__ += ["write_rectangle_msh"]


def _number(value: Any, what: str, positive: bool = False) -> float:
    x = float(value) if isinstance(value, int | float | np.number) else math.nan
    if not math.isfinite(x) or (positive and x <= 0):
        raise ConfigError(f"{what} = {value!r}: must be a finite{' positive' * positive} number")
    return x


def _point(value: Any, what: str) -> tuple[float, float]:
    if not (isinstance(value, Sequence | np.ndarray) and len(value) == 2):
        raise ConfigError(f"{what} = {value!r}: must be two numbers (x, y)")
    return _number(value[0], f"{what}[0]"), _number(value[1], f"{what}[1]")


class Rectangle(Shape):
    """``corners = ((x0, y0), (x1, y1))`` in ``cells = (mx, my)`` cells.

    Parts ``base`` (y = y0), ``top``, ``left``, ``right``.
    """

    kind = "rectangle"
    PARTS = {"base": 1, "top": 2, "left": 3, "right": 4}

    def __init__(self, corners: Sequence[Sequence[float]], cells: Sequence[int], name="bar"):
        self.name = name
        bad = ConfigError(f"{self._label}: corners = {corners!r} must be lower-left, upper-right")
        try:
            (x0, y0), (x1, y1) = ((float(a), float(b)) for a, b in corners)
        except (TypeError, ValueError):
            raise bad from None
        if not (math.isfinite(x1 - x0 + y1 - y0) and x1 > x0 and y1 > y0):
            raise bad
        self.corners = ((x0, y0), (x1, y1))
        if len(cells) != 2 or not all(isinstance(n, int | np.integer) and n >= 1 for n in cells):
            raise ConfigError(f"{self._label}: cells = {cells!r} must be two positive integers")
        self.cells = (int(cells[0]), int(cells[1]))

    def mesh(self, comm: MPI.Comm) -> SolidMesh:
        """``dolfinx.mesh.create_rectangle``, as the former ``mesh.create_solid_mesh``."""
        (x0, y0), (x1, y1) = self.corners
        corners, quad = [np.array([x0, y0]), np.array([x1, y1])], dmesh.CellType.quadrilateral
        msh = dmesh.create_rectangle(comm, corners, list(self.cells), quad)
        where = {"base": (1, y0), "top": (1, y1), "left": (0, x0), "right": (0, x1)}
        markers = [(t, side(*where[n], scale=x1 - x0 + y1 - y0)) for n, t in self.PARTS.items()]
        return SolidMesh(msh, tag_boundaries(msh, markers), dict(self.PARTS))

    def occ(self) -> int:  # noqa: D102
        (x0, y0), (x1, y1) = self.corners
        return gmsh.model.occ.addRectangle(x0, y0, 0.0, x1 - x0, y1 - y0)

    def contains(self, x: Points) -> Bools:  # noqa: D102
        x, (lo, hi), t = np.asarray(x, dtype=float).reshape(-1, 2), self.corners, self._tol()
        return np.all((x >= np.array(lo) - t) & (x <= np.array(hi) + t), axis=1)

    def bounds(self) -> Box:  # noqa: D102
        return self.corners

    def area(self) -> float:  # noqa: D102
        return float(np.prod(np.subtract(self.corners[1], self.corners[0])))


class Ellipse(Shape):
    """An ellipse, meshed by gmsh with the characteristic length ``h``; part ``boundary``.

    Args:
        center: ``(x, y)``.
        a, b: The semi-major and semi-minor axes (``b > a``: the ellipse ``b, a, angle + pi/2``).
        angle: Of the axis ``a`` from x, in radians.
        h: Mesh size, at most the smaller semi-axis.
        name: The solid's name.
        nodes: ``"arc"``: boundary nodes evenly spaced in arc length (gmsh's own);
            ``"eccentric"``: evenly in the eccentric angle ``t`` of ``(a cos t, b sin t)``,
            as many (a circle: the same mesh).

    Raises:
        ConfigError: ``nodes`` neither.
    """

    kind, extent = "ellipse", "smaller semi-axis"

    def __init__(self, center, a, b, angle=0.0, h=None, name="ellipse", nodes="arc"):
        self.name = name
        if nodes not in ("arc", "eccentric"):
            raise ConfigError(f"{name}: nodes = {nodes!r}: must be 'arc' or 'eccentric'")
        self.nodes = nodes
        self.center = _point(center, f"{self._label}: center")
        self.a = _number(a, f"{self._label}: a", positive=True)
        self.b = _number(b, f"{self._label}: b", positive=True)
        self.angle = _number(angle, f"{self._label}: angle")
        self.h, size = _number(h, f"{self._label}: h", positive=True), min(self.a, self.b)
        if self.h > size:
            msg = f"h = {self.h:g} is larger than the shape ({self.extent} {size:g})"
            raise ConfigError(f"{self._label}: {msg}")

    def _parts(self, curves: list[int]) -> dict[str, list[int]]:
        return {"boundary": curves}

    def mesh(self, comm: MPI.Comm) -> SolidMesh:
        """The gmsh quadrilateral mesh, its nodes on the exact boundary (collective)."""

        def build() -> None:
            surface = self.occ()
            gmsh.model.occ.synchronize()
            curves = [abs(c) for _, c in gmsh.model.getBoundary([(2, surface)], oriented=False)]
            for tag, (part, cs) in enumerate(self._parts(curves).items(), start=1):
                gmsh.model.addPhysicalGroup(1, cs, tag=tag, name=part)
            gmsh.model.addPhysicalGroup(2, [surface], tag=1, name=self.name)
            gmsh.model.mesh.generate(2)
            check_quads(f"{self._label} (h = {self.h:g})")

        size = {"Mesh.MeshSizeMin": self.h, "Mesh.MeshSizeMax": self.h}
        if self.nodes == "eccentric" and self.a != self.b:
            size = {"Mesh.MeshSizeMin": 0.0, "Mesh.MeshSizeMax": 1e22}
            return mesh_on_root(comm, self._label, self._eccentric(build), QUAD_OPTIONS | size)
        return mesh_on_root(comm, self._label, build, QUAD_OPTIONS | size)

    def _eccentric(self, build: Callable) -> Callable:
        """``build`` with a size callback: boundary nodes evenly spaced in the eccentric angle.

        On the curve and at its end point the size is ``c |dx/dt|`` at the eccentric
        angle ``t`` of the point
        (``x = a cos t, y = b sin t`` in the ellipse's frame), with ``c`` such that the
        mean over ``t`` is ``h``: as many boundary nodes as the even spacing gives. Inside,
        gmsh's own size (extended from the boundary) capped at ``h``.
        """
        (cx, cy), a, b = self.center, self.a, self.b
        cos, sin = math.cos(self.angle), math.sin(self.angle)
        t = np.linspace(0.0, 2 * math.pi, 4097)[:-1]
        c = self.h / float(np.mean(np.hypot(a * np.sin(t), b * np.cos(t))))

        def size(dim, tag, x, y, z, lc):
            if dim == 2:  # (the curve's end point, dim 0, takes the curve's size)
                return min(lc, self.h)
            u, v = cos * (x - cx) + sin * (y - cy), -sin * (x - cx) + cos * (y - cy)
            s = math.atan2(v / b, u / a)
            return c * math.hypot(a * math.sin(s), b * math.cos(s))

        def wrapped() -> None:
            gmsh.model.mesh.setSizeCallback(size)
            try:
                build()
            finally:
                gmsh.model.mesh.removeSizeCallback()

        return wrapped

    def occ(self) -> int:  # noqa: D102
        occ, (cx, cy), a, b, angle = gmsh.model.occ, self.center, self.a, self.b, self.angle
        if b > a:  # gmsh needs the larger radius along x
            a, b, angle = b, a, angle + math.pi / 2
        s = occ.addDisk(cx, cy, 0.0, a, b)
        if angle != 0.0:
            occ.rotate([(2, s)], cx, cy, 0.0, 0.0, 0.0, 1.0, angle)
        return s

    def contains(self, x: Points) -> Bools:  # noqa: D102
        d = np.asarray(x, dtype=float).reshape(-1, 2) - self.center
        c, s = math.cos(self.angle), math.sin(self.angle)
        u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        return (u / self.a) ** 2 + (v / self.b) ** 2 <= 1.0 + 1e-10

    def bounds(self) -> Box:  # noqa: D102
        c, s, (cx, cy) = math.cos(self.angle), math.sin(self.angle), self.center
        wx, wy = math.hypot(self.a * c, self.b * s), math.hypot(self.a * s, self.b * c)
        return (cx - wx, cy - wy), (cx + wx, cy + wy)

    def area(self) -> float:  # noqa: D102
        return math.pi * self.a * self.b


class Disk(Ellipse):
    """The disk of ``radius`` about ``center`` (mesh size ``h <= radius``); part ``boundary``."""

    kind, extent = "disk", "radius"

    def __init__(self, center: Sequence[float], radius: float, h: float, name: str = "disk"):
        self.name = name
        self.radius = _number(radius, f"{self._label}: radius", positive=True)
        super().__init__(center, self.radius, self.radius, 0.0, h, name)


class HalfDisk(Disk):
    """The half-disk above ``y = center[1]`` (a dome on a wall); parts ``base`` (flat), ``arc``."""

    kind = "half-disk"

    def __init__(self, center: Sequence[float], radius: float, h: float, name: str = "dome"):
        super().__init__(center, radius, h, name)

    def occ(self) -> int:  # noqa: D102
        occ, (cx, cy), r = gmsh.model.occ, self.center, self.radius
        at = ((0, 0), (r, 0), (0, r), (-r, 0))
        c, e, n, w = (occ.addPoint(cx + u, cy + v, 0.0) for u, v in at)
        curves = [occ.addCircleArc(e, c, n), occ.addCircleArc(n, c, w), occ.addLine(w, e)]
        occ.remove([(0, c)])  # the centre is no vertex of the shape
        return occ.addPlaneSurface([occ.addCurveLoop(curves)])

    def _parts(self, curves: list[int]) -> dict[str, list[int]]:
        cy, tol = self.center[1], self._tol()
        flat = [c for c in curves if abs(gmsh.model.occ.getCenterOfMass(1, c)[1] - cy) <= tol]
        return {"base": flat, "arc": [c for c in curves if c not in flat]}

    def contains(self, x: Points) -> Bools:  # noqa: D102
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        return super().contains(x) & (x[:, 1] >= self.center[1] - self._tol())

    def bounds(self) -> Box:  # noqa: D102
        (cx, cy), r = self.center, self.radius
        return (cx - r, cy), (cx + r, cy + r)

    def area(self) -> float:  # noqa: D102
        return 0.5 * math.pi * self.radius**2


def write_rectangle_msh(path: str | Path, corners: Sequence[Sequence[float]], cells: Sequence[int]):
    """Writes the rectangle as a gmsh ``.msh`` (format 4.1) of transfinite quadrilaterals.

    The nodes are those of :class:`Rectangle` (``mx x my`` equal cells). Physical curves
    ``base`` (y = y0), ``top``, ``left``, ``right`` (tags 1-4); physical surface ``solid``.
    Not collective: call it on one process.
    """
    shape = Rectangle(corners, cells)
    (x0, y0), (x1, y1) = shape.corners
    with gmsh_model("rectangle-msh", QUAD_OPTIONS | {"Mesh.MshFileVersion": 4.1}):
        s, part = shape.occ(), {}
        gmsh.model.occ.synchronize()
        curves = [abs(c) for _, c in gmsh.model.getBoundary([(2, s)], oriented=False)]
        for c in curves:
            cx, cy, _ = gmsh.model.occ.getCenterOfMass(1, c)
            dist = {"base": cy - y0, "top": y1 - cy, "left": cx - x0, "right": x1 - cx}
            part[c] = min(dist, key=lambda k: abs(dist[k]))
            gmsh.model.mesh.setTransfiniteCurve(c, shape.cells[part[c] in ("left", "right")] + 1)
        gmsh.model.mesh.setTransfiniteSurface(s)
        gmsh.model.mesh.setRecombine(2, s)
        for name, tag in Rectangle.PARTS.items():
            gmsh.model.addPhysicalGroup(1, [c for c in curves if part[c] == name], tag, name=name)
        gmsh.model.addPhysicalGroup(2, [s], 1, name="solid")
        gmsh.model.mesh.generate(2)
        check_quads(f"mesh file {str(path)!r}")
        gmsh.write(str(path))
