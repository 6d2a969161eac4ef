# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Quantities the paper plots: the profile along the bar's left side (Figs. 2-8).

Strains of the Q1 displacement are discontinuous between cells; they are
brought to the nodes by a lumped L2 projection (nodal averages weighted by
the basis integrals), which is assembled and so independent of the mesh
partition: serial and parallel runs give the same profile to round-off.
"""

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

import ufl
from dolfinx import fem, la
from fsi_dlm.forms import strain_components

__all__ = [
    "force_on_bar",
    "force_on_solid",
    "left_side",
    "max_displacement",
    "nodal_strains",
    "side_profile",
]


def nodal_strains(u: fem.Function) -> fem.Function:
    """``(eps11, eps22, eps12)`` of ``u`` at the nodes (lumped L2 projection).

    Args:
        u: A vector Q1 displacement on the solid mesh.

    Returns:
        A 3-component Q1 function.

    Note:
        Collective.
    """
    T = fem.functionspace(u.function_space.mesh, ("Lagrange", 1, (3,)))
    t = ufl.TestFunction(T)
    eps = fem.Function(T, name="strain")
    b = fem.assemble_vector(fem.form(ufl.inner(strain_components(u), t) * ufl.dx))
    m = fem.assemble_vector(fem.form(ufl.inner(ufl.as_vector([1.0, 1.0, 1.0]), t) * ufl.dx))
    for vec in (b, m):
        vec.scatter_reverse(la.InsertMode.add)
    n = b.index_map.size_local * b.block_size
    eps.x.array[:n] = b.array[:n] / m.array[:n]
    eps.x.scatter_forward()
    return eps


def _owned_nodes(u: fem.Function) -> tuple[npt.NDArray, npt.NDArray]:
    W = u.function_space
    n = W.dofmap.index_map.size_local
    bs = W.dofmap.index_map_bs
    return W.tabulate_dof_coordinates()[:n, :2], u.x.array.reshape(-1, bs)[:n]


def side_profile(u: fem.Function, axis: int, value: float) -> dict[str, list[float]]:
    """Displacement and strains at the solid nodes on the line ``x[axis] = value``.

    Sorted along the line; the coordinate along it is ``y`` for a vertical
    line (``axis = 0``, the bar's left side of Figs. 2-8) and ``x`` for a
    horizontal one.

    Note:
        Collective.
    """
    return _line(u, axis, value, "y" if axis == 0 else "x")


def max_displacement(u: fem.Function) -> float:
    """Largest nodal displacement magnitude of a solid (over all processes).

    Note:
        Collective.
    """
    _, uu = _owned_nodes(u)
    local = float(np.max(np.linalg.norm(uu, axis=1), initial=0.0))
    return u.function_space.mesh.comm.allreduce(local, op=MPI.MAX)


def left_side(u: fem.Function, x_left: float) -> dict[str, list[float]]:
    """Displacement and strains along the bar's left side ``x = x_left``, sorted by ``y``.

    Args:
        u: Total solid displacement (vector Q1 on the undeformed bar).
        x_left: x of the undeformed left side.

    Returns:
        Lists ``y, ux, uy, du, eps11, eps22`` (the same on every process).

    Note:
        Collective.
    """
    return _line(u, 0, x_left, "y")


def _line(u: fem.Function, axis: int, value: float, along: str) -> dict[str, list[float]]:
    """The nodes on ``x[axis] = value``, sorted along the line (key ``along``)."""
    comm = u.function_space.mesh.comm
    eps = nodal_strains(u)
    X, uu = _owned_nodes(u)
    n = X.shape[0]
    e = eps.x.array.reshape(-1, 3)[:n]
    on = np.isclose(X[:, axis], value, atol=1e-10 * max(1.0, abs(value)))
    rows = np.column_stack([X[on, 1 - axis], uu[on], e[on, :2]])
    rows = np.concatenate(comm.allgather(rows), axis=0)
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    s, ux, uy, e11, e22 = rows.T
    return {
        along: s.tolist(),
        "ux": ux.tolist(),
        "uy": uy.tolist(),
        "du": np.hypot(ux, uy).tolist(),
        "eps11": e11.tolist(),
        "eps22": e22.tolist(),
    }


def force_on_solid(lam: fem.Function) -> list[float]:
    """Total force of the fluid on a solid: the sum of its multipliers.

    The solid equation reads ``K_s u = N_s lambda``: the multipliers are the
    point forces the fluid exerts on the solid nodes.

    Note:
        Collective.
    """
    W = lam.function_space
    n = W.dofmap.index_map.size_local
    local = lam.x.array.reshape(-1, W.dofmap.index_map_bs)[:n].sum(axis=0)
    return [float(x) for x in W.mesh.comm.allreduce(local, op=MPI.SUM)]


#: The paper's name of :func:`force_on_solid`.
force_on_bar = force_on_solid
