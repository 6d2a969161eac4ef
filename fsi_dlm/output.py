# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Field output (XDMF/HDF5, VTX) of a solved state, time series, and a Fig. 9 picture.

Everything is nondimensional, in the units of the run parameters
(:class:`fsi_dlm.config.Parameters`): lengths (coordinates, displacement) in
the units of the channel size (``height = 1`` by default), pressure, stress,
``dp``, ``E`` and ``eta`` in one stress unit, velocity in length per time with
the time unit ``eta / (stress unit)``, the shear rate in 1 / time; strain is
dimensionless. The multipliers are point forces (stress units times
length) at the collocation points; their sum is the force of the fluid on
the bar (:func:`fsi_dlm.postprocess.force_on_bar`).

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

All writers are collective: every rank calls them with the same arguments.
Only rank 0 reads HDF5 files back and draws (:func:`render_png`).
"""

import io as _io
import json
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

import dolfinx.io
import ufl
from dolfinx import fem, la
from fsi_dlm.forms import shear_rate, strain
from fsi_dlm.io import atomic_write_bytes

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


class _Fields:
    """The output spaces, Functions and Expressions of one solver, built once.

    Each ``fem.Expression`` is compiled once here (three in all), so writing a
    time series costs only interpolations per step.
    """

    def __init__(self, solver):
        self.solver = solver
        fm, sm = solver.fluid_mesh, solver.solid_mesh
        self.P1v = fem.functionspace(fm, ("Lagrange", 1, (2,)))
        self.P1 = fem.functionspace(fm, ("Lagrange", 1))
        self.DG1 = fem.functionspace(fm, ("DG", 1))
        self.DG0 = fem.functionspace(fm, ("DG", 0))
        f = {}
        f["velocity"] = fem.Function(self.P1v, name="velocity")
        for name in ("pressure", "shear_rate"):
            f[name] = fem.Function(self.P1, name=name)
            f[name + "_cell"] = fem.Function(self.DG0, name=name + "_cell")
        self.fluid = f
        self.fluid_dg1 = {
            name: fem.Function(self.DG1, name=name) for name in ("pressure", "shear_rate")
        }
        self._count = _vertex_counts(self.DG1, self.P1)
        gamma = shear_rate(solver.v)
        self._shear_dg1 = fem.Expression(gamma, self.DG1.element.interpolation_points)
        self._shear_dg0 = fem.Expression(gamma, self.DG0.element.interpolation_points)

        self.S0 = fem.functionspace(sm, ("DG", 0))
        self.S6 = fem.functionspace(sm, ("DG", 0, (6,)))
        self.S1 = fem.functionspace(sm, ("Lagrange", 1))
        eps = strain(solver.u)
        sigma = -solver.ps * ufl.Identity(2) + 2 * solver.mu * eps
        comps = [eps[0, 0], eps[1, 1], eps[0, 1], sigma[0, 0], sigma[1, 1], sigma[0, 1]]
        self._solid_expr = fem.Expression(
            ufl.as_vector(comps), self.S6.element.interpolation_points
        )
        self._solid6 = fem.Function(self.S6)
        self.solid_cell = {name: fem.Function(self.S0, name=name) for name in SOLID_CELL_FIELDS}
        mask = fem.Function(self.S1, name="carries_multiplier")
        mask.x.array[:] = solver.multipliers.mask.astype(mask.x.array.dtype)
        self.mask = mask

    def update(self) -> None:
        """Recompute every output Function from the solver's current state.

        Note:
            Collective (scatters).
        """
        s, f = self.solver, self.fluid
        f["velocity"].interpolate(s.v)
        dg1 = self.fluid_dg1
        dg1["pressure"].interpolate(s.p)
        dg1["shear_rate"].interpolate(self._shear_dg1)
        f["pressure_cell"].interpolate(s.p)
        f["shear_rate_cell"].interpolate(self._shear_dg0)
        for name in ("pressure", "shear_rate"):
            _vertex_average(dg1[name], f[name], self._count)

        self._solid6.interpolate(self._solid_expr)
        vals = self._solid6.x.array.reshape(-1, 6)
        d6, d0 = self.S6.dofmap.list[:, 0], self.S0.dofmap.list[:, 0]
        for k, name in enumerate(SOLID_CELL_FIELDS):
            self.solid_cell[name].x.array[d0] = vals[d6, k]

    def fluid_functions(self) -> list[fem.Function]:
        """The fluid fields XDMF carries, in writing order."""
        return list(self.fluid.values())

    def solid_functions(self) -> list[fem.Function]:
        """The solid fields XDMF carries, in writing order."""
        s = self.solver
        return [s.u, s.ps, *self.solid_cell.values(), s.lam, self.mask]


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


def _gather_multipliers(solver) -> dict[str, np.ndarray] | None:
    """Multiplier points (global node, reference and deformed position, value) on rank 0.

    Note:
        Collective.
    """
    W = solver.W
    imap = W.dofmap.index_map
    own = np.flatnonzero(solver.multipliers.mask[: imap.size_local])
    local = {
        "node": imap.local_to_global(own.astype(np.int32)).astype(np.int64),
        "x_ref": W.tabulate_dof_coordinates()[own, :2],
        "displacement": solver.u.x.array.reshape(-1, 2)[own],
        "multiplier": solver.lam.x.array.reshape(-1, 2)[own],
    }
    gathered = solver.comm.gather(local, root=0)
    if solver.comm.rank != 0:
        return None
    out = {k: np.concatenate([g[k] for g in gathered]) for k in local}
    order = np.argsort(out["node"])
    out = {k: v[order] for k, v in out.items()}
    out["x"] = out["x_ref"] + out["displacement"]
    return out


def _pad3(a: np.ndarray) -> np.ndarray:
    return np.hstack([a, np.zeros((a.shape[0], 1))])


def _write_point_cloud(path: Path, data: dict[str, np.ndarray], t: float) -> None:
    """An XDMF ``Polyvertex`` grid with its HDF5 file, written serially (rank 0)."""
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
        '<Grid Name="multipliers" GridType="Uniform">'
        f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1"/>'
        f'<Geometry GeometryType="XY">{item("geometry", f"{n} 2")}</Geometry>'
        f'<Time Value="{t!r}"/>{attrs}</Grid></Domain></Xdmf>\n'
    )
    path.write_text(xml)


def _idle_barrier(comm: MPI.Comm, poll: float = 0.01) -> None:
    """A barrier that sleeps while it waits (MPI's busy wait would slow rank 0's drawing)."""
    req = comm.Ibarrier()
    while not req.Test():
        time.sleep(poll)


def _on_root(comm: MPI.Comm, work, what: str) -> None:
    """Run ``work()`` on rank 0; raise its error on every rank (so that none waits forever).

    Note:
        Collective.
    """
    error = None
    if comm.rank == 0:
        try:
            work()
        except Exception as e:
            logger.exception(what)
            error = f"{type(e).__name__}: {e}"
    _idle_barrier(comm)
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"{what}: {error}")


def write_fields(solver, outdir: Path, t: float = 0.0, scale: float = 1.0) -> list[Path]:
    """Write the solver's current (final) state to XDMF/HDF5 and VTX files.

    Files, in ``outdir`` (the ``.xdmf`` files name their ``.h5`` data file;
    open the ``.xdmf`` in ParaView):

    * ``fluid.xdmf``/``.h5``, on the fluid mesh (grid ``fluid``): ``velocity``
      (vector Q1: the Q2 velocity at the vertices), ``pressure`` and
      ``shear_rate`` (Q1 vertex averages of the cell-wise DPC1 pressure and of
      ``sqrt(2 D(v):D(v))``), ``pressure_cell`` and ``shear_rate_cell`` (DG0,
      values at the cell midpoints).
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

    Every HDF5 file carries the attribute ``units`` (see the module
    docstring); ``fluid.h5`` also ``parameters`` (the run parameters as JSON).
    The files are written into a temporary folder in ``outdir`` and then
    renamed into place, so a killed run leaves no half-written file under a
    final name.

    Args:
        solver: A :class:`fsi_dlm.solver.DLMSolver` after :meth:`run`.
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
        solid = fields.solid_functions()
        _write_xdmf(comm, tmp / "solid.xdmf", solver.solid_mesh, "solid", solid, t)
        names += ["solid.xdmf", "solid.h5"]
        sm = solver.solid_mesh
        x = sm.geometry.x
        # Geometry nodes and Q1 dofs differ in numbering: move each node by its dof's value.
        moved = x.copy()
        W = solver.W
        u = solver.u.x.array.reshape(-1, 2)
        gdofs, wdofs = sm.geometry.dofmaps[0], W.dofmap.list
        moved[gdofs.ravel(), :2] += scale * u[wdofs.ravel()]
        scale_f = fem.Function(fields.S0, name="deformation_scale")
        scale_f.x.array[:] = scale
        _write_xdmf(
            comm,
            tmp / "solid_deformed.xdmf",
            sm,
            "solid_deformed",
            [*solid, scale_f],
            t,
            geometry=moved,
        )
        names += ["solid_deformed.xdmf", "solid_deformed.h5"]
        cloud = _gather_multipliers(solver)
        names += ["multipliers.xdmf", "multipliers.h5"]
        comm.Barrier()  # every rank has closed its files

        def finish() -> None:
            import h5py

            _write_point_cloud(tmp / "multipliers.xdmf", cloud, t)
            extra = {
                "fluid.h5": {"parameters": json.dumps(solver.params.to_dict())},
                "solid_deformed.h5": {"deformation_scale": float(scale)},
            }
            for h5name in ("fluid.h5", "solid.h5", "solid_deformed.h5"):
                with h5py.File(tmp / h5name, "a") as f:
                    f.attrs["units"] = UNITS
                    for k, v in extra.get(h5name, {}).items():
                        f.attrs[k] = v
            for name in names:
                dst = outdir / name
                if dst.is_dir():
                    shutil.rmtree(dst)
                os.replace(tmp / name, dst)

        _on_root(comm, finish, f"cannot finish the field files in {outdir}")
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
    Warp By Vector with ``displacement`` in ParaView), at ``t = step * dt``.
    The files are opened and the meshes written once; each :meth:`write` adds
    one time. Usable as a context manager and as the ``on_step`` callback of
    :meth:`fsi_dlm.solver.DLMSolver.run`.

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
        self.paths = [self.outdir / "series_fluid.xdmf", self.outdir / "series_solid.xdmf"]
        self._files = []
        for path, msh, name in zip(
            self.paths, (solver.fluid_mesh, solver.solid_mesh), ("fluid", "solid"), strict=True
        ):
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
        fluid, solid = self._files
        for f in self._fields.fluid_functions():
            fluid.write_function(f, t)
        for f in self._fields.solid_functions():
            solid.write_function(f, t)
        self.steps.append(step)
        return True

    def __call__(self, solver, step: int, tc: float) -> None:
        """``on_step`` callback of :meth:`fsi_dlm.solver.DLMSolver.run`."""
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


