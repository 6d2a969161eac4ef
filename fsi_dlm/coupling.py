# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Non-matching coupling between the solid and the fluid mesh.

This module builds, as coordinate (COO) triplets with global indices, the
blocks of eq. (29) that no single-mesh UFL form can give:

- ``N_f``: the fluid velocity basis evaluated at each multiplier point
  (collocation at the solid nodes, paper section 4.1);
- ``I`` and ``P``: the fluid stress inside the solid (SV sets), integrated
  with the solid's Gauss rule at quadrature points located in the fluid mesh.

``N_s`` needs no work: the multipliers share the solid's vector Q1 dofs, so
``N_s`` is the 0/1 diagonal that selects the multiplier nodes.

Point location uses dolfinx's bounding-box tree and GJK collision test
(``dolfinx.geometry``); basis values come from basix tabulation at the
pulled-back reference points. Everything is vectorised over points.

Parallel layout: the multiplier points and solid quadrature points are few
(the solid mesh is small next to the fluid mesh), so their coordinates are
replicated on every process. Each process then claims the points that fall
in a fluid cell it owns; a point on a cell edge or vertex shared between
processes goes to the lowest such rank, and to the first such cell on that
rank, so every point is counted exactly once. The triplets are inserted with
``MatSetValuesCOO``, which sends entries of rows owned elsewhere to their owner.
"""

from mpi4py import MPI

import numpy as np
import numpy.typing as npt

import basix
from dolfinx import fem, geometry
from dolfinx import mesh as dmesh

__all__ = [
    "COO",
    "CollocationError",
    "MultiplierPoints",
    "PointLocator",
    "SolidQuadrature",
    "collocation_coo",
    "fluid_stress_coo",
    "locate_points",
    "multiplier_mask",
    "owned_cell_tree",
    "pull_back",
    "tabulate_at",
]


class CollocationError(RuntimeError):
    """The multiplier points cannot be carried by the fluid velocity space."""


COO = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]


def _cell_nodes(msh: dmesh.Mesh, cells: npt.NDArray[np.int32]) -> npt.NDArray[np.float64]:
    """Geometry node coordinates ``(n, 4, gdim)`` of linear quadrilateral cells."""
    if msh.geometry.cmaps[0].degree != 1 or msh.topology.cell_type != dmesh.CellType.quadrilateral:
        raise NotImplementedError("coupling supports degree-1 quadrilateral meshes only")
    gdim = msh.geometry.dim
    return msh.geometry.x[msh.geometry.dofmaps[0][cells]][:, :, :gdim]


def _q1(X: npt.NDArray[np.float64]) -> tuple[npt.NDArray, npt.NDArray]:
    """Q1 shape functions ``(n, 4)`` and reference gradients ``(n, 4, 2)``.

    Vertex order is basix's: (0,0), (1,0), (0,1), (1,1).
    """
    s, t = X[:, 0], X[:, 1]
    N = np.empty((X.shape[0], 4))
    N[:, 0] = (1 - s) * (1 - t)
    N[:, 1] = s * (1 - t)
    N[:, 2] = (1 - s) * t
    N[:, 3] = s * t
    dN = np.empty((X.shape[0], 4, 2))
    dN[:, 0, 0], dN[:, 0, 1] = t - 1, s - 1
    dN[:, 1, 0], dN[:, 1, 1] = 1 - t, -s
    dN[:, 2, 0], dN[:, 2, 1] = -t, 1 - s
    dN[:, 3, 0], dN[:, 3, 1] = t, s
    return N, dN


def _jacobian(nodes: npt.NDArray, X: npt.NDArray) -> npt.NDArray[np.float64]:
    """Jacobians ``dx/dX`` ``(n, 2, 2)`` of the Q1 maps at reference points."""
    _, dN = _q1(X)
    return np.matmul(nodes.transpose(0, 2, 1), dN)


def _solve2(J: npt.NDArray, r: npt.NDArray) -> npt.NDArray[np.float64]:
    """``J^-1 r`` for a stack of 2 x 2 systems ``(n, 2, 2)``, ``(n, 2)`` (Cramer's rule)."""
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    out = np.empty_like(r)
    out[:, 0] = (J[:, 1, 1] * r[:, 0] - J[:, 0, 1] * r[:, 1]) / det
    out[:, 1] = (J[:, 0, 0] * r[:, 1] - J[:, 1, 0] * r[:, 0]) / det
    return out


def pull_back(
    msh: dmesh.Mesh, cells: npt.NDArray[np.int32], x: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Reference coordinates of physical points in given linear quadrilateral cells.

    Newton's method on the bilinear map, vectorised over the points (exact in
    one iteration on parallelograms, as on the rectangle meshes here).

    Args:
        msh: The mesh.
        cells: Local cell index of each point, ``shape=(n,)``.
        x: Physical points, ``shape=(n, gdim)``.

    Returns:
        Reference points ``(n, 2)`` clipped to the unit square, and the
        Jacobians ``(n, 2, 2)`` of the map at them.
    """
    nodes = _cell_nodes(msh, cells)
    X = np.clip(_reference_coordinates(nodes, x), 0.0, 1.0)
    return X, _jacobian(nodes, X)


def _reference_coordinates(nodes: npt.NDArray, x: npt.NDArray) -> npt.NDArray[np.float64]:
    """Reference coordinates (not clipped) of points ``x`` under the Q1 maps of ``nodes``."""
    X = np.full((nodes.shape[0], 2), 0.5)
    for _ in range(20):
        N, _ = _q1(X)
        r = x[:, :2] - np.matmul(N[:, None, :], nodes)[:, 0, :]
        J = _jacobian(nodes, X)
        dX = _solve2(J, r)
        X = X + dX
        if nodes.shape[0] == 0 or np.max(np.abs(dX)) < 1e-14:
            break
    return X


def owned_cell_tree(msh: dmesh.Mesh) -> geometry.BoundingBoxTree:
    """Bounding-box tree of the cells this process owns (build once per mesh; reuse).

    Note:
        Collective.
    """
    tdim = msh.topology.dim
    num_owned = msh.topology.index_map(tdim).size_local
    return geometry.bb_tree(msh, tdim, entities=np.arange(num_owned, dtype=np.int32), padding=1e-12)


def locate_points(
    msh: dmesh.Mesh,
    points: npt.NDArray[np.float64],
    tree: geometry.BoundingBoxTree | None = None,
) -> npt.NDArray[np.int32]:
    """Claim each of a replicated set of points for exactly one process and cell.

    Args:
        msh: The (fluid) mesh.
        points: The same points on every process, ``shape=(n, 2 or 3)``.
        tree: :func:`owned_cell_tree` of ``msh`` (built here if not given).

    Returns:
        For each point, the local index of the owned cell that holds it if this
        process claims the point, else -1.

    Raises:
        CollocationError: If a point lies in no cell of the mesh (on any process).

    Note:
        Collective.
    """
    comm = msh.comm
    n = points.shape[0]
    x = np.zeros((n, 3))
    x[:, : points.shape[1]] = points
    if tree is None:
        tree = owned_cell_tree(msh)
    candidates = geometry.compute_collisions_points(tree, x)
    colliding = geometry.compute_colliding_cells(msh, candidates, x)
    offsets = colliding.offsets
    found = np.diff(offsets) > 0
    first = np.full(n, -1, dtype=np.int32)
    first[found] = colliding.array[offsets[:-1][found]]
    claim = np.where(found, comm.rank, comm.size).astype(np.int32)
    owner = np.empty_like(claim)
    comm.Allreduce(claim, owner, op=MPI.MIN)
    if np.any(owner == comm.size):
        bad = points[np.flatnonzero(owner == comm.size)[0]]
        raise CollocationError(f"point {tuple(bad)} lies outside the fluid mesh")
    return np.where(owner == comm.rank, first, -1).astype(np.int32)


class PointLocator:
    """:func:`locate_points` for points that move a little between calls.

    The multiplier (and Gauss) points move by a small fraction of a fluid
    cell per pseudo-time step. A point whose claimed cell still contains it
    (reference coordinates within ``[-tol, 1 + tol]``) keeps its cell and
    its process; only the points that left their cell are located again
    (collectively, with the bounding-box tree and dolfinx's exact cell
    test). The first call locates every point. The result satisfies the
    same contract as :func:`locate_points`: each point claimed by exactly one
    process and one cell that holds it.

    dolfinx's collision test is written for any cell and point set; this
    check needs only the Q1 pull-back that the coupling computes anyway, and
    cut the location of F(50x50)/S(5x25)'s 150 points from 1.0 ms to 0.2 ms
    per step (measured).

    Args:
        msh: The fluid mesh.
        tree: :func:`owned_cell_tree` of ``msh``.
        tol: Tolerance of the inside test, in reference coordinates.

    Note:
        Collective.
    """

    def __init__(self, msh: dmesh.Mesh, tree: geometry.BoundingBoxTree, tol: float = 1e-12):
        self.msh, self.tree, self.tol = msh, tree, tol
        self._cells: npt.NDArray[np.int32] | None = None
        #: whether the last :meth:`locate` changed any point's cell (the same on every process)
        self.changed = True

    def locate(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.int32]:
        """Claimed local cell of each (replicated) point, -1 where another process claims it.

        Note:
            Collective.
        """
        cells = self._cells
        self.changed = True
        if cells is None or cells.shape[0] != points.shape[0]:
            cells = locate_points(self.msh, points, self.tree)
        else:
            cells = cells.copy()
            mine = np.flatnonzero(cells >= 0)
            X = _reference_coordinates(_cell_nodes(self.msh, cells[mine]), points[mine])
            inside = np.all((X >= -self.tol) & (X <= 1.0 + self.tol), axis=1)
            lost = np.zeros(points.shape[0], dtype=np.int8)
            lost[mine[~inside]] = 1
            self.msh.comm.Allreduce(MPI.IN_PLACE, lost, op=MPI.MAX)
            moved = np.flatnonzero(lost)
            if moved.size:
                relocated = locate_points(self.msh, points[moved], self.tree)
                self.changed = bool(
                    self.msh.comm.allreduce(not np.array_equal(relocated, cells[moved]), op=MPI.LOR)
                )
                cells[moved] = relocated
            else:
                self.changed = False
        self._cells = cells
        return cells


def tabulate_at(
    V: fem.FunctionSpace, X: npt.NDArray[np.float64], J: npt.NDArray[np.float64], derivatives: bool
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None]:
    """Scalar basis values ``(n, ndofs)`` and physical gradients ``(n, ndofs, 2)``.

    Args:
        V: The space (its scalar basix element is used; blocked spaces repeat it per component).
        X: Reference points ``(n, 2)``, one per cell.
        J: Jacobians ``(n, 2, 2)`` of the cells at those points.
        derivatives: Whether to return physical gradients (else ``None``).
    """
    element = V.element.basix_element
    if element.dof_transformations_are_identity is False:
        raise NotImplementedError(f"{element} needs DOF transformations; not supported")
    tab = element.tabulate(1 if derivatives else 0, X)
    values = tab[0, :, :, 0]
    if not derivatives:
        return values, None
    dref = np.moveaxis(tab[1:3, :, :, 0], 0, -1)  # (n, ndofs, 2)
    invJ = np.linalg.inv(J)
    grads = np.einsum("nak,nkj->naj", dref, invJ)  # dphi/dx_j = dphi/dX_k dX_k/dx_j
    return values, grads


def _global_nodes(V: fem.FunctionSpace, cells: npt.NDArray[np.int32]) -> npt.NDArray[np.int64]:
    """Global (block) dof indices ``(n, ndofs)`` of the given local cells."""
    local = V.dofmap.list[cells]
    return V.dofmap.index_map.local_to_global(local.ravel()).reshape(local.shape).astype(np.int64)


def _bc_mask(V: fem.FunctionSpace, bcs: list[fem.DirichletBC]) -> npt.NDArray[np.bool_]:
    """Boolean over the local (unrolled, ghosts included) dofs of ``V``: True on a Dirichlet dof.

    ``bcs`` must all be conditions on ``V`` itself.
    """
    imap = V.dofmap.index_map
    bs = V.dofmap.index_map_bs
    mask = np.zeros((imap.size_local + imap.num_ghosts) * bs, dtype=bool)
    for bc in bcs:
        mask[bc.dof_indices()[0]] = True
    return mask


def multiplier_mask(
    W: fem.FunctionSpace, box: tuple[tuple[float, float], tuple[float, float]], distributed: bool
) -> npt.NDArray[np.bool_]:
    """Which local nodes of the solid space carry a multiplier.

    D sets: every solid node; B sets: the nodes on the solid boundary. Nodes
    pinned at the bar's base are always left out: their constraint would
    duplicate the fluid's wall condition and make the matrix singular.

    Args:
        W: Solid displacement space (vector Q1).
        box: Lower-left and upper-right corners of the undeformed bar.
        distributed: D set (whole solid) rather than B set (boundary).

    Returns:
        Boolean per local node (owned and ghost).
    """
    (x0, y0), (x1, y1) = box
    X = W.tabulate_dof_coordinates()
    tol = 1e-10 * max(x1 - x0, y1 - y0)
    base = np.isclose(X[:, 1], y0, atol=tol)
    if distributed:
        return ~base
    side = np.isclose(X[:, 0], x0, atol=tol) | np.isclose(X[:, 0], x1, atol=tol)
    top = np.isclose(X[:, 1], y1, atol=tol)
    return (side | top) & ~base


def _allgather(comm: MPI.Comm, a: npt.NDArray) -> npt.NDArray:
    """Concatenate an array over all processes, in rank order, on every process."""
    return np.concatenate(comm.allgather(np.ascontiguousarray(a)), axis=0)


class MultiplierPoints:
    """The collocation points of the multipliers: solid nodes, replicated on every process.

    Args:
        W: Solid displacement space (vector Q1); the multipliers share its dofs.
        box: Lower-left and upper-right corners of the undeformed bar.
        distributed: D set (whole solid) rather than B set (boundary only).

    Attributes:
        mask: Boolean per local solid node (ghosts included): carries a multiplier.
        nodes: Global solid node index of every point (all processes).
        x_ref: Undeformed position of every point (all processes), ``(n, 2)``.

    Note:
        Collective.
    """

    def __init__(
        self,
        W: fem.FunctionSpace,
        box: tuple[tuple[float, float], tuple[float, float]],
        distributed: bool,
    ):
        comm = W.mesh.comm
        imap = W.dofmap.index_map
        self.W = W
        self.mask = multiplier_mask(W, box, distributed)
        self._own = np.flatnonzero(self.mask[: imap.size_local]).astype(np.int32)
        self.nodes = _allgather(comm, imap.local_to_global(self._own).astype(np.int64))
        self.x_ref = _allgather(comm, W.tabulate_dof_coordinates()[self._own, :2])

    @property
    def size(self) -> int:
        """Number of multiplier points (each carries one multiplier per component)."""
        return int(self.nodes.size)

    def positions(self, u: fem.Function) -> npt.NDArray[np.float64]:
        """Current positions: undeformed nodes plus the total displacement ``u`` there.

        Note:
            Collective.
        """
        bs = self.W.dofmap.index_map_bs
        return self.x_ref + _allgather(self.W.mesh.comm, u.x.array.reshape(-1, bs)[self._own])


def collocation_coo(
    V: fem.FunctionSpace,
    bcs: list[fem.DirichletBC],
    points: npt.NDArray[np.float64],
    multiplier_nodes: npt.NDArray[np.int64],
    tree: geometry.BoundingBoxTree | None = None,
    cells: npt.NDArray[np.int32] | None = None,
    indices: bool = True,
) -> tuple[COO, npt.NDArray[np.int32]]:
    """Triplets of ``N_f``: fluid velocity basis at the multiplier points.

    Row ``2 g_f + c`` (fluid dof), column ``2 g_m + c`` (multiplier dof) holds
    ``phi_f(x_m)`` for each velocity component ``c``. Rows of fluid Dirichlet
    dofs are left out (index -1), as dolfinx does for off-diagonal blocks.

    Args:
        V: Fluid velocity space (blocked, bs = 2).
        bcs: Fluid Dirichlet conditions.
        points: Current multiplier positions, replicated, ``(n, 2)``.
        multiplier_nodes: Global solid node index of each point, replicated.
        tree: :func:`owned_cell_tree` of the fluid mesh, to reuse.
        cells: The points' cells, from :func:`locate_points` or
            :meth:`PointLocator.locate` (located here if not given).
        indices: Whether to compute ``rows`` and ``cols`` (else None: with the
            same cells as before they are the same, in the same order).

    Returns:
        ``(rows, cols, vals)`` for the points this process claims, and the
        claimed cells (-1 where another process claims the point).

    Note:
        Collective (point location).
    """
    msh = V.mesh
    if cells is None:
        cells = locate_points(msh, points, tree)
    mine = np.flatnonzero(cells >= 0)
    c = cells[mine]
    X, J = pull_back(msh, c, points[mine])
    phi, _ = tabulate_at(V, X, J, derivatives=False)  # (n, 9)
    bs = V.dofmap.index_map_bs
    if not indices:
        return (None, None, np.repeat(phi.ravel(), bs)), cells
    gf = _global_nodes(V, c)  # (n, 9)
    bcmask = _bc_mask(V, bcs)
    lf = V.dofmap.list[c]
    comps = np.arange(bs)
    rows = bs * gf[:, :, None] + comps  # (n, 9, bs)
    fixed = bcmask[bs * lf[:, :, None] + comps]
    rows = np.where(fixed, -1, rows)
    cols = np.broadcast_to(bs * multiplier_nodes[mine][:, None, None] + comps, rows.shape)
    vals = np.broadcast_to(phi[:, :, None], rows.shape)
    return (rows.ravel(), cols.ravel().copy(), vals.ravel().copy()), cells


class SolidQuadrature:
    """Gauss points of the solid cells, replicated on every process.

    Holds, for every solid cell of the whole mesh and every Gauss point, the
    reference-configuration data the I and P blocks need: the global solid
    nodes of the cell, the weighted physical gradients of the Q1 basis, and
    the Q1 basis values used to move the points with the displacement.

    Args:
        W: Solid displacement space (vector Q1).
        bcs: Solid Dirichlet conditions (their rows are left out).
        degree: Degree of the Gauss rule (4: 3 x 3 points, exact for the
            products of Q1 and Q2 gradients on a matching mesh).

    Note:
        Collective.
    """

    def __init__(self, W: fem.FunctionSpace, bcs: list[fem.DirichletBC], degree: int = 4):
        msh = W.mesh
        comm = msh.comm
        ncells = msh.topology.index_map(msh.topology.dim).size_local
        cells = np.arange(ncells, dtype=np.int32)
        Xq, wq = basix.make_quadrature(basix.CellType.quadrilateral, degree)
        nq = wq.size
        self._Xq = Xq
        element = W.element.basix_element
        tab = element.tabulate(1, Xq)
        psi = tab[0, :, :, 0]  # (nq, 4)
        dpsi = np.moveaxis(tab[1:3, :, :, 0], 0, -1)  # (nq, 4, 2)
        xdofs = W.tabulate_dof_coordinates()[:, :2]
        ldofs = W.dofmap.list[cells]  # (nc, 4)
        nodes = xdofs[ldofs]  # (nc, 4, 2) nodal coordinates in W's dof order
        J = np.einsum("cai,qaj->cqij", nodes, dpsi)
        detJ = np.abs(np.linalg.det(J))
        invJ = np.linalg.inv(J)
        grads = np.einsum("qak,cqkj->cqaj", dpsi, invJ)  # (nc, nq, 4, 2)
        wgrad = grads * (wq[None, :, None, None] * detJ[:, :, None, None])
        x_ref = np.einsum("qa,cai->cqi", psi, nodes)
        bs = W.dofmap.index_map_bs
        gnodes = _global_nodes(W, cells)
        bcmask = _bc_mask(W, bcs)
        comps = np.arange(bs)
        rows = bs * gnodes[:, :, None] + comps  # (nc, 4, 2)
        rows = np.where(bcmask[bs * ldofs[:, :, None] + comps], -1, rows)
        rows = np.broadcast_to(rows[:, None], (ncells, nq, 4, bs))

        def gather(a: npt.NDArray) -> npt.NDArray:
            return _allgather(comm, a)

        self.W = W
        self._psi = psi
        self._ldofs = ldofs
        self.x_ref = gather(x_ref.reshape(-1, 2))
        self.wgrad = gather(wgrad.reshape(-1, 4, 2))
        self.rows = gather(rows.reshape(-1, 4, bs))
        self.nq = nq

    def positions(self, u: fem.Function) -> npt.NDArray[np.float64]:
        """Current positions of all Gauss points, replicated: reference plus ``u`` there.

        Note:
            Collective.
        """
        bs = self.W.dofmap.index_map_bs
        uval = u.x.array.reshape(-1, bs)[self._ldofs]  # (nc, 4, 2)
        uq = np.einsum("qa,cai->cqi", self._psi, uval).reshape(-1, 2)
        return self.x_ref + _allgather(self.W.mesh.comm, uq)


def fluid_stress_coo(
    V: fem.FunctionSpace,
    Q: fem.FunctionSpace,
    bcs: list[fem.DirichletBC],
    quad: SolidQuadrature,
    points: npt.NDArray[np.float64],
    eta: float,
    tree: geometry.BoundingBoxTree | None = None,
    cells: npt.NDArray[np.int32] | None = None,
    indices: bool = True,
) -> tuple[COO, COO]:
    """Triplets of the I and P blocks of eq. (29) (SV sets).

    ``I``: ``-2 eta D(v_f) : eps(w_s)`` and ``P``: ``p_f div(w_s)``, integrated
    over the solid with its Gauss rule (:func:`fsi_dlm.forms.fluid_stress_on_solid`),
    the fluid basis tabulated at the Gauss points located in the fluid mesh.

    Args:
        V: Fluid velocity space.
        Q: Fluid pressure space.
        bcs: Fluid Dirichlet conditions (their columns are left out).
        quad: Solid Gauss points.
        points: Current positions of the Gauss points (``quad.positions``).
        eta: Viscosity.
        tree: :func:`owned_cell_tree` of the fluid mesh, to reuse.
        cells: The points' cells, from :func:`locate_points` or
            :meth:`PointLocator.locate` (located here if not given).
        indices: Whether to compute the row and column indices (else None: with
            the same cells as before they are the same, in the same order).

    Returns:
        ``(I, P)`` triplets, rows in the solid space, columns in ``V`` and ``Q``.

    Note:
        Collective.
    """
    msh = V.mesh
    if cells is None:
        cells = locate_points(msh, points, tree)
    mine = np.flatnonzero(cells >= 0)
    c = cells[mine]
    X, J = pull_back(msh, c, points[mine])
    _, gphi = tabulate_at(V, X, J, derivatives=True)  # (n, 9, 2)
    chi, _ = tabulate_at(Q, X, J, derivatives=False)  # (n, 3)
    wg = quad.wgrad[mine]  # (n, 4, 2)
    bs = V.dofmap.index_map_bs
    # I[(a,i),(b,j)] = -eta (delta_ij grad psi_a . grad phi_b + dpsi_a/dx_j dphi_b/dx_i)
    dot = np.einsum("nak,nbk->nab", wg, gphi)
    eye = np.eye(bs)
    Ivals = -eta * (
        eye[None, None, :, None, :] * dot[:, :, None, :, None]
        + np.einsum("naj,nbi->naibj", wg, gphi)
    )
    # P[(a,i),k] = dpsi_a/dx_i chi_k
    Pvals = np.einsum("nai,nk->naik", wg, chi)
    if not indices:
        return (None, None, Ivals.ravel()), (None, None, Pvals.ravel())
    srows = quad.rows[mine]  # (n, 4, 2)
    gf = _global_nodes(V, c)
    fixed = _bc_mask(V, bcs)[bs * V.dofmap.list[c][:, :, None] + np.arange(bs)]
    fcols = np.where(fixed, -1, bs * gf[:, :, None] + np.arange(bs))  # (n, 9, 2)
    Irows = np.broadcast_to(srows[:, :, :, None, None], Ivals.shape)
    Icols = np.broadcast_to(fcols[:, None, None, :, :], Ivals.shape)
    gq = _global_nodes(Q, c)  # (n, 3)
    Prows = np.broadcast_to(srows[:, :, :, None], Pvals.shape)
    Pcols = np.broadcast_to(gq[:, None, None, :], Pvals.shape)
    return (
        (Irows.ravel().copy(), Icols.ravel().copy(), Ivals.ravel()),
        (Prows.ravel().copy(), Pcols.ravel().copy(), Pvals.ravel()),
    )
