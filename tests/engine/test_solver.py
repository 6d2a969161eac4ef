"""The DLM/FD solver on the channel-bar problem: sets, modes, linearity, parallel.

Reference values come from the body-fitted profile shipped in
``fsi_dlm/reference/data/bodyfitted_base.json`` (an independent computation, see its
README) and from exact properties of the linear problem (linearity in dp,
the pseudo-time fixed point not depending on dt, the steady mode solving the
same fixed point). Small meshes keep the suite fast: F(20x20)/S(2x10) is the
paper's coarsest pair.
"""

from mpi4py import MPI

import numpy as np
import pytest

from fsi_dlm.diagnostics.profiles import force_on_bar, left_side
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.fem.coupling import CollocationError
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.spec.problem import SETS

REF_TOP = bodyfitted_base()["du"][-1]  # 2.2463e-4, body-fitted, 160 cells per unit length


def solve(comm=MPI.COMM_WORLD, **kw):
    s = DLMSolver(Parameters(**{"fluid": (20, 20), "solid": (2, 10), **kw}).validate(), comm)
    r = s.run()
    assert r.converged, r.reason
    return s, r, left_side(s.u, bar_box(s.params)[0][0])


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.fixture(scope="module")
def steady_sets():
    return {name: solve(set=name, steady=True) for name in SETS}


def test_four_sets_near_bodyfitted(steady_sets):
    """All four sets of Table 1 land within 10 % of the body-fitted top-left |u|.

    The paper's coarsest pair F(20x20)/S(2x10); the top-left error at the
    base pair F(50x50)/S(5x25) is about -3 % (test_base_case_reference).
    """
    tops = {name: prof["du"][-1] for name, (_, _, prof) in steady_sets.items()}
    for name, top in tops.items():
        assert abs(top / REF_TOP - 1) < 0.10, (name, top)
    values = np.array(list(tops.values()))
    assert (values.max() - values.min()) / values.mean() < 0.05  # sets agree (paper 5.2)


def test_profile_shape(steady_sets):
    """The bar bends downstream: ux > 0 grows from the pinned base to the top."""
    _, _, prof = steady_sets["D_V"]
    y, ux, du = map(np.asarray, (prof["y"], prof["ux"], prof["du"]))
    assert y[0] == pytest.approx(0.0) and y[-1] == pytest.approx(0.5)
    assert du[0] == pytest.approx(0.0, abs=1e-14)  # pinned
    assert np.all(np.diff(ux) > 0)


def test_multipliers_balance_load(steady_sets):
    """Sum of multipliers = force of the fluid on the bar, of the size of the body-fitted one.

    x-force: the body-fitted reference gives 0.7114 (its README). The DLM/FD
    force differs by the fluid stress inside the fictitious domain, so the
    bound is loose (20 %); its sign and size still catch a sign error in
    N_f or N_s.
    """
    s, _, _ = steady_sets["D_V"]
    fx, fy = force_on_bar(s.lam)
    assert 0.8 * 0.7114 < fx < 1.2 * 0.7114
    assert abs(fy) < 0.2


def test_steady_matches_pseudo_time(steady_sets):
    """Pseudo-time stepping (dt = 1e-3) converges to the steady fixed point within 0.1 %."""
    _, r, prof = solve(set="D_V", dt=1e-3)
    assert 20 <= r.steps <= 40  # independent prototype: 27 steps at F(50x50)/S(5x25)
    assert rel(prof["du"], steady_sets["D_V"][2]["du"]) < 1e-3


@pytest.mark.parametrize("name", ["B_SV"])
def test_sv_pseudo_time(name, steady_sets):
    """The SV sets (I and P blocks) in pseudo-time agree with their steady solution."""
    _, _, prof = solve(set=name, dt=1e-3)
    assert rel(prof["du"], steady_sets[name][2]["du"]) < 1e-3


def test_dt_independence(steady_sets):
    """dt = 0.1 gives the dt = 1e-3 (and steady) profile within 0.1 %; bigger dt, fewer steps."""
    _, r, prof = solve(set="D_V", dt=0.1)
    assert r.steps < 10
    assert rel(prof["du"], steady_sets["D_V"][2]["du"]) < 1e-3


def test_linear_in_dp(steady_sets):
    """dp = 10 gives ten times the displacement of dp = 1.

    The linearised problem (points at the undeformed bar) is exactly linear in
    dp. With the geometry update the points move ten times further at dp = 10
    and the answer departs from linearity: measured +2.0 % at F(20x20)/S(2x10),
    +1.7 % at F(50x50)/S(5x25), +1.1 % at F(100x100)/S(10x50); bounded here by 2.5 %.
    """
    lin = [solve(set="D_V", steady=True, dp=dp, geometry_update=False)[2]["du"] for dp in (1, 10)]
    np.testing.assert_allclose(lin[1], 10 * np.asarray(lin[0]), rtol=1e-9, atol=1e-15)
    _, _, prof = solve(set="D_V", steady=True, dp=10.0)
    ratio = prof["du"][-1] / steady_sets["D_V"][2]["du"][-1]
    assert 10.0 < ratio < 10.25


