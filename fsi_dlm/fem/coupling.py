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

Both meshes may be any degree-1 quadrilateral (2D) or hexahedral (3D) mesh,
affine or not (gdim = tdim). Points are located with dolfinx's bounding-box
tree and collision test, confirmed by the pull-back of the multilinear cell map
(:mod:`fsi_dlm.geometry.refcell`), where basix tabulates the bases. All is vectorised.

Parallel layout: the multiplier points and solid quadrature points are few
(the solid mesh is small next to the fluid mesh), so their coordinates are
replicated on every process. Each process then claims the points that fall
in a fluid cell it owns; a point on a cell face, edge or vertex shared between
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
from fsi_dlm.geometry import refcell
from fsi_dlm.geometry.refcell import pull_back, tabulate_at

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


def owned_cell_tree(msh: dmesh.Mesh) -> geometry.BoundingBoxTree:
    """Bounding-box tree of the cells this process owns (build once per mesh; reuse). Collective."""
    tdim = msh.topology.dim
    num_owned = msh.topology.index_map(tdim).size_local
    return geometry.bb_tree(msh, tdim, entities=np.arange(num_owned, dtype=np.int32), padding=1e-12)


def _holds(msh: dmesh.Mesh, cells: npt.NDArray[np.int32], x: npt.NDArray, tol: float):
    """Whether each cell holds its point (pull-back within ``tol`` of the reference cell)."""
    X = refcell.reference_coordinates(refcell.cell_nodes(msh, cells), x)
    return refcell.inside(X, tol)


def locate_points(
    msh: dmesh.Mesh,
    points: npt.NDArray[np.float64],
    tree: geometry.BoundingBoxTree | None = None,
    tol: float = 1e-12,
) -> npt.NDArray[np.int32]:
    """Claim each of a replicated set of points for exactly one process and cell.

    A cell holds a point if dolfinx's collision test finds it (within a distance
    of 1e-6, and on the convex hull of the cell's nodes) and the pull-back puts
    it in the reference cell within ``tol``. The point goes to the lowest rank
    with such a cell, and its first such cell there; a point that no cell holds
    (outside the mesh by less than 1e-6) goes to the first colliding cell.

    Args:
        msh: The (fluid) mesh.
        points: The same points on every process, ``shape=(n, gdim)``.
        tree: :func:`owned_cell_tree` of ``msh`` (built here if not given).
        tol: Tolerance of the inside test, in reference coordinates.

    Returns:
        For each point, the local index of the owned cell that holds it if this
        process claims the point, else -1.

    Raises:
        CollocationError: If a point lies in no cell of the mesh (on any process).

    Note:
        Collective.
    """
    comm, size, n = msh.comm, msh.comm.size, points.shape[0]
    x = np.zeros((n, 3))
    x[:, : points.shape[1]] = points
    if tree is None:
        tree = owned_cell_tree(msh)
    candidates = geometry.compute_collisions_points(tree, x)
    colliding = geometry.compute_colliding_cells(msh, candidates, x)
    offsets, arr = colliding.offsets, colliding.array
    count = np.diff(offsets)
    found = count > 0
    first = np.full(n, -1, dtype=np.int32)
    first[found] = arr[offsets[:-1][found]]
    held = np.zeros(n, dtype=bool)
    held[found] = _holds(msh, first[found], points[found], tol)  # the first candidates
    retry = np.flatnonzero(~held & (count > 1))  # rare: try their other candidates
    first_held = np.where(held, first, -1)
    if retry.size:
        point = np.repeat(retry, count[retry] - 1)
        at = np.concatenate([np.arange(offsets[i] + 1, offsets[i + 1]) for i in retry])
        ok = _holds(msh, arr[at], points[point], tol)
        todo, k = np.unique(point[ok], return_index=True)  # the first that holds it
        first_held[todo] = arr[at[ok][k]]
        held[todo] = True
    # rank (cell holds the point) < size + rank (collision only) < 2 size (nothing)
    claim = np.where(found, size + comm.rank, 2 * size).astype(np.int32)
    claim[held] = comm.rank
    owner = np.empty_like(claim)
    comm.Allreduce(claim, owner, op=MPI.MIN)
    if np.any(owner == 2 * size):
        bad = points[np.flatnonzero(owner == 2 * size)[0]]
        raise CollocationError(f"point {tuple(bad)} lies outside the fluid mesh")
    cells = np.where(owner == size + comm.rank, first, -1)
    return np.where(owner == comm.rank, first_held, cells).astype(np.int32)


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
    check needs only the multilinear pull-back that the coupling computes
    anyway, and cut the location of F(50x50)/S(5x25)'s 150 points from 1.0 ms
    to 0.2 ms per step (measured).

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
            cells = locate_points(self.msh, points, self.tree, self.tol)
        else:
            cells = cells.copy()
            mine = np.flatnonzero(cells >= 0)
            inside = _holds(self.msh, cells[mine], points[mine], self.tol)
            lost = np.zeros(points.shape[0], dtype=np.int8)
            lost[mine[~inside]] = 1
            self.msh.comm.Allreduce(MPI.IN_PLACE, lost, op=MPI.MAX)
            moved = np.flatnonzero(lost)
            if moved.size:
                relocated = locate_points(self.msh, points[moved], self.tree, self.tol)
                self.changed = bool(
                    self.msh.comm.allreduce(not np.array_equal(relocated, cells[moved]), op=MPI.LOR)
                )
                cells[moved] = relocated
            else:
                self.changed = False
        self._cells = cells
        return cells


