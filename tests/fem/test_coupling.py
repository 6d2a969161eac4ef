# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Exactness of the non-matching coupling blocks of :mod:`fsi_dlm.fem.coupling`.

``N_f^T`` must evaluate a fluid velocity at arbitrary points (random, on cell
edges, on vertices, on partition boundaries), each point claimed by exactly
one process and cell; ``I v + P p`` must integrate the fluid stress over the
solid exactly when the fluid fields are polynomials of the fluid spaces; the
pull-back must invert the bilinear map of non-affine quadrilaterals.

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
from fsi_dlm.engine import flat as flatmod
from fsi_dlm.fem.coupling import (
    MultiplierPoints,
    PointLocator,
    SolidQuadrature,
    collocation_coo,
    fluid_stress_coo,
    locate_points,
    multiplier_mask,
    pull_back,
)
from fsi_dlm.forms import fluid_stress_on_solid

COMM = MPI.COMM_WORLD
LENGTH, HEIGHT, NX, NY = 2.0, 1.0, 8, 4
HX, HY = LENGTH / NX, HEIGHT / NY
TOL = 1e-12


# -- helpers ---------------------------------------------------------------------------
def _fluid_mesh() -> mesh.Mesh:
    return mesh.create_rectangle(
        COMM,
        [np.array([0.0, 0.0]), np.array([LENGTH, HEIGHT])],
        [NX, NY],
        mesh.CellType.quadrilateral,
    )


def _allgather(a: npt.NDArray) -> npt.NDArray:
    return np.concatenate(COMM.allgather(np.ascontiguousarray(a)), axis=0)


def _shared_vertex_coords(msh: mesh.Mesh) -> npt.NDArray[np.float64]:
    """Coordinates of the vertices on the partition boundaries (ghost vertices), gathered."""
    imap = msh.topology.index_map(0)
    ghosts = np.arange(imap.size_local, imap.size_local + imap.num_ghosts, dtype=np.int32)
    msh.topology.create_connectivity(0, msh.topology.dim)
    x = mesh.compute_midpoints(msh, 0, ghosts)[:, :2] if ghosts.size else np.zeros((0, 2))
    return _allgather(x)


def _points(msh: mesh.Mesh, interior_only: bool = False) -> npt.NDArray[np.float64]:
    """A replicated set of points: random, on cell edges, on vertices, on partition boundaries.

    With ``interior_only`` the points avoid the cells touching the walls y = 0, 1.
    """
    rng = np.random.default_rng(20070419)
    y0, y1 = (HY, HEIGHT - HY) if interior_only else (0.0, HEIGHT)
    rand = np.column_stack([rng.uniform(0, LENGTH, 40), rng.uniform(y0, y1, 40)])
    gx = np.arange(NX + 1) * HX
    gy = np.arange(NY + 1) * HY
    gy = gy[(gy >= y0 - 1e-14) & (gy <= y1 + 1e-14)]
    vertices = np.array([[a, b] for a in gx for b in gy])
    on_vertical = np.column_stack([rng.choice(gx, 12), rng.uniform(y0, y1, 12)])
    on_horizontal = np.column_stack([rng.uniform(0, LENGTH, 12), rng.choice(gy, 12)])
    shared = _shared_vertex_coords(msh)
    if interior_only:
        shared = shared[(shared[:, 1] >= y0 - 1e-14) & (shared[:, 1] <= y1 + 1e-14)]
    return np.vstack([rand, vertices, on_vertical, on_horizontal, shared])


def _column_layout(n: int) -> tuple[int, int]:
    """``(local, global)`` PETSc layout of ``2 n`` multiplier columns, spread over the ranks."""
    local = n // COMM.size + (1 if COMM.rank < n % COMM.size else 0)
    return 2 * local, 2 * n


def _N_f(V: fem.FunctionSpace, bcs: list, points: npt.NDArray) -> tuple[PETSc.Mat, npt.NDArray]:
    n = points.shape[0]
    coo, cells = collocation_coo(V, bcs, points, np.arange(n, dtype=np.int64))
    A = assembly.coo_matrix(COMM, coo, assembly.layout(V), _column_layout(n))
    return A, cells


def _apply_NfT(Nf: PETSc.Mat, f: fem.Function) -> npt.NDArray[np.float64]:
    """``N_f^T f``, gathered on every rank, shape ``(n, 2)``."""
    y = Nf.createVecRight()
    Nf.multTranspose(f.x.petsc_vec, y)
    out = _allgather(y.getArray().copy()).reshape(-1, 2)
    y.destroy()
    return out


