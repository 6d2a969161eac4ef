# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Solid shapes: each meshes itself (quadrilaterals) and adds itself to a gmsh OCC model.

:meth:`Shape.mesh` gives the undeformed solid mesh of the DLM/FD engine, a degree-1
quadrilateral dolfinx mesh (gdim 2) with named boundary parts (:class:`SolidMesh`);
:meth:`Shape.occ` adds the same geometry to the current gmsh OpenCASCADE model, for the
body-fitted reference (the fluid minus the shapes, fragmented so interfaces conform).

* :class:`Rectangle` (the paper's bar) is ``dolfinx.mesh.create_rectangle``, the very
  call of the former ``fsi_dlm.mesh.create_solid_mesh``, so results do not change.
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
* :class:`MshFile` reads a user's ``.msh`` (physical curves: facet parts by name; the
  physical surface(s): the solid); its ``occ()`` adds the polygon of its boundary.

gmsh runs on rank 0 only, in a fresh model removed afterwards (initialised and finalised
here unless the caller runs it; options restored); ``model_to_mesh`` distributes the
mesh, and an error on rank 0 is raised on every rank.
"""

import contextlib
import dataclasses
import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from mpi4py import MPI

import gmsh
import numpy as np
import numpy.typing as npt

from dolfinx import mesh as dmesh
from dolfinx.io.gmsh import model_to_mesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.meshes import side, tag_boundaries

__all__ = ["Disk", "Ellipse", "HalfDisk", "MshFile", "Rectangle", "Shape", "SolidMesh"]
__all__ += ["write_rectangle_msh"]

Points, Bools = npt.NDArray[np.float64], npt.NDArray[np.bool_]
Box = tuple[tuple[float, float], tuple[float, float]]
QUAD = 3  # gmsh's element type of the 4-node quadrilateral
#: gmsh options of the all-quadrilateral meshes (see the module docstring).
QUAD_OPTIONS = {"Mesh.Algorithm": 6, "Mesh.RecombineAll": 1, "Mesh.RecombinationAlgorithm": 2}
QUAD_OPTIONS |= {"Mesh.ElementOrder": 1, "Mesh.SubdivisionAlgorithm": 0, "Mesh.MeshSizeFactor": 1}
_ids = itertools.count()


@dataclasses.dataclass
class SolidMesh:
    """A solid's mesh.

    Attributes:
        mesh: Degree-1 quadrilateral mesh, geometric dimension 2.
        facet_tags: Boundary facets tagged by part.
        parts: Part name -> tag in ``facet_tags``.
    """

    mesh: dmesh.Mesh
    facet_tags: dmesh.MeshTags
    parts: dict[str, int]


@contextlib.contextmanager
def _gmsh_model(label: str, options: dict[str, float] | None = None) -> Iterator[None]:
    """A fresh current gmsh model (removed afterwards), with ``options`` set meanwhile."""
    if own := not gmsh.isInitialized():
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    options = {"General.Terminal": 0, **(options or {})}
    saved = {k: gmsh.option.getNumber(k) for k in options}
    previous, name = gmsh.model.getCurrent(), f"fsi_dlm-{label}-{next(_ids)}"
    try:
        for k, v in options.items():
            gmsh.option.setNumber(k, v)
        gmsh.model.add(name)
        yield
    finally:
        gmsh.model.setCurrent(name)
        gmsh.model.remove()
        with contextlib.suppress(Exception):
            gmsh.model.setCurrent(previous)
        for k, v in saved.items():
            gmsh.option.setNumber(k, v)
        if own:
            gmsh.finalize()


def _check_quads(label: str, surfaces: Sequence[int] = (-1,)) -> None:
    """Refuses any 2D element of the ``surfaces`` but the 4-node quadrilateral."""
    m = gmsh.model.mesh
    cells = [(t, len(e)) for s in surfaces for t, e in zip(*m.getElements(2, s)[:2], strict=True)]
    if bad := ", ".join(f"{n} {m.getElementProperties(t)[0]!r}" for t, n in cells if t != QUAD):
        raise ConfigError(f"{label}: cells must be 4-node quadrilaterals, found {bad}")


def _mesh_on_root(comm: MPI.Comm, label: str, build: Callable, options=None) -> SolidMesh:
    """``build()`` fills a fresh model on rank 0; the mesh is distributed from there."""
    with _gmsh_model(label, options) if comm.rank == 0 else contextlib.nullcontext():
        error = None
        if comm.rank == 0:
            try:
                build()
                gmsh.model.mesh.renumberNodes()  # model_to_mesh needs the nodes 1..N
            except ConfigError as e:
                error = (ConfigError, str(e))
            except Exception as e:  # every rank must learn of it
                error = (RuntimeError, f"{label}: gmsh failed: {' '.join(str(e).split())}")
        error = comm.bcast(error, root=0)
        if error is not None:
            raise error[0](error[1])
        data = model_to_mesh(gmsh.model, comm, 0, gdim=2)
    tags, none = data.facet_tags, np.zeros(0, dtype=np.int32)  # None: no physical curves
    tags = dmesh.meshtags(data.mesh, 1, none, none) if tags is None else tags
    parts = {n: int(t) for n, (d, t) in data.physical_groups.items() if d == 1 and n}
    return SolidMesh(data.mesh, tags, parts)


def _number(value: Any, what: str, positive: bool = False) -> float:
    x = float(value) if isinstance(value, int | float | np.number) else math.nan
    if not math.isfinite(x) or (positive and x <= 0):
        raise ConfigError(f"{what} = {value!r}: must be a finite{' positive' * positive} number")
    return x


def _point(value: Any, what: str) -> tuple[float, float]:
    if not (isinstance(value, Sequence | np.ndarray) and len(value) == 2):
        raise ConfigError(f"{what} = {value!r}: must be two numbers (x, y)")
    return _number(value[0], f"{what}[0]"), _number(value[1], f"{what}[1]")


class Shape:
    """A solid shape (the base class); ``name`` is the solid's name."""

    name, kind = "solid", "shape"

    def mesh(self, comm: MPI.Comm) -> SolidMesh:
        """The quadrilateral mesh with its boundary parts (collective)."""
        raise NotImplementedError

    def occ(self) -> int:
        """Adds the surface to the current ``gmsh.model.occ`` (no synchronize); its tag."""
        raise NotImplementedError

    def contains(self, x: Points) -> Bools:
        """Whether the points ``x`` (shape ``(n, 2)``) lie in the closed shape."""
        raise NotImplementedError

    def bounds(self) -> Box:
        """The bounding box ``((xmin, ymin), (xmax, ymax))``."""
        raise NotImplementedError

    def area(self) -> float:
        """The exact area of the geometric shape."""
        raise NotImplementedError

    @property
    def _label(self) -> str:
        return f"{self.kind} {self.name!r}"

    def _tol(self) -> float:
        (x0, y0), (x1, y1) = self.bounds()
        return 1e-10 * max(x1 - x0, y1 - y0)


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
            _check_quads(f"{self._label} (h = {self.h:g})")

        size = {"Mesh.MeshSizeMin": self.h, "Mesh.MeshSizeMax": self.h}
        if self.nodes == "eccentric" and self.a != self.b:
            size = {"Mesh.MeshSizeMin": 0.0, "Mesh.MeshSizeMax": 1e22}
            return _mesh_on_root(comm, self._label, self._eccentric(build), QUAD_OPTIONS | size)
        return _mesh_on_root(comm, self._label, build, QUAD_OPTIONS | size)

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


