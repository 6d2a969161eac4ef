"""Periodic and sliding (Lees-Edwards) constraints as a prolongation ``P``, on the fluid alone.

Stokes on vector Q2 / DPC1 (:func:`fsi_dlm.forms.stokes_blocks`) reduced to
``P^T A P`` by :class:`fsi_dlm.fem.periodic.PeriodicMap`: the x-periodic
Poiseuille channel (nodally exact), the bi-periodic cell under a sinusoidal
force (Q2 rate), the sliding pairing with a jump (exact reproduction of Q2
fields), the structure of ``P`` and serial = parallel.

The solves use shifts that are multiples of the cell size (a conforming
pairing; see :mod:`fsi_dlm.fem.sliding` for the others). The bi-periodic velocity
keeps its constant mode (no wall): the origin node is fixed to the exact
value, zero. The pressure (discontinuous, no constraint of its own) keeps its
constant mode in every solve here: with the walls fixed and the other sides paired no
natural boundary is left, so ``G_r^T 1 = 0``. The continuity right-hand side is
then orthogonal to the constant (it is ``-G^T g``, and ``1^T G^T g = -int div g
dx``, the net flux of the offset through the paired sides, which is zero for a
tangential jump) and one pressure dof is pinned to zero: the solution of the
pinned system solves the singular one, with a pressure fixed up to that constant.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import gc

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np
import pytest

import basix.ufl
import dolfinx.fem.petsc
import ufl
from dolfinx import default_scalar_type, fem, geometry, mesh

from fsi_dlm.fem.assembly import coo_matrix, diagonal_matrix
from fsi_dlm.fem.assembly import layout as assembly_layout
from fsi_dlm.forms import body_load, stokes_blocks
from fsi_dlm.fem.pairing import Pairing, trace_jump
from fsi_dlm.fem.periodic import PeriodicMap
from fsi_dlm.fem.sliding import SplitReduction

ETA = 0.7


def _spaces(comm: MPI.Comm, n: tuple[int, int], box: tuple[float, float]):
    msh = mesh.create_rectangle(
        comm, [np.zeros(2), np.array(box, dtype=float)], list(n), mesh.CellType.quadrilateral
    )
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    Q = fem.functionspace(msh, basix.ufl.element("DPC", msh.basix_cell(), 1))
    return msh, V, Q


def _walls(V: fem.FunctionSpace, H: float):
    """Node indices of the no-slip walls ``y = 0`` and ``y = H``."""
    msh = V.mesh
    facets = mesh.locate_entities_boundary(
        msh, 1, lambda x: np.isclose(x[1], 0.0) | np.isclose(x[1], H)
    )
    return fem.locate_dofs_topological(V, 1, facets)


def _stokes(pm: PeriodicMap, V, Q, force, pin: bool = True) -> tuple[fem.Function, fem.Function]:
    """Solve the reduced periodic Stokes problem (``pin``: one pressure dof set to zero)."""
    comm = V.mesh.comm
    eta = fem.Constant(V.mesh, default_scalar_type(ETA))
    a_vv, a_vp, a_pv = stokes_blocks(V, Q, eta)
    K = dolfinx.fem.petsc.assemble_matrix(fem.form(a_vv))
    G = dolfinx.fem.petsc.assemble_matrix(fem.form(a_vp))
    GT = dolfinx.fem.petsc.assemble_matrix(fem.form(a_pv))
    for M in (K, G, GT):
        M.assemble()
    b = dolfinx.fem.petsc.assemble_vector(fem.form(body_load(V, force)))
    b.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
    Kr = pm.reduce(K)
    Gr = PeriodicMap.reduce_rect(G, pm, None)
    GTr = PeriodicMap.reduce_rect(GT, None, pm)
    br, bp = pm.reduce_rhs(K, b), pm.lift(GT)
    Z = diagonal_matrix(comm, np.zeros(GT.getLocalSize()[0]), GT.getSizes()[0])  # stored zeros
    nest = PETSc.Mat().createNest([[Kr, Gr], [GTr, Z]], comm=comm)
    A = nest.convert("aij")
    nv, npl = br.getLocalSize(), bp.getLocalSize()
    rhs = A.createVecLeft()
    rhs.setArray(np.concatenate([br.getArray(readonly=True), bp.getArray(readonly=True)]))
    pin = [A.getOwnershipRange()[0] + nv] if comm.rank == 0 and pin else []
    sol = A.createVecRight()
    sol.set(0.0)
    A.zeroRowsColumns(np.asarray(pin, dtype=PETSc.IntType), 1.0, sol, rhs)
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    ksp.solve(rhs, sol)
    assert ksp.getConvergedReason() > 0
    x = sol.getArray(readonly=True)
    x_r = pm.P.createVecRight()
    x_r.setArray(x[:nv])
    uh, ph = fem.Function(V), fem.Function(Q)
    pm.expand(x_r, uh)
    ph.x.array[:npl] = x[nv:]
    ph.x.scatter_forward()
    for obj in (ksp, A, nest, Z, Kr, Gr, GTr, K, G, GT):
        obj.destroy()
    return uh, ph


def _owned(V: fem.FunctionSpace, u: fem.Function) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates ``(n, 2)`` and values ``(n, bs)`` of the owned nodes."""
    n = V.dofmap.index_map.size_local
    bs = V.dofmap.index_map_bs
    return V.tabulate_dof_coordinates()[:n, :2], u.x.array[: n * bs].reshape(n, bs)