def _eval_global(u: fem.Function, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Reference values of ``u`` at replicated points with dolfinx's own location and ``eval``."""
    msh = u.function_space.mesh
    n = points.shape[0]
    x = np.zeros((n, 3))
    x[:, :2] = points
    tree = geometry.bb_tree(msh, msh.topology.dim)
    coll = geometry.compute_colliding_cells(msh, geometry.compute_collisions_points(tree, x), x)
    found = np.diff(coll.offsets) > 0
    cells = np.full(n, -1, dtype=np.int32)
    cells[found] = coll.array[coll.offsets[:-1][found]]
    bs = u.function_space.dofmap.index_map_bs
    vals = np.zeros((n, bs))
    if found.any():
        vals[found] = u.eval(x[found], cells[found], tol=1e-13, maxit=50)
    total = COMM.allreduce(vals * found[:, None], op=MPI.SUM)
    count = COMM.allreduce(found.astype(np.int64), op=MPI.SUM)
    assert np.all(count > 0)
    return total / count[:, None]


def _quadratic(x: npt.NDArray) -> npt.NDArray:
    """A vector field in Q2 (degree <= 2 in each variable)."""
    X, Y = x[0], x[1]
    return np.vstack(
        [
            1 + X - 2 * Y + X**2 + 3 * X * Y - Y**2 + 0.5 * X**2 * Y**2,
            0.5 - X + Y + X * Y**2 - 2 * X**2 * Y,
        ]
    )


def _random_function(V: fem.FunctionSpace, seed: int) -> fem.Function:
    f = fem.Function(V)
    rng = np.random.default_rng(seed + COMM.rank)
    f.x.array[:] = rng.uniform(-1.0, 1.0, f.x.array.size)
    f.x.scatter_forward()
    return f


def _nonzero_columns(A: PETSc.Mat) -> int:
    """Global number of columns of ``A`` holding a nonzero value."""
    T = A.copy()
    T.transpose()
    r0, r1 = T.getOwnershipRange()
    count = sum(1 for i in range(r0, r1) if np.any(T.getRow(i)[1] != 0.0))
    T.destroy()
    return COMM.allreduce(count, op=MPI.SUM)


# -- N_f -------------------------------------------------------------------------------
def test_points_cover_partition_boundaries():
    msh = _fluid_mesh()
    shared = _shared_vertex_coords(msh)
    assert (shared.shape[0] > 0) == (COMM.size > 1)


def test_collocation_reproduces_quadratic():
    """``N_f^T f`` equals a Q2 polynomial at the points, to rounding."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    f = fem.Function(V)
    f.interpolate(_quadratic)
    points = _points(msh)
    Nf, _ = _N_f(V, [], points)
    values = _apply_NfT(Nf, f)
    exact = _quadratic(points.T).T
    assert np.max(np.abs(values - exact)) < TOL
    Nf.destroy()


def test_collocation_matches_function_eval():
    """``N_f^T f`` equals ``Function.eval`` for a random Q2 function."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    f = _random_function(V, 7)
    points = _points(msh)
    Nf, _ = _N_f(V, [], points)
    values = _apply_NfT(Nf, f)
    assert np.max(np.abs(values - _eval_global(f, points))) < TOL
    Nf.destroy()


def test_each_point_claimed_once():
    """Every point is claimed by exactly one rank, and gives exactly two nonzero columns."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    points = _points(msh)
    n = points.shape[0]
    Nf, cells = _N_f(V, [], points)
    claims = COMM.allreduce((cells >= 0).astype(np.int64), op=MPI.SUM)
    assert np.all(claims == 1)
    assert np.array_equal(cells, locate_points(msh, points))
    assert _nonzero_columns(Nf) == 2 * n
    Nf.destroy()


def test_point_locator_follows_moving_points():
    """PointLocator: after the points move (some across cell and partition boundaries),
    each is still claimed once, by a cell that holds it, and ``N_f^T f`` is exact."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    f = _random_function(V, 11)
    tree = geometry.bb_tree(msh, msh.topology.dim, padding=1e-12)
    locator = PointLocator(msh, tree)
    points = _points(msh, interior_only=True)
    n = points.shape[0]
    rng = np.random.default_rng(5)
    shifts = [np.zeros((n, 2)), 1e-9 * rng.uniform(-1, 1, (n, 2))]
    shifts.append(shifts[-1] + 0.4 * HX * rng.uniform(-1, 1, (n, 2)))  # many leave their cell
    for shift in shifts:
        x = np.clip(points + shift, 0.0, [LENGTH, HEIGHT])  # stay in the mesh
        located = locator.locate(x)
        coo, cells = collocation_coo(V, [], x, np.arange(n, dtype=np.int64), cells=located)
        assert np.array_equal(cells, located)
        claims = COMM.allreduce((cells >= 0).astype(np.int64), op=MPI.SUM)
        assert np.all(claims == 1)
        Nf = assembly.coo_matrix(COMM, coo, assembly.layout(V), _column_layout(n))
        assert np.max(np.abs(_apply_NfT(Nf, f) - _eval_global(f, x))) < TOL
        Nf.destroy()
        assert np.array_equal(locator.locate(x), located) and not locator.changed  # same points
    assert locator.changed is False
    locator.locate(points)  # back to the start: many points change cells again
    assert locator.changed


def test_flat_numbering_matches_nest_conversion():
    """FlatLayout.flat_index and SumOperator reproduce MatConvert(nest -> AIJ) of the blocks."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    Q = fem.functionspace(msh, ("DG", 0))
    lV, lQ = assembly.layout(V), assembly.layout(Q)
    rng = np.random.default_rng(3 + COMM.rank)
    # random blocks from triplets with global indices (any process's rows and columns)
    blocks, parts = {}, []
    for (i, j), (lr, lc) in {(0, 0): (lV, lV), (0, 1): (lV, lQ), (1, 0): (lQ, lV)}.items():
        coo = (
            rng.integers(0, lr[1], 50).astype(np.int64),
            rng.integers(0, lc[1], 50).astype(np.int64),
            rng.uniform(-1, 1, 50),
        )
        blocks[i, j] = assembly.coo_matrix(COMM, coo, lr, lc)
        parts.append((i, j, coo))
    Z = assembly.diagonal_matrix(COMM, np.zeros(lQ[0]), lQ)
    nest = assembly.nest_matrix([[blocks[0, 0], blocks[0, 1]], [blocks[1, 0], Z]], COMM)
    A = nest.convert(PETSc.Mat.Type.AIJ)
    funcs = [fem.Function(S) for S in (V, Q)]  # kept alive: their vectors share the memory
    flat = flatmod.FlatLayout([f.x.petsc_vec for f in funcs], COMM)
    assert flat.size == A.getSizes()[0]
    # the coupling part as one flat matrix, added to a fixed part (the diagonal Z)
    C = assembly.coo_matrix(COMM, flatmod.flat_coo(flat, parts), flat.size, flat.size)
    F = assembly.coo_matrix(
        COMM, (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)), flat.size, flat.size
    )
    op = flatmod.SumOperator(F, [C])
    x, y = A.createVecs()
    x.setRandom()
    A.mult(x, y)
    z = y.duplicate()
    op.mat.mult(x, z)
    S = op.assembled()
    w = y.duplicate()
    S.mult(x, w)
    for v in (z, w):
        v.axpy(-1.0, y)
        assert v.norm() < 1e-13 * y.norm()
    for obj in (op, S, C, F, A, x, y, z, w, Z, *blocks.values()):
        obj.destroy()


def test_collocation_partition_of_unity():
    """Each column of one component of ``N_f`` sums to one (twice-counted points would give 2)."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    points = _points(msh)
    Nf, _ = _N_f(V, [], points)
    for c in range(2):
        e = fem.Function(V)
        e.x.array.reshape(-1, 2)[:, c] = 1.0
        sums = _apply_NfT(Nf, e)
        assert np.max(np.abs(sums[:, c] - 1.0)) < TOL
        assert np.max(np.abs(sums[:, 1 - c])) < TOL
    Nf.destroy()


def test_collocation_drops_dirichlet_rows():
    """With wall conditions, interior points still sum to one; points on the walls see nothing."""
    msh = _fluid_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    fdim = msh.topology.dim - 1
    walls = mesh.locate_entities_boundary(
        msh, fdim, lambda x: np.isclose(x[1], 0.0) | np.isclose(x[1], HEIGHT)
    )
    zero = np.zeros(2, dtype=default_scalar_type)
    bcs = [fem.dirichletbc(zero, fem.locate_dofs_topological(V, fdim, walls), V)]
    interior = _points(msh, interior_only=True)
    rng = np.random.default_rng(3)
    wall = np.column_stack([rng.uniform(0, LENGTH, 6), np.repeat([0.0, HEIGHT], 3)])
    points = np.vstack([interior, wall])
    Nf, _ = _N_f(V, bcs, points)
    e = fem.Function(V)
    e.x.array[:] = 1.0
    sums = _apply_NfT(Nf, e)
    ni = interior.shape[0]
    assert np.max(np.abs(sums[:ni] - 1.0)) < TOL
    assert np.max(np.abs(sums[ni:])) < TOL
    # The interior points are also exact for a Q2 field (no row of theirs is dropped).
    f = fem.Function(V)
    f.interpolate(_quadratic)
    values = _apply_NfT(Nf, f)
    assert np.max(np.abs(values[:ni] - _quadratic(interior.T).T)) < TOL
    Nf.destroy()


@pytest.mark.parametrize("distributed", [True, False])
def test_collocation_at_solid_nodes(distributed):
    """As in the solver: columns on the solid space, ``N_f^T f`` = ``f`` at the multiplier nodes."""
    fmsh = _fluid_mesh()
    V = fem.functionspace(fmsh, ("Lagrange", 2, (2,)))
    box = ((0.55, 0.0), (1.3, 0.85))
    smsh = mesh.create_rectangle(
        COMM, [np.array(box[0]), np.array(box[1])], [3, 5], mesh.CellType.quadrilateral
    )
    W = fem.functionspace(smsh, ("Lagrange", 1, (2,)))
    mult = MultiplierPoints(W, distributed, exclude=_base(W, box))
    coo, _ = collocation_coo(V, [], mult.positions(fem.Function(W)), mult.nodes)
    Nf = assembly.coo_matrix(COMM, coo, assembly.layout(V), assembly.layout(W))
    f = fem.Function(V)
    f.interpolate(_quadratic)
    g = fem.Function(W)  # f at the solid nodes
    g.interpolate(_quadratic)
    y = Nf.createVecRight()
    Nf.multTranspose(f.x.petsc_vec, y)
    nown = W.dofmap.index_map.size_local
    mask = np.repeat(mult.mask[:nown], 2)
    expected = np.where(mask, g.x.array[: 2 * nown], 0.0)
    err = COMM.allreduce(np.abs(y.getArray() - expected).max(initial=0.0), op=MPI.MAX)
    assert err < TOL
    assert COMM.allreduce(int(mask.sum()), op=MPI.SUM) == 2 * mult.size
    assert _nonzero_columns(Nf) == 2 * mult.size
    y.destroy()
    Nf.destroy()


def _base(W: fem.FunctionSpace, box: tuple) -> npt.NDArray[np.bool_]:
    """The local nodes of ``W`` at the bar's base y = y0 (pinned: no multiplier)."""
    (x0, y0), (x1, y1) = box
    return np.isclose(W.tabulate_dof_coordinates()[:, 1], y0, atol=1e-10 * max(x1 - x0, y1 - y0))


def _box_mask(W: fem.FunctionSpace, box: tuple, distributed: bool) -> npt.NDArray[np.bool_]:
    """The former rule: the nodes on the sides and top of the bar's box (B) or all (D), no base."""
    (x0, y0), (x1, y1) = box
    X = W.tabulate_dof_coordinates()
    tol = 1e-10 * max(x1 - x0, y1 - y0)
    base = np.isclose(X[:, 1], y0, atol=tol)
    if distributed:
        return ~base
    side = np.isclose(X[:, 0], x0, atol=tol) | np.isclose(X[:, 0], x1, atol=tol)
    top = np.isclose(X[:, 1], y1, atol=tol)
    return (side | top) & ~base


@pytest.mark.parametrize("distributed", [True, False])
@pytest.mark.parametrize("cells", [(3, 5), (5, 25), (1, 1)])
def test_multiplier_mask_matches_box_rule(distributed, cells):
    """The topological B set (exterior facets) less the base equals the old box rule, as do
    the D sets, and every rank agrees on the shared nodes."""
    box = ((0.45, 0.0), (0.55, 0.5))
    smsh = mesh.create_rectangle(
        COMM, [np.array(box[0]), np.array(box[1])], list(cells), mesh.CellType.quadrilateral
    )
    W = fem.functionspace(smsh, ("Lagrange", 1, (2,)))
    mult = MultiplierPoints(W, distributed, exclude=_base(W, box))
    expected = _box_mask(W, box, distributed)
    assert np.array_equal(mult.mask, expected)
    assert np.array_equal(multiplier_mask(W, distributed, _base(W, box)), expected)
    n = (cells[0] + 1) * cells[1] if distributed else cells[0] - 1 + 2 * cells[1]
    assert mult.size == n == mult.x_ref.shape[0]
    assert np.unique(mult.nodes).size == n
    assert np.all(mult.x_ref[:, 1] > 0.0)
    # without exclude the base is in both sets
    everything = MultiplierPoints(W, distributed)
    assert everything.size == n + cells[0] + 1


# -- I and P ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "box, cells",
    [
        (((0.55, 0.1), (1.3, 0.85)), (3, 4)),  # not aligned with the fluid mesh
        (((0.5, 0.0), (1.5, 1.0)), (2, 2)),  # Gauss points on fluid vertices and edges
    ],
)
def test_fluid_stress_blocks_exact(box, cells):
    """``w^T (I v + P p)`` equals the solid-mesh integral of ``fluid_stress_on_solid``."""
    eta = 0.37
    fmsh = _fluid_mesh()
    V = fem.functionspace(fmsh, ("Lagrange", 2, (2,)))
    Q = fem.functionspace(fmsh, basix.ufl.element("DPC", fmsh.basix_cell(), 1))
    smsh = mesh.create_rectangle(
        COMM, [np.array(box[0]), np.array(box[1])], list(cells), mesh.CellType.quadrilateral
    )
    W = fem.functionspace(smsh, ("Lagrange", 1, (2,)))

    def v_ex(x):
        return [
            1 + x[0] - 2 * x[1] + x[0] ** 2 - 3 * x[0] * x[1] + 0.5 * x[0] ** 2 * x[1],
            2 * x[0] + x[1] ** 2 - x[0] * x[1] + 0.7 * x[0] * x[1] ** 2,
        ]

    def p_ex(x):
        return 1.5 + 2 * x[0] - 3 * x[1]

    v, p = fem.Function(V), fem.Function(Q)
    v.interpolate(lambda x: np.vstack(v_ex(x)))
    p.interpolate(lambda x: p_ex(x))

    quad = SolidQuadrature(W, bcs=[])
    xq = quad.positions(fem.Function(W))
    (I_coo, P_coo) = fluid_stress_coo(V, Q, [], quad, xq, eta)
    lW = assembly.layout(W)
    I = assembly.coo_matrix(COMM, I_coo, lW, assembly.layout(V))
    P = assembly.coo_matrix(COMM, P_coo, lW, assembly.layout(Q))
    r = I.createVecLeft()
    I.mult(v.x.petsc_vec, r)
    P.multAdd(p.x.petsc_vec, r, r)

    xs = ufl.SpatialCoordinate(smsh)
    v_ufl, p_ufl = ufl.as_vector(v_ex(xs)), p_ex(xs)
    eta_c = fem.Constant(smsh, default_scalar_type(eta))
    tests = [
        lambda x: np.vstack([1 + x[0] - x[1] + 2 * x[0] * x[1], x[0] * x[1] - 3 * x[1] + 0.5]),
        lambda x: np.vstack([np.ones_like(x[0]), np.zeros_like(x[0])]),
        lambda x: np.vstack([-x[1], x[0]]),
    ]
    ws = []
    for g in tests:
        w = fem.Function(W)
        w.interpolate(g)
        ws.append(w)
    ws.append(_random_function(W, 11))
    for w in ws:
        discrete = r.dot(w.x.petsc_vec)
        form = fem.form(fluid_stress_on_solid(v_ufl, p_ufl, w, eta_c) * ufl.dx)
        exact = COMM.allreduce(fem.assemble_scalar(form), op=MPI.SUM)
        assert abs(discrete - exact) < TOL * max(1.0, abs(exact))
    for A in (I, P, r):
        A.destroy()


