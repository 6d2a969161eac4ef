import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
#
# The staggered Oldroyd-B polymer stress of the DLM/FD engine (fsi_dlm.physics.polymer): at
# Wi = 0 a channel-bar run equals the Newtonian one (eta = eta_s + eta_p) to 1e-10,
# steady and in pseudo-time; the constitutive solve reproduces the exact Poiseuille
# stress (tau_xy = eta_p u', tau_xx = 2 lambda eta_p u'^2, tau_yy = 0) at second order
# for the exact velocity; Wi > 0 changes the channel-bar solution. Serial and mpirun -n 2.

import math

from mpi4py import MPI

import numpy as np
import pytest

import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.physics.polymer import PolymerStress
from fsi_dlm.engine.solver import DLMSolver

ETA_P = 0.41  # polymer viscosity (beta = 0.59 with the channel-bar's eta = 1)


_runs: dict = {}


@pytest.fixture(scope="module", autouse=True)
def _close_cached_runs():
    """Close the cached solvers when the module is done (their meshes' communicators)."""
    yield
    for s in _runs.values():
        s.close()
    _runs.clear()


def _run(lam: float | None, steady: bool) -> DLMSolver:
    """The channel-bar on F(10x10)/S(2x10), Newtonian (``lam`` None) or Oldroyd-B (cached)."""
    if (lam, steady) not in _runs:
        s = DLMSolver(Parameters(fluid=(10, 10), solid=(2, 10), steady=steady).validate())
        if lam is not None:
            s.polymer = PolymerStress(s.v, s.bcs_f, ETA_P, lam)
        r = s.run()
        assert r.converged, r.reason
        _runs[lam, steady] = s
    return _runs[lam, steady]


def _rel(a: fem.Function, b: fem.Function) -> float:
    comm = a.function_space.mesh.comm
    d = comm.allreduce(np.abs(a.x.array - b.x.array).max(initial=0.0), op=MPI.MAX)
    return d / comm.allreduce(np.abs(b.x.array).max(initial=0.0), op=MPI.MAX)


@pytest.mark.parametrize("steady", [True, False])
def test_wi0_is_newtonian(steady):
    newtonian, polymer = _run(None, steady), _run(0.0, steady)
    assert polymer.polymer.updates > 0
    for name in ("v", "p", "u"):
        assert _rel(getattr(polymer, name), getattr(newtonian, name)) < 1e-10, name  # 1e-14


def test_wi_changes_the_flow():
    newtonian, polymer = _run(None, True), _run(0.2, True)
    d = _rel(polymer.v, newtonian.v)
    assert 1e-4 < d < 1e-1, d  # measured 2.9e-3: elastic, but a small change at Wi = 0.2


def _poiseuille_stress_error(n: int, lam: float) -> float:
    msh = dmesh.create_rectangle(
        MPI.COMM_WORLD, [[0.0, -1.0], [1.0, 1.0]], [n, 2 * n], dmesh.CellType.quadrilateral
    )
    v = fem.Function(fem.functionspace(msh, ("Lagrange", 2, (2,))))
    v.interpolate(lambda x: np.vstack([1.5 * (1 - x[1] ** 2), 0 * x[0]]))  # exact in Q2
    poly = PolymerStress(v, [], ETA_P, lam)
    poly.update()
    y = ufl.SpatialCoordinate(msh)[1]
    du = -3.0 * y
    exact = ufl.as_matrix([[2 * lam * ETA_P * du**2, ETA_P * du], [ETA_P * du, 0 * y]])
    dx = ufl.dx(metadata={"quadrature_degree": 6})

    def norm(e):
        local = fem.assemble_scalar(fem.form(ufl.inner(e, e) * dx))
        return math.sqrt(msh.comm.allreduce(local, op=MPI.SUM))

    err = norm(poly.tau - exact) / norm(exact)
    poly.destroy()
    return err


def test_poiseuille_stress():
    e1, e2 = (_poiseuille_stress_error(n, 0.5) for n in (8, 16))
    assert e2 < 5e-3, (e1, e2)
    assert math.log2(e1 / e2) > 1.8, (e1, e2)  # Q1 stress, tau_xx quadratic in y


# -- the command line -------------------------------------------------------------------
def _cli_run(root, name: str, *options: str) -> tuple[int, dict | None]:
    import json

    from fsi_dlm.cli import commands as cli

    out = root / name
    base = ["run", "--fluid", "10x10", "--solid", "2x10", "--steady", "--no-fields", "--quiet"]
    rc = cli.main([*base, "--output", str(out), *options])
    path = out / "summary.json"
    return rc, json.loads(path.read_text()) if path.exists() else None


