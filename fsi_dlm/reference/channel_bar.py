# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Body-fitted reference solution of the linearised steady channel-bar problem.

This is the independent check of the DLM/FD solver (issue 4): the same
physics as ``fsi_dlm/data/bodyfitted_base.json``, computed in the project.

1. Stokes flow (viscosity ``eta``, traction ``sigma n = -dp n`` on ``x = 0``,
   zero traction on ``x = L``, no-slip on ``y = 0`` and ``y = H``) around the
   fixed, undeformed bar ``[x_c - w/2, x_c + w/2] x [0, h_b]`` with no-slip on
   its surface, on a conforming grid of the channel with the bar cut out.
2. The consistent fluid reaction forces on the bar surface: the residual of
   the Stokes momentum equations at the bar-surface velocity dofs, assembled
   with the solution but without the no-slip condition on the bar. Their sum
   is the total force of the fluid on the bar.
3. Incompressible linear elasticity (``mu = E/3``, displacement-pressure
   mixed form) of the bar, pinned at ``y = 0``, loaded by these nodal forces.

Meshes. One structured quadrilateral *parent* grid of the whole channel with
``cells_per_unit`` cells per unit length; the bar edges must lie on its grid
lines (:class:`~fsi_dlm.errors.ConfigError` otherwise). The fluid and the
solid meshes are the submeshes of the cells outside and inside the bar
(``dolfinx.mesh.create_submesh``), so both live on the same partition and
their nodes coincide on the interface. Both displacement and velocity are
vector Q2, so the consistent nodal forces transfer dof to dof: every
interface dof of either submesh is mapped, cell by cell, to the dof of a Q2
space on the parent grid at the same node; the fluid's values are gathered on
the parent dofs' owners and sent to every process holding them, whatever the
partition (a process may hold an interface node in a solid cell but not in
any fluid cell). The transfer is therefore exact and the results agree with
the serial ones to round-off under ``mpirun``.

