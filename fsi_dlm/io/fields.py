# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Field output (XDMF/HDF5, VTX) of a solved state, time series, and a Fig. 9 picture.

Everything is nondimensional, in the units of the run parameters
(:class:`fsi_dlm.problems.parameters.Parameters`): lengths (coordinates, displacement) in
the units of the channel size (``height = 1`` by default), pressure, stress,
``dp``, ``E`` and ``eta`` in one stress unit, velocity in length per time with
the time unit ``eta / (stress unit)``, the shear rate in 1 / time; strain is
dimensionless. The multipliers are point forces (stress units times
length) at the collocation points; their sum is the force of the fluid on
the bar (:func:`fsi_dlm.diagnostics.profiles.force_on_bar`).

What XDMF can carry (checked with dolfinx 0.11's ``XDMFFile.write_function``):
Lagrange functions of the mesh geometry degree (here degree 1, nodal data)
and cell-wise constants (DG0, cell data). It refuses Q2 and discontinuous
degree-1 (DG1, DPC1) functions, so:

* the Q2 velocity goes to XDMF as its vertex values (vector Q1 interpolant,
  exact at the vertices) and, in full, to the VTX file ``fluid_q2.bp``;
* the discontinuous fields (DPC1 pressure, shear rate of the Q2 velocity) go
  to XDMF twice: as cell values (DG0, at the cell midpoint; the honest form)
  and as vertex averages (Q1: the mean of the cell-wise values of the cells
  around a vertex; smooth, for contour plots), and exactly, as DG1
  (discontinuous Q1), to the VTX file ``fluid_dg1.bp``;
* the solid strain and stress of the Q1 displacement are cell values (DG0).

The derived fields (shear rate ``sqrt(2 D(v):D(v))`` as
:func:`fsi_dlm.forms.shear_rate`, strain, stress) are evaluated with numpy
from basix tabulations, not through compiled ``fem.Expression`` objects, so
writing compiles nothing (no cost with a cold JIT cache). Each solid of the
solver (``solver.solids``) has its own files; with one solid their names are
``solid``, ``solid_deformed`` and ``multipliers`` (see :func:`write_fields`).

All writers are collective: every rank calls them with the same arguments.
Only rank 0 reads HDF5 files back and draws (:func:`render_png`).
"""

import json
import logging
import os
import re
import shutil
import tempfile
from pathlib import Path

from mpi4py import MPI

import numpy as np

import dolfinx.io
import ufl
from dolfinx import fem, la
from fsi_dlm.io.files import idle_barrier, on_root

__all__ = ["FieldSeries", "read_h5_fields", "render_png", "write_fields"]

logger = logging.getLogger(__name__)

#: The unit convention, written into the HDF5 files as the attribute ``units``.
UNITS = (
    "nondimensional: lengths and displacement in channel-size units (height = 1 by default); "
    "pressure, stress, multipliers, dp, E, eta in one stress unit; velocity in length/time with "
    "time unit eta/stress; shear rate in 1/time; strain dimensionless"
)

#: Names of the solid cell fields, in the order of the components of :meth:`_Fields.solid_expr`.
SOLID_CELL_FIELDS = ("eps11", "eps22", "eps12", "sigma11", "sigma22", "sigma12")


class _Solid:
    """What the writers need of one solid: the per-solid objects of the solver.

    An engine with ``solver.solids`` gives one per entry (attributes ``name,
    mesh, W, u, ps, lam, mu, multipliers``); an engine with one solid only
    (``solver.solid_mesh`` etc.) gives one named ``solid``.
    """

    def __init__(self, name: str, mesh, W, u, ps, lam, mu, multipliers, material="linear"):
        self.name, self.mesh, self.W = name, mesh, W
        self.u, self.ps, self.lam, self.mu, self.multipliers = u, ps, lam, mu, multipliers
        self.material = material


def _solids(solver) -> list[_Solid]:
    """The solver's solids (one or more), in its order."""
    solids = getattr(solver, "solids", None)
    if solids is not None and not solids:
        return []  # a fluid alone (a periodic channel, an empty frame)
    if solids:
        return [
            _Solid(
                str(getattr(b, "name", None) or f"{k}"),
                b.mesh,
                b.W,
                b.u,
                b.ps,
                b.lam,
                b.mu,
                b.multipliers,
                getattr(getattr(b, "spec", None), "material", "linear"),
            )
            for k, b in enumerate(solids)
        ]
    return [
        _Solid(
            "solid",
            solver.solid_mesh,
            solver.W,
            solver.u,
            solver.ps,
            solver.lam,
            solver.mu,
            solver.multipliers,
        )
    ]


def _value(c) -> float:
    """A float from a number or a ``fem.Constant``."""
    return float(np.asarray(getattr(c, "value", c)))


def _cell_gradients(u: fem.Function, X: np.ndarray) -> np.ndarray | None:
    """Gradient of a vector Lagrange Function at reference points of every cell.

    Evaluated with numpy from basix tabulations of the element and of the
    coordinate element (no form compilation): ``grad u = (dU/dX) J^{-1}`` with
    ``J = dx/dX`` of the cell geometry, exact for any (also non-affine) cell.

    Args:
        u: Vector-valued (2 components) Function on a 2D mesh.
        X: Reference points, shape ``(points, 2)``.

    Returns:
        ``(cells, points, 2, 2)``: ``[c, q, a, j] = d u_a / d x_j`` on every
        local cell (owned and ghost), or ``None`` where the element needs dof
        transformations (the numpy evaluation would be wrong; use an Expression).
    """
    V = u.function_space
    msh = V.mesh
    if V.element.needs_dof_transformations:
        return None
    dphi = V.ufl_element().basix_element.tabulate(1, X)[1:3, :, :, 0]  # (2, q, k)
    cel = msh.ufl_domain().ufl_coordinate_element().basix_element
    dpsi = cel.tabulate(1, X)[1:3, :, :, 0]
    xg = msh.geometry.x[msh.geometry.dofmaps[0], :2]  # (c, kg, 2)
    J = np.einsum("cki,jqk->cqij", xg, dpsi)  # d x_i / d X_j
    bs = V.dofmap.bs
    U = u.x.array.reshape(-1, bs)[V.dofmap.list]  # (c, k, 2)
    G = np.einsum("cka,jqk->cqaj", U, dphi)  # d u_a / d X_j
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    Jinv = np.empty_like(J)
    Jinv[..., 0, 0], Jinv[..., 1, 1] = J[..., 1, 1] / det, J[..., 0, 0] / det
    Jinv[..., 0, 1], Jinv[..., 1, 0] = -J[..., 0, 1] / det, -J[..., 1, 0] / det
    return np.einsum("cqaj,cqji->cqai", G, Jinv)


def _sym_grad(u: fem.Function, X: np.ndarray) -> np.ndarray:
    """``sym(grad u)`` at reference points ``X`` of every local cell: ``(cells, points, 2, 2)``.

    With numpy (:func:`_cell_gradients`), or, for an element with dof
    transformations, through a compiled ``fem.Expression``.
    """
    g = _cell_gradients(u, X)
    if g is None:
        msh = u.function_space.mesh
        imap = msh.topology.index_map(msh.topology.dim)
        cells = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
        g = fem.Expression(ufl.grad(u), X).eval(msh, cells).reshape(cells.size, len(X), 2, 2)
    return 0.5 * (g + g.transpose(0, 1, 3, 2))


class _Fields:
    """The output spaces and Functions of one solver, built once.

    The derived fields (shear rate, strain, stress) are evaluated with numpy
    from basix tabulations (:func:`_cell_gradients`), so writing needs no form
    compilation (a cold JIT cache costs nothing here) and a time series costs
    only a few array operations per step.
    """

    def __init__(self, solver):
        self.solver = solver
        fm = solver.fluid_mesh
        self.P1v = fem.functionspace(fm, ("Lagrange", 1, (2,)))
        self.P1 = fem.functionspace(fm, ("Lagrange", 1))
        self.DG1 = fem.functionspace(fm, ("DG", 1))
        self.DG0 = fem.functionspace(fm, ("DG", 0))
        f = {}
        f["velocity"] = fem.Function(self.P1v, name="velocity")
        for name in ("pressure", "shear_rate"):
            f[name] = fem.Function(self.P1, name=name)
            f[name + "_cell"] = fem.Function(self.DG0, name=name + "_cell")
        self.polymer = getattr(solver, "polymer", None)  # Oldroyd-B: tau and c too
        if self.polymer is not None:
            T = fem.functionspace(fm, ("Lagrange", 1, (3, 3)))  # what ParaView reads as a tensor
            if not np.array_equal(T.dofmap.list, self.polymer.T.dofmap.list):  # pragma: no cover
                raise RuntimeError(
                    "the full and symmetric Q1 tensor spaces number nodes differently"
                )
            f["polymer_stress"] = fem.Function(T, name="polymer_stress")
            for name in ("conformation_trace", "conformation_min_eigenvalue"):
                f[name] = fem.Function(self.P1, name=name)
        self.fluid = f
        self.fluid_dg1 = {
            name: fem.Function(self.DG1, name=name) for name in ("pressure", "shear_rate")
        }
        self._count = _vertex_counts(self.DG1, self.P1)
        self._X_dg1 = self.DG1.element.interpolation_points
        self._X_dg0 = self.DG0.element.interpolation_points
        self.solids = [_SolidFields(b) for b in _solids(solver)]

    def update(self) -> None:
        """Recompute every output Function from the solver's current state.

        Note:
            Collective (scatters).
        """
        s, f = self.solver, self.fluid
        f["velocity"].interpolate(s.v)
        dg1 = self.fluid_dg1
        dg1["pressure"].interpolate(s.p)
        f["pressure_cell"].interpolate(s.p)
        X = np.vstack([self._X_dg1, self._X_dg0])
        D = _sym_grad(s.v, X)
        gamma = np.sqrt(2.0 * np.einsum("cqij,cqij->cq", D, D))
        nq = len(self._X_dg1)
        dg1["shear_rate"].x.array[self.DG1.dofmap.list] = gamma[:, :nq]
        f["shear_rate_cell"].x.array[self.DG0.dofmap.list[:, 0]] = gamma[:, nq]
        for name in ("pressure", "shear_rate"):
            _vertex_average(dg1[name], f[name], self._count)
        if self.polymer is not None:
            self._polymer_fields()
        for b in self.solids:
            b.update()

    def _polymer_fields(self) -> None:
        """``tau`` as a 3x3 tensor, ``tr c`` and the least eigenvalue of ``c`` at the nodes.

        ``c = I + (lambda / eta_p) tau`` (:mod:`fsi_dlm.physics.conformation`); ``tau`` is
        symmetric Q1 (components ``xx, xy, yy``) on the same nodes as the Q1 output.
        """
        from fsi_dlm.physics.conformation import conformation_components, min_eigenvalues

        poly, f = self.polymer, self.fluid
        t = poly.tau.x.array.reshape(-1, 3)
        f["polymer_stress"].x.array.reshape(-1, 9)[:, [0, 1, 3, 4]] = t[:, [0, 1, 1, 2]]
        eta_p, lam = _value(poly.eta_p), _value(poly.lam)
        a, b, d = conformation_components(t[:, 0], t[:, 1], t[:, 2], lam, eta_p)
        f["conformation_trace"].x.array[:] = a + d
        f["conformation_min_eigenvalue"].x.array[:] = min_eigenvalues(a, b, d)

    def fluid_functions(self) -> list[fem.Function]:
        """The fluid fields XDMF carries, in writing order."""
        return list(self.fluid.values())


class _SolidFields:
    """The output Functions of one solid: strain and stress cell values, multiplier mask."""

    def __init__(self, body: _Solid):
        self.body = body
        sm = body.mesh
        self.S0 = fem.functionspace(sm, ("DG", 0))
        self.S1 = fem.functionspace(sm, ("Lagrange", 1))
        self._X = self.S0.element.interpolation_points
        self.cell = {name: fem.Function(self.S0, name=name) for name in SOLID_CELL_FIELDS}
        mask = fem.Function(self.S1, name="carries_multiplier")
        mask.x.array[:] = body.multipliers.mask.astype(mask.x.array.dtype)
        self.mask = mask

    def update(self) -> None:
        """Strain and stress at the cell midpoints.

        The paper's linear solid: ``eps(u)`` and ``-p_s I + 2 mu eps(u)``. The
        neo-Hookean solid: the Green-Lagrange strain ``(F^T F - I) / 2`` and the
        Cauchy stress ``mu / J (F F^T - I) - p_s I`` (``F = I + grad u``).
        """
        b = self.body
        ps = b.ps.x.array[b.ps.function_space.dofmap.list[:, 0]]
        mu = _value(b.mu)
        g = _cell_gradients(b.u, self._X) if b.material == "neo-hookean" else None
        if g is None:
            eps = _sym_grad(b.u, self._X)[:, 0]  # (cells, 2, 2)
            sig = 2.0 * mu * eps - ps[:, None, None] * np.eye(2)
        else:
            F = np.eye(2) + g[:, 0]
            eps = 0.5 * (np.einsum("cki,ckj->cij", F, F) - np.eye(2))
            J = F[:, 0, 0] * F[:, 1, 1] - F[:, 0, 1] * F[:, 1, 0]
            B = np.einsum("cik,cjk->cij", F, F)
            sig = (mu / J)[:, None, None] * (B - np.eye(2)) - ps[:, None, None] * np.eye(2)
        vals = (
            eps[:, 0, 0],
            eps[:, 1, 1],
            eps[:, 0, 1],
            sig[:, 0, 0],
            sig[:, 1, 1],
            sig[:, 0, 1],
        )
        d0 = self.S0.dofmap.list[:, 0]
        for name, v in zip(SOLID_CELL_FIELDS, vals, strict=True):
            self.cell[name].x.array[d0] = v

    def functions(self) -> list[fem.Function]:
        """The solid fields XDMF carries, in writing order."""
        b = self.body
        return [b.u, b.ps, *self.cell.values(), b.lam, self.mask]


def _vertex_counts(dg1: fem.FunctionSpace, p1: fem.FunctionSpace) -> fem.Function:
    """Number of (owned, over all processes) cells around each Q1 node."""
    n = p1.mesh.topology.index_map(p1.mesh.topology.dim).size_local
    count = fem.Function(p1)
    np.add.at(count.x.array, p1.dofmap.list[:n].ravel(), 1.0)
    count.x.scatter_reverse(la.InsertMode.add)
    count.x.scatter_forward()
    return count


def _vertex_average(src: fem.Function, dst: fem.Function, count: fem.Function) -> None:
    """Average a DG1 field over the cells around each vertex into a Q1 field.

    DG1 and Q1 are the same basix Lagrange element (discontinuous or not), so
    local dof ``i`` of a cell is the same vertex in both dofmaps.

    Note:
        Collective.
    """
    V = dst.function_space
    n = V.mesh.topology.index_map(V.mesh.topology.dim).size_local
    dst.x.array[:] = 0.0
    np.add.at(
        dst.x.array,
        V.dofmap.list[:n].ravel(),
        src.x.array[src.function_space.dofmap.list[:n]].ravel(),
    )
    dst.x.scatter_reverse(la.InsertMode.add)
    dst.x.array[:] /= count.x.array
    dst.x.scatter_forward()


class _MeshName:
    """Give a mesh a name for the duration of a ``with`` block (the XDMF grid name)."""

    def __init__(self, msh, name: str):
        self.msh, self.name = msh, name

    def __enter__(self):
        self.old = self.msh.name
        self.msh.name = self.name
        return self.msh

    def __exit__(self, *exc):
        self.msh.name = self.old


def _write_xdmf(comm, path: Path, msh, name: str, functions, t: float, geometry=None) -> None:
    """One XDMF/HDF5 pair: the mesh (optionally with other node coordinates) and functions.

    Args:
        comm: Communicator of the mesh.
        path: The ``.xdmf`` file (the ``.h5`` goes next to it).
        msh: The mesh.
        name: Grid name in the file (the mesh is renamed only while writing).
        functions: Functions to write (nodal Q1 or DG0 on ``msh``).
        t: Time stamp.
        geometry: Node coordinates to write instead of the mesh's (same
            layout as ``msh.geometry.x``); the mesh is left unchanged.
    """
    with _MeshName(msh, name), dolfinx.io.XDMFFile(comm, str(path), "w") as xdmf:
        if geometry is None:
            xdmf.write_mesh(msh)
        else:
            x = msh.geometry.x
            saved = x.copy()
            try:
                x[:] = geometry
                xdmf.write_mesh(msh)
            finally:
                x[:] = saved
        for f in functions:
            xdmf.write_function(f, t)


def _gather_multipliers(body: _Solid, comm: MPI.Comm) -> dict[str, np.ndarray] | None:
    """Multiplier points of one solid (global node, positions, value) on rank 0.

    Note:
        Collective.
    """
    W = body.W
    imap = W.dofmap.index_map
    own = np.flatnonzero(body.multipliers.mask[: imap.size_local])
    local = {
        "node": imap.local_to_global(own.astype(np.int32)).astype(np.int64),
        "x_ref": W.tabulate_dof_coordinates()[own, :2],
        "displacement": body.u.x.array.reshape(-1, 2)[own],
        "multiplier": body.lam.x.array.reshape(-1, 2)[own],
    }
    gathered = comm.gather(local, root=0)
    if comm.rank != 0:
        return None
    out = {k: np.concatenate([g[k] for g in gathered]) for k in local}
    order = np.argsort(out["node"])
    out = {k: v[order] for k, v in out.items()}
    out["x"] = out["x_ref"] + out["displacement"]
    return out


def _pad3(a: np.ndarray) -> np.ndarray:
    return np.hstack([a, np.zeros((a.shape[0], 1))])


def _write_point_cloud(path: Path, data: dict[str, np.ndarray], t: float) -> None:
    """An XDMF ``Polyvertex`` grid (named as the file) with its HDF5 file, serially (rank 0)."""
    import h5py

    h5 = path.with_suffix(".h5")
    n = data["node"].size
    with h5py.File(h5, "w") as f:
        f["geometry"] = data["x"]
        f["multiplier"] = _pad3(data["multiplier"])
        f["displacement"] = _pad3(data["displacement"])
        f["x_ref"] = _pad3(data["x_ref"])
        f["node"] = data["node"]
        f.attrs["units"] = UNITS

    def item(name: str, dims: str, kind: str = "Float") -> str:
        return (
            f'<DataItem Dimensions="{dims}" NumberType="{kind}" Format="HDF">'
            f"{h5.name}:/{name}</DataItem>"
        )

    attrs = "".join(
        f'<Attribute Name="{a}" AttributeType="Vector" Center="Node">'
        f"{item(a, f'{n} 3')}</Attribute>"
        for a in ("multiplier", "displacement", "x_ref")
    )
    attrs += (
        '<Attribute Name="node" AttributeType="Scalar" Center="Node">'
        f"{item('node', str(n), 'Int')}</Attribute>"
    )
    xml = (
        '<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>'
        f'<Grid Name="{path.stem}" GridType="Uniform">'
        f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1"/>'
        f'<Geometry GeometryType="XY">{item("geometry", f"{n} 2")}</Geometry>'
        f'<Time Value="{t!r}"/>{attrs}</Grid></Domain></Xdmf>\n'
    )
    path.write_text(xml)


def _file_stems(solids: list[_Solid]) -> list[tuple[str, str, str]]:
    """``(solid, deformed, multipliers)`` file stems (also the XDMF grid names) per solid.

    One solid: ``solid``, ``solid_deformed``, ``multipliers``. Several:
    ``solid_<name>``, ``solid_<name>_deformed``, ``multipliers_<name>``, the
    name reduced to letters, digits, ``-`` and ``_`` (and made unique).
    """
    if len(solids) == 1:
        return [("solid", "solid_deformed", "multipliers")]
    out, seen = [], set()
    for k, b in enumerate(solids):
        name = re.sub(r"[^A-Za-z0-9_-]+", "_", b.name).strip("_") or str(k)
        if name in seen:
            name = f"{name}_{k}"
        seen.add(name)
        out.append((f"solid_{name}", f"solid_{name}_deformed", f"multipliers_{name}"))
    return out


def _moved_geometry(body: _Solid, scale: float) -> np.ndarray:
    """The solid's node coordinates moved by ``scale * u`` (layout of ``geometry.x``)."""
    sm = body.mesh
    moved = sm.geometry.x.copy()
    # Geometry nodes and Q1 dofs differ in numbering: move each node by its dof's value.
    u = body.u.x.array.reshape(-1, body.W.dofmap.bs)
    gdofs, wdofs = sm.geometry.dofmaps[0], body.W.dofmap.list
    moved[gdofs.ravel(), :2] += scale * u[wdofs.ravel(), :2]
    return moved


def write_fields(solver, outdir: Path, t: float = 0.0, scale: float = 1.0) -> list[Path]:
    """Write the solver's current (final) state to XDMF/HDF5 and VTX files.

    Files, in ``outdir`` (the ``.xdmf`` files name their ``.h5`` data file;
    open the ``.xdmf`` in ParaView):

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
    * ``solid_deformed.xdmf``/``.h5``: the same fields on the bar whose node
      coordinates are ``x + scale * u`` (grid ``solid_deformed``), so ParaView
      shows the bent bar without Warp By Vector; ``scale`` is recorded as the
      DG0 field ``deformation_scale`` and the HDF5 attribute of that name.
      With ``scale = 1`` the nodes carrying a multiplier are exactly the
      multiplier points. (The moved coordinates are written through the
      solver's solid mesh, whose coordinates are restored bit for bit right
      after ``write_mesh``: the solver's state is unchanged.)
    * ``multipliers.xdmf``/``.h5``: the multiplier points as a point cloud
      (XDMF ``Polyvertex``, written by rank 0 with h5py because dolfinx
      writes no point meshes) at their deformed positions ``x_ref + u``, with
      the vectors ``multiplier``, ``displacement``, ``x_ref`` and the global
      solid ``node`` index.

    With several solids (``solver.solids``), each has its own three files,
    ``solid_<name>.xdmf``, ``solid_<name>_deformed.xdmf`` and
    ``multipliers_<name>.xdmf`` (grids named as the files; see
    :func:`_file_stems`); with one, the names above.

    Every HDF5 file carries the attribute ``units`` (see the module
    docstring); ``fluid.h5`` also ``parameters`` (the run parameters as JSON)
    and ``solids`` (JSON: the deformed solid files, read by :func:`render_png`),
    each solid file ``solid`` (the solid's name). The files are written into a
    temporary folder in ``outdir`` and then renamed into place, so a killed
    run leaves no half-written file under a final name.

    The derived fields are computed with numpy (no form compilation, see
    :class:`_Fields`), so the cost is the file writing itself.

    Args:
        solver: A :class:`fsi_dlm.engine.solver.DLMSolver` after :meth:`run`.
        outdir: Output folder (created if missing); the same on every rank.
        t: Time stamp of the fields in the files.
        scale: Displacement factor of the ``solid_deformed`` geometry.

    Returns:
        The paths written (``.xdmf``, ``.h5`` and ``.bp`` entries).

    Note:
        Collective.
    """
    comm = solver.comm
    outdir = Path(outdir)
    fields = _Fields(solver)
    fields.update()
    tmp = None
    if comm.rank == 0:
        outdir.mkdir(parents=True, exist_ok=True)
        tmp = tempfile.mkdtemp(dir=outdir, prefix=".fields-")
    tmp = Path(comm.bcast(tmp, root=0))
    names: list[str] = []
    try:
        _write_xdmf(
            comm, tmp / "fluid.xdmf", solver.fluid_mesh, "fluid", fields.fluid_functions(), t
        )
        names += ["fluid.xdmf", "fluid.h5"]
        if dolfinx.io.has_adios2:
            for fname, funcs in (
                ("fluid_q2.bp", [solver.v]),
                ("fluid_dg1.bp", list(fields.fluid_dg1.values())),
            ):
                writer = dolfinx.io.VTXWriter(comm, str(tmp / fname), funcs, engine="BP4")
                writer.write(t)
                writer.close()
                names.append(fname)
        stems = _file_stems([sf.body for sf in fields.solids])
        clouds = []
        for sf, (ref, dfm, cloud) in zip(fields.solids, stems, strict=True):
            body = sf.body
            funcs = sf.functions()
            _write_xdmf(comm, tmp / f"{ref}.xdmf", body.mesh, ref, funcs, t)
            scale_f = fem.Function(sf.S0, name="deformation_scale")
            scale_f.x.array[:] = scale
            geometry = _moved_geometry(body, scale)
            _write_xdmf(comm, tmp / f"{dfm}.xdmf", body.mesh, dfm, [*funcs, scale_f], t, geometry)
            clouds.append(_gather_multipliers(body, comm))
            names += [f"{stem}.{ext}" for stem in (ref, dfm, cloud) for ext in ("xdmf", "h5")]
        idle_barrier(comm)  # every rank has closed its files

        def finish() -> None:
            import h5py

            for (_, _, cloud), data in zip(stems, clouds, strict=True):
                _write_point_cloud(tmp / f"{cloud}.xdmf", data, t)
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

        on_root(comm, finish, f"cannot finish the field files in {outdir}")
    finally:
        if comm.rank == 0:
            shutil.rmtree(tmp, ignore_errors=True)
    paths = [outdir / name for name in names]
    if comm.rank == 0:
        logger.info("fields written to %s: %s", outdir, ", ".join(names))
    return paths


class FieldSeries:
    """Time series of the fields, written every ``every`` pseudo-time steps.

    ``series_fluid.xdmf`` holds the XDMF fluid fields of :func:`write_fields`
    and ``series_solid.xdmf`` the solid ones, on the undeformed bar (use
    Warp By Vector with ``displacement`` in ParaView), at ``t = step * dt``;
    with several solids, one ``series_solid_<name>.xdmf`` per solid (names as
    in :func:`write_fields`). The files are opened and the meshes written
    once; each :meth:`write` adds one time. Usable as a context manager and
    as the ``on_step`` callback of :meth:`fsi_dlm.engine.solver.DLMSolver.run`.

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
        self._fields = _Fields(solver)
        stems = [ref for ref, _, _ in _file_stems([sf.body for sf in self._fields.solids])]
        grids = [("series_fluid", solver.fluid_mesh, "fluid")]
        grids += [
            (f"series_{ref}", sf.body.mesh, ref)
            for sf, ref in zip(self._fields.solids, stems, strict=True)
        ]
        self.paths = [self.outdir / f"{stem}.xdmf" for stem, _, _ in grids]
        self._files = []
        for path, (_, msh, name) in zip(self.paths, grids, strict=True):
            xdmf = dolfinx.io.XDMFFile(comm, str(path), "w")
            with _MeshName(msh, name):
                xdmf.write_mesh(msh)
            self._files.append(xdmf)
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
        self.steps.append(step)
        return True

    def __call__(self, solver, step: int, tc: float) -> None:
        """``on_step`` callback of :meth:`fsi_dlm.engine.solver.DLMSolver.run`."""
        self.write(step)

    def close(self) -> None:
        """Close the files (collective; safe to call twice)."""
        if self._files is not None:
            for f in self._files:
                f.close()
            self._files = None

    def __enter__(self) -> "FieldSeries":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# the picture and the reader live in fsi_dlm.io.picture; kept importable from here
from fsi_dlm.io.picture import _outline, read_h5_fields, render_png  # noqa: E402, F401