@pytest.fixture
def root(tmp_path_factory):
    from pathlib import Path

    comm = MPI.COMM_WORLD
    path = tmp_path_factory.mktemp("poly") if comm.rank == 0 else None
    return Path(comm.bcast(str(path) if path else None))


def test_cli_wi0_equals_newtonian(root):
    """``channel-bar --fluid-model oldroyd-b --wi 0`` = the Newtonian run to 1e-10."""
    rc0, a = _cli_run(root, "newtonian")
    rc1, b = _cli_run(root, "oldroyd", "--fluid-model", "oldroyd-b", "--wi", "0", "--beta", "0.3")
    assert rc0 == 0 and rc1 == 0
    assert b["parameters"]["fluid_model"] == "oldroyd-b" and b["parameters"]["beta"] == 0.3
    scale = abs(a["top_left"]["du"])
    for key in ("ux", "uy", "du"):
        assert abs(a["top_left"][key] - b["top_left"][key]) < 1e-10 * scale, key
    for fa, fb in zip(a["force_on_bar"], b["force_on_bar"], strict=True):
        assert abs(fa - fb) < 1e-10 * abs(a["force_on_bar"][0])
    for key in ("ux", "uy"):
        da = np.abs(np.asarray(a["left_side"][key]) - np.asarray(b["left_side"][key])).max()
        assert da < 1e-10 * scale, key


@pytest.mark.parametrize(
    "options, word",
    [
        (["--wi", "0.1"], "wi = 0.1"),  # Newtonian with a Weissenberg number
        (["--fluid-model", "oldroyd-b", "--wi", "-1"], "wi = -1.0"),
        (["--fluid-model", "oldroyd-b", "--beta", "2"], "beta = 2.0"),
        (["--fluid-model", "maxwell"], "fluid_model = 'maxwell'"),
    ],
)
def test_cli_bad_input(root, capsys, options, word):
    rc, summary = _cli_run(root, "bad", *options)
    assert rc == 2 and summary is None and not (root / "bad").exists()
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0], err


# -- the fluid model on every problem ------------------------------------------------------
def test_every_problem_has_the_fluid_model():
    """``fluid_model``, ``wi``, ``beta`` on every built-in problem (shared or its own)."""
    from fsi_dlm import problems
    from fsi_dlm.problems.parameters import Parameters

    for name in problems.BUILTIN:
        p = Parameters(problem=name).validate("test")
        default = "oldroyd-b" if name == "confined-cylinder" else "newtonian"
        assert (p.fluid_model, p.wi, p.beta) == (default, 0.0, 0.59), name
        assert [q.name for q in p.module().PARAMETERS].count("wi") == 1, name


def _bad(root, capsys, argv: list[str], word: str) -> None:
    from fsi_dlm.cli import commands as cli

    out = root / "bad"
    rc = cli.main(["run", *argv, "--no-fields", "--quiet", "--output", str(out)])
    assert rc == 2 and not out.exists()
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0], err


@pytest.mark.parametrize(
    "argv, word",
    [
        (["--problem", "shear-particle", "--beta", "0"], "beta = 0.0"),
        (["--problem", "shear-particle", "--wi", "0.5"], "wi = 0.5"),  # Newtonian
        (["--problem", "elongation-particle", "--beta", "1.5"], "beta = 1.5"),
    ],
)
def test_bad_fluid_model_on_other_problems(root, capsys, argv, word):
    _bad(root, capsys, argv, word)


USER_PROBLEM = """
from fsi_dlm.spec.params import Param
from fsi_dlm.problems import channel_bar

NAME = "user-bar"
DESCRIPTION = "channel-bar without Wi scales"
OWN = [q for q in channel_bar.PARAMETERS if q.name not in ("fluid_model", "wi", "beta")]
PARAMETERS = [{extra}*OWN]
build = channel_bar.build
"""


@pytest.mark.parametrize(
    "extra, argv, word",
    [
        ("", ["--fluid-model", "oldroyd-b", "--wi", "0.1"], "viscoelastic_scales"),
        ('Param("beta", 1.0, "a beta of its own"), ', [], "'beta' has the name"),
    ],
)
def test_user_problem_fluid_model(root, capsys, extra, argv, word):
    comm = MPI.COMM_WORLD
    path = root / f"user_{len(extra)}.py"
    if comm.rank == 0:
        path.write_text(USER_PROBLEM.format(extra=extra))
    comm.barrier()
    _bad(root, capsys, ["--problem", str(path), *argv], word)


