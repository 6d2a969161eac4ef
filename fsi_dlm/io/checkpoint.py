# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Checkpoints of the pseudo-time state that survive a change of process count.

The state of the loop is small: the total solid displacement (one vector
per solid node), the total solid pressure (one value per solid cell), the
step count, the t_c history and the reference norm of eq. (30). It is
gathered to rank 0 and stored in one ``.npz`` keyed by the undeformed
coordinates of the nodes and cell midpoints, so a run can resume on any
number of processes: each process picks its own dofs by coordinate.

Why not adios4dolfinx: its 0.11 release installs only against a
``fenics-dolfinx`` distribution and the ``adios2`` Python bindings, neither
of which the ``dolfinx-solver-real`` wheel stack provides; the solid state is
a few thousand numbers, for which a gathered ``.npz`` is simpler and as
portable. The file is written atomically (temporary name, then rename).
"""

import io
import json
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

from dolfinx import fem
from fsi_dlm.io.files import atomic_write_bytes

__all__ = ["CheckpointError", "load", "save"]

FILENAME = "checkpoint.npz"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing or does not fit the run."""


def _keys(coords: npt.NDArray[np.float64]) -> npt.NDArray[np.complex128]:
    """Sortable keys of 2D points: ``x + i y`` rounded to 1e-10."""
    c = np.round(coords[:, :2], 10)
    return c[:, 0] + 1j * c[:, 1]


def _gather(f: fem.Function) -> tuple[npt.NDArray, npt.NDArray]:
    V = f.function_space
    n = V.dofmap.index_map.size_local
    bs = V.dofmap.index_map_bs
    local = (V.tabulate_dof_coordinates()[:n, :2], f.x.array.reshape(-1, bs)[:n])
    comm = V.mesh.comm
    coords = np.concatenate(comm.allgather(local[0]))
    values = np.concatenate(comm.allgather(local[1]))
    order = np.argsort(_keys(coords), kind="stable")
    return coords[order], values[order]


def _scatter(f: fem.Function, coords: npt.NDArray, values: npt.NDArray, name: str) -> None:
    V = f.function_space
    bs = V.dofmap.index_map_bs
    keys = _keys(coords)
    mine = _keys(V.tabulate_dof_coordinates())
    idx = np.searchsorted(keys, mine)
    idx = np.clip(idx, 0, keys.size - 1)
    if keys.size == 0 or not np.all(keys[idx] == mine):
        raise CheckpointError(f"checkpoint field {name!r} does not match this mesh")
    f.x.array[:] = values[idx].reshape(-1, bs).ravel()
    f.x.scatter_forward()


def _as_list(f: fem.Function | list[fem.Function]) -> list[fem.Function]:
    return list(f) if isinstance(f, (list, tuple)) else [f]


def _suffix(i: int) -> str:
    """Key suffix of solid ``i`` (none for the first: checkpoints of one solid stay as before)."""
    return "" if i == 0 else f"_{i}"


def save(
    path: Path,
    u: fem.Function | list[fem.Function],
    ps: fem.Function | list[fem.Function],
    state: dict[str, Any],
    comm: MPI.Comm | None = None,
) -> None:
    """Write the solid state (one or several solids) and loop ``state`` to ``path`` atomically.

    ``comm`` (the solids' by default) is needed for a run without solids.

    Note:
        Collective.
    """
    us, pss = _as_list(u), _as_list(ps)
    arrays = {}
    for i, (ui, pi) in enumerate(zip(us, pss, strict=True)):
        cu, vu = _gather(ui)
        cp, vp = _gather(pi)
        k = _suffix(i)
        arrays.update({f"u_coords{k}": cu, f"u{k}": vu, f"p_coords{k}": cp, f"p{k}": vp})
    comm = comm if comm is not None else us[0].function_space.mesh.comm
    if comm.rank == 0:
        buf = io.BytesIO()
        np.savez(
            buf,
            **arrays,
            state=np.frombuffer(json.dumps(state).encode(), dtype=np.uint8),
        )
        atomic_write_bytes(path, buf.getvalue())
    comm.Barrier()


def load(
    path: Path,
    u: fem.Function | list[fem.Function],
    ps: fem.Function | list[fem.Function],
    comm: MPI.Comm | None = None,
) -> dict[str, Any]:
    """Read a checkpoint into ``u`` and ``ps`` (one or several solids); return the loop state.

    ``comm`` (the solids' by default) is needed for a run without solids.

    Raises:
        CheckpointError: If the file is missing, unreadable or for other meshes.

    Note:
        Collective.
    """
    us, pss = _as_list(u), _as_list(ps)
    comm = comm if comm is not None else us[0].function_space.mesh.comm
    data = None
    error = None
    if comm.rank == 0:
        try:
            with np.load(path) as z:
                data = {k: z[k] for k in z.files}
            data["state"] = json.loads(bytes(data["state"]).decode())
        except FileNotFoundError:
            error = f"no checkpoint at {path}"
        except Exception as e:  # a damaged file: report it in words
            error = f"checkpoint {path} cannot be read ({e})"
    error = comm.bcast(error, root=0)
    if error:
        raise CheckpointError(error)
    data = comm.bcast(data, root=0)
    for i, (ui, pi) in enumerate(zip(us, pss, strict=True)):
        k = _suffix(i)
        if f"u{k}" not in data:
            raise CheckpointError(f"checkpoint {path} holds fewer solids than this run")
        _scatter(ui, data[f"u_coords{k}"], data[f"u{k}"], f"displacement {i}")
        _scatter(pi, data[f"p_coords{k}"], data[f"p{k}"], f"solid pressure {i}")
    return data["state"]
