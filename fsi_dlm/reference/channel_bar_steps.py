# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The steps of the channel-bar reference (:func:`fsi_dlm.reference.channel_bar.solve_reference`).

On the fluid and solid submeshes of the parent grid
(:func:`fsi_dlm.reference.channel_bar.create_meshes`), in this order:

1. :func:`solve_fluid`: Stokes flow around the fixed bar (traction ``-dp n`` on
   the inlet, no slip on the walls and on the bar);
2. :func:`bar_forces`: the consistent reaction forces at the bar-surface
   velocity dofs (the momentum residual without the bar's no-slip), moved to the
   Q2 nodes of the parent grid (:func:`fsi_dlm.reference.common.forces_on_parent`);
3. :func:`solve_solid`: incompressible linear elasticity of the bar, pinned at
   ``y = 0``, loaded by those forces dof to dof;
4. :func:`strains`: the lumped L2 projection of ``eps(u)`` onto vector Q2, and
   :func:`left_side`: the displacement and strains on the bar's left side.

:data:`ELEMENTS` names the element pairs of both problems.
"""

import dataclasses
from collections.abc import Callable
from typing import Any

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import basix.ufl
import dolfinx.fem.petsc
import dolfinx.la
import ufl
from dolfinx import default_scalar_type, fem
from dolfinx import mesh as dmesh
from fsi_dlm.errors import ConfigError
from fsi_dlm.forms import elasticity_blocks, inlet_traction, stokes_blocks, strain_components
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.common import block_vector, forces_on_parent, parent_dofs, solve_blocks
from fsi_dlm.timing import Timings

__all__ = [
    "ELEMENTS",
    "Mixed",
    "bar_forces",
    "bar_surface",
    "left_side",
    "solve_fluid",
    "solve_solid",
    "strains",
]

#: Element pairs (velocity or displacement, pressure) by name.
ELEMENTS: dict[str, str] = {
    "TH": "Taylor-Hood Q2-Q1 (continuous pressure)",
    "Q2P1": "Q2-P1disc (basix DPC degree 1 pressure)",
}

_INLET = 1


@dataclasses.dataclass
class Mixed:
    """One solved mixed problem (the fluid's Stokes or the bar's elasticity).

    Attributes:
        V: The vector Q2 space (velocity or displacement).
        Q: The pressure space.
        a: The compiled block form ``[[a_vv, a_vp], [a_pv, None]]``.
        load: The load (right-hand side without boundary conditions), on ``V``.
        u: The velocity or displacement.
        p: The pressure.
        surface: The local dofs of ``V`` on the bar's surface.
    """

    V: fem.FunctionSpace
    Q: fem.FunctionSpace
    a: Any
    load: fem.Function
    u: fem.Function
    p: fem.Function
    surface: npt.NDArray[np.int32]


def bar_surface(bar: tuple[float, float, float], tol: float) -> Callable:
    """The marker of the bar's surface (its two sides and its top), ``bar = (x0, x1, y1)``."""
    x0, x1, y1 = bar

    def on_bar(x):
        side = (np.isclose(x[0], x0, atol=tol) | np.isclose(x[0], x1, atol=tol)) & (
            x[1] <= y1 + tol
        )
        top = np.isclose(x[1], y1, atol=tol) & (x[0] >= x0 - tol) & (x[0] <= x1 + tol)
        return side | top

    return on_bar


def _pressure_element(msh: dmesh.Mesh, element: str) -> Any:
    if element == "TH":
        return basix.ufl.element("Lagrange", msh.basix_cell(), 1)
    if element == "Q2P1":
        return basix.ufl.element("DPC", msh.basix_cell(), 1)
    raise ConfigError(f"element = {element!r}: must be one of {', '.join(ELEMENTS)}")


def solve_fluid(
    fm: dmesh.Mesh,
    params: Parameters,
    element: str,
    on_bar: Callable,
    tol: float,
    t: Timings,
) -> Mixed:
    """Stokes flow on the fluid submesh ``fm`` around the fixed bar (collective).

    Traction ``sigma n = -dp n`` on ``x = 0`` (the load), zero traction on
    ``x = L``, no slip on ``y = 0``, ``y = H`` and the bar's surface ``on_bar``.
    """
    H = params.height
    with t.phase("fluid assembly"):
        V = fem.functionspace(fm, ("Lagrange", 2, (2,)))
        Q = fem.functionspace(fm, _pressure_element(fm, element))
        eta = fem.Constant(fm, default_scalar_type(params.eta))
        dp = fem.Constant(fm, default_scalar_type(params.dp))
        fdim = fm.topology.dim - 1
        fm.topology.create_connectivity(fdim, fdim + 1)
        inlet = dmesh.locate_entities_boundary(fm, fdim, lambda x: np.isclose(x[0], 0.0, atol=tol))
        ft = dmesh.meshtags(fm, fdim, inlet, np.full(inlet.size, _INLET, dtype=np.int32))
        ds = ufl.Measure("ds", domain=fm, subdomain_data=ft)
        a_vv, a_vp, a_pv = stokes_blocks(V, Q, eta)
        a_f = fem.form([[a_vv, a_vp], [a_pv, None]])
        L_f = fem.form(inlet_traction(V, dp, ds(_INLET)))
        bar_dofs_f = fem.locate_dofs_geometrical(V, on_bar)
        wall_dofs = fem.locate_dofs_geometrical(
            V, lambda x: np.isclose(x[1], 0.0, atol=tol) | np.isclose(x[1], H, atol=tol) | on_bar(x)
        )
        bc_f = fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), wall_dofs, V)
        f_v = fem.Function(V)  # the inlet traction load, without boundary conditions
        dolfinx.fem.petsc.assemble_vector(f_v.x.petsc_vec, L_f)
        f_v.x.petsc_vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        f_v.x.scatter_forward()
        rhs_v = fem.Function(V)
        rhs_v.x.array[:] = f_v.x.array
        bc_f.set(rhs_v.x.array)
        b_f = block_vector([rhs_v, fem.Function(Q)])
    v, p = fem.Function(V, name="velocity"), fem.Function(Q, name="pressure")
    with t.phase("fluid solve"):
        solve_blocks(a_f, b_f, [v, p], [bc_f], "fluid")
    return Mixed(V, Q, a_f, f_v, v, p, bar_dofs_f)


