# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A solid read from a user's gmsh ``.msh`` file (``MshFile``).

The file must be a 2D mesh of 4-node quadrilaterals: its physical surface(s)
are the solid, its physical curves the solid's facet parts by name. The file
is read and checked on rank 0 and the mesh distributed from there
(:func:`fsi_dlm.geometry.gmsh_mesh.mesh_on_root`); the geometric questions of a
:class:`~fsi_dlm.geometry.shape.Shape` (:meth:`MshFile.occ`, ``contains``,
``bounds``, ``area``) are answered from the polygon(s) of the mesh's boundary
loops (:meth:`MshFile.outline`), which ``occ()`` adds to the gmsh model of the
body-fitted reference.
"""

from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

import gmsh
import numpy as np

from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.gmsh_mesh import check_quads, gmsh_model, mesh_on_root
from fsi_dlm.geometry.shape import Bools, Box, Points, Shape, SolidMesh

__all__ = ["MshFile"]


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
        check_quads(label, surfaces)
        curves = [model.getPhysicalName(1, t) for _, t in model.getPhysicalGroups(1)]
        for part in (p for p in self.require if p not in curves):
            has = ", ".join(repr(n) for n in sorted(filter(None, curves))) or "none"
            raise ConfigError(f"{label}: has no physical curve group {part!r} (it has: {has})")
        return surfaces

    def mesh(self, comm: MPI.Comm) -> SolidMesh:
        """The file's mesh from rank 0 (collective; a bad file: ConfigError on every rank)."""
        return mesh_on_root(comm, self._label, self._load)

    def outline(self) -> tuple[list[Points], list[int]]:
        """The mesh's boundary loops and how many other loops enclose each (even: outer)."""
        if self._loops is None:
            with gmsh_model("outline"):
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
