# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The coupling of :mod:`fsi_dlm.fem.coupling` on hexahedra (3D) and on non-affine cells.

On a hexahedral fluid box (Q2 velocity, DPC1 pressure) with a hexahedral
solid inside it: ``N_f^T f`` evaluates a Q2 field exactly at random points, at
points on cell faces, edges and vertices and on the partition boundaries, each
point claimed once over all processes; ``I v + P p`` integrates the fluid
stress over the solid exactly for polynomial fields; the multiplier sets are
found topologically. On perturbed (non-affine) quadrilateral and hexahedral
meshes the pull-back inverts the multilinear map and ``N_f^T f`` equals the
exact evaluation of the finite element function.

Every check compares globally reduced or gathered quantities, so the tests
run unchanged under ``mpirun -n 1, 2, 3``.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import numpy.typing as npt
import pytest

import basix.ufl
import ufl
from dolfinx import default_scalar_type, fem, geometry, mesh

from fsi_dlm.fem import assembly
from fsi_dlm.geometry import refcell
from fsi_dlm.fem.coupling import (
    MultiplierPoints,
    PointLocator,
    SolidQuadrature,
    collocation_coo,
    fluid_stress_coo,
    locate_points,
    pull_back,
)
from fsi_dlm.forms import fluid_stress_on_solid

COMM = MPI.COMM_WORLD
SIZE = np.array([1.0, 0.8, 0.6])  # the fluid box
CELLS = (4, 4, 3)
H = SIZE / CELLS  # 0.25, 0.2, 0.2
TOL = 1e-12


# -- helpers ---------------------------------------------------------------------------
def _fluid_box() -> mesh.Mesh:
    return mesh.create_box(COMM, [np.zeros(3), SIZE], list(CELLS), mesh.CellType.hexahedron)


def _solid_box(box: tuple, cells: tuple) -> mesh.Mesh:
    lo, hi = (np.array(c, dtype=float) for c in box)
    return mesh.create_box(COMM, [lo, hi], list(cells), mesh.CellType.hexahedron)


def _allgather(a: npt.NDArray) -> npt.NDArray:
    return np.concatenate(COMM.allgather(np.ascontiguousarray(a)), axis=0)


def _partition_points(msh: mesh.Mesh) -> npt.NDArray[np.float64]:
    """Ghost vertices and midpoints of the facets between an owned and a ghost cell, gathered."""
    tdim, gdim = msh.topology.dim, msh.geometry.dim
    imap = msh.topology.index_map(0)
    ghosts = np.arange(imap.size_local, imap.size_local + imap.num_ghosts, dtype=np.int32)
    msh.topology.create_connectivity(0, tdim)
    msh.topology.create_connectivity(tdim - 1, tdim)
    f2c = msh.topology.connectivity(tdim - 1, tdim)
    nfacets = msh.topology.index_map(tdim - 1)
    nowned = msh.topology.index_map(tdim).size_local
    shared = [
        f
        for f in range(nfacets.size_local + nfacets.num_ghosts)
        if len(c := f2c.links(f)) == 2 and (min(c) < nowned) != (max(c) < nowned)
    ]
    x = [np.zeros((0, gdim))]
    for dim, ents in ((0, ghosts), (tdim - 1, np.array(shared, dtype=np.int32))):
        if ents.size:
            x.append(mesh.compute_midpoints(msh, dim, ents)[:, :gdim])
    return _allgather(np.vstack(x))


def _box_points(msh: mesh.Mesh) -> npt.NDArray[np.float64]:
    """Replicated points: random, on cell faces, on cell edges, on vertices, on partitions."""
    rng = np.random.default_rng(20070419)
    grid = [np.arange(n + 1) * h for n, h in zip(CELLS, H)]
    rand = rng.uniform(0, 1, (40, 3)) * SIZE
    faces, edges = rng.uniform(0, 1, (15, 3)) * SIZE, rng.uniform(0, 1, (15, 3)) * SIZE
    for k in range(15):
        on = rng.permutation(3)
        faces[k, on[0]] = rng.choice(grid[on[0]])
        edges[k, on[:2]] = [rng.choice(grid[on[0]]), rng.choice(grid[on[1]])]
    vertices = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.vstack([rand, faces, edges, vertices, _partition_points(msh)])


def _layout(n: int, bs: int) -> tuple[int, int]:
    """``(local, global)`` PETSc layout of ``bs n`` multiplier columns, spread over the ranks."""
    local = n // COMM.size + (1 if COMM.rank < n % COMM.size else 0)
    return bs * local, bs * n