def bar_forces(
    fluid: Mixed, parent: dmesh.Mesh, fluid_cells: dmesh.EntityMap, comm: MPI.Comm
) -> tuple[npt.NDArray[np.float64], fem.FunctionSpace, dolfinx.la.Vector]:
    """The force of the fluid on the bar: its sum, and its nodal values on the parent grid.

    The nodal forces are minus the residual of the fluid's momentum rows, assembled
    with the solution but without the no-slip condition on the bar (the fluid's
    outward normal points into the bar), at the bar-surface dofs.

    Returns:
        ``(total, Vp, nodal)``: the total force (the same on every rank), the
        scalar Q2 space of the parent grid and the forces at its nodes
        (:func:`fsi_dlm.reference.common.forces_on_parent`).
    """
    V, a_f, f_v, v, p, bar_dofs_f = fluid.V, fluid.a, fluid.load, fluid.u, fluid.p, fluid.surface
    r = fem.Function(V)
    A_vv = dolfinx.fem.petsc.assemble_matrix(a_f[0][0])
    A_vv.assemble()
    A_vp = dolfinx.fem.petsc.assemble_matrix(a_f[0][1])
    A_vp.assemble()
    rv = r.x.petsc_vec
    A_vv.mult(v.x.petsc_vec, rv)
    A_vp.multAdd(p.x.petsc_vec, rv, rv)
    rv.axpy(-1.0, f_v.x.petsc_vec)
    A_vv.destroy()
    A_vp.destroy()
    r.x.scatter_forward()
    force = -r.x.array.reshape(-1, 2)
    n_own_f = V.dofmap.index_map.size_local
    own_bar = bar_dofs_f[bar_dofs_f < n_own_f]
    total_force = comm.allreduce(force[own_bar].sum(axis=0), op=MPI.SUM)
    # transfer to the solid through the parent grid's Q2 dofs
    Vp = fem.functionspace(parent, ("Lagrange", 2))
    return total_force, Vp, forces_on_parent(force, V, fluid_cells, Vp, [bar_dofs_f])


def solve_solid(
    sm: dmesh.Mesh,
    params: Parameters,
    element: str,
    on_bar: Callable,
    tol: float,
    nodal: tuple[fem.FunctionSpace, dmesh.EntityMap, dolfinx.la.Vector],
    comm: MPI.Comm,
    t: Timings,
) -> tuple[Mixed, npt.NDArray[np.float64]]:
    """Incompressible linear elasticity of the bar, pinned at ``y = 0`` (collective).

    Args:
        sm: The solid submesh.
        params: The parameters (``mu``).
        element: The element pair (:data:`ELEMENTS`).
        on_bar: The marker of the bar's surface.
        tol: Geometric tolerance.
        nodal: ``(Vp, solid_cells, forces)``: the parent grid's Q2 space, the
            solid's cells -> parent cells, and the fluid's forces at ``Vp``'s nodes.
        comm: Communicator of the reference.
        t: Where to accumulate the time of each phase.

    Returns:
        The solved problem (``load``: the nodal forces, the pinned nodes' share
        removed) and the sum of the forces at the bar-surface nodes, pinned
        corners included (the same on every rank).
    """
    Vp, solid_cells, val = nodal
    arr = val.array.reshape(-1, 3)
    with t.phase("solid assembly"):
        W = fem.functionspace(sm, ("Lagrange", 2, (2,)))
        R = fem.functionspace(sm, _pressure_element(sm, element))
        mu = fem.Constant(sm, default_scalar_type(params.mu))
        a_uu, a_up, a_pu = elasticity_blocks(W, R, mu)
        a_s = fem.form([[a_uu, a_up], [a_pu, None]])
        pinned = fem.locate_dofs_geometrical(W, lambda x: np.isclose(x[1], 0.0, atol=tol))
        bc_s = fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), pinned, W)
        bar_dofs_s = fem.locate_dofs_geometrical(W, on_bar)
        sdofs, spdofs = parent_dofs(W, solid_cells, Vp, bar_dofs_s)
        load = fem.Function(W, name="load")
        got = arr[spdofs]
        if not np.all(got[:, 2] > 0):
            raise RuntimeError("an interface node of the solid received no fluid force")
        load.x.array.reshape(-1, 2)[sdofs] = got[:, :2]
        bc_s.set(load.x.array)  # the pinned nodes' share goes to the support
        n_own_s = W.dofmap.index_map.size_local
        own_s = sdofs[sdofs < n_own_s]
        load_total = comm.allreduce(load.x.array.reshape(-1, 2)[own_s].sum(axis=0), op=MPI.SUM)
        b_s = block_vector([load, fem.Function(R)])
    u, ps = fem.Function(W, name="displacement"), fem.Function(R, name="solid_pressure")
    with t.phase("solid solve"):
        solve_blocks(a_s, b_s, [u, ps], [bc_s], "solid")
    return Mixed(W, R, a_s, load, u, ps, sdofs), load_total


