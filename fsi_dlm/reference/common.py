# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What the body-fitted references share: dof maps of sub-spaces, one MUMPS solve, results folders.

:func:`parent_dofs` matches a submesh's dofs with its parent's at the same
nodes, by which :func:`forces_on_parent` moves the consistent fluid forces from
the fluid's interface nodes to the solids' through a space on the whole mesh;
:func:`solve_blocks` is one block solve with the DLM/FD solver's ``lu`` options;
:func:`prepare_output` creates a results folder or says why it cannot.
"""

from pathlib import Path

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt

import dolfinx
import dolfinx.fem.petsc
import dolfinx.la
from dolfinx import fem
from dolfinx import mesh as dmesh
from fsi_dlm.engine.solver_options import SOLVER_OPTIONS, scoped_options
from fsi_dlm.errors import ConfigError

__all__ = [
    "PREFIX",
    "block_vector",
    "constant",
    "forces_on_parent",
    "parent_dofs",
    "prepare_output",
    "solve_blocks",
]

#: PETSc options prefix of the references' solvers.
PREFIX = "fsi_dlm_reference_"


def constant(msh: dmesh.Mesh, value) -> fem.Constant:
    """A constant on ``msh`` holding ``value`` (a number or a vector)."""
    return fem.Constant(msh, np.asarray(value, dtype=dolfinx.default_scalar_type))


def parent_dofs(
    V: fem.FunctionSpace, cell_map: dmesh.EntityMap, P: fem.FunctionSpace, wanted: npt.NDArray
) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]:
    """Match the ``wanted`` local (block) dofs of ``V`` to the dofs of ``P`` at the same node.

    ``V`` lives on a submesh, ``P`` (same scalar element) on its parent. The
    match is made within each cell holding a wanted dof, by dof coordinates,
    so it depends on no ordering convention.

    Returns:
        ``(v_dofs, p_dofs)``: local block dofs of ``V`` and of ``P`` at the same nodes.
    """
    flag = np.zeros(V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts, dtype=bool)
    flag[wanted] = True
    dofs_v = V.dofmap.list
    cells = np.flatnonzero(flag[dofs_v].any(axis=1)).astype(np.int32)
    if cells.size == 0:
        return np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32)
    pcells = cell_map.sub_topology_to_topology(cells, False)
    dv, dp = dofs_v[cells], P.dofmap.list[pcells]
    xv, xp = V.tabulate_dof_coordinates(), P.tabulate_dof_coordinates()
    dist = np.linalg.norm(xv[dv][:, :, None, :] - xp[dp][:, None, :, :], axis=3)
    perm = np.argmin(dist, axis=2)
    h = np.linalg.norm(xv[dv][:, 0] - xv[dv][:, -1], axis=1)
    if not np.all(
        np.take_along_axis(dist, perm[:, :, None], axis=2)[:, :, 0] <= 1e-10 * h[:, None]
    ):
        raise RuntimeError("submesh and parent dofs do not coincide")
    mapped = np.take_along_axis(dp, perm, axis=1)
    keep = flag[dv]
    v_dofs, p_dofs = dv[keep], mapped[keep]
    _, first = np.unique(v_dofs, return_index=True)
    return v_dofs[first].astype(np.int32), p_dofs[first].astype(np.int32)


def forces_on_parent(
    force: npt.NDArray[np.float64],
    V: fem.FunctionSpace,
    cell_map: dmesh.EntityMap,
    P: fem.FunctionSpace,
    dof_sets: list[npt.NDArray[np.int32]],
) -> dolfinx.la.Vector:
    """Nodal forces at some dofs of a submesh's space, moved to the same nodes of the parent's.

    ``force`` holds the forces at every local node of ``V`` (shape ``(n, 2)``, ghosts
    up to date); those at each set of ``dof_sets`` are written at the matching
    nodes of ``P`` (:func:`parent_dofs`) with a count, summed on the owners over the
    processes that hold the node, averaged there, and sent back to the ghosts.

    Returns:
        The vector of ``P``'s nodes, ``(fx, fy, count)`` per node (count 0: no
        force arrived there); its ``array.reshape(-1, 3)`` holds them.
    """
    val = dolfinx.la.vector(P.dofmap.index_map, bs=3)  # (fx, fy, 1) per node
    arr = val.array.reshape(-1, 3)
    for dofs in dof_sets:
        v_dofs, p_dofs = parent_dofs(V, cell_map, P, dofs)
        arr[p_dofs, :2] = force[v_dofs]
        arr[p_dofs, 2] = 1.0
    val.scatter_reverse(dolfinx.la.InsertMode.add)
    own = arr[: P.dofmap.index_map.size_local]
    hit = own[:, 2] > 0
    own[hit, :2] /= own[hit, 2:3]
    val.scatter_forward()
    return val


def solve_blocks(a, b: PETSc.Vec, functions: list[fem.Function], bcs, name: str) -> None:
    """Assemble the block matrix ``a`` with ``bcs``; solve ``A x = b`` into ``functions``.

    ``b`` is destroyed. The solver options are those of the DLM/FD solver's
    ``lu`` strategy, under the prefix ``fsi_dlm_reference_<name>_``.
    """
    A = dolfinx.fem.petsc.assemble_matrix(a, bcs=bcs, kind="mpi")
    A.assemble()
    x = dolfinx.fem.petsc.create_vector([f.function_space for f in functions], kind="mpi")
    ksp = PETSc.KSP().create(A.getComm())
    prefix = f"{PREFIX}{name}_"
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    with scoped_options(prefix, SOLVER_OPTIONS["lu"]):
        ksp.setFromOptions()
        ksp.solve(b, x)
    reason = ksp.getConvergedReason()
    ksp.destroy()
    A.destroy()
    if reason < 0:
        raise RuntimeError(f"{name} solve failed (KSP reason {reason})")
    x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    dolfinx.fem.petsc.assign(x, functions)
    for f in functions:
        f.x.scatter_forward()
    b.destroy()
    x.destroy()


def block_vector(funcs: list[fem.Function]) -> PETSc.Vec:
    """A monolithic block vector holding the owned values of ``funcs``."""
    x = dolfinx.fem.petsc.create_vector([f.function_space for f in funcs], kind="mpi")
    dolfinx.fem.petsc.assign(funcs, x)
    return x


def prepare_output(outdir: Path, comm: MPI.Comm) -> None:
    """Create the results folder ``outdir`` on rank 0 (collective).

    Raises:
        ConfigError: On every rank, if it exists and is not a folder or cannot be created.
    """
    problem = None
    if comm.rank == 0:
        try:
            outdir.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            problem = f"output = {str(outdir)!r}: exists and is not a folder"
        except OSError as e:
            problem = f"output = {str(outdir)!r}: cannot be created ({e.strerror})"
    problem = comm.bcast(problem, root=0)
    if problem:
        raise ConfigError(problem)