def _N_f(V: fem.FunctionSpace, points: npt.NDArray) -> tuple[PETSc.Mat, npt.NDArray]:
    n, bs = points.shape[0], V.dofmap.index_map_bs
    coo, cells = collocation_coo(V, [], points, np.arange(n, dtype=np.int64))
    return assembly.coo_matrix(COMM, coo, assembly.layout(V), _layout(n, bs)), cells


def _apply_NfT(Nf: PETSc.Mat, f: fem.Function) -> npt.NDArray[np.float64]:
    """``N_f^T f``, gathered on every rank, shape ``(n, bs)``."""
    y = Nf.createVecRight()
    Nf.multTranspose(f.x.petsc_vec, y)
    out = _allgather(y.getArray().copy()).reshape(-1, f.function_space.dofmap.index_map_bs)
    y.destroy()
    return out


def _q2(x: npt.NDArray) -> npt.NDArray:
    """A vector field in Q2 (degree <= 2 in each variable)."""
    X, Y, Z = x[0], x[1], x[2]
    return np.vstack(
        [
            1 + X - 2 * Y + Z + X**2 * Y * Z**2 - 3 * X * Y * Z + Y**2,
            0.5 - X * Z + Y**2 * Z - 2 * X**2 * Y**2 * Z**2,
            X * Y + Z**2 - 0.7 * X**2 * Y + Y * Z,
        ]
    )


def _random_function(V: fem.FunctionSpace, seed: int) -> fem.Function:
    f = fem.Function(V)
    f.x.array[:] = np.random.default_rng(seed + COMM.rank).uniform(-1, 1, f.x.array.size)
    f.x.scatter_forward()
    return f


def _nonzero_columns(A: PETSc.Mat) -> int:
    T = A.copy()
    T.transpose()
    r0, r1 = T.getOwnershipRange()
    count = sum(1 for i in range(r0, r1) if np.any(T.getRow(i)[1] != 0.0))
    T.destroy()
    return COMM.allreduce(count, op=MPI.SUM)


# -- N_f on hexahedra ------------------------------------------------------------------
def test_partition_points_exist():
    assert (_partition_points(_fluid_box()).shape[0] > 0) == (COMM.size > 1)


def test_collocation_reproduces_q2_hex():
    """``N_f^T f`` equals a Q2 polynomial at random, face, edge, vertex and partition points."""
    msh = _fluid_box()
    V = fem.functionspace(msh, ("Lagrange", 2, (3,)))
    f = fem.Function(V)
    f.interpolate(_q2)
    points = _box_points(msh)
    Nf, _ = _N_f(V, points)
    assert np.max(np.abs(_apply_NfT(Nf, f) - _q2(points.T).T)) < TOL
    Nf.destroy()


def test_each_point_claimed_once_hex():
    """One claim per point over all ranks; each column of a component sums to one."""
    msh = _fluid_box()
    V = fem.functionspace(msh, ("Lagrange", 2, (3,)))
    points = _box_points(msh)
    n = points.shape[0]
    Nf, cells = _N_f(V, points)
    assert np.all(COMM.allreduce((cells >= 0).astype(np.int64), op=MPI.SUM) == 1)
    assert np.array_equal(cells, locate_points(msh, points))
    assert _nonzero_columns(Nf) == 3 * n
    for c in range(3):
        e = fem.Function(V)
        e.x.array.reshape(-1, 3)[:, c] = 1.0
        sums = _apply_NfT(Nf, e)
        assert np.max(np.abs(sums - np.eye(3)[c])) < TOL
    Nf.destroy()


def test_point_locator_hex():
    """PointLocator in 3D: points that move (some across cells and partitions) stay exact."""
    msh = _fluid_box()
    V = fem.functionspace(msh, ("Lagrange", 2, (3,)))
    f = fem.Function(V)
    f.interpolate(_q2)
    locator = PointLocator(msh, geometry.bb_tree(msh, 3, padding=1e-12))
    points = _box_points(msh)
    n = points.shape[0]
    rng = np.random.default_rng(5)
    for shift in (0.0, 1e-9, 0.4 * H.min()):
        x = np.clip(points + shift * rng.uniform(-1, 1, (n, 3)), 0.0, SIZE)
        cells = locator.locate(x)
        coo, _ = collocation_coo(V, [], x, np.arange(n, dtype=np.int64), cells=cells)
        assert np.all(COMM.allreduce((cells >= 0).astype(np.int64), op=MPI.SUM) == 1)
        Nf = assembly.coo_matrix(COMM, coo, assembly.layout(V), _layout(n, 3))
        assert np.max(np.abs(_apply_NfT(Nf, f) - _q2(x.T).T)) < TOL
        Nf.destroy()
        assert np.array_equal(locator.locate(x), cells) and not locator.changed