def _time_key(group) -> str:
    """The last time stamp of a ``/Function/<name>`` group (keys like ``0_5``)."""
    return max(group.keys(), key=lambda k: float(k.replace("_", ".", 1)))


def read_h5_fields(path: Path, names: list[str] | None = None) -> dict[str, np.ndarray]:
    """Read a dolfinx XDMF's HDF5 file: geometry, topology and the last time of each field.

    The layout dolfinx 0.11 writes: ``/Mesh/<grid>/geometry`` (nodes, 2),
    ``/Mesh/<grid>/topology`` (cells, 4; the four nodes of each quadrilateral
    in cyclic order, indices into the geometry), ``/Function/<name>/<t>``
    (nodes, 1 or 3: vectors padded to 3 components; or cells, 1 for DG0).
    Serial (h5py), call it on one rank.

    Args:
        path: The ``.h5`` file.
        names: Fields to read (default: all).

    Returns:
        ``geometry``, ``topology``, the fields by name (scalars flattened,
        vectors cut to 2 components) and the file attributes under ``attrs``.
    """
    import h5py

    out: dict = {}
    with h5py.File(path, "r") as f:
        (grid,) = f["Mesh"].keys()
        out["geometry"] = f[f"Mesh/{grid}/geometry"][:, :2]
        out["topology"] = f[f"Mesh/{grid}/topology"][:]
        for name in names if names is not None else f["Function"].keys():
            g = f[f"Function/{name}"]
            a = g[_time_key(g)][:]
            out[name] = a[:, 0] if a.shape[1] == 1 else a[:, :2]
        out["attrs"] = dict(f.attrs)
    return out