# -- physical time --------------------------------------------------------------------------
def _startup(n: int) -> tuple[np.ndarray, float, float]:
    """Start-up of simple shear v = (y, 0): tau at the centre after n steps to t = lambda.

    Also the backward-Euler recurrences of the homogeneous equations
    ``tau_xy' = (eta_p - tau_xy) / lam``, ``tau_xx' = 2 tau_xy - tau_xx / lam``.
    """
    from dolfinx import geometry

    comm = MPI.COMM_WORLD
    corners = [np.array([-1.0, -0.5]), np.array([1.0, 0.5])]
    msh = dmesh.create_rectangle(comm, corners, [16, 8], dmesh.CellType.quadrilateral)
    v = fem.Function(fem.functionspace(msh, ("Lagrange", 2, (2,))))
    v.interpolate(lambda x: np.vstack([x[1], 0.0 * x[1]]))
    eta_p, lam = 0.41, 0.5
    P = PolymerStress(v, [], eta_p, lam, transient=True)
    dt = lam / n
    P.set_dt(dt)
    xy = xx = 0.0
    for _ in range(n):
        P.begin_step()
        P.update()
        xy = (xy + dt / lam * eta_p) / (1 + dt / lam)
        xx = (xx + dt * 2 * xy) / (1 + dt / lam)
    pt = np.zeros((1, 3))
    tree = geometry.bb_tree(msh, 2)
    cells = geometry.compute_colliding_cells(msh, geometry.compute_collisions_points(tree, pt), pt)
    mine = cells.links(0)
    val = np.asarray(P.tau.eval(pt, mine[:1])).ravel()[:2] if len(mine) else None
    found = comm.allgather(val)
    val = next(x for x in found if x is not None)  # tau_xx, tau_xy
    P.destroy()
    return val, xx, xy


def test_startup_of_shear():
    """tau(t = lambda) of the start-up of shear: backward Euler, first order in dt.

    Exact (Oldroyd-B, homogeneous): tau_xy = eta_p g (1 - e^-s), tau_xx = 2 eta_p lam g^2
    (1 - e^-s - s e^-s), s = t / lam. Measured: tau_xy within 3e-4 of the discrete
    recurrence and 2.8 %, 1.4 % from the exact at 10, 20 steps; tau_xx within 0.2 %.
    """
    eta_p, lam = 0.41, 0.5
    exy = eta_p * (1 - math.exp(-1))
    exx = 2 * eta_p * lam * (1 - 2 * math.exp(-1))
    errors = []
    for n in (10, 20):
        (txx, txy), bxx, bxy = _startup(n)
        assert abs(txy / bxy - 1) < 1e-3 and abs(txx / bxx - 1) < 3e-3, (n, txy, bxy, txx, bxx)
        assert abs(txx / exx - 1) < 5e-3, (n, txx, exx)
        errors.append(abs(txy / exy - 1))
    assert 1.8 < errors[0] / errors[1] < 2.2, errors  # first order in dt


def _particle(root, name: str, *options: str) -> dict:
    import json

    from fsi_dlm.cli import commands as cli

    argv = ["run", "--problem", "shear-particle", "--fluid", "32x16", "--t-end", "0.04"]
    assert cli.main([*argv, "--no-fields", "--quiet", "--output", str(root / name), *options]) == 0
    return json.loads((root / name / "summary.json").read_text())["particles"][0]


def test_free_particle_in_oldroyd_b(root):
    """Physical time: Wi 0 is the Newtonian run; at Wi 0.5 the polymer, starting from rest,
    first carries less stress than the Newtonian fluid: a smaller deformation D."""
    a = _particle(root, "newtonian")
    b = _particle(root, "wi0", "--fluid-model", "oldroyd-b", "--wi", "0")
    c = _particle(root, "wi05", "--fluid-model", "oldroyd-b", "--wi", "0.5")
    for key in ("D", "theta"):
        assert np.allclose(a[key][1:], b[key][1:], rtol=1e-10, atol=1e-14), key
    assert all(0 < d < 0.8 * n for d, n in zip(c["D"][1:], a["D"][1:], strict=True))


def test_no_resume_in_physical_time(root):
    from fsi_dlm.errors import ConfigError
    from fsi_dlm.simulation.case import run_case

    p = Parameters(problem="shear-particle", fluid_model="oldroyd-b").validate("test")
    with pytest.raises(ConfigError, match="cannot be resumed"):
        run_case(p, root / "resume", resume=True)