def _l2(u: fem.Function, exact) -> float:
    dx = ufl.dx(metadata={"quadrature_degree": 8})
    e = u - exact
    local = fem.assemble_scalar(fem.form(ufl.inner(e, e) * dx))
    return float(np.sqrt(u.function_space.mesh.comm.allreduce(local, op=MPI.SUM)))


def test_poiseuille_channel():
    """x-periodic channel [0, 2] x [0, 1], walls y = 0, 1: Poiseuille nodally exact."""
    comm, fx = MPI.COMM_WORLD, 1.5
    msh, V, Q = _spaces(comm, (8, 4), (2.0, 1.0))
    pm = PeriodicMap(V, [Pairing(0, 0.0, 2.0)], fixed=_walls(V, 1.0))
    uh, ph = _stokes(pm, V, Q, fem.Constant(msh, np.array([fx, 0.0], dtype=default_scalar_type)))
    xy, u = _owned(V, uh)
    exact = fx / (2 * ETA) * xy[:, 1] * (1 - xy[:, 1])
    err = comm.allreduce(np.abs(u - np.c_[exact, 0 * exact]).max(initial=0.0), op=MPI.MAX)
    p_err = comm.allreduce(np.abs(ph.x.array).max(initial=0.0), op=MPI.MAX)
    assert err < 1e-10
    assert p_err < 1e-10


def _biperiodic(
    comm, n: int, shift: float = 0.0, gamma: float = 0.0, pin: bool = True, mortar: bool = False
):
    """Unit cell, force (sin 2 pi y, 0); exact u = (gamma y + sin(2 pi y) / (4 pi^2 eta), 0)."""
    msh, V, Q = _spaces(comm, (n, n), (1.0, 1.0))
    origin = fem.locate_dofs_geometrical(V, lambda x: np.isclose(x[0], 0) & np.isclose(x[1], 0))
    slide = Pairing(1, 0.0, 1.0, shift=shift, jump=(gamma, 0.0), mortar=mortar)
    pairs = [Pairing(0, 0.0, 1.0), slide]
    pm = PeriodicMap(V, pairs, fixed=origin)  # the velocity's constant mode: u(0, 0) = 0
    x = ufl.SpatialCoordinate(msh)
    f = ufl.as_vector([ufl.sin(2 * ufl.pi * x[1]), 0.0])
    uh, ph = _stokes(pm, V, Q, f, pin)
    exact = ufl.as_vector([gamma * x[1] + ufl.sin(2 * ufl.pi * x[1]) / (4 * ufl.pi**2 * ETA), 0.0])
    return V, uh, ph, exact