def _nice(x: float) -> float:
    """The 1, 2, 5 x 10^k number nearest ``x`` (in ratio)."""
    k = np.floor(np.log10(x))
    cands = np.array([1.0, 2.0, 5.0, 10.0]) * 10**k
    return float(cands[np.argmin(np.abs(np.log(cands / x)))])


def _outline(topology: np.ndarray) -> np.ndarray:
    """The boundary of a quadrilateral mesh as one closed loop of node indices."""
    edges = np.concatenate([topology[:, [i, (i + 1) % 4]] for i in range(4)])
    key = np.sort(edges, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    bnd = edges[counts[inv.ravel()] == 1]
    nxt = {}
    for a, b in bnd:
        nxt.setdefault(a, []).append(b)
        nxt.setdefault(b, []).append(a)
    start = bnd[0, 0]
    loop, prev, cur = [start], -1, start
    while True:
        cand = [n for n in nxt[cur] if n != prev]
        prev, cur = cur, cand[0]
        if cur == start:
            break
        loop.append(cur)
    return np.array([*loop, start])


def _draw(outdir: Path, title: str | None, exaggeration: float | None) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.path import Path as MplPath
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    fl = read_h5_fields(outdir / "fluid.h5", ["velocity", "shear_rate"])
    so = read_h5_fields(outdir / "solid_deformed.h5", ["displacement"])
    quads = fl["topology"]
    tri = Triangulation(
        fl["geometry"][:, 0],
        fl["geometry"][:, 1],
        np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]),
    )
    u = so["displacement"]
    x_ref = so["geometry"] - so["attrs"].get("deformation_scale", 1.0) * u
    width = np.ptp(x_ref[:, 0])
    umax = float(np.linalg.norm(u, axis=1).max())
    if exaggeration is None:
        exaggeration = _nice(0.05 * width / umax) if umax > 0 else 1.0
    x_bar = x_ref + exaggeration * u
    loop = _outline(so["topology"])

    fig, ax = plt.subplots(figsize=(7.0, 6.2), layout="constrained")
    gamma = fl["shear_rate"]
    # The colour scale is set by the real fluid: nodes strictly inside the bar
    # (fictitious fluid, drawn over by the bar) are left out; it ends at the
    # 99th percentile, so that the two corner peaks do not flatten the rest.
    bar = MplPath(x_bar[loop])
    fluid = ~bar.contains_points(fl["geometry"], radius=-1e-9 * width)
    g_fluid = gamma[fluid] if fluid.any() else gamma
    gmax = float(np.percentile(g_fluid, 99))
    levels = np.linspace(0.0, gmax if gmax > 0 else 1.0, 25)
    cs = ax.tricontourf(tri, gamma, levels=levels, cmap="turbo", extend="max")
    fig.colorbar(cs, ax=ax, label="shear rate", format="%.3g")

    xmin, ymin = fl["geometry"].min(axis=0)
    xmax, ymax = fl["geometry"].max(axis=0)
    n = 100
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, n), np.linspace(ymin, ymax, n))
    vx = LinearTriInterpolator(tri, fl["velocity"][:, 0])(gx, gy)
    vy = LinearTriInterpolator(tri, fl["velocity"][:, 1])(gx, gy)
    inside = bar.contains_points(np.c_[gx.ravel(), gy.ravel()])
    vx = np.ma.masked_where(inside.reshape(gx.shape) | np.ma.getmaskarray(vx), vx)
    vy = np.ma.masked_where(np.ma.getmaskarray(vx), vy)
    ax.streamplot(gx, gy, vx, vy, color="white", linewidth=0.7, density=1.2, arrowsize=0.8)
    ax.fill(*x_bar[loop].T, color="0.75", zorder=3)
    ax.plot(*x_bar[loop].T, "-", color="k", lw=1.4, zorder=4, label="bar, deformed")
    ax.plot(*x_ref[loop].T, ":", color="w", lw=1.0, zorder=5, label="bar, undeformed")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    if title is None:
        try:
            p = json.loads(fl["attrs"]["parameters"])
            title = f"set {p['set']}, F({p['fluid']})/S({p['solid']})"
        except (KeyError, ValueError, TypeError):
            title = outdir.name
    ax.set_title(
        f"{title}: shear rate (max {g_fluid.max():.3g}), streamlines\n"
        f"bar outline with displacement x {exaggeration:g} (max |u| = {umax:.3g})"
    )
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def render_png(
    outdir: Path,
    png: Path,
    title: str | None = None,
    exaggeration: float | None = None,
    comm: MPI.Comm = MPI.COMM_WORLD,
) -> Path:
    """Draw Fig. 9 of the paper from the files :func:`write_fields` wrote.

    Rank 0 reads ``fluid.h5`` and ``solid_deformed.h5`` with h5py (nothing
    is taken from memory) and draws with matplotlib (Agg): the shear rate
    (Q1 vertex averages) as filled contours over the quadrilaterals split in
    triangles (colour scale up to the 99th percentile of the values outside
    the bar; the maximum is in the title), streamlines of the vertex velocity
    (linearly interpolated on a regular grid, masked inside the bar), and the
    bar, filled grey, deformed with the displacement multiplied by
    ``exaggeration`` (stated in the title), over the undeformed outline
    (dotted). The PNG is written atomically.

    Args:
        outdir: Folder holding the files of :func:`write_fields`.
        png: The picture to write.
        title: Title head; default: the set and meshes recorded in ``fluid.h5``.
        exaggeration: Displacement factor of the drawn outline; default: a
            1-2-5 number making the largest displacement about 5% of the bar width.
        comm: Communicator; rank 0 works, the others wait.

    Returns:
        ``png``.

    Raises:
        RuntimeError: On every rank, if drawing failed on rank 0 (e.g. a
            missing or unreadable file), with rank 0's error.

    Note:
        Collective.
    """
    outdir, png = Path(outdir), Path(png)
    _on_root(
        comm,
        lambda: atomic_write_bytes(png, _draw(outdir, title, exaggeration)),
        f"cannot draw {png} from {outdir}",
    )
    return png