class MshFile(Shape):
    """A user's gmsh ``.msh`` file: a 2D mesh of 4-node quadrilaterals.

    The physical surface(s) are the solid, the physical curves its facet parts by name.
    :meth:`occ`, :meth:`contains`, :meth:`bounds` and :meth:`area` use the polygon(s)
    of the mesh's boundary loops (:meth:`outline`), read on the calling process.

    Args:
        path: The ``.msh`` file (missing or not ``.msh``: :class:`ConfigError`).
        name: The solid's name (default: the file's stem).
        require: Physical curve groups that must be there (e.g. ``("base",)``).
    """

    def __init__(self, path: str | Path, name: str | None = None, require: Sequence[str] = ()):
        self.path = Path(path)
        self.name = name if name is not None else self.path.stem
        if not self.path.is_file():
            raise ConfigError(f"{self._label}: no such file")
        if self.path.suffix.lower() != ".msh":
            raise ConfigError(f"{self._label}: must be a gmsh .msh file")
        self.require = (require,) if isinstance(require, str) else tuple(require)
        self._loops: tuple[list[Points], list[int]] | None = None

    @property
    def _label(self) -> str:
        return f"mesh file {str(self.path)!r}"

    def _load(self) -> list[int]:
        """Merges the file into the current (fresh) model, checks it; its physical surfaces."""
        label, model = self._label, gmsh.model
        try:
            with open(self.path, "rb") as f:
                msh = f.read(256).lstrip().startswith(b"$MeshFormat")
            if msh:  # else gmsh would run it as a script
                gmsh.merge(str(self.path))
        except Exception as e:
            why = " ".join(str(e).split())
            raise ConfigError(f"{label}: cannot be read as a gmsh mesh ({why})") from None
        if not msh:
            raise ConfigError(f"{label}: not a gmsh .msh file (no $MeshFormat header)")
        dims = {model.mesh.getElementProperties(t)[1] for t in model.mesh.getElementTypes()}
        if max(dims, default=0) == 3 or model.getPhysicalGroups(3):
            raise ConfigError(f"{label}: is a 3D mesh (volume cells); a solid must be 2D")
        x = model.mesh.getNodes()[1].reshape(-1, 3)
        if x.size and np.abs(x[:, 2]).max() > 1e-10 * np.ptp(x[:, :2], axis=0).max():
            raise ConfigError(f"{label}: is not a 2D mesh (its nodes are not all at z = 0)")
        groups = model.getPhysicalGroups(2)
        surfaces = [e for _, t in groups for e in model.getEntitiesForPhysicalGroup(2, t)]
        if not surfaces:
            raise ConfigError(f"{label}: has no physical surface (the solid)")
        _check_quads(label, surfaces)
        curves = [model.getPhysicalName(1, t) for _, t in model.getPhysicalGroups(1)]
        for part in (p for p in self.require if p not in curves):
            has = ", ".join(repr(n) for n in sorted(filter(None, curves))) or "none"
            raise ConfigError(f"{label}: has no physical curve group {part!r} (it has: {has})")
        return surfaces

    def mesh(self, comm: MPI.Comm) -> SolidMesh:
        """The file's mesh from rank 0 (collective; a bad file: ConfigError on every rank)."""
        return _mesh_on_root(comm, self._label, self._load)

    def outline(self) -> tuple[list[Points], list[int]]:
        """The mesh's boundary loops and how many other loops enclose each (even: outer)."""
        if self._loops is None:
            with _gmsh_model("outline"):
                surfaces = self._load()
                tags, x, _ = gmsh.model.mesh.getNodes()
                xy = np.zeros((int(tags.max()) + 1, 2))
                xy[tags.astype(np.int64)] = x.reshape(-1, 3)[:, :2]
                cells = [n for s in surfaces for n in gmsh.model.mesh.getElements(2, s)[2]]
            quads = np.concatenate(cells).astype(np.int64).reshape(-1, 4)
            edges = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2))
            uniq, counts = np.unique(edges, axis=0, return_counts=True)
            nbrs: dict[int, list[int]] = {}
            for a, b in uniq[counts == 1].tolist():  # the boundary edges
                nbrs.setdefault(a, []).append(b)
                nbrs.setdefault(b, []).append(a)
            if any(len(n) != 2 for n in nbrs.values()):
                raise ConfigError(f"{self._label}: its boundary is not simple closed loops")
            loops, todo = [], set(nbrs)
            while todo:  # walk each loop from any of its nodes back to it
                loop = [start := todo.pop(), nbrs[start][0]]
                while loop[-1] != start:
                    loop.append(next(n for n in nbrs[loop[-1]] if n != loop[-2]))
                todo -= set(loop)
                loops.append(xy[loop[:-1]])

            def enclosing(p: Points) -> int:
                return sum(_inside(p[:1], q, np.roll(q, -1, 0))[0] for q in loops if q is not p)

            self._loops = (loops, [enclosing(p) for p in loops])
        return self._loops

    def occ(self) -> int:
        """Adds the polygon of the boundary loops (one piece, any holes); returns its tag."""
        loops, depth = self.outline()
        outer = [i for i, d in enumerate(depth) if d % 2 == 0]
        if len(outer) != 1:
            raise ConfigError(f"{self._label}: has {len(outer)} separate pieces; occ() needs one")
        occ, wires = gmsh.model.occ, []
        for i in outer + [i for i, d in enumerate(depth) if d == 1]:
            pts = [occ.addPoint(float(a), float(b), 0.0) for a, b in loops[i]]
            lines = [occ.addLine(pts[k - 1], pts[k]) for k in range(len(pts))]
            wires.append(occ.addCurveLoop(lines))
        return occ.addPlaneSurface(wires)

    def contains(self, x: Points) -> Bools:  # noqa: D102
        x, loops = np.asarray(x, dtype=float).reshape(-1, 2), self.outline()[0]
        p, q = np.concatenate(loops), np.concatenate([np.roll(lp, -1, axis=0) for lp in loops])
        d, out, tol = q - p, np.zeros(len(x), dtype=bool), self._tol()
        for i in range(0, len(x), 512):
            r = x[i : i + 512, None, :] - p  # and the points within tol of an edge:
            t = np.clip(np.sum(r * d, axis=-1) / np.sum(d * d, axis=-1), 0, 1)
            near = (np.linalg.norm(r - t[..., None] * d, axis=-1) <= tol).any(axis=1)
            out[i : i + 512] = _inside(x[i : i + 512], p, q) | near
        return out

    def bounds(self) -> Box:  # noqa: D102
        v = np.concatenate(self.outline()[0])
        return tuple(v.min(axis=0).tolist()), tuple(v.max(axis=0).tolist())

    def area(self) -> float:
        """The area of the polygon(s): of the mesh, as the file knows no other geometry."""
        loops, depth = self.outline()
        twice = [
            np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]) for p in loops
        ]
        return float(sum(abs(a) * (-1) ** d for a, d in zip(twice, depth, strict=True))) / 2