def _dof_indices(
    V: fem.FunctionSpace, bcs: list[fem.DirichletBC], cells: npt.NDArray[np.int32]
) -> npt.NDArray[np.int64]:
    """Global unrolled dof indices ``(n, ndofs, bs)`` of local cells; -1 on Dirichlet dofs.

    ``bcs`` must all be conditions on ``V`` itself.
    """
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    local = V.dofmap.list[cells]
    glob = imap.local_to_global(local.ravel()).reshape(local.shape).astype(np.int64)
    comps = np.arange(bs)
    dofs = bs * glob[:, :, None] + comps
    if not bcs:
        return dofs
    fixed = np.zeros((imap.size_local + imap.num_ghosts) * bs, dtype=bool)
    for bc in bcs:
        fixed[bc.dof_indices()[0]] = True
    return np.where(fixed[bs * local[:, :, None] + comps], -1, dofs)


def multiplier_mask(
    W: fem.FunctionSpace, distributed: bool, exclude: npt.NDArray[np.bool_] | None = None
) -> npt.NDArray[np.bool_]:
    """Which local nodes of the solid space carry a multiplier.

    D sets: every solid node; B sets: the nodes on the solid mesh's exterior
    facets (found topologically: any solid shape). Nodes in ``exclude`` never
    carry one: e.g. the pinned nodes of a solid, whose constraint would
    duplicate the fluid's wall condition and make the matrix singular.

    Args:
        W: Solid displacement space (vector Q1).
        distributed: D set (whole solid) rather than B set (boundary).
        exclude: Boolean per local node (owned and ghost) of ``W``: no multiplier
            (it should agree with the owner on ghost nodes).

    Returns:
        Boolean per local node (owned and ghost).

    Note:
        Collective (B sets).
    """
    imap = W.dofmap.index_map
    nlocal = imap.size_local + imap.num_ghosts
    if distributed:
        mask = np.ones(nlocal, dtype=bool)
    else:
        msh = W.mesh
        fdim = msh.topology.dim - 1
        msh.topology.create_connectivity(fdim, fdim + 1)
        facets = dmesh.exterior_facet_indices(msh.topology)
        mask = np.zeros(nlocal, dtype=bool)  # remote=True: ghosts on others' facets too
        mask[fem.locate_dofs_topological(W, fdim, facets)] = True
    if exclude is not None:
        exclude = np.asarray(exclude, dtype=bool)
        if exclude.shape != (nlocal,):
            raise ValueError(f"exclude has shape {exclude.shape}, not ({nlocal},) (local nodes)")
        mask &= ~exclude
    return mask


def _allgather(comm: MPI.Comm, a: npt.NDArray) -> npt.NDArray:
    """Concatenate an array over all processes, in rank order, on every process."""
    return np.concatenate(comm.allgather(np.ascontiguousarray(a)), axis=0)


class MultiplierPoints:
    """The collocation points of the multipliers: solid nodes, replicated on every process.

    Args:
        W: Solid displacement space (vector Q1); the multipliers share its dofs.
        distributed: D set (whole solid) rather than B set (exterior facets only).
        exclude: Boolean per local node (owned and ghost) of ``W`` that must carry
            no multiplier (see :func:`multiplier_mask`).

    Attributes:
        mask: Boolean per local solid node (ghosts included): carries a multiplier.
        nodes: Global solid node index of every point (all processes).
        x_ref: Undeformed position of every point (all processes), ``(n, gdim)``.

    Note:
        Collective.
    """

    def __init__(
        self, W: fem.FunctionSpace, distributed: bool, exclude: npt.NDArray[np.bool_] | None = None
    ):
        comm, imap = W.mesh.comm, W.dofmap.index_map
        self.W = W
        self.mask = multiplier_mask(W, distributed, exclude)
        self._own = np.flatnonzero(self.mask[: imap.size_local]).astype(np.int32)
        self.nodes = _allgather(comm, imap.local_to_global(self._own).astype(np.int64))
        gdim = W.mesh.geometry.dim
        self.x_ref = _allgather(comm, W.tabulate_dof_coordinates()[self._own, :gdim])

    @property
    def size(self) -> int:
        """Number of multiplier points (each carries one multiplier per component)."""
        return int(self.nodes.size)

    def positions(self, u: fem.Function) -> npt.NDArray[np.float64]:
        """Current positions: undeformed nodes plus the displacement ``u`` there. Collective."""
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

    Row ``bs g_f + c`` (fluid dof), column ``bs g_m + c`` (multiplier dof) holds
    ``phi_f(x_m)`` for each velocity component ``c``. Rows of fluid Dirichlet
    dofs are left out (index -1), as dolfinx does for off-diagonal blocks.

    Args:
        V: Fluid velocity space (blocked, bs = gdim).
        bcs: Fluid Dirichlet conditions.
        points: Current multiplier positions, replicated, ``(n, gdim)``.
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
    phi, _ = tabulate_at(V, X, J, derivatives=False)  # (n, ndofs)
    bs = V.dofmap.index_map_bs
    if not indices:
        return (None, None, np.repeat(phi.ravel(), bs)), cells
    rows = _dof_indices(V, bcs, c)  # (n, ndofs, bs)
    cols = bs * multiplier_nodes[mine][:, None, None] + np.arange(bs)
    cols = np.broadcast_to(cols, rows.shape)
    vals = np.broadcast_to(phi[:, :, None], rows.shape)
    return (rows.ravel(), cols.ravel().copy(), vals.ravel().copy()), cells


