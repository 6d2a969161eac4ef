# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The field files of a solved state (XDMF/HDF5, VTK for ParaView, VTX): ``write_fields``.

Everything is nondimensional, in the units of the run parameters
(:class:`fsi_dlm.problems.parameters.Parameters`): lengths (coordinates, displacement) in
the units of the channel size (``height = 1`` by default), pressure, stress,
``dp``, ``E`` and ``eta`` in one stress unit, velocity in length per time with
the time unit ``eta / (stress unit)``, the shear rate in 1 / time; strain is
dimensionless (:data:`fsi_dlm.io.xdmf.UNITS`). The multipliers are point forces (stress units times
length) at the collocation points; their sum is the force of the fluid on
the bar (:func:`fsi_dlm.diagnostics.profiles.force_on_bar`).

Which file for what:

* ParaView: open ``fluid.pvd`` (and ``solid.pvd`` or ``solid_deformed.pvd``):
  each opens as one dataset with all its fields (:mod:`fsi_dlm.io.paraview`),
  the fluid's on discontinuous Q2 cells, so the Q2 velocity and the DPC1
  pressure are exact there. No reader to choose, no ADIOS2 needed.
* Scripts and the picture: the HDF5 files of the XDMF output, read with h5py
  (:func:`fsi_dlm.io.readback.read_h5_fields`); the XDMF files open in
  ParaView too (Xdmf3ReaderS), but as one block per field beside the mesh's,
  as dolfinx writes them.
* VTX (``.bp``, when dolfinx has ADIOS2): the Q2 velocity and the DG1
  pressure and shear rate, for a ParaView built with ADIOS2.