@pytest.mark.parametrize(
    "shift, gamma, mortar", [(0.0, 0.0, False), (0.25, 0.5, False), (0.3, 0.5, True)]
)
def test_biperiodic_rate(shift, gamma, mortar):
    """Bi-periodic cell (plain, then sliding by 2 h and 4 h with a shear jump; then by 0.3,
    no multiple of h, with the mortar pairing): L2 ~ h^3, the pressure's constant mode kept."""
    comm = MPI.COMM_WORLD
    ns, errs = [8, 16], []
    for n in ns:
        _, uh, ph, exact = _biperiodic(comm, n, shift, gamma, mortar=mortar)
        errs.append(_l2(uh, exact))
        p_err = comm.allreduce(np.abs(ph.x.array).max(initial=0.0), op=MPI.MAX)
        assert p_err < 1e-8
    rate = np.log2(errs[0] / errs[1])
    if comm.rank == 0:
        print(f"biperiodic s={shift} gamma={gamma}: L2 {errs[0]:.3e} {errs[1]:.3e} rate {rate:.3f}")
    assert rate == pytest.approx(3.0, abs=0.3)
    assert errs[1] < 1e-4


def _compare_by_coordinates(parts, xs, vs):
    """Rank 0: the gathered ``(coordinates, values)`` of all ranks equal the serial ones."""
    xg = np.concatenate([q[0] for q in parts])
    ug = np.concatenate([q[1] for q in parts])
    key = lambda a: np.lexsort(np.round(a, 10).T)  # noqa: E731
    assert np.allclose(xg[key(xg)], xs[key(xs)], atol=1e-12)
    assert np.abs(ug[key(xg)] - vs[key(xs)]).max() < 1e-10


def test_serial_equals_parallel():
    """The sliding bi-periodic solution (shift 2 h) and ``P x_r + g`` (shift off the
    nodes) on all ranks equal those on each rank alone."""
    comm = MPI.COMM_WORLD

    def field(x):
        return np.vstack([np.sin(2 * np.pi * x[0]) * np.cos(3 * x[1]), x[0] * (1 - x[0]) * x[1]])

    def prolong(c):
        _, V, pm = _sliding(c, 7, 0.3, 0.5)
        w, out = fem.Function(V), fem.Function(V)
        w.interpolate(field)
        pm.expand(pm.master_values(w), out)
        return _owned(V, out)

    solved = comm.gather(_owned(*_biperiodic(comm, 6, 1 / 3, 0.5)[:2]), root=0)
    prolonged = comm.gather(prolong(comm), root=0)
    gc.collect()  # the parallel PETSc objects go collectively, before the serial runs on rank 0
    comm.Barrier()
    if comm.rank == 0:
        _compare_by_coordinates(solved, *_owned(*_biperiodic(MPI.COMM_SELF, 6, 1 / 3, 0.5)[:2]))
        _compare_by_coordinates(prolonged, *prolong(MPI.COMM_SELF))


def _sliding(comm, n: int, shift: float, gamma: float):
    msh, V, _ = _spaces(comm, (n, n), (1.0, 1.0))
    pm = PeriodicMap(
        V, [Pairing(0, 0.0, 1.0), Pairing(1, 0.0, 1.0, shift=shift, jump=(gamma, 0.0))]
    )
    return msh, V, pm


def _paired(xy: np.ndarray, shift: float) -> np.ndarray:
    """The master point of slave points on the top (``x - s mod 1``, ``y = 0``)."""
    return np.c_[np.mod(xy[:, 0] - shift, 1.0), 0 * xy[:, 1]]