class SolidQuadrature:
    """Gauss points of the solid cells, replicated on every process.

    Holds, for every solid cell of the whole mesh and every Gauss point, the
    reference-configuration data the I and P blocks need: the global solid
    nodes of the cell, the weighted physical gradients of the Q1 basis, and
    the Q1 basis values used to move the points with the displacement. The
    solid mesh is any degree-1 quadrilateral or hexahedral mesh.

    Args:
        W: Solid displacement space (vector Q1, bs = gdim).
        bcs: Solid Dirichlet conditions (their rows are left out).
        degree: Degree of the Gauss rule (4: 3 points per direction, exact for
            the products of Q1 and Q2 gradients on a matching affine mesh).

    Note:
        Collective.
    """

    def __init__(self, W: fem.FunctionSpace, bcs: list[fem.DirichletBC], degree: int = 4):
        msh = W.mesh
        comm, tdim = msh.comm, msh.topology.dim
        ncells = msh.topology.index_map(tdim).size_local
        cells = np.arange(ncells, dtype=np.int32)
        refcell.cell_nodes(msh, cells[:0])  # a supported mesh
        Xq, wq = basix.make_quadrature(msh.basix_cell(), degree)
        nq = wq.size
        element = W.element.basix_element
        tab = element.tabulate(1, Xq)
        psi = tab[0, :, :, 0]  # (nq, nv)
        nv = psi.shape[1]
        dpsi = np.moveaxis(tab[1 : 1 + tdim, :, :, 0], 0, -1)  # (nq, nv, d)
        xdofs = W.tabulate_dof_coordinates()[:, :tdim]
        ldofs = W.dofmap.list[cells]  # (nc, nv)
        nodes = xdofs[ldofs]  # (nc, nv, d) nodal coordinates in W's dof order
        J = np.einsum("cai,qaj->cqij", nodes, dpsi)
        detJ = np.abs(np.linalg.det(J))
        invJ = np.linalg.inv(J)
        grads = np.einsum("qak,cqkj->cqaj", dpsi, invJ)  # (nc, nq, nv, d)
        wgrad = grads * (wq[None, :, None, None] * detJ[:, :, None, None])
        x_ref = np.einsum("qa,cai->cqi", psi, nodes)
        bs = W.dofmap.index_map_bs
        rows = _dof_indices(W, bcs, cells)  # (nc, nv, bs)
        rows = np.broadcast_to(rows[:, None], (ncells, nq, nv, bs))
        self.W = W
        self._psi = psi
        self._ldofs = ldofs
        self.x_ref = _allgather(comm, x_ref.reshape(-1, tdim))
        self.wgrad = _allgather(comm, wgrad.reshape(-1, nv, tdim))
        self.rows = _allgather(comm, rows.reshape(-1, nv, bs))
        self.nq = nq

    def positions(self, u: fem.Function) -> npt.NDArray[np.float64]:
        """Current positions of all Gauss points, replicated: reference plus ``u`` there.

        Note:
            Collective.
        """
        bs = self.W.dofmap.index_map_bs
        uval = u.x.array.reshape(-1, bs)[self._ldofs]  # (nc, nv, bs)
        uq = np.einsum("qa,cai->cqi", self._psi, uval).reshape(-1, bs)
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
    _, gphi = tabulate_at(V, X, J, derivatives=True)  # (n, ndofs, d)
    chi, _ = tabulate_at(Q, X, J, derivatives=False)  # (n, ndofs_p)
    wg = quad.wgrad[mine]  # (n, nv, d)
    bs = V.dofmap.index_map_bs  # = d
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
    srows = quad.rows[mine]  # (n, nv, bs)
    fcols = _dof_indices(V, bcs, c)  # (n, ndofs, bs)
    Irows = np.broadcast_to(srows[:, :, :, None, None], Ivals.shape)
    Icols = np.broadcast_to(fcols[:, None, None, :, :], Ivals.shape)
    gq = _dof_indices(Q, [], c)[:, :, 0]  # (n, ndofs_p)
    Prows = np.broadcast_to(srows[:, :, :, None], Pvals.shape)
    Pcols = np.broadcast_to(gq[:, None, None, :], Pvals.shape)
    return (
        (Irows.ravel().copy(), Icols.ravel().copy(), Ivals.ravel()),
        (Prows.ravel().copy(), Pcols.ravel().copy(), Pvals.ravel()),
    )
