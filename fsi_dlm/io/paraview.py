# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""VTK files for ParaView: one dataset per mesh, with every field on it.

dolfinx's XDMF files (:mod:`fsi_dlm.io.xdmf`) hold the mesh and each function
as a grid of its own, which ParaView opens as overlapping blocks, and its VTX
files (``.bp``) need a ParaView built with ADIOS2. The files written here are
dolfinx's ``VTKFile`` output, which any ParaView (and any VTK reader) opens as
one unstructured grid holding all the fields:

* ``<stem>.pvd``: the collection to open; it names one ``.pvtu`` per time
  (``<stem>000000.pvtu``, ``<stem>000001.pvtu``, ...) with its time stamp;
* each ``.pvtu`` names its pieces ``<stem>_p<rank>_<index>.vtu``, one per
  process (``_p0_`` in serial too): the process's cells, the ghost cells
  among them marked in ``vtkGhostType`` (ParaView hides them);
* Lagrange functions are point data, on VTK's Lagrange cells
  (``VTK_LAGRANGE_QUADRILATERAL``/``TRIANGLE``) whose nodes are the
  function's nodes; cell-wise constants (DG0) are cell data. Vectors have 3
  components (the third 0), as ParaView expects.

The fluid's fields are put on one space (:class:`FluidVTKFields`),
discontinuous Lagrange of the velocity's degree (DG2: discontinuous Q2 on
quadrilaterals, 9 nodes a cell): ``velocity`` exactly (Q2), ``pressure``
exactly (the DPC1 pressure is linear in each cell), ``shear_rate``
``sqrt(2 D(v):D(v))`` at the nodes of each cell, from that cell (so
discontinuous between cells, as it is), and with an Oldroyd-B fluid
``polymer_stress`` (3x3), ``conformation_trace`` and
``conformation_min_eigenvalue`` (the Q1 fields of
:class:`fsi_dlm.io.output_fields.OutputFields`, exact in DG2). A solid's
fields are written as they are: the Q1 ``displacement``, ``multiplier`` and
``carries_multiplier`` as point data, the DG0 ``solid_pressure``, strain and
stress as cell data.

The files are ASCII: the fluid file of F(128x128) (147 456 nodes of DG2) is
about 17 MB and takes about 0.5 s to write.
"""

from pathlib import Path

import numpy as np

import dolfinx.io
from dolfinx import fem
from fsi_dlm.io.output_fields import OutputFields, geometry_replaced, sym_grad

__all__ = ["FluidVTKFields", "write_vtk"]


class FluidVTKFields:
    """The fluid's fields on one space, discontinuous Lagrange of the velocity's degree.

    Built once from the output Functions of a solver (their solver and
    polymer fields); :meth:`update` recomputes them.

    Args:
        fields: The solver's output Functions.
    """

    def __init__(self, fields: OutputFields):
        self.fields = fields
        solver = fields.solver
        fm = solver.fluid_mesh
        degree = solver.v.function_space.ufl_element().degree
        self.vector = fem.functionspace(fm, ("DG", degree, (2,)))
        self.scalar = fem.functionspace(fm, ("DG", degree))
        f = {"velocity": fem.Function(self.vector, name="velocity")}
        for name in ("pressure", "shear_rate"):
            f[name] = fem.Function(self.scalar, name=name)
        if fields.polymer is not None:
            T = fem.functionspace(fm, ("DG", degree, (3, 3)))
            f["polymer_stress"] = fem.Function(T, name="polymer_stress")
            for name in ("conformation_trace", "conformation_min_eigenvalue"):
                f[name] = fem.Function(self.scalar, name=name)
        self.fluid = f
        self._X = self.scalar.element.interpolation_points

    def update(self) -> None:
        """Recompute the fields from the solver's state (the polymer's from ``fields``).

        Call it after :meth:`fsi_dlm.io.output_fields.OutputFields.update`: the polymer fields are
        interpolated from its Q1 ones. The shear rate is evaluated with numpy
        (:func:`fsi_dlm.io.output_fields.sym_grad`) at the nodes of every
        local cell: no form compilation.
        """
        s, f = self.fields.solver, self.fluid
        f["velocity"].interpolate(s.v)
        f["pressure"].interpolate(s.p)
        D = sym_grad(s.v, self._X)
        gamma = np.sqrt(2.0 * np.einsum("cqij,cqij->cq", D, D))
        f["shear_rate"].x.array[self.scalar.dofmap.list] = gamma
        if self.fields.polymer is not None:
            for name in ("polymer_stress", "conformation_trace", "conformation_min_eigenvalue"):
                f[name].interpolate(self.fields.fluid[name])

    def functions(self) -> list[fem.Function]:
        """The fields, in writing order."""
        return list(self.fluid.values())


def write_vtk(
    comm, path: Path, functions: list[fem.Function], t: float, geometry: np.ndarray | None = None
) -> None:
    """One ``.pvd`` collection of one time: the functions as one dataset.

    Args:
        comm: Communicator of the functions' mesh.
        path: The ``.pvd`` file (its ``.pvtu`` and ``.vtu`` pieces go next to it).
        functions: Functions on one mesh: Lagrange functions of one element
            (vector, scalar or tensor valued; the point data) and DG0
            functions (the cell data).
        t: Time stamp.
        geometry: Node coordinates of the mesh to write instead of its own
            (layout of ``geometry.x``); the mesh is left unchanged.

    Note:
        Collective.
    """
    msh = functions[0].function_space.mesh
    with dolfinx.io.VTKFile(comm, str(path), "w") as vtk:
        with geometry_replaced(msh, geometry):
            vtk.write_function(functions, t)