# -- pull-back on non-affine cells -----------------------------------------------------
def _perturbed_mesh() -> mesh.Mesh:
    """The unit square with its interior nodes moved: non-affine (but convex) quadrilaterals."""
    n = 4
    msh = mesh.create_rectangle(
        COMM, [np.array([0.0, 0.0]), np.array([1.0, 1.0])], [n, n], mesh.CellType.quadrilateral
    )
    x = msh.geometry.x
    inner = (x[:, 0] > 1e-12) & (x[:, 0] < 1 - 1e-12) & (x[:, 1] > 1e-12) & (x[:, 1] < 1 - 1e-12)
    # A deterministic function of the node (same on every rank), up to 0.2 h.
    dx = 0.2 / n * np.sin(37.0 * x[:, 0] + 91.0 * x[:, 1])
    dy = 0.2 / n * np.cos(53.0 * x[:, 0] - 29.0 * x[:, 1])
    x[inner, 0] += dx[inner]
    x[inner, 1] += dy[inner]
    return msh


def _forward(nodes: npt.NDArray, X: npt.NDArray) -> npt.NDArray:
    s, t = X[:, 0], X[:, 1]
    N = np.stack([(1 - s) * (1 - t), s * (1 - t), (1 - s) * t, s * t], axis=1)
    return np.einsum("na,nai->ni", N, nodes)