# -- positive-definiteness of the conformation c = I + (lambda / eta_p) tau ------------------
def test_min_eigenvalues_closed_form():
    """The closed form against numpy's symmetric eigensolver."""
    from fsi_dlm.physics.conformation import min_eigenvalues

    rng = np.random.default_rng(7)
    a, b, d = rng.normal(size=(3, 50))
    exact = np.linalg.eigvalsh(np.stack([np.stack([a, b], -1), np.stack([b, d], -1)], -2))[:, 0]
    assert np.allclose(min_eigenvalues(a, b, d), exact, rtol=0, atol=1e-13)


def _poiseuille_polymer(n: int, lam: float) -> PolymerStress:
    msh = dmesh.create_rectangle(
        MPI.COMM_WORLD, [[0.0, -1.0], [1.0, 1.0]], [n, 2 * n], dmesh.CellType.quadrilateral
    )
    v = fem.Function(fem.functionspace(msh, ("Lagrange", 2, (2,))))
    v.interpolate(lambda x: np.vstack([1.5 * (1 - x[1] ** 2), 0 * x[0]]))  # exact in Q2
    return PolymerStress(v, [], ETA_P, lam)


def test_conformation_of_poiseuille_flow():
    """Steady shear: c = [[1 + 2 s^2, s], [s, 1]], s = lambda gdot; least eigenvalue
    1 + s^2 - s sqrt(1 + s^2), smallest at the walls (|gdot| = 3 there for u = 1.5 (1 - y^2)).

    Measured: 5.3e-4 relative below the exact 0.54584 on 16x32 cells (2.1e-3 on 8x16: the
    second-order error of tau), at y = -1 or 1.
    """
    lam = 0.5
    poly = _poiseuille_polymer(16, lam)
    poly.set_when(step=1)
    poly.update()
    s = lam * 3.0
    exact = 1 + s * s - s * math.sqrt(1 + s * s)
    rec = poly.record()
    assert abs(rec["min_eigenvalue"] / exact - 1) < 1e-3, (rec, exact)
    x, y = rec["at"]
    assert abs(abs(y) - 1) < 1e-12 and -1e-12 <= x <= 1 + 1e-12, rec
    assert rec["when"] == {"step": 1} and rec["not_positive_definite"] == []
    poly.destroy()


def test_conformation_not_positive_definite(caplog):
    """A stress set through the API whose c = (1 - 3 e^(-r^2 / 0.01)) I at (0.25, 0.5):
    least eigenvalue -2 there, reported with its place and step (once per step)."""
    import logging

    lam = 0.5
    poly = _poiseuille_polymer(8, lam)
    x0, y0 = 0.25, 0.5  # a node of the 8x16 mesh

    def bump(x):
        g = -3.0 * ETA_P / lam * np.exp(-((x[0] - x0) ** 2 + (x[1] - y0) ** 2) / 0.01)
        return np.vstack([g, 0 * g, 0 * g, g])

    poly.tau.interpolate(bump)
    with caplog.at_level(logging.WARNING, logger="fsi_dlm.physics.conformation"):
        for t in (0.5, 0.5, 1.0):  # twice in the step t = 0.5: one entry
            value = poly.monitor.check(poly.tau, lam, ETA_P, {"t": t})
            assert abs(value + 2.0) < 1e-12, value
    rec = poly.record()
    assert rec["not_positive_definite_checks"] == 3
    assert [e["t"] for e in rec["not_positive_definite"]] == [0.5, 1.0]
    for e in rec["not_positive_definite"]:
        assert np.allclose(e["at"], [x0, y0], atol=1e-12) and abs(e["min_eigenvalue"] + 2) < 1e-12
    if MPI.COMM_WORLD.rank == 0:
        lines = [
            r.getMessage() for r in caplog.records if "not positive definite" in r.getMessage()
        ]
        assert len(lines) == 2 and "(x, y) = (0.25, 0.5), t = 0.5" in lines[0], lines
    poly.destroy()