@pytest.mark.skip_in_parallel
def test_sliding_reproduces_q2_exactly():
    """``P`` gives each top slave the Q2 field at ``x - s`` (cell basis, dolfinx eval) + jump."""
    shift, gamma = 0.3, 0.5  # 0.3 is no multiple of h / 2 = 1 / 16
    msh, V, pm = _sliding(MPI.COMM_WORLD, 8, shift, gamma)
    w = fem.Function(V)
    w.interpolate(
        lambda x: np.vstack([np.sin(2 * np.pi * x[0]) + x[1] ** 2, x[0] * (1 - x[0]) + x[1]])
    )
    out = fem.Function(V)
    pm.expand(pm.master_values(w), out)
    xy, u = _owned(V, out)
    top = np.flatnonzero(np.isclose(xy[:, 1], 1.0) & ~np.isclose(xy[:, 0], 1.0))
    pts = np.c_[_paired(xy[top], shift), np.zeros(top.size)]
    tree = geometry.bb_tree(msh, msh.topology.dim)
    cells = geometry.compute_colliding_cells(
        msh, geometry.compute_collisions_points(tree, pts), pts
    )
    values = w.eval(pts, np.array([cells.links(i)[0] for i in range(top.size)], dtype=np.int32))
    assert np.abs(u[top] - values - [gamma, 0.0]).max() < 1e-12
    # the steady shear (gamma y, 0) is reproduced on every dof
    w.interpolate(lambda x: np.vstack([gamma * x[1], 0 * x[1]]))
    pm.expand(pm.master_values(w), out)
    assert np.abs(out.x.array - w.x.array).max() < 1e-12


def test_sliding_smooth_field():
    """A smooth shift-periodic field is reproduced on the slaves at the P2 trace rate h^3."""
    comm, shift, gamma = MPI.COMM_WORLD, 0.3, 0.5
    errs = []
    ns = (8, 32)  # s / (h / 2) = 4.8 and 19.2: mirror positions in a half cell
    for n in ns:
        _, V, pm = _sliding(comm, n, shift, gamma)
        w = fem.Function(V)  # u(x, 1) = u(x - s, 0) + gamma, u x-periodic
        w.interpolate(
            lambda x: np.vstack(
                [gamma * x[1] + np.sin(2 * np.pi * (x[0] - shift * x[1])), np.cos(2 * np.pi * x[0])]
            )
        )
        out = fem.Function(V)
        pm.expand(pm.master_values(w), out)
        xy, u = _owned(V, out)
        top = np.isclose(xy[:, 1], 1.0) & ~np.isclose(xy[:, 0], 1.0)
        xs = _paired(xy[top], shift)
        ex = np.c_[gamma + np.sin(2 * np.pi * xs[:, 0]), np.cos(2 * np.pi * xs[:, 0])]
        errs.append(comm.allreduce(np.abs(u[top] - ex).max(initial=0.0), op=MPI.MAX))
    rate = np.log(errs[0] / errs[1]) / np.log(ns[1] / ns[0])
    if comm.rank == 0:
        print(f"sliding trace error {errs[0]:.3e} {errs[1]:.3e} rate {rate:.3f}")
    assert rate == pytest.approx(3.0, abs=0.2)
    assert max(e * n**3 for e, n in zip(errs, ns, strict=True)) < 2.5  # C h^3, C = 1.4 .. 2


