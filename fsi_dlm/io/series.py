# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Time series of the fields during a run (``--save-every``): ``FieldSeries``.

The fields of :func:`fsi_dlm.io.fields.write_fields` at every ``every``-th
pseudo-time step, each as one XDMF file and one VTK collection (``.pvd``,
:mod:`fsi_dlm.io.paraview`) per mesh, the files kept open and one time added
per write.
"""

from pathlib import Path

import dolfinx.io
from fsi_dlm.io.output_fields import OutputFields, file_stems
from fsi_dlm.io.paraview import FluidVTKFields
from fsi_dlm.io.xdmf import MeshName

__all__ = ["FieldSeries"]


class FieldSeries:
    """Time series of the fields, written every ``every`` pseudo-time steps.

    ``series_fluid.xdmf`` holds the XDMF fluid fields of
    :func:`fsi_dlm.io.fields.write_fields` and ``series_solid.xdmf`` the
    solid ones, on the undeformed bar (use Warp By Vector with
    ``displacement`` in ParaView), at ``t = step * dt``; with several solids,
    one ``series_solid_<name>.xdmf`` per solid (names as in
    :func:`fsi_dlm.io.fields.write_fields`). ``series_fluid.pvd`` and
    ``series_solid.pvd`` (``series_solid_<name>.pvd``) hold the same times as
    VTK collections, one dataset per time with all the fields (the fluid's on
    discontinuous Q2 cells, as in ``fluid.pvd``), one ``.pvtu`` and its
    ``.vtu`` pieces per time; a ``.pvd`` is written when the series is closed.
    The files are opened and the XDMF meshes written once; each :meth:`write`
    adds one time. Usable as a context manager and as the ``on_step``
    callback of :meth:`fsi_dlm.engine.solver.DLMSolver.run`.

    Args:
        solver: The solver whose state is written.
        outdir: Output folder (created if missing); the same on every rank.
        every: Write at the steps that are multiples of this (>= 1).

    Raises:
        ValueError: If ``every`` < 1.

    Note:
        Collective: every rank constructs, writes and closes.
    """

    def __init__(self, solver, outdir: Path, every: int):
        if int(every) != every or every < 1:
            raise ValueError(f"every = {every!r}: must be a positive integer")
        self.solver, self.every = solver, int(every)
        self.outdir = Path(outdir)
        comm = solver.comm
        if comm.rank == 0:
            self.outdir.mkdir(parents=True, exist_ok=True)
        comm.Barrier()
        self._fields = OutputFields(solver)
        self._vtk = FluidVTKFields(self._fields)
        stems = [ref for ref, _, _ in file_stems([sf.body for sf in self._fields.solids])]
        grids = [("series_fluid", solver.fluid_mesh, "fluid")]
        grids += [
            (f"series_{ref}", sf.body.mesh, ref)
            for sf, ref in zip(self._fields.solids, stems, strict=True)
        ]
        self.paths = [self.outdir / f"{stem}.xdmf" for stem, _, _ in grids]
        self.vtk_paths = [self.outdir / f"{stem}.pvd" for stem, _, _ in grids]
        self._files = []
        for path, (_, msh, name) in zip(self.paths, grids, strict=True):
            xdmf = dolfinx.io.XDMFFile(comm, str(path), "w")
            with MeshName(msh, name):
                xdmf.write_mesh(msh)
            self._files.append(xdmf)
        self._vtk_files = [dolfinx.io.VTKFile(comm, str(p), "w") for p in self.vtk_paths]
        self.steps: list[int] = []

    def write(self, step: int, force: bool = False) -> bool:
        """Write the current state as time ``step * dt`` if ``step`` is due.

        Args:
            step: Pseudo-time step number.
            force: Write even if ``step`` is not a multiple of ``every``.

        Returns:
            Whether the fields were written.

        Note:
            Collective.
        """
        if self._files is None:
            raise RuntimeError("FieldSeries is closed")
        if (step % self.every and not force) or step in self.steps:
            return False
        t = step * self.solver.params.dt
        self._fields.update()
        fluid, *solids = self._files
        for f in self._fields.fluid_functions():
            fluid.write_function(f, t)
        for xdmf, sf in zip(solids, self._fields.solids, strict=True):
            for f in sf.functions():
                xdmf.write_function(f, t)
        self._vtk.update()
        fluid_vtk, *solids_vtk = self._vtk_files
        fluid_vtk.write_function(self._vtk.functions(), t)
        for vtk, sf in zip(solids_vtk, self._fields.solids, strict=True):
            vtk.write_function(sf.functions(), t)
        self.steps.append(step)
        return True

    def __call__(self, solver, step: int, tc: float) -> None:
        """``on_step`` callback of :meth:`fsi_dlm.engine.solver.DLMSolver.run`."""
        self.write(step)

    def close(self) -> None:
        """Close the files, writing the ``.pvd`` collections (collective; safe to call twice)."""
        if self._files is not None:
            for f in [*self._files, *self._vtk_files]:
                f.close()
            self._files = None

    def __enter__(self) -> "FieldSeries":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