def test_mesh_is_non_affine():
    msh = _perturbed_mesh()
    nodes = msh.geometry.x[msh.geometry.dofmaps[0]][:, :, :2]
    # A parallelogram has x0 + x3 == x1 + x2.
    defect = np.abs(nodes[:, 0] + nodes[:, 3] - nodes[:, 1] - nodes[:, 2]).max(initial=0.0)
    assert COMM.allreduce(defect, op=MPI.MAX) > 1e-2


def test_pull_back_non_affine():
    """``pull_back`` inverts the bilinear map and agrees with dolfinx's coordinate element."""
    msh = _perturbed_mesh()
    ncells = msh.topology.index_map(msh.topology.dim).size_local
    cells = np.repeat(np.arange(ncells, dtype=np.int32), 5)
    rng = np.random.default_rng(100 + COMM.rank)
    X = rng.uniform(0.0, 1.0, (cells.size, 2))
    X[::5] = [0.0, 0.0]  # a vertex
    X[1::5, 0] = 1.0  # an edge
    nodes = msh.geometry.x[msh.geometry.dofmaps[0][cells]][:, :, :2]
    x = _forward(nodes, X)
    Xb, J = pull_back(msh, cells, x)
    err = np.abs(Xb - X).max(initial=0.0)
    # The Jacobian against central differences of the (quadratic) map: exact up to rounding.
    e = 1e-6
    Jfd = np.stack(
        [(_forward(nodes, X + e * d) - _forward(nodes, X - e * d)) / (2 * e) for d in np.eye(2)],
        axis=-1,
    )
    jerr = np.abs(J - Jfd).max(initial=0.0)
    cmap = msh.geometry.cmaps[0]
    derr = 0.0
    for k in range(0, cells.size, 7):
        geom = msh.geometry.x[msh.geometry.dofmaps[0][cells[k]]]
        Xd = cmap.pull_back(np.array([[*x[k], 0.0]]), geom, tol=1e-13, maxit=50)
        derr = max(derr, float(np.abs(Xd[0, :2] - Xb[k]).max()))
    assert COMM.allreduce(err, op=MPI.MAX) < TOL
    assert COMM.allreduce(jerr, op=MPI.MAX) < 1e-8
    assert COMM.allreduce(derr, op=MPI.MAX) < TOL


def test_collocation_non_affine():
    """``N_f^T f`` equals ``Function.eval`` of a random Q2 function on non-affine cells."""
    msh = _perturbed_mesh()
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    ncells = msh.topology.index_map(msh.topology.dim).size_local
    cells = np.repeat(np.arange(ncells, dtype=np.int32), 3)
    rng = np.random.default_rng(200 + COMM.rank)
    X = rng.uniform(0.0, 1.0, (cells.size, 2))
    X[::3, 1] = 0.0  # on an edge
    nodes = msh.geometry.x[msh.geometry.dofmaps[0][cells]][:, :, :2]
    owned = msh.geometry.x[: msh.geometry.index_map().size_local, :2]
    points = np.vstack([_allgather(_forward(nodes, X)), _allgather(owned)])
    f = _random_function(V, 5)
    Nf, cells_claimed = _N_f(V, [], points)
    claims = COMM.allreduce((cells_claimed >= 0).astype(np.int64), op=MPI.SUM)
    assert np.all(claims == 1)
    values = _apply_NfT(Nf, f)
    assert np.max(np.abs(values - _eval_global(f, points))) < TOL
    Nf.destroy()