@pytest.mark.parametrize("shift", [0.0, 0.3])
def test_prolongation_structure(shift):
    """Slave weights sum to one; master rows are a permutation of the identity (full rank)."""
    comm = MPI.COMM_WORLD
    n = 7  # h / 2 = 1 / 14: 0.3 is no multiple
    pm = _sliding(comm, n, shift, 0.0)[2]
    P = pm.P
    r0 = P.getOwnershipRange()[0]
    indptr, _, vals = P.getValuesCSR()
    sums = np.add.reduceat(vals, indptr[:-1]) * (np.diff(indptr) > 0)
    assert np.abs(sums[pm.slave_dofs] - 1.0).max(initial=0.0) < 1e-12
    master = pm.master_dofs
    assert np.all(np.diff(indptr)[master] == 1)
    assert np.allclose(vals[indptr[master]], 1.0)
    # every column is hit by exactly one master row: P^T e_master = 1
    e = P.createVecLeft()
    e.set(0.0)
    e.setValues((r0 + master).astype(PETSc.IntType), np.ones(master.size))
    e.assemble()
    hits = pm.restrict(e)
    assert hits.min()[1] == pytest.approx(1.0) and hits.max()[1] == pytest.approx(1.0)
    assert pm.layout_r[1] == 2 * (2 * n) ** 2  # the (2n + 1)^2 nodes less the top and right


@pytest.mark.parametrize("shift", [0.0, 0.3, 0.77])
def test_mortar_linear_shear_exact(shift):
    """The mortar pairing: the linear shear (gamma y, 0) is the discrete solution at any shift.

    The nodal pairing misses it at 0.3 on 8 x 8 cells by 2.9e-3 (module note).
    """
    comm, gamma = MPI.COMM_WORLD, 0.5
    msh, V, Q = _spaces(comm, (8, 8), (1.0, 1.0))
    origin = fem.locate_dofs_geometrical(V, lambda x: np.isclose(x[0], 0) & np.isclose(x[1], 0))
    pairs = [Pairing(0, 0.0, 1.0), Pairing(1, 0.0, 1.0, shift, (gamma, 0.0), mortar=True)]
    pm = PeriodicMap(V, pairs, fixed=origin)
    zero = fem.Constant(msh, np.zeros(2, dtype=default_scalar_type))
    uh, ph = _stokes(pm, V, Q, zero)
    xy, u = _owned(V, uh)
    err = comm.allreduce(np.abs(u - np.c_[gamma * xy[:, 1], 0 * xy[:, 1]]).max(), op=MPI.MAX)
    p_err = comm.allreduce(np.abs(ph.x.array).max(initial=0.0), op=MPI.MAX)
    assert err < 1e-12
    assert p_err < 1e-10


