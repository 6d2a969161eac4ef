# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Body-fitted reference solution of the linearised steady channel-bar problem.

This is the independent check of the DLM/FD solver (issue 4): the same
physics as ``fsi_dlm/reference/data/bodyfitted_base.json``, computed in the project.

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

from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

import dolfinx
from dolfinx import mesh as dmesh
from fsi_dlm import __version__
from fsi_dlm.errors import ConfigError
from fsi_dlm.io.files import atomic_write_json
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.reference.channel_bar_steps import (
    ELEMENTS,
    Mixed,
    bar_forces,
    bar_surface,
    left_side,
    solve_fluid,
    solve_solid,
    strains,
)
from fsi_dlm.timing import Timings

__all__ = [
    "PARAMETER_OPTIONS",
    "aligned_cells",
    "compare_with_reference",
    "create_meshes",
    "grid_cells",
    "solve_reference",
    "write_summary",
]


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


def grid_cells(params: Parameters, cells_per_unit: int) -> tuple[int, int]:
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
    nx, ny = grid_cells(params, cells_per_unit)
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


def solve_reference(
    params: Parameters,
    cells_per_unit: int,
    comm: MPI.Comm = MPI.COMM_WORLD,
    fluid_element: str = "TH",
    solid_element: str = "TH",
    timings: Timings | None = None,
) -> dict[str, Any]:
    """Solve the body-fitted linearised problem and return its global results.

    The steps are those of :mod:`fsi_dlm.reference.channel_bar_steps`.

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
    tol = 1e-10 * max(params.length, params.height)
    with t.phase("mesh"):
        parent, fm, fluid_cells, sm, solid_cells = create_meshes(comm, params, cells_per_unit)
    on_bar = bar_surface((x0, x1, y1), tol)
    fluid = solve_fluid(fm, params, fluid_element, on_bar, tol, t)
    with t.phase("reaction"):
        total_force, Vp, nodal = bar_forces(fluid, parent, fluid_cells, comm)
    solid, load_total = solve_solid(
        sm, params, solid_element, on_bar, tol, (Vp, solid_cells, nodal), comm, t
    )
    with t.phase("strain"):
        strain = strains(solid.u)
    with t.phase("output"):
        side = left_side(solid.u, strain, x0, tol, comm)
        dofs = _dofs(fluid, solid)
    times = t.as_dict()
    times = {k: comm.allreduce(val_, op=MPI.MAX) for k, val_ in sorted(times.items())}
    ys, uxy, du, et = side["y"], side["ux_uy"], side["du"], side["eps"]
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
        "max_displacement": side["umax"],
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


def _dofs(fluid: Mixed, solid: Mixed) -> dict[str, int]:
    """The global unknowns of each field, each problem and in all."""

    def size(S):
        return S.dofmap.index_map.size_global * S.dofmap.index_map_bs

    dofs = {
        "fluid_velocity": size(fluid.V),
        "fluid_pressure": size(fluid.Q),
        "solid_displacement": size(solid.V),
        "solid_pressure": size(solid.Q),
    }
    dofs["fluid"] = dofs["fluid_velocity"] + dofs["fluid_pressure"]
    dofs["solid"] = dofs["solid_displacement"] + dofs["solid_pressure"]
    dofs["total"] = dofs["fluid"] + dofs["solid"]
    return dofs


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
