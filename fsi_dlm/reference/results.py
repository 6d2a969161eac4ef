# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The results folder of a body-fitted reference: ``summary.json`` and one file per solid.

Written into a temporary folder and renamed into place, so that an
interrupted reference leaves no half-written results.
"""

import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

import dolfinx
from dolfinx import fem
from fsi_dlm import __version__
from fsi_dlm.errors import ConfigError
from fsi_dlm.io.files import atomic_write_json
from fsi_dlm.reference.bodyfitted import P2_ORDER
from fsi_dlm.reference.common import prepare_output

__all__ = ["KIND", "write_results"]


KIND = "body-fitted reference (generic: Stokes, then linear elasticity)"


def _jsonable(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return repr(value)


def write_results(
    outdir: Path,
    result: dict[str, Any],
    comm: MPI.Comm,
    problem: str = "",
    parameters: dict[str, Any] | None = None,
    kind: str = KIND,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write ``summary.json`` and the ``solid_<name>`` files into ``outdir`` (collective).

    The files are written into a temporary folder in ``outdir`` and then
    renamed into place. ``kind`` is the summary's ``kind``; ``extra`` (keys and
    values) goes into the summary after ``solids``. Returns the summary.
    """
    outdir = Path(outdir)
    for s in result["solids"]:
        if not re.fullmatch(r"[A-Za-z0-9_.+-]+", s.name):
            raise ConfigError(
                f"solid name {s.name!r}: letters, digits and _ . + - only (file names)"
            )
    prepare_output(outdir, comm)
    tmp = Path(
        comm.bcast(tempfile.mkdtemp(dir=outdir, prefix=".reference-") if comm.rank == 0 else None)
    )
    entries = []
    try:
        for s in result["solids"]:
            entries.append(_write_solid(s, tmp, outdir, comm))
        summary = {
            "kind": kind,
            "problem": problem,
            "parameters": {k: _jsonable(v) for k, v in (parameters or {}).items()},
            "mesh": result["mesh"],
            "dofs": result["dofs"],
            "mpi_size": comm.size,
            "timings": result["timings"],
            "solids": entries,
            **(extra or {}),
            "versions": {"fsi_dlm": __version__, "dolfinx": dolfinx.__version__},
        }
        atomic_write_json(tmp / "summary.json", summary, comm)
        if comm.rank == 0:
            for name in sorted(os.listdir(tmp)):
                os.replace(tmp / name, outdir / name)
        comm.Barrier()
    finally:
        if comm.rank == 0:
            shutil.rmtree(tmp, ignore_errors=True)
    return summary


def _write_solid(s, tmp: Path, outdir: Path, comm: MPI.Comm) -> dict[str, Any]:
    """Write ``solid_<name>.xdmf``/``.h5`` of the solid ``s`` into ``tmp``; its summary entry.

    The ``.h5`` also gets the exact P2 field, group ``/P2`` (written on rank 0). Collective.

    Raises:
        ConfigError: The ``.h5`` cannot be written (named as in ``outdir``).
    """
    import h5py

    msh = s.u.function_space.mesh
    u1 = fem.Function(fem.functionspace(msh, ("Lagrange", 1, (2,))), name="displacement")
    u1.interpolate(s.u)
    stem = f"solid_{s.name}"
    old, msh.name = msh.name, "solid"
    with dolfinx.io.XDMFFile(comm, str(tmp / f"{stem}.xdmf"), "w") as xdmf:
        xdmf.write_mesh(msh)
        xdmf.write_function(u1, 0.0)
    msh.name = old
    comm.Barrier()
    error = None
    if comm.rank == 0:
        try:
            with h5py.File(tmp / f"{stem}.h5", "a") as f:
                f.attrs["solid"] = s.name
                g = f.create_group("P2")
                g.attrs["order"] = P2_ORDER
                g.create_dataset("points", data=s.points)
                g.create_dataset("displacement", data=s.displacement)
                g.create_dataset("cells", data=s.cells)
        except OSError as e:
            error = f"output = {str(outdir)!r}: cannot write {stem}.h5 ({e})"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise ConfigError(error)
    return {
        "name": s.name,
        "dofs": int(s.dofs),
        "force": {"x": s.force[0], "y": s.force[1]},
        "load": {"x": s.load[0], "y": s.load[1]},
        "max_displacement": s.max_displacement,
        "file": f"{stem}.h5",
    }