What XDMF can carry (checked with dolfinx 0.11's ``XDMFFile.write_function``):
Lagrange functions of the mesh geometry degree (here degree 1, nodal data)
and cell-wise constants (DG0, cell data). It refuses Q2 and discontinuous
degree-1 (DG1, DPC1) functions, so:

* the Q2 velocity goes to XDMF as its vertex values (vector Q1 interpolant,
  exact at the vertices) and, in full, to the VTX file ``fluid_q2.bp`` and
  the VTK file ``fluid.pvd``;
* the discontinuous fields (DPC1 pressure, shear rate of the Q2 velocity) go
  to XDMF twice: as cell values (DG0, at the cell midpoint; the honest form)
  and as vertex averages (Q1: the mean of the cell-wise values of the cells
  around a vertex; smooth, for contour plots), and exactly, as DG1
  (discontinuous Q1), to the VTX file ``fluid_dg1.bp`` (and as DG2 to
  ``fluid.pvd``);
* the solid strain and stress of the Q1 displacement are cell values (DG0).

The fields are computed by :class:`fsi_dlm.io.output_fields.OutputFields`
(with numpy: writing compiles nothing). Each solid of the solver
(``solver.solids``) has its own files; with one solid their names are
``solid``, ``solid_deformed`` and ``multipliers`` (see :func:`write_fields`).
A time series of the fields is :class:`fsi_dlm.io.series.FieldSeries`.

All writers are collective: every rank calls them with the same arguments.
Only rank 0 reads HDF5 files back and draws (:func:`fsi_dlm.io.picture.render_png`).
"""

import json
import logging
import os
import shutil
import tempfile
from pathlib import Path

import dolfinx.io
from dolfinx import fem
from fsi_dlm.io.files import idle_barrier, on_root
from fsi_dlm.io.output_fields import OutputFields, file_stems, moved_geometry
from fsi_dlm.io.paraview import FluidVTKFields, write_vtk
from fsi_dlm.io.xdmf import UNITS, gather_multipliers, write_point_cloud, write_xdmf

__all__ = ["write_fields"]

logger = logging.getLogger(__name__)


def write_fields(solver, outdir: Path, t: float = 0.0, scale: float = 1.0) -> list[Path]:
    """Write the solver's current (final) state to XDMF/HDF5, VTK and VTX files.

    Files, in ``outdir`` (the ``.xdmf`` files name their ``.h5`` data file,
    the ``.pvd`` files their ``.pvtu`` and ``.vtu`` files; open the ``.pvd``
    in ParaView):

    * ``fluid.pvd`` with ``fluid000000.pvtu`` and its pieces
      ``fluid_p<rank>_000000.vtu`` (:mod:`fsi_dlm.io.paraview`): one dataset
      on discontinuous Q2 cells (DG2) with ``velocity`` (the Q2 velocity,
      exact), ``pressure`` (the DPC1 pressure, exact) and ``shear_rate``
      (``sqrt(2 D(v):D(v))`` at the nodes of each cell) as point data, and the
      polymer fields below with an Oldroyd-B fluid.
    * ``fluid.xdmf``/``.h5``, on the fluid mesh (grid ``fluid``): ``velocity``
      (vector Q1: the Q2 velocity at the vertices), ``pressure`` and
      ``shear_rate`` (Q1 vertex averages of the cell-wise DPC1 pressure and of
      ``sqrt(2 D(v):D(v))``), ``pressure_cell`` and ``shear_rate_cell`` (DG0,
      values at the cell midpoints). With an Oldroyd-B fluid (``solver.polymer``)
      also ``polymer_stress`` (the Q1 polymer stress ``tau``, as the 3x3 tensor
      ``[[xx, xy, 0], [xy, yy, 0], [0, 0, 0]]`` that ParaView reads),
      ``conformation_trace`` (``tr c``) and ``conformation_min_eigenvalue`` (the least eigenvalue of
      ``c = I + (lambda / eta_p) tau``, Q1; ``<= 0`` where ``c`` is not positive
      definite).
    * ``fluid_q2.bp`` (VTX/ADIOS2, when dolfinx has ADIOS2): the full Q2
      ``velocity``; ``fluid_dg1.bp``: ``pressure`` and ``shear_rate`` as exact
      DG1 (discontinuous Q1) fields.
    * ``solid.xdmf``/``.h5``, on the undeformed bar (grid ``solid``):
      ``displacement`` (total, vector Q1), ``solid_pressure`` (DG0), the strain
      ``eps11, eps22, eps12`` and the stress ``sigma11, sigma22, sigma12`` of
      ``sigma = -p_s I + 2 mu eps(u)`` (DG0, cell midpoints), ``multiplier``
      (vector Q1: zero at nodes without a multiplier) and
      ``carries_multiplier`` (Q1, 1 at the multiplier points, 0 elsewhere).
      ``solid.pvd`` (and its ``.pvtu``, ``.vtu``): the same fields as one
      dataset (the Q1 fields point data, the DG0 fields cell data).
    * ``solid_deformed.xdmf``/``.h5``: the same fields on the bar whose node
      coordinates are ``x + scale * u`` (grid ``solid_deformed``), so ParaView
      shows the bent bar without Warp By Vector; ``scale`` is recorded as the
      DG0 field ``deformation_scale`` and the HDF5 attribute of that name.
      With ``scale = 1`` the nodes carrying a multiplier are exactly the
      multiplier points. (The moved coordinates are written through the
      solver's solid mesh, whose coordinates are restored bit for bit right
      after ``write_mesh``: the solver's state is unchanged.)
      ``solid_deformed.pvd``: the same as one dataset.
    * ``multipliers.xdmf``/``.h5``: the multiplier points as a point cloud
      (XDMF ``Polyvertex``, written by rank 0 with h5py because dolfinx
      writes no point meshes) at their deformed positions ``x_ref + u``, with
      the vectors ``multiplier``, ``displacement``, ``x_ref`` and the global
      solid ``node`` index (one grid: one dataset in ParaView).

    With several solids (``solver.solids``), each has its own files,
    ``solid_<name>.xdmf``/``.pvd``, ``solid_<name>_deformed.xdmf``/``.pvd`` and
    ``multipliers_<name>.xdmf`` (grids named as the files; see
    :func:`fsi_dlm.io.output_fields.file_stems`); with one, the names above.

    Every HDF5 file carries the attribute ``units`` (see the module
    docstring); ``fluid.h5`` also ``parameters`` (the run parameters as JSON)
    and ``solids`` (JSON: the deformed solid files, read by
    :func:`fsi_dlm.io.picture.render_png`), each solid file ``solid`` (the
    solid's name). The files are written into a temporary folder in ``outdir``
    and then renamed into place, so a killed run leaves no half-written file
    under a final name.

    The derived fields are computed with numpy (no form compilation, see
    :class:`fsi_dlm.io.output_fields.OutputFields`), so the cost is the file
    writing itself.

    Args:
        solver: A :class:`fsi_dlm.engine.solver.DLMSolver` after
            :meth:`~fsi_dlm.engine.solver.DLMSolver.run`.
        outdir: Output folder (created if missing); the same on every rank.
        t: Time stamp of the fields in the files.
        scale: Displacement factor of the ``solid_deformed`` geometry.

    Returns:
        The paths written (``.xdmf``, ``.h5``, ``.pvd``, ``.pvtu``, ``.vtu``
        and ``.bp`` entries), the same on every rank.

    Note:
        Collective.
    """
    comm = solver.comm
    outdir = Path(outdir)
    fields = OutputFields(solver)
    fields.update()
    tmp = None
    if comm.rank == 0:
        outdir.mkdir(parents=True, exist_ok=True)
        tmp = tempfile.mkdtemp(dir=outdir, prefix=".fields-")
    tmp = Path(comm.bcast(tmp, root=0))
    try:
        names, clouds = _write_files(solver, fields, tmp, t, scale)
        idle_barrier(comm)  # every rank has closed its files
        # the VTK pieces (one per process) as dolfinx named them: what else is in the folder
        vtk = sorted(set(os.listdir(tmp)) - set(names)) if comm.rank == 0 else None
        names += comm.bcast(vtk, root=0)
        on_root(
            comm,
            lambda: _finish(solver, fields, tmp, outdir, names, clouds, t, scale),
            f"cannot finish the field files in {outdir}",
        )
    finally:
        if comm.rank == 0:
            shutil.rmtree(tmp, ignore_errors=True)
    paths = [outdir / name for name in names]
    if comm.rank == 0:
        logger.info("fields written to %s: %s", outdir, ", ".join(names))
    return paths


def _write_files(
    solver, fields: OutputFields, tmp: Path, t: float, scale: float
) -> tuple[list[str], list]:
    """Every rank's part of the files, in ``tmp``; the names of the XDMF and VTX ones.

    Returns:
        The XDMF/HDF5 (the multiplier clouds' too, written later) and VTX
        names, and per solid its multiplier points (:func:`gather_multipliers`:
        on rank 0, ``None`` elsewhere).

    Note:
        Collective.
    """
    comm = solver.comm
    write_xdmf(comm, tmp / "fluid.xdmf", solver.fluid_mesh, "fluid", fields.fluid_functions(), t)
    names = ["fluid.xdmf", "fluid.h5"]
    if dolfinx.io.has_adios2:
        for fname, funcs in (
            ("fluid_q2.bp", [solver.v]),
            ("fluid_dg1.bp", list(fields.fluid_dg1.values())),
        ):
            writer = dolfinx.io.VTXWriter(comm, str(tmp / fname), funcs, engine="BP4")
            writer.write(t)
            writer.close()
            names.append(fname)
    fluid_vtk = FluidVTKFields(fields)
    fluid_vtk.update()
    write_vtk(comm, tmp / "fluid.pvd", fluid_vtk.functions(), t)
    stems = file_stems([sf.body for sf in fields.solids])
    clouds = []
    for sf, (ref, dfm, cloud) in zip(fields.solids, stems, strict=True):
        body = sf.body
        funcs = sf.functions()
        write_xdmf(comm, tmp / f"{ref}.xdmf", body.mesh, ref, funcs, t)
        scale_f = fem.Function(sf.S0, name="deformation_scale")
        scale_f.x.array[:] = scale
        geometry = moved_geometry(body, scale)
        write_xdmf(comm, tmp / f"{dfm}.xdmf", body.mesh, dfm, [*funcs, scale_f], t, geometry)
        write_vtk(comm, tmp / f"{ref}.pvd", funcs, t)
        write_vtk(comm, tmp / f"{dfm}.pvd", [*funcs, scale_f], t, geometry)
        clouds.append(gather_multipliers(body, comm))
        names += [f"{stem}.{ext}" for stem in (ref, dfm, cloud) for ext in ("xdmf", "h5")]
    return names, clouds


def _finish(
    solver,
    fields: OutputFields,
    tmp: Path,
    outdir: Path,
    names: list[str],
    clouds: list,
    t: float,
    scale: float,
) -> None:
    """Rank 0: the multiplier clouds, the HDF5 attributes, every file renamed into ``outdir``."""
    import h5py

    stems = file_stems([sf.body for sf in fields.solids])
    for (_, _, cloud), data in zip(stems, clouds, strict=True):
        write_point_cloud(tmp / f"{cloud}.xdmf", data, t)
    attrs = {
        "fluid.h5": {
            "parameters": json.dumps(solver.params.to_dict()),
            "solids": json.dumps([f"{dfm}.h5" for _, dfm, _ in stems]),
        }
    }
    for sf, (ref, dfm, _) in zip(fields.solids, stems, strict=True):
        attrs[f"{ref}.h5"] = {"solid": sf.body.name}
        attrs[f"{dfm}.h5"] = {"solid": sf.body.name, "deformation_scale": float(scale)}
    for h5name, extra in attrs.items():
        with h5py.File(tmp / h5name, "a") as f:
            f.attrs["units"] = UNITS
            for k, v in extra.items():
                f.attrs[k] = v
    for name in names:
        dst = outdir / name
        if dst.is_dir():
            shutil.rmtree(dst)
        os.replace(tmp / name, dst)