def _inside(x: Points, p: Points, q: Points) -> Bools:
    """Even-odd rule: the points ``x`` inside the polygon(s) of the edges ``p -> q``."""
    px, py = x[:, None, 0], x[:, None, 1]
    crosses = (p[:, 1] > py) != (q[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = p[:, 0] + (py - p[:, 1]) * (q[:, 0] - p[:, 0]) / (q[:, 1] - p[:, 1])
    return np.count_nonzero(crosses & (px < xs), axis=1) % 2 == 1


def write_rectangle_msh(path: str | Path, corners: Sequence[Sequence[float]], cells: Sequence[int]):
    """Writes the rectangle as a gmsh ``.msh`` (format 4.1) of transfinite quadrilaterals.

    The nodes are those of :class:`Rectangle` (``mx x my`` equal cells). Physical curves
    ``base`` (y = y0), ``top``, ``left``, ``right`` (tags 1-4); physical surface ``solid``.
    Not collective: call it on one process.
    """
    shape = Rectangle(corners, cells)
    (x0, y0), (x1, y1) = shape.corners
    with _gmsh_model("rectangle-msh", QUAD_OPTIONS | {"Mesh.MshFileVersion": 4.1}):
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
        _check_quads(f"mesh file {str(path)!r}")
        gmsh.write(str(path))
