# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A pair of periodic sides: its declaration, the trace basis on a side, the jump across it.

:class:`Pairing` declares a pair of opposite sides of a rectangle mesh (the
masters at ``x_axis = lo``, the slaves at ``x_axis = hi``), with a tangential
shift, a jump of the field and the kind of pairing (nodal or mortar);
:class:`fsi_dlm.fem.periodic.PeriodicMap` imposes it. :func:`lagrange_basis`
is the 1D Lagrange basis of a facet's nodes, the trace of the Lagrange space
on a straight side. :func:`trace_jump` measures how far a field is from
satisfying a pairing, from dolfinx's evaluation in the cells.
"""

import dataclasses
from collections.abc import Sequence

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import fem

__all__ = ["WEIGHT_TOL", "Pairing", "lagrange_basis", "trace_jump"]

#: Trace weights below this (relative) are exact zeros of the trace basis.
WEIGHT_TOL = 1e-14


@dataclasses.dataclass(frozen=True)
class Pairing:
    """A pair of opposite sides ``x_axis = lo`` (masters) and ``x_axis = hi`` (slaves).

    Attributes:
        axis: The normal axis of the two sides (0: left/right, 1: bottom/top).
        lo, hi: Their coordinates (the translation is ``(hi - lo) e_axis``).
        shift: Tangential shift ``s``: the slave at tangential coordinate ``t``
            pairs with the master point at ``t - s`` (wrapped by the other
            pairing). Zero for plain periodicity.
        jump: Value added on the slaves, one number per component of ``V``
            (e.g. ``(gamma * H, 0)``: top velocity = bottom velocity + jump), or
            None.
        mortar: The slave trace is the L2 projection (onto the slave side's
            trace space) of the shifted master trace, instead of its nodal
            interpolant: conforming in the weak (mortar) sense at every shift
            (see the module note); the same as the nodal pairing when the
            shift is a multiple of the cell size. Needs the other axis paired
            (the tangential period).
    """

    axis: int
    lo: float
    hi: float
    shift: float = 0.0
    jump: Sequence[float] | None = None
    mortar: bool = False


def lagrange_basis(nodes: npt.NDArray, t: npt.NDArray) -> npt.NDArray:
    """The 1D Lagrange basis of ``nodes`` (m,) at the points ``t`` (n,): ``(n, m)``."""
    eye = np.eye(nodes.size, dtype=bool)
    diff = np.where(eye, 1.0, nodes[:, None] - nodes[None, :])  # (m, m)
    fac = np.where(eye[None], 1.0, t[:, None, None] - nodes[None, None, :])  # (n, m, m)
    return np.prod(fac / diff[None], axis=2)


def _eval_points(v: fem.Function, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``v`` at replicated points ``(n, 2)`` on every rank (each from the owned cells holding it).

    A point on the boundary between two ranks' cells is found on both: the mean of the
    (equal, to round-off) values is returned. Collective.
    """
    from dolfinx import geometry

    msh = v.function_space.mesh
    tdim = msh.topology.dim
    n = msh.topology.index_map(tdim).size_local
    tree = geometry.bb_tree(msh, tdim, entities=np.arange(n, dtype=np.int32), padding=1e-12)
    x = np.zeros((points.shape[0], 3))
    x[:, :2] = points
    cells = geometry.compute_colliding_cells(msh, geometry.compute_collisions_points(tree, x), x)
    bs = v.function_space.dofmap.index_map_bs
    total = np.zeros((points.shape[0], bs + 1))
    hit = np.flatnonzero(np.diff(cells.offsets) > 0)
    if hit.size:
        first = np.array([cells.links(i)[0] for i in hit], dtype=np.int32)
        total[hit, :bs] = v.eval(x[hit], first).reshape(hit.size, bs)
        total[hit, bs] = 1.0
    msh.comm.Allreduce(MPI.IN_PLACE, total, op=MPI.SUM)
    if np.any(total[:, bs] == 0):
        raise ValueError("trace_jump: a point lies in no cell of the mesh")
    return total[:, :bs] / total[:, bs : bs + 1]


def trace_jump(
    v: fem.Function, pairing: Pairing, period: tuple[float, float], per_edge: int = 10
) -> tuple[float, float]:
    """The largest jump of ``v`` across a pair of sides, at the slave nodes and between them.

    The jump at a point ``t`` of the slave side ``x_axis = hi`` is ``v(t) -
    v(t - s mod period on lo) - jump``: zero for a conforming pairing. Both
    values come from dolfinx's evaluation of ``v`` in the cells (not from
    ``P``): at the slave side's nodes (the distinct tangential coordinates of
    the dofs on it, vertices and edge midpoints) and at ``per_edge`` equally
    spaced points inside each of its facets (none of them a node).

    Args:
        v: A (blocked) Lagrange function on a 2D rectangle mesh.
        pairing: The pair of sides (its ``shift`` and ``jump`` as solved).
        period: The tangential interval ``[t0, t1)`` (the other pair's sides).
        per_edge: Points between the nodes on each facet.

    Returns:
        ``(at_nodes, between)``: the largest component-wise absolute jumps.

    Note:
        Collective.
    """
    V = v.function_space
    j, t = pairing.axis, 1 - pairing.axis
    t0, t1 = period
    L = t1 - t0
    tol = 1e-10 * max(L, abs(pairing.hi - pairing.lo), 1.0)
    n = V.dofmap.index_map.size_local
    xy = V.tabulate_dof_coordinates()[:n, :2]
    on = np.concatenate(V.mesh.comm.allgather(xy[np.abs(xy[:, j] - pairing.hi) < tol, t]))
    _, first = np.unique(np.round(on / tol), return_index=True)  # one of each (sorted)
    nodes = on[first]  # the dofs' own coordinates, not rounded ones
    ends = nodes[::2]  # the facets' vertices (a Q2 side: vertex, midpoint, vertex, ...)
    frac = (np.arange(per_edge) + 0.5) / per_edge
    inner = (ends[:-1, None] + frac[None, :] * np.diff(ends)[:, None]).ravel()
    jump = np.zeros(V.dofmap.index_map_bs) if pairing.jump is None else np.asarray(pairing.jump)
    out = []
    for tt in (nodes, inner):
        slave = np.zeros((tt.size, 2))
        slave[:, j], slave[:, t] = pairing.hi, tt
        master = np.zeros((tt.size, 2))
        master[:, j], master[:, t] = pairing.lo, np.mod(tt - pairing.shift - t0, L) + t0
        d = _eval_points(v, slave) - _eval_points(v, master) - jump
        out.append(float(np.abs(d).max(initial=0.0)))
    return out[0], out[1]
