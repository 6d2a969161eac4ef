# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What the body-fitted references share: dof maps of sub-spaces, one MUMPS solve, results folders."""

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
from fsi_dlm.engine.linear_system import SOLVER_OPTIONS, scoped_options
from fsi_dlm.errors import ConfigError

_PREFIX = "fsi_dlm_reference_"


def _parent_dofs(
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


def _solve(a, b: PETSc.Vec, functions: list[fem.Function], bcs, name: str) -> None:
    """Assemble the block matrix ``a`` with ``bcs``; solve ``A x = b`` into ``functions``.

    ``b`` is destroyed. The solver options are those of the DLM/FD solver's
    ``lu`` strategy, under the prefix ``fsi_dlm_reference_<name>_``.
    """
    A = dolfinx.fem.petsc.assemble_matrix(a, bcs=bcs, kind="mpi")
    A.assemble()
    x = dolfinx.fem.petsc.create_vector([f.function_space for f in functions], kind="mpi")
    ksp = PETSc.KSP().create(A.getComm())
    prefix = f"{_PREFIX}{name}_"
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


def _block_vector(funcs: list[fem.Function]) -> PETSc.Vec:
    """A monolithic block vector holding the owned values of ``funcs``."""
    x = dolfinx.fem.petsc.create_vector([f.function_space for f in funcs], kind="mpi")
    dolfinx.fem.petsc.assign(funcs, x)
    return x


def _prepare_output(outdir: Path, comm: MPI.Comm) -> None:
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