def strains(u: fem.Function) -> tuple[fem.FunctionSpace, npt.NDArray[np.float64]]:
    """The lumped L2 projection of ``eps(u)`` onto vector Q2: ``int(eps phi_i) / int(phi_i)``.

    Returns:
        The space ``T`` (vector Q2, ``(eps11, eps22, eps12)``) and the owned nodal
        values, shape ``(n_owned, 3)``.
    """
    sm = u.function_space.mesh
    T = fem.functionspace(sm, ("Lagrange", 2, (3,)))
    tt = ufl.TestFunction(T)
    num = dolfinx.fem.petsc.assemble_vector(fem.form(ufl.inner(strain_components(u), tt) * ufl.dx))
    den = dolfinx.fem.petsc.assemble_vector(
        fem.form(ufl.inner(ufl.as_vector([1.0, 1.0, 1.0]), tt) * ufl.dx)
    )
    for vec in (num, den):
        vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    num.pointwiseDivide(num, den)
    n_own_t = T.dofmap.index_map.size_local
    eps = num.getArray(readonly=True).reshape(-1, 3)[:n_own_t].copy()
    num.destroy()
    den.destroy()
    return T, eps


def _gather(comm: MPI.Comm, *arrays: npt.NDArray) -> list[npt.NDArray]:
    """Concatenate per-process arrays on every process (rank order)."""
    return [np.concatenate(comm.allgather(np.asarray(a))) for a in arrays]


def left_side(
    u: fem.Function,
    strain: tuple[fem.FunctionSpace, npt.NDArray[np.float64]],
    x0: float,
    tol: float,
    comm: MPI.Comm,
) -> dict[str, Any]:
    """The displacement and the strains at the solid nodes on ``x = x0``, sorted by ``y``.

    Args:
        u: The displacement.
        strain: :func:`strains` of ``u``.
        x0: The bar's left side.
        tol: Geometric tolerance.
        comm: Communicator of the reference.

    Returns:
        ``y`` and ``ux_uy`` (n, 2), ``du`` (``|u|``) and ``eps`` (n, 3) at those
        nodes, and ``umax`` (the largest ``|u|`` over the solid); the same on every rank.
    """
    W, (T, eps) = u.function_space, strain
    n_own_s = W.dofmap.index_map.size_local
    n_own_t = T.dofmap.index_map.size_local
    xw = W.tabulate_dof_coordinates()[:n_own_s]
    xt = T.tabulate_dof_coordinates()[:n_own_t]
    uu = u.x.array.reshape(-1, 2)[:n_own_s]
    left = np.flatnonzero(np.isclose(xw[:, 0], x0, atol=tol))
    left_t = np.flatnonzero(np.isclose(xt[:, 0], x0, atol=tol))
    ys, uxy = _gather(comm, xw[left, 1], uu[left])
    yt, et = _gather(comm, xt[left_t, 1], eps[left_t])
    order, order_t = np.argsort(ys, kind="stable"), np.argsort(yt, kind="stable")
    ys, uxy, yt, et = ys[order], uxy[order], yt[order_t], et[order_t]
    if not np.allclose(ys, yt, rtol=0.0, atol=tol):
        raise RuntimeError("strain and displacement nodes differ on the left side")
    du = np.linalg.norm(uxy, axis=1)
    umax = comm.allreduce(float(np.max(np.linalg.norm(uu, axis=1), initial=0.0)), op=MPI.MAX)
    return {"y": ys, "ux_uy": uxy, "du": du, "eps": et, "umax": umax}
