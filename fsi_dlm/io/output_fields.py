# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The output Functions of a solver's state: what the field files are written from.

:class:`OutputFields` holds, for one solver, the output spaces and Functions,
built once and recomputed from the solver's state by
:meth:`OutputFields.update`: the fluid's (the vertex velocity, the vertex
averages and cell values of the pressure and of the shear rate, exact DG1
pressure and shear rate; the polymer stress and conformation of an Oldroyd-B
fluid) and, per solid (:class:`SolidFields`), the strain and stress cell
values and the multiplier mask. :func:`solid_parts` gives what the writers need
of each solid of the solver, :func:`file_stems` the names of its files,
:func:`moved_geometry` its deformed node coordinates and
:func:`geometry_replaced` a mesh with them while a file is written.

The derived fields (shear rate ``sqrt(2 D(v):D(v))`` as
:func:`fsi_dlm.forms.shear_rate`, strain, stress) are evaluated with numpy
from basix tabulations (:func:`cell_gradients`), not through compiled
``fem.Expression`` objects, so writing compiles nothing (no cost with a cold
JIT cache) and a time series costs only a few array operations per step.
"""

import contextlib
import re
from collections.abc import Iterator

import numpy as np

import ufl
from dolfinx import fem, la

__all__ = [
    "SOLID_CELL_FIELDS",
    "OutputFields",
    "SolidFields",
    "SolidParts",
    "cell_gradients",
    "file_stems",
    "geometry_replaced",
    "moved_geometry",
    "solid_parts",
    "sym_grad",
]

#: Names of the solid cell fields, in the order of the values of :meth:`SolidFields.update`.
SOLID_CELL_FIELDS = ("eps11", "eps22", "eps12", "sigma11", "sigma22", "sigma12")


class SolidParts:
    """What the writers need of one solid: the per-solid objects of the solver.

    An engine with ``solver.solids`` gives one per entry (attributes ``name,
    mesh, W, u, ps, lam, mu, multipliers``); an engine with one solid only
    (``solver.solid_mesh`` etc.) gives one named ``solid``.
    """

    def __init__(self, name: str, mesh, W, u, ps, lam, mu, multipliers, material="linear"):
        self.name, self.mesh, self.W = name, mesh, W
        self.u, self.ps, self.lam, self.mu, self.multipliers = u, ps, lam, mu, multipliers
        self.material = material


def solid_parts(solver) -> list[SolidParts]:
    """The solver's solids (one or more), in its order."""
    solids = getattr(solver, "solids", None)
    if solids is not None and not solids:
        return []  # a fluid alone (a periodic channel, an empty frame)
    if solids:
        return [
            SolidParts(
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
        SolidParts(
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


def cell_gradients(u: fem.Function, X: np.ndarray) -> np.ndarray | None:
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


def sym_grad(u: fem.Function, X: np.ndarray) -> np.ndarray:
    """``sym(grad u)`` at reference points ``X`` of every local cell: ``(cells, points, 2, 2)``.

    With numpy (:func:`cell_gradients`), or, for an element with dof
    transformations, through a compiled ``fem.Expression``.
    """
    g = cell_gradients(u, X)
    if g is None:
        msh = u.function_space.mesh
        imap = msh.topology.index_map(msh.topology.dim)
        cells = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
        g = fem.Expression(ufl.grad(u), X).eval(msh, cells).reshape(cells.size, len(X), 2, 2)
    return 0.5 * (g + g.transpose(0, 1, 3, 2))


class OutputFields:
    """The output spaces and Functions of one solver, built once.

    The derived fields (shear rate, strain, stress) are evaluated with numpy
    from basix tabulations (:func:`cell_gradients`), so writing needs no form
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
        self.solids = [SolidFields(b) for b in solid_parts(solver)]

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
        D = sym_grad(s.v, X)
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


class SolidFields:
    """The output Functions of one solid: strain and stress cell values, multiplier mask."""

    def __init__(self, body: SolidParts):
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
        g = cell_gradients(b.u, self._X) if b.material == "neo-hookean" else None
        if g is None:
            eps = sym_grad(b.u, self._X)[:, 0]  # (cells, 2, 2)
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


def file_stems(solids: list[SolidParts]) -> list[tuple[str, str, str]]:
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


def moved_geometry(body: SolidParts, scale: float) -> np.ndarray:
    """The solid's node coordinates moved by ``scale * u`` (layout of ``geometry.x``)."""
    sm = body.mesh
    moved = sm.geometry.x.copy()
    # Geometry nodes and Q1 dofs differ in numbering: move each node by its dof's value.
    u = body.u.x.array.reshape(-1, body.W.dofmap.bs)
    gdofs, wdofs = sm.geometry.dofmaps[0], body.W.dofmap.list
    moved[gdofs.ravel(), :2] += scale * u[wdofs.ravel(), :2]
    return moved


@contextlib.contextmanager
def geometry_replaced(msh, geometry: np.ndarray | None) -> Iterator:
    """The mesh with other node coordinates for the duration of a ``with`` block.

    The writers write a deformed solid through the solver's own mesh: its
    coordinates are replaced while the file is written and restored bit for
    bit after, so the solver's state is unchanged.

    Args:
        msh: The mesh.
        geometry: Node coordinates (layout of ``msh.geometry.x``, as
            :func:`moved_geometry` gives them); ``None``: the mesh's own.
    """
    if geometry is None:
        yield msh
        return
    x = msh.geometry.x
    saved = x.copy()
    try:
        x[:] = geometry
        yield msh
    finally:
        x[:] = saved