def test_mortar_fixed_value_and_prolong_coo():
    """A fixed master with a nonzero value enters ``g``; ``prolong_coo`` of triplets with ghost
    rows equals ``P^T N`` formed by PETSc."""
    comm, gamma, shift = MPI.COMM_WORLD, 0.5, 0.3
    msh, V, _ = _spaces(comm, (6, 6), (1.0, 1.0))
    origin = fem.locate_dofs_geometrical(V, lambda x: np.isclose(x[0], 0) & np.isclose(x[1], 0))
    values = fem.Function(V)
    values.x.array[(2 * origin[:, None] + np.arange(2)).ravel()] = np.tile(
        [-0.25, 0.0], origin.size
    )
    pairs = [Pairing(0, 0.0, 1.0), Pairing(1, 0.0, 1.0, shift, (gamma, 0.0), mortar=True)]
    pm = PeriodicMap(V, pairs, fixed=origin, fixed_values=values.x.array)
    # the field gamma y - 0.25 (its value at the fixed origin) is reproduced by P x_r + g
    w, out = fem.Function(V), fem.Function(V)
    w.interpolate(lambda x: np.vstack([gamma * x[1] - 0.25, 0 * x[1]]))
    pm.expand(pm.master_values(w), out)
    n = V.dofmap.index_map.size_local * 2
    free = np.setdiff1d(np.arange(n), (2 * origin[:, None] + np.arange(2)).ravel())
    err = comm.allreduce(np.abs(out.x.array[free] - w.x.array[free]).max(initial=0), op=MPI.MAX)
    assert err < 1e-12
    # the cell-dof incidence N (rows on V, ghosts included; one column per cell)
    imap, cmap = V.dofmap.index_map, msh.topology.index_map(2)
    nc = cmap.size_local
    cells = np.arange(nc, dtype=np.int32)
    dofs = imap.local_to_global(V.dofmap.list[cells].ravel()).reshape(nc, -1).astype(np.int64)
    rows = (2 * dofs[:, :, None] + np.arange(2)).ravel()
    gcell = cmap.local_to_global(cells).astype(np.int64)
    cols = np.repeat(gcell, rows.size // nc)
    vals = np.sin(rows + 0.5 * cols)
    N = coo_matrix(comm, (rows, cols, vals), assembly_layout(V), (nc, cmap.size_global))
    PtN = pm.P.transposeMatMult(N)
    src, red, v = pm.prolong_coo(rows, vals)
    R = coo_matrix(comm, (red, cols[src], v), pm.layout_r, (nc, cmap.size_global))
    R.axpy(-1.0, PtN, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    assert R.norm(PETSc.NormType.INFINITY) < 1e-13
    for M in (N, PtN, R):
        M.destroy()


def test_split_reduction_equals_ptap():
    """``SplitReduction`` (``Q^T K Q`` once, the sliding rows' share anew) equals ``PtAP`` at
    two shifts in turn (the cached ``Q`` reused), on a symmetric Stokes block."""
    comm = MPI.COMM_WORLD
    msh, V, Q = _spaces(comm, (6, 6), (1.0, 1.0))
    eta = fem.Constant(msh, default_scalar_type(ETA))
    K = dolfinx.fem.petsc.assemble_matrix(fem.form(stokes_blocks(V, Q, eta)[0]))
    K.assemble()
    n = V.dofmap.index_map.size_local
    top = np.repeat(np.isclose(V.tabulate_dof_coordinates()[:n, 1], 1.0), 2)
    split = None
    for shift in (0.3, 0.77):
        pairs = [Pairing(0, 0.0, 1.0), Pairing(1, 0.0, 1.0, shift, (0.5, 0.0), mortar=True)]
        pm = PeriodicMap(V, pairs)
        split = split or SplitReduction(K, top)
        assert split.symmetric
        A, B = split.reduce(pm), pm.reduce(K)
        A.axpy(-1.0, B, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        assert A.norm(PETSc.NormType.INFINITY) < 1e-12 * B.norm(PETSc.NormType.INFINITY)
        for M in (A, B):
            M.destroy()
    split.destroy()
    K.destroy()


@pytest.mark.parametrize("mortar", [False, True])
def test_trace_jump_nodal_and_mortar(mortar):
    """``trace_jump`` of ``P x + g`` (any master values) at shift 0.3 (no multiple of h): the
    nodal pairing's top trace equals the shifted bottom trace plus the jump at every top node
    (to round-off), not between the nodes; the mortar pairing's at neither (measured, 6 x 6
    cells, the field (sin 2 pi x, cos 2 pi x + y): nodal 7e-15 / 0.012, mortar 0.0063 /
    0.0082)."""
    comm, gamma, shift = MPI.COMM_WORLD, 0.5, 0.3
    _, V, _ = _spaces(comm, (6, 6), (1.0, 1.0))
    slide = Pairing(1, 0.0, 1.0, shift, (gamma, 0.0), mortar=mortar)
    pm = PeriodicMap(V, [Pairing(0, 0.0, 1.0), slide])
    w, out = fem.Function(V), fem.Function(V)
    w.interpolate(lambda x: np.vstack([np.sin(2 * np.pi * x[0]), np.cos(2 * np.pi * x[0]) + x[1]]))
    pm.expand(pm.master_values(w), out)
    at_nodes, between = trace_jump(out, slide, (0.0, 1.0))
    assert between > 1e-3
    if mortar:
        assert at_nodes > 1e-3
    else:
        assert at_nodes < 1e-13