@pytest.mark.parametrize("distributed", [True, False])
def test_collocation_at_solid_nodes_hex(distributed):
    """Multipliers at the nodes of a solid box (B: exterior facets), base excluded."""
    V = fem.functionspace(_fluid_box(), ("Lagrange", 2, (3,)))
    box, cells = ((0.3, 0.15, 0.1), (0.7, 0.65, 0.45)), (2, 3, 2)
    W = fem.functionspace(_solid_box(box, cells), ("Lagrange", 1, (3,)))
    base = np.isclose(W.tabulate_dof_coordinates()[:, 2], box[0][2])
    mult = MultiplierPoints(W, distributed, exclude=base)
    mx, my, mz = cells
    total, inner = (mx + 1) * (my + 1) * (mz + 1), (mx - 1) * (my - 1) * (mz - 1)
    expected = total - (mx + 1) * (my + 1) - (0 if distributed else inner)
    assert mult.size == expected == np.unique(mult.nodes).size
    assert np.all(mult.x_ref[:, 2] > box[0][2])
    coo, _ = collocation_coo(V, [], mult.positions(fem.Function(W)), mult.nodes)
    Nf = assembly.coo_matrix(COMM, coo, assembly.layout(V), assembly.layout(W))
    f, g = fem.Function(V), fem.Function(W)
    f.interpolate(_q2)
    g.interpolate(_q2)
    y = Nf.createVecRight()
    Nf.multTranspose(f.x.petsc_vec, y)
    nown = W.dofmap.index_map.size_local
    mask = np.repeat(mult.mask[:nown], 3)
    err = np.abs(y.getArray() - np.where(mask, g.x.array[: 3 * nown], 0.0)).max(initial=0.0)
    assert COMM.allreduce(err, op=MPI.MAX) < TOL
    assert _nonzero_columns(Nf) == 3 * mult.size
    y.destroy()
    Nf.destroy()


# -- I and P on hexahedra --------------------------------------------------------------
@pytest.mark.parametrize(
    "box, cells",
    [
        (((0.3, 0.15, 0.1), (0.7, 0.65, 0.45)), (2, 3, 2)),  # not aligned with the fluid mesh
        (((0.25, 0.2, 0.0), (0.75, 0.6, 0.4)), (1, 1, 1)),  # Gauss points on fluid faces, edges
    ],
)
def test_fluid_stress_blocks_exact_hex(box, cells):
    """``w^T (I v + P p)`` equals the solid-mesh integral of ``fluid_stress_on_solid``."""
    eta = 0.37
    fmsh = _fluid_box()
    V = fem.functionspace(fmsh, ("Lagrange", 2, (3,)))
    Q = fem.functionspace(fmsh, basix.ufl.element("DPC", fmsh.basix_cell(), 1))
    smsh = _solid_box(box, cells)
    W = fem.functionspace(smsh, ("Lagrange", 1, (3,)))

    def v_ex(x):
        return [
            1 + x[0] - 2 * x[1] * x[2] + x[0] ** 2 * x[2] - 3 * x[0] * x[1] * x[2] ** 2,
            2 * x[0] + x[1] ** 2 * x[2] - x[0] * x[1] + 0.7 * x[0] ** 2 * x[1] ** 2,
            x[2] ** 2 - x[0] * x[2] + 0.5 * x[1] * x[2] ** 2 * x[0] ** 2,
        ]

    def p_ex(x):
        return 1.5 + 2 * x[0] - 3 * x[1] + 0.5 * x[2]

    v, p = fem.Function(V), fem.Function(Q)
    v.interpolate(lambda x: np.vstack(v_ex(x)))
    p.interpolate(p_ex)
    quad = SolidQuadrature(W, bcs=[])
    assert quad.x_ref.shape == (27 * np.prod(cells), 3)
    I_coo, P_coo = fluid_stress_coo(V, Q, [], quad, quad.positions(fem.Function(W)), eta)
    lW = assembly.layout(W)
    I = assembly.coo_matrix(COMM, I_coo, lW, assembly.layout(V))
    P = assembly.coo_matrix(COMM, P_coo, lW, assembly.layout(Q))
    r = I.createVecLeft()
    I.mult(v.x.petsc_vec, r)
    P.multAdd(p.x.petsc_vec, r, r)

    xs = ufl.SpatialCoordinate(smsh)
    eta_c = fem.Constant(smsh, default_scalar_type(eta))
    ws = []
    for g in (
        lambda x: np.vstack([1 + x[0] * x[1] - x[2], x[1] * x[2] - 3 * x[0], x[0] * x[2] + 0.5]),
        lambda x: np.vstack([-x[1], x[0], np.zeros_like(x[0])]),
        lambda x: np.vstack([np.zeros_like(x[0]), np.zeros_like(x[0]), np.ones_like(x[0])]),
    ):
        w = fem.Function(W)
        w.interpolate(g)
        ws.append(w)
    ws.append(_random_function(W, 11))
    for w in ws:
        discrete = r.dot(w.x.petsc_vec)
        form = fem.form(fluid_stress_on_solid(ufl.as_vector(v_ex(xs)), p_ex(xs), w, eta_c) * ufl.dx)
        exact = COMM.allreduce(fem.assemble_scalar(form), op=MPI.SUM)
        assert abs(discrete - exact) < TOL * max(1.0, abs(exact))
    for A in (I, P, r):
        A.destroy()