def test_parallel_matches_serial(steady_sets):
    """The profile on COMM_WORLD equals a serial solve on each process to round-off."""
    _, _, serial = solve(MPI.COMM_SELF, set="D_SV", steady=True)
    _, _, world = steady_sets["D_SV"]
    for k in ("ux", "uy", "eps11", "eps22"):
        assert rel(world[k], serial[k]) < 1e-8, k


def test_collocation_too_dense_is_refused():
    """S(4x20) on F(10x10): solid nodes denser than the Q2 nodes, reported before factorising."""
    s = DLMSolver(Parameters(fluid=(10, 10), solid=(4, 20), steady=True).validate())
    with pytest.raises(CollocationError, match="collocation too dense"):
        s.run()


def test_max_steps_reported():
    s = DLMSolver(Parameters(fluid=(10, 10), solid=(2, 10), max_steps=3).validate())
    r = s.run()
    assert not r.converged and r.steps == 3 and "max_steps = 3" in r.reason


def test_no_multiplier_at_pinned_nodes():
    s = DLMSolver(Parameters(fluid=(10, 10), solid=(2, 10), set="D_V").validate())
    y = s.multipliers.x_ref[:, 1]
    assert np.all(y > 0) and s.multipliers.size == 3 * 10  # 3 x 11 nodes minus the 3 at y = 0
    b = DLMSolver(Parameters(fluid=(10, 10), solid=(2, 10), set="B_V").validate())
    assert b.multipliers.size == 2 * 10 + 1  # both sides above the base, plus the top middle


@pytest.mark.parametrize("name", list(SETS))
def test_base_case_reference(name):
    """Fixed reference displacement at the paper's base pair F(50x50)/S(5x25), steady mode.

    Independent source: the body-fitted top-left |u| = 2.2463e-4 (shipped
    data). Independent prototypes of this discretisation (project brief) found
    -3.1 % (D_V) and -3.4 % (B_V); we require -5 % < error < 0.
    Regression (this code's own output when written, not an independent
    check): top-left |u| 2.1828e-4 (D_V), 2.1762e-4 (B_V), 2.1851e-4 (D_SV),
    2.1780e-4 (B_SV) to 0.1 %.
    """
    regression = {"D_V": 2.1828e-4, "B_V": 2.1762e-4, "D_SV": 2.1851e-4, "B_SV": 2.1780e-4}
    _, _, prof = solve(fluid=(50, 50), solid=(5, 25), set=name, steady=True)
    err = prof["du"][-1] / REF_TOP - 1
    assert -0.05 < err < 0.0
    assert prof["du"][-1] == pytest.approx(regression[name], rel=1e-3)


@pytest.mark.parametrize("name", ["D_V", "B_SV"])
def test_reuse_matches_lu(name):
    """One factorisation reused over the pseudo-steps gives the refactorise-every-step answer.

    The criterion of issue 8 (1e-8 relative); ``lu`` refilling its matrix in
    place while the points keep their cells repeats only the numerical
    factorisation (MUMPS' analysis runs once per sparsity, counted by PETSc's log).
    """
    from petsc4py import PETSc

    PETSc.Log.begin()
    sym, num = PETSc.Log.Event("MatLUFactorSym"), PETSc.Log.Event("MatLUFactorNum")
    before = sym.getPerfInfo()["count"], num.getPerfInfo()["count"]
    s_lu, r_lu, p_lu = solve(set=name, solver="lu")
    counts = sym.getPerfInfo()["count"] - before[0], num.getPerfInfo()["count"] - before[1]
    s_re, r_re, p_re = solve(set=name, solver="reuse")
    assert r_re.steps == r_lu.steps
    assert s_lu.factorisations == r_lu.steps and s_re.factorisations == 1
    assert s_re.krylov_iterations < 2 * r_re.steps  # the extrapolated guess: about 1 a step
    for k in ("ux", "uy"):
        assert rel(p_re[k], p_lu[k]) < 1e-8, k
    assert counts[1] == r_lu.steps and counts[0] < counts[1] / 2, counts


def test_refactorisation_after_a_sparsity_change():
    """After the points change cells and the whole system is assembled (which rebuilds the
    fixed matrix for the new coupling sparsity, as the benchmark's floor does), the next
    factorisation solves the current system (it does not refill the older matrix)."""
    from petsc4py import PETSc

    s = DLMSolver(Parameters(fluid=(20, 20), solid=(2, 10)).validate())
    s.update_coupling()
    s.solve(steady=False)  # the first factorisation, at the undeformed points
    s.u.x.array[0::2] += 0.3 / 20  # every point moves 0.3 fluid cells: new cells
    s.u.x.scatter_forward()
    s.update_coupling()
    A, b = s.system(steady=False)
    x = A.createVecRight()
    ksp = PETSc.KSP().create(s.comm)
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    ksp.solve(b, x)
    s.linear.refactor_next()  # as after a slow Krylov solve
    s.solve(steady=False)
    assert s.factorisations == 2
    x.axpy(-1.0, s.linear.x)
    assert x.norm() < 1e-10 * s.linear.x.norm()
    for obj in (ksp, A, b, x):
        obj.destroy()