def test_fields_hold_the_polymer(root):
    """fluid.xdmf of an Oldroyd-B run: tau (a tensor), tr c and c's least eigenvalue, the
    latter equal to the summary's last check."""
    import h5py

    rc, s = _cli_run(root, "fields", "--fluid-model", "oldroyd-b", "--wi", "0.2")
    assert rc == 0
    out = root / "fields2"
    from fsi_dlm.cli import commands as cli

    base = ["run", "--fluid", "10x10", "--solid", "2x10", "--steady", "--quiet"]
    assert cli.main([*base, "--fluid-model", "oldroyd-b", "--wi", "0.2", "--output", str(out)]) == 0
    if MPI.COMM_WORLD.rank == 0:
        import json

        summary = json.loads((out / "summary.json").read_text())
        text = (out / "fluid.xdmf").read_text()
        assert 'Attribute Name="polymer_stress" AttributeType="Tensor"' in text
        with h5py.File(out / "fluid.h5") as f:
            tau = f["Function/polymer_stress/0"][:]
            trace = f["Function/conformation_trace/0"][:]
            least = f["Function/conformation_min_eigenvalue/0"][:]
        assert tau.shape[1] == 9 and np.allclose(tau[:, 1], tau[:, 3])  # symmetric 3x3
        assert not tau[:, [2, 5, 6, 7, 8]].any()
        lam, eta_p = 12 * 0.2, 0.41  # lambda = Wi H / U, U = 1/12; eta_p = (1 - beta) eta
        assert np.allclose(trace.ravel(), 2 + lam / eta_p * (tau[:, 0] + tau[:, 4]))
        conf = summary["conformation"]
        assert abs(least.min() - conf["last"]["min_eigenvalue"]) < 1e-12, conf
        assert 0 < conf["min_eigenvalue"] < 1 and conf["not_positive_definite"] == []
        assert abs(s["conformation"]["min_eigenvalue"] / conf["min_eigenvalue"] - 1) < 1e-10


# -- failures: exit 3 with the history and the last state ----------------------------------
def test_divergence_exit_3(root, capsys):
    """channel-bar at Wi 2 (F 10x10): the passes diverge (pass 9, 0.1 s): exit 3, the
    history of t_c and of the change of tau, c not positive definite where and when, and
    the fields of the last pass that did not diverge."""
    import h5py

    from fsi_dlm.cli import commands as cli

    out = root / "diverged"
    base = ["run", "--fluid", "10x10", "--solid", "2x10", "--steady", "--quiet"]
    rc = cli.main([*base, "--fluid-model", "oldroyd-b", "--wi", "2", "--output", str(out)])
    assert rc == 3
    import json

    s = json.loads((out / "summary.json").read_text())
    assert not s["converged"] and "diverged at pass" in s["reason"], s["reason"]
    hist = s["residual_history"]
    assert (
        hist == s["tc"][-10:] and hist[-1] > 1e6 and len(s["polymer_change_history"]) == len(hist)
    )
    assert s["fields_step"] == s["steps"] - 1
    bad = s["conformation"]["not_positive_definite"]
    assert bad and all(e["Wi"] == 2.0 and e["min_eigenvalue"] <= 0 for e in bad)
    assert [e["pass"] for e in bad] == sorted({e["pass"] for e in bad})  # one entry per pass
    if MPI.COMM_WORLD.rank == 0:
        with h5py.File(out / "fluid.h5") as f:
            assert np.isfinite(f["Function/velocity/0"][:]).all()
        err = capsys.readouterr().err
        line = next(x for x in err.splitlines() if "not converged" in x)
        assert "Oldroyd-B at Wi = 2" in line and f"{hist[-1]:.3e}" in line, line
        assert f"state of pass {s['fields_step']}" in line, line


def test_pass_limit_exit_3(root):
    """The pass limit (--max-steps 3 at Wi 0.5): exit 3 with the three passes' history."""
    rc, s = _cli_run(root, "limit", "--fluid-model", "oldroyd-b", "--wi", "0.5", "--max-steps", "3")
    assert rc == 3 and not s["converged"] and "max_steps = 3" in s["reason"]
    assert s["residual_history"] == s["tc"] and len(s["tc"]) == 3
    assert len(s["polymer_change_history"]) == 3 and s["fields_step"] is None


def test_inside_solids():
    """The stress nodes in the bar (F 10x10: x in [0.4, 0.6], y <= 0.5; on its edges too),
    whose conformation is the fictitious fluid's: the monitor keeps the least value outside."""
    s = _run(0.2, True)
    from fsi_dlm.physics.conformation import _components, inside_solids

    mask = inside_solids(s.polymer.tau, [b.mesh for b in s.solids])
    X = _components(s.polymer.tau)[3]
    bar = (X[:, 0] > 0.4 - 1e-9) & (X[:, 0] < 0.6 + 1e-9) & (X[:, 1] < 0.5 + 1e-9)
    assert np.array_equal(mask, bar)
    assert MPI.COMM_WORLD.allreduce(int(mask.sum()), op=MPI.SUM) == 3 * 6  # 3 x 6 nodes