Elements. ``TH`` is Taylor-Hood Q2-Q1 (continuous pressure), ``Q2P1`` is Q2
velocity/displacement with a discontinuous linear pressure (basix ``DPC`` 1,
the paper's fluid element). Both pairs satisfy the inf-sup condition on
quadrilateral (here affine, rectangular) meshes, so both are stable for
Stokes flow and for incompressible (nu = 1/2) elasticity, which is the same
saddle-point problem with ``mu`` in place of ``eta``; neither locks. The
default is ``TH`` for both the fluid and the solid, the discretisation of
the shipped reference. With the same pair in both problems the fluid and the
solid blocks are the same UFL forms up to the name of the constant, so they
share their compiled kernels (:func:`fsi_dlm.forms.stokes_blocks` and
:func:`fsi_dlm.forms.elasticity_blocks`).

Strains are the lumped L2 projection of ``eps(u)`` onto the vector Q2 space
of the bar: ``eps_i = int(eps(u) phi_i) / int(phi_i)`` per node (the Q2
row sums are positive on quadrilaterals), an assembled quantity and so
independent of the partition.
"""

import logging
from pathlib import Path
from typing import Any

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import basix.ufl
import dolfinx
import dolfinx.fem.petsc
import dolfinx.la
import ufl
from dolfinx import default_scalar_type, fem
from dolfinx import mesh as dmesh
from fsi_dlm import __version__
from fsi_dlm.errors import ConfigError
from fsi_dlm.forms import elasticity_blocks, inlet_traction, stokes_blocks, strain_components
from fsi_dlm.io.files import atomic_write_json
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.reference.common import _block_vector, _parent_dofs, _solve
from fsi_dlm.timing import Timings

__all__ = [
    "ELEMENTS",
    "aligned_cells",
    "compare_with_reference",
    "create_meshes",
    "solve_reference",
    "write_summary",
]

logger = logging.getLogger(__name__)

#: Element pairs (velocity or displacement, pressure) by name.
ELEMENTS: dict[str, str] = {
    "TH": "Taylor-Hood Q2-Q1 (continuous pressure)",
    "Q2P1": "Q2-P1disc (basix DPC degree 1 pressure)",
}

_INLET = 1


def aligned_cells(value: float, cells_per_unit: int, name: str) -> int:
    """Number of grid cells in ``value``, which must be a whole number of them.

    Args:
        value: A length or coordinate (``L``, ``H``, a bar edge).
        cells_per_unit: Grid cells per unit length.
        name: What ``value`` is, for the error message.

    Returns:
        ``round(value * cells_per_unit)``.

    Raises:
        ConfigError: If ``value`` is not on a grid line (relative tolerance 1e-9).
    """
    n = value * cells_per_unit
    k = round(n)
    if abs(n - k) > 1e-9 * max(1.0, abs(n)):
        raise ConfigError(
            f"{name} = {value:g} is not on a grid line of {cells_per_unit} cells per unit "
            f"length ({name} x {cells_per_unit} = {n:g} is not an integer): the body-fitted "
            "grid needs every bar edge and the channel size on grid lines; choose "
            "cells_per_unit accordingly"
        )
    return int(k)


def _grid(params: Parameters, cells_per_unit: int) -> tuple[int, int]:
    """Check the grid alignment and return the parent grid's ``(nx, ny)``."""
    if (
        isinstance(cells_per_unit, bool)
        or int(cells_per_unit) != cells_per_unit
        or cells_per_unit < 1
    ):
        raise ConfigError(f"cells_per_unit = {cells_per_unit!r}: must be a positive integer")
    (x0, _), (x1, y1) = bar_box(params)
    nx = aligned_cells(params.length, cells_per_unit, "length")
    ny = aligned_cells(params.height, cells_per_unit, "height")
    for value, name in (
        (x0, "bar left edge x_c - w/2"),
        (x1, "bar right edge x_c + w/2"),
        (y1, "bar_height"),
    ):
        aligned_cells(value, cells_per_unit, name)
    return nx, ny


def create_meshes(
    comm: MPI.Comm, params: Parameters, cells_per_unit: int
) -> tuple[dmesh.Mesh, dmesh.Mesh, dmesh.EntityMap, dmesh.Mesh, dmesh.EntityMap]:
    """The parent grid of the channel and its fluid and solid submeshes.

    Args:
        comm: Communicator the meshes are distributed over.
        params: Validated parameters (channel and bar geometry).
        cells_per_unit: Grid cells per unit length.

    Returns:
        ``(parent, fluid, fluid_cells, solid, solid_cells)``: the entity maps
        take local submesh cells to local parent cells.

    Raises:
        ConfigError: If the bar edges or the channel size are not on grid lines.

    Note:
        Collective.
    """
    nx, ny = _grid(params, cells_per_unit)
    (x0, _), (x1, y1) = bar_box(params)
    parent = dmesh.create_rectangle(
        comm,
        [np.array([0.0, 0.0]), np.array([params.length, params.height])],
        [nx, ny],
        dmesh.CellType.quadrilateral,
    )
    tdim = parent.topology.dim
    imap = parent.topology.index_map(tdim)
    cells = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    mid = dmesh.compute_midpoints(parent, tdim, cells)
    inside = (mid[:, 0] > x0) & (mid[:, 0] < x1) & (mid[:, 1] < y1)
    fluid, fluid_cells, _, _ = dmesh.create_submesh(parent, tdim, cells[~inside])
    solid, solid_cells, _, _ = dmesh.create_submesh(parent, tdim, cells[inside])
    return parent, fluid, fluid_cells, solid, solid_cells


def _pressure_element(msh: dmesh.Mesh, element: str) -> Any:
    if element == "TH":
        return basix.ufl.element("Lagrange", msh.basix_cell(), 1)
    if element == "Q2P1":
        return basix.ufl.element("DPC", msh.basix_cell(), 1)
    raise ConfigError(f"element = {element!r}: must be one of {', '.join(ELEMENTS)}")


def _gather(comm: MPI.Comm, *arrays: npt.NDArray) -> list[npt.NDArray]:
    """Concatenate per-process arrays on every process (rank order)."""
    return [np.concatenate(comm.allgather(np.asarray(a))) for a in arrays]


def solve_reference(
    params: Parameters,
    cells_per_unit: int,
    comm: MPI.Comm = MPI.COMM_WORLD,
    fluid_element: str = "TH",
    solid_element: str = "TH",
    timings: Timings | None = None,
) -> dict[str, Any]:
    """Solve the body-fitted linearised problem and return its global results.

    Args:
        params: Validated parameters (``dp``, ``E``, ``eta`` and the geometry).
        cells_per_unit: Grid cells per unit length (the bar edges must lie on
            grid lines).
        comm: Communicator.
        fluid_element: ``"TH"`` (Q2-Q1) or ``"Q2P1"`` (Q2-P1disc) for the fluid.
        solid_element: The same choice for the solid.
        timings: Where to accumulate the time of each phase.

    Returns:
        The same dictionary on every process, with keys ``left_side`` (lists
        ``y, ux, uy, du, eps11, eps22, eps12`` at the solid nodes on
        ``x = x_c - w/2``, sorted by ``y``), ``top_left`` (``ux, uy, du`` at
        ``(x_c - w/2, h_b)``), ``force_on_bar`` (``x, y``: the total fluid
        force, the sum of the nodal forces at every bar-surface node, the two
        bottom corners included, as in the shipped reference; those corners
        also carry the bottom wall's reaction over their basis functions'
        support, ``-(p(x0) + p(x1)) h / 6`` in ``y``, which vanishes as the
        grid is refined), ``load_on_solid`` (the same sum without the pinned
        corners: what the solid carries), ``dofs``, ``max_displacement``,
        ``timings`` (seconds per phase, the maximum over processes) and
        ``discretisation``.

    Raises:
        ConfigError: If the bar is not aligned with the grid or an element is unknown.

    Note:
        Collective.
    """
    for name, el in (("fluid_element", fluid_element), ("solid_element", solid_element)):
        if el not in ELEMENTS:
            raise ConfigError(f"{name} = {el!r}: must be one of {', '.join(ELEMENTS)}")
    t = timings if timings is not None else Timings()
    (x0, _), (x1, y1) = bar_box(params)
    L, H = params.length, params.height
    tol = 1e-10 * max(L, H)

    with t.phase("mesh"):
        parent, fm, fluid_cells, sm, solid_cells = create_meshes(comm, params, cells_per_unit)

    def on_bar(x):
        side = (np.isclose(x[0], x0, atol=tol) | np.isclose(x[0], x1, atol=tol)) & (
            x[1] <= y1 + tol
        )
        top = np.isclose(x[1], y1, atol=tol) & (x[0] >= x0 - tol) & (x[0] <= x1 + tol)
        return side | top

    # -- fluid ----------------------------------------------------------------------------
    with t.phase("fluid assembly"):
        V = fem.functionspace(fm, ("Lagrange", 2, (2,)))
        Q = fem.functionspace(fm, _pressure_element(fm, fluid_element))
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
        b_f = _block_vector([rhs_v, fem.Function(Q)])
    v, p = fem.Function(V, name="velocity"), fem.Function(Q, name="pressure")
    with t.phase("fluid solve"):
        _solve(a_f, b_f, [v, p], [bc_f], "fluid")

    # -- reaction forces: residual of the momentum rows without the bar's no-slip ---------
    with t.phase("reaction"):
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
        # force of the fluid on the bar = minus the fluid's reaction (outward normal
        # of the fluid points into the bar)
        force = -r.x.array.reshape(-1, 2)
        n_own_f = V.dofmap.index_map.size_local
        own_bar = bar_dofs_f[bar_dofs_f < n_own_f]
        total_force = comm.allreduce(force[own_bar].sum(axis=0), op=MPI.SUM)

        # transfer to the solid through the parent grid's Q2 dofs
        Vp = fem.functionspace(parent, ("Lagrange", 2))
        imap_p = Vp.dofmap.index_map
        val = dolfinx.la.vector(imap_p, bs=3)  # (fx, fy, 1) per node
        fdofs, pdofs = _parent_dofs(V, fluid_cells, Vp, bar_dofs_f)
        arr = val.array.reshape(-1, 3)
        arr[pdofs, :2] = force[fdofs]
        arr[pdofs, 2] = 1.0
        val.scatter_reverse(dolfinx.la.InsertMode.add)
        n_own_p = imap_p.size_local
        own = arr[:n_own_p]
        hit = own[:, 2] > 0
        own[hit, :2] /= own[hit, 2:3]
        val.scatter_forward()

    # -- solid ----------------------------------------------------------------------------
    with t.phase("solid assembly"):
        W = fem.functionspace(sm, ("Lagrange", 2, (2,)))
        R = fem.functionspace(sm, _pressure_element(sm, solid_element))
        mu = fem.Constant(sm, default_scalar_type(params.mu))
        a_uu, a_up, a_pu = elasticity_blocks(W, R, mu)
        a_s = fem.form([[a_uu, a_up], [a_pu, None]])
        pinned = fem.locate_dofs_geometrical(W, lambda x: np.isclose(x[1], 0.0, atol=tol))
        bc_s = fem.dirichletbc(np.zeros(2, dtype=default_scalar_type), pinned, W)
        bar_dofs_s = fem.locate_dofs_geometrical(W, on_bar)
        sdofs, spdofs = _parent_dofs(W, solid_cells, Vp, bar_dofs_s)
        load = fem.Function(W, name="load")
        got = arr[spdofs]
        if not np.all(got[:, 2] > 0):
            raise RuntimeError("an interface node of the solid received no fluid force")
        load.x.array.reshape(-1, 2)[sdofs] = got[:, :2]
        bc_s.set(load.x.array)  # the pinned nodes' share goes to the support
        n_own_s = W.dofmap.index_map.size_local
        own_s = sdofs[sdofs < n_own_s]
        load_total = comm.allreduce(load.x.array.reshape(-1, 2)[own_s].sum(axis=0), op=MPI.SUM)
        b_s = _block_vector([load, fem.Function(R)])
    u, ps = fem.Function(W, name="displacement"), fem.Function(R, name="solid_pressure")
    with t.phase("solid solve"):
        _solve(a_s, b_s, [u, ps], [bc_s], "solid")

    # -- strains: lumped L2 projection onto vector Q2 -------------------------------------
    with t.phase("strain"):
        T = fem.functionspace(sm, ("Lagrange", 2, (3,)))
        tt = ufl.TestFunction(T)
        num = dolfinx.fem.petsc.assemble_vector(
            fem.form(ufl.inner(strain_components(u), tt) * ufl.dx)
        )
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

    # -- global results -------------------------------------------------------------------
    with t.phase("output"):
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

        def size(S):
            return S.dofmap.index_map.size_global * S.dofmap.index_map_bs

        dofs = {
            "fluid_velocity": size(V),
            "fluid_pressure": size(Q),
            "solid_displacement": size(W),
            "solid_pressure": size(R),
        }
        dofs["fluid"] = dofs["fluid_velocity"] + dofs["fluid_pressure"]
        dofs["solid"] = dofs["solid_displacement"] + dofs["solid_pressure"]
        dofs["total"] = dofs["fluid"] + dofs["solid"]
    times = t.as_dict()
    times = {k: comm.allreduce(val_, op=MPI.MAX) for k, val_ in sorted(times.items())}
    return {
        "left_side": {
            "x": x0,
            "y": ys.tolist(),
            "ux": uxy[:, 0].tolist(),
            "uy": uxy[:, 1].tolist(),
            "du": du.tolist(),
            "eps11": et[:, 0].tolist(),
            "eps22": et[:, 1].tolist(),
            "eps12": et[:, 2].tolist(),
        },
        "top_left": {
            "x": x0,
            "y": y1,
            "ux": float(uxy[-1, 0]),
            "uy": float(uxy[-1, 1]),
            "du": float(du[-1]),
        },
        "force_on_bar": {"x": float(total_force[0]), "y": float(total_force[1])},
        "load_on_solid": {"x": float(load_total[0]), "y": float(load_total[1])},
        "max_displacement": umax,
        "dofs": dofs,
        "timings": times,
        "discretisation": {
            "cells_per_unit": int(cells_per_unit),
            "fluid_element": fluid_element,
            "solid_element": solid_element,
            "fluid_cells": fm.topology.index_map(2).size_global,
            "solid_cells": sm.topology.index_map(2).size_global,
        },
    }


def compare_with_reference(
    result: dict[str, Any], reference: dict[str, Any], y_min: float = 0.05
) -> dict[str, float]:
    """Relative errors of a left-side profile against the shipped reference.

    Args:
        result: A :func:`solve_reference` result (or its ``summary.json``).
        reference: The shipped profile (:func:`fsi_dlm.reference.base_profile.bodyfitted_base`).
        y_min: Points below this height, near the pinned base where ``|u|`` is
            tiny, are left out of the maximum.

    Returns:
        ``top_left`` (signed relative error of ``|u|`` at the top-left
        corner), ``max_profile`` (largest relative error of ``|u|`` over the
        points with ``y >= y_min``), ``force_x`` and ``force_y`` (signed
        relative errors of the total force) and ``points`` (points compared).
        The reference is interpolated linearly at the result's nodes, which
        are reference nodes for 20, 40, 80 and 160 cells per unit length.
    """
    side = result["left_side"]
    y, du = np.asarray(side["y"]), np.asarray(side["du"])
    ref_du = np.interp(y, reference["y"], reference["du"])
    rel = (du - ref_du) / np.where(ref_du > 0, ref_du, np.inf)
    keep = y >= y_min
    fr, f = reference["force_on_bar"], result["force_on_bar"]
    return {
        "top_left": float(rel[-1]),
        "max_profile": float(np.max(np.abs(rel[keep]), initial=0.0)),
        "force_x": float(f["x"] / fr["x"] - 1.0),
        "force_y": float(f["y"] / fr["y"] - 1.0),
        "points": int(np.count_nonzero(keep)),
    }


#: option -> (Parameters field, help)
PARAMETER_OPTIONS: dict[str, tuple[str, str]] = {
    "--dp": ("dp", "pressure drop"),
    "--E": ("E", "Young's modulus (nu = 0.5, mu = E/3)"),
    "--eta": ("eta", "fluid viscosity"),
    "--length": ("length", "channel length"),
    "--height": ("height", "channel height"),
    "--bar-center": ("bar_center", "x of the bar's bottom centre"),
    "--bar-width": ("bar_width", "bar width"),
    "--bar-height": ("bar_height", "bar height"),
}


def write_summary(
    outdir: Path, params: Parameters, result: dict[str, Any], comm: MPI.Comm
) -> dict[str, Any]:
    """Write ``outdir/summary.json`` atomically on rank 0 and return its content.

    Args:
        outdir: Existing results folder.
        params: The parameters solved for.
        result: The :func:`solve_reference` result.
        comm: Communicator of the run.

    Note:
        Collective.
    """
    summary = {
        "converged": True,
        "kind": "body-fitted reference (linearised steady state)",
        "parameters": params.to_dict(),
        "discretisation": result["discretisation"],
        "dofs": result["dofs"],
        "mpi_size": comm.size,
        "timings": result["timings"],
        "top_left": result["top_left"],
        "force_on_bar": result["force_on_bar"],
        "load_on_solid": result["load_on_solid"],
        "max_displacement": result["max_displacement"],
        "left_side": result["left_side"],
        "versions": {"fsi_dlm": __version__, "dolfinx": dolfinx.__version__},
    }
    base = Parameters()
    if all(getattr(params, k) == getattr(base, k) for _, (k, _) in PARAMETER_OPTIONS.items()):
        summary["against_shipped_reference"] = compare_with_reference(result, bodyfitted_base())
    atomic_write_json(outdir / "summary.json", summary, comm)
    return summary