# -- non-affine cells ------------------------------------------------------------------
def _perturbed(msh: mesh.Mesh, amplitude: float) -> mesh.Mesh:
    """Move the nodes by a smooth field that vanishes on the boundary (cells not affine)."""
    x = msh.geometry.x
    d = msh.topology.dim
    lo, hi = np.empty(d), np.empty(d)
    COMM.Allreduce(x[:, :d].min(axis=0), lo, op=MPI.MIN)
    COMM.Allreduce(x[:, :d].max(axis=0), hi, op=MPI.MAX)
    s = (x[:, :d] - lo) / (hi - lo)  # in [0, 1]: the same function on every rank
    bubble = np.prod(np.sin(np.pi * s), axis=1)
    for k in range(d):
        x[:, k] += amplitude * bubble * np.cos(2 * np.pi * s[:, (k + 1) % d] + k)
    return msh


def _square() -> mesh.Mesh:
    msh = mesh.create_rectangle(
        COMM, [np.zeros(2), np.array([1.0, 0.8])], [6, 5], mesh.CellType.quadrilateral
    )
    return _perturbed(msh, 0.05)


def _skewed_box() -> mesh.Mesh:
    return _perturbed(_fluid_box(), 0.04)


def _samples(msh: mesh.Mesh, seed: int) -> tuple[npt.NDArray[np.int32], npt.NDArray]:
    """Owned cells and reference points in them: random, on facets, edges and vertices."""
    d = msh.topology.dim
    ncells = msh.topology.index_map(d).size_local
    cells = np.repeat(np.arange(ncells, dtype=np.int32), 4)
    X = np.random.default_rng(seed + COMM.rank).uniform(0, 1, (cells.size, d))
    X[1::4, 0] = 1.0  # on a facet
    X[2::4, : d - 1] = 0.0  # on an edge (3D) or another facet (2D)
    X[3::4] = 1.0  # on a vertex
    return cells, X


def _exact(f: fem.Function, cells: npt.NDArray[np.int32], X: npt.NDArray) -> npt.NDArray:
    """``f`` at reference points of cells, from its cell dofs (no point location)."""
    V = f.function_space
    bs = V.dofmap.index_map_bs
    phi = V.element.basix_element.tabulate(0, X)[0, :, :, 0]
    return np.einsum("na,nai->ni", phi, f.x.array.reshape(-1, bs)[V.dofmap.list[cells]])


@pytest.mark.parametrize("make", [_square, _skewed_box], ids=["quadrilateral", "hexahedron"])
def test_mesh_is_non_affine(make):
    msh = make()
    nodes = refcell.cell_nodes(msh, np.arange(msh.topology.index_map(msh.topology.dim).size_local))
    # a parallelogram (parallelepiped) has x0 + x3 == x1 + x2 on each (bottom) face
    defect = np.abs(nodes[:, 0] + nodes[:, 3] - nodes[:, 1] - nodes[:, 2]).max(initial=0.0)
    assert COMM.allreduce(defect, op=MPI.MAX) > 5e-3
    d = msh.topology.dim

    def det(X):
        _, dN = refcell.shape_functions(np.broadcast_to(X, (nodes.shape[0], d)).copy())
        return np.linalg.det(refcell.jacobian(nodes, dN))

    centre = det(np.full(d, 0.5))
    corners = np.stack(np.meshgrid(*[[0.0, 1.0]] * d, indexing="ij"), -1).reshape(-1, d)
    worst = min((det(X) * np.sign(centre)).min(initial=1.0) for X in corners)
    assert COMM.allreduce(worst, op=MPI.MIN) > 0.0  # not folded: det J keeps its sign


@pytest.mark.parametrize("make", [_square, _skewed_box], ids=["quadrilateral", "hexahedron"])
def test_pull_back_non_affine(make):
    """``pull_back`` inverts dolfinx's coordinate map to 1e-12 and agrees with its pull-back."""
    msh = make()
    cells, X = _samples(msh, 100)
    cmap, dofmap, gx = msh.geometry.cmaps[0], msh.geometry.dofmaps[0], msh.geometry.x
    x = np.vstack([cmap.push_forward(X[k : k + 1], gx[dofmap[c]]) for k, c in enumerate(cells)])
    Xb, J = pull_back(msh, cells, x[:, : msh.geometry.dim])
    err = np.abs(Xb - X).max(initial=0.0)
    jerr, derr = 0.0, 0.0
    eps = 1e-6
    for k in range(0, cells.size, 5):
        geom = gx[dofmap[cells[k]]]
        fd = [
            (
                cmap.push_forward(X[k : k + 1] + eps * e, geom)
                - cmap.push_forward(X[k : k + 1] - eps * e, geom)
            )
            / (2 * eps)
            for e in np.eye(X.shape[1])
        ]
        Jfd = np.stack([v[0, : X.shape[1]] for v in fd], axis=-1)
        jerr = max(jerr, float(np.abs(J[k] - Jfd).max()))
        Xd = cmap.pull_back(x[k : k + 1], geom)
        derr = max(derr, float(np.abs(Xd[0, : X.shape[1]] - Xb[k]).max()))
    assert COMM.allreduce(err, op=MPI.MAX) < TOL
    assert COMM.allreduce(jerr, op=MPI.MAX) < 1e-8
    assert COMM.allreduce(derr, op=MPI.MAX) < 1e-10


@pytest.mark.parametrize("make", [_square, _skewed_box], ids=["quadrilateral", "hexahedron"])
def test_collocation_non_affine(make):
    """``N_f^T f`` of a Q2 function equals its exact evaluation, each point claimed once."""
    msh = make()
    d = msh.topology.dim
    V = fem.functionspace(msh, ("Lagrange", 2, (d,)))
    f = _random_function(V, 5)
    cells, X = _samples(msh, 200)
    x = refcell.forward(refcell.cell_nodes(msh, cells), X)
    points, exact = _allgather(x), _allgather(_exact(f, cells, X))
    Nf, claimed = _N_f(V, points)
    assert np.all(COMM.allreduce((claimed >= 0).astype(np.int64), op=MPI.SUM) == 1)
    mine = np.flatnonzero(claimed >= 0)  # the claimed cell holds the point
    Xc = refcell.reference_coordinates(refcell.cell_nodes(msh, claimed[mine]), points[mine])
    assert COMM.allreduce(bool(np.all(refcell.inside(Xc, 1e-10))), op=MPI.LAND)
    assert np.max(np.abs(_apply_NfT(Nf, f) - exact)) < 1e-11
    Nf.destroy()


@pytest.mark.parametrize("make", [_square, _skewed_box], ids=["quadrilateral", "hexahedron"])
def test_points_near_facets_claimed_by_their_cell(make):
    """Points within 1e-8 of a facet go to the cell that holds them, not to a neighbour
    that dolfinx's collision test (1e-6 allowance, convex hulls) also finds."""
    msh = make()
    d = msh.topology.dim
    ncells = msh.topology.index_map(d).size_local
    rng = np.random.default_rng(3 + COMM.rank)
    cells = np.repeat(np.arange(ncells, dtype=np.int32), 10)
    X = rng.uniform(0.05, 0.95, (cells.size, d))
    X[np.arange(cells.size), rng.integers(0, d, cells.size)] = rng.choice([0.0, 1.0], cells.size)
    x = refcell.forward(refcell.cell_nodes(msh, cells), X)
    x += 1e-8 * rng.normal(size=x.shape)
    lo, hi = np.zeros(d), np.full(d, -np.inf)  # keep the points in the (flat-sided) domain
    COMM.Allreduce(msh.geometry.x[:, :d].max(axis=0), hi, op=MPI.MAX)
    points = _allgather(np.clip(x, lo, hi))
    claimed = locate_points(msh, points)
    assert np.all(COMM.allreduce((claimed >= 0).astype(np.int64), op=MPI.SUM) == 1)
    mine = np.flatnonzero(claimed >= 0)
    Xc = refcell.reference_coordinates(refcell.cell_nodes(msh, claimed[mine]), points[mine])
    assert COMM.allreduce(bool(np.all(refcell.inside(Xc, TOL))), op=MPI.LAND)
