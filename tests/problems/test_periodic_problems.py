"""The periodic problems through the engine: ``periodic-channel`` and ``shear-frame``.

The fluid's periodic parts (:class:`fsi_dlm.spec.problem.Periodic`) reduce the
engine's system by the prolongation of :mod:`fsi_dlm.fem.periodic`. References,
both analytic and held exactly by Q2: plane Poiseuille ``u = G y (H - y) /
(2 eta)`` in the x-periodic channel driven by the body force ``(G, 0)`` (the
periodic pressure constant, zero mean: zero), and the linear shear ``(gamma y,
0)`` in the sliding bi-periodic frame at shifts 0, 0.3 L and 0.77 L (no
multiples of the cell size; the mortar pairing), with its bulk stress
``sigma_xy = eta gamma``, ``N1 = 0``. A stiff disk in the frame: the 2D
intrinsic viscosity 2 of rigid disks. Bad input: periodic parts that do not
match and a frame smaller than the particle, one line, exit 2.
"""

import json
import subprocess
import sys

from mpi4py import MPI

import numpy as np
import pytest

from fsi_dlm.cli import main
from fsi_dlm.diagnostics.particles import measure
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.case import run_case
from fsi_dlm.spec.conditions import Boundary, NoSlip, Paired, Periodic, Velocity
from fsi_dlm.spec.problem import Setup, rectangle_fluid


def _error(solver: DLMSolver, exact) -> tuple[float, float]:
    """Largest nodal velocity error and largest |pressure| (all ranks)."""
    V, comm = solver.V, solver.comm
    n = V.dofmap.index_map.size_local
    xy = V.tabulate_dof_coordinates()[:n]
    u = solver.v.x.array[: 2 * n].reshape(n, 2)
    err = np.abs(u - exact(xy.T).T).max(initial=0.0)
    p = np.abs(solver.p.x.array).max(initial=0.0)
    return comm.allreduce(err, op=MPI.MAX), comm.allreduce(p, op=MPI.MAX)


def test_periodic_channel_poiseuille():
    """x-periodic channel [0, 2] x [0, 1] driven by G = 1.5, eta = 0.7: Poiseuille to 1e-10."""
    p = Parameters(
        problem="periodic-channel",
        fluid=(8, 4),
        length=2.0,
        pressure_gradient=1.5,
        eta=0.7,
        steady=True,
    ).validate()
    solver = DLMSolver(p, MPI.COMM_WORLD)
    solver.update_coupling()
    solver.solve(True)
    G, eta = 1.5, 0.7
    err, p_max = _error(solver, lambda x: np.vstack([G / (2 * eta) * x[1] * (1 - x[1]), 0 * x[1]]))
    assert err < 1e-10
    assert p_max < 1e-10
    assert solver.fluid.closed  # no natural boundary: the pressure's zero mean


@pytest.mark.parametrize(
    ("frame", "cells", "drift"), [((1.0, 1.0), (8, 8), 0.0), ((2.0, 1.0), (10, 6), 0.25)]
)
def test_shear_frame_linear_shear(frame, cells, drift):
    """The empty sliding frame: the linear shear (gamma y, drift) to 1e-10 at s = 0, 0.3 L,
    0.77 L (the mortar pairing, the default; a uniform vertical drift is compatible with the
    sliding sides).

    The shift moves with time (s = gamma H t mod L): the solver is set to the
    times of the three shifts, and the fluid's prolongation follows.
    """
    gamma = 0.5
    L, H = frame
    p = Parameters(
        problem="shear-frame", frame=frame, fluid=cells, particles=0, shear_rate=gamma, drift=drift
    )
    solver = DLMSolver(p.validate(), MPI.COMM_WORLD)
    for fraction in (0.0, 0.3, 0.77):
        solver.t = fraction * L / (gamma * H)
        solver.update_coupling()
        solver.solve(False)
        assert solver.fluid.periodic.shifts[1] == pytest.approx(fraction * L, abs=1e-12)
        err, p_max = _error(solver, lambda x: np.vstack([gamma * x[1], drift + 0 * x[1]]))
        assert err < 1e-10, fraction
        assert p_max < 1e-10, fraction


def test_disk_crossing_the_sliding_top():
    """A stiff disk (radius 0.1, Ca = 1e-3) at (0, 0.41) in the frame drifting up at 0.5
    (F(16x16), s_0 = 0.3, dt = 0.04, 8 steps): its centroid crosses y = H/2 at the fifth step.

    * ``--sliding-pairing nodal``: the velocity's top and bottom traces agree at every top
      node to round-off (1e-12) at every step (dolfinx's evaluation in the cells, not P);
      between the nodes they do not (measured up to 7.0e-3), nor, at the nodes, with the
      mortar pairing (up to 3.5e-3; both zero at the step whose shift 0.5 is a multiple of h).
    * The trajectory is continuous across the top: the centroid rises by drift dt = 0.02
      a step (to 2e-4, the crossing step included; measured 8e-5) and moves along x with the
      undisturbed flow at its centre at the start of the step (explicit geometry), gamma y_c
      (each disk of the sheared periodic lattice of images is a centre of symmetry of the
      flow), to 5e-3 (measured 2.3e-3), for both pairings; their centroids agree to 1e-3.
    """
    dt, drift, steps = 0.04, 0.5, 8
    paths, jumps = {}, {}
    for pairing in ("nodal", "mortar"):
        p = Parameters(
            problem="shear-frame",
            fluid=(16, 16),
            particles=1,
            radius=0.1,
            center_y=0.41,
            E=3e3,
            dt=dt,
            t_end=steps * dt,
            drift=drift,
            shift=0.3,
            sliding_pairing=pairing,
        ).validate()
        solver = DLMSolver(p, MPI.COMM_WORLD)
        c, j = [measure(solver.solids[0].u)["centroid"]], []

        def on_step(s, step, tc, c=c, j=j):
            j.append(s.fluid.periodic.sliding_jump(s.v))
            c.append(measure(s.solids[0].u)["centroid"])

        assert solver.run(on_step=on_step).converged
        solver.close()
        paths[pairing], jumps[pairing] = np.array(c), np.array(j)
    assert np.abs(jumps["nodal"][:, 0]).max() < 1e-12
    assert jumps["nodal"][:, 1].max() > 1e-4
    assert jumps["mortar"][:, 0].max() > 1e-4
    for c in paths.values():
        assert c[4, 1] < 0.5 < c[5, 1]  # the crossing
        v = np.diff(c, axis=0) / dt
        assert np.abs(v[:, 1] - drift).max() * dt < 2e-4
        assert np.abs(v[:, 0] - c[:-1, 1]).max() < 5e-3  # gamma = 1, y_c at the step's start
    assert np.abs(paths["nodal"] - paths["mortar"]).max() < 1e-3


def _channel_setup(comm, top, bottom_name="bottom"):
    """A unit square with no-slip sides and a top/bottom pair given by ``top``."""
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (1.0, 1.0)),
        (4, 4),
        [
            Boundary("bottom", Paired(), lambda x: np.isclose(x[1], 0.0)),
            Boundary("top", top[0], top[1]),
            Boundary("sides", NoSlip(), lambda x: np.isclose(x[0], 0.0) | np.isclose(x[0], 1.0)),
        ],
    )
    return Setup(fluid, [])


@pytest.mark.parametrize(
    ("top", "message"),
    [
        ((Periodic("nowhere"), lambda x: np.isclose(x[1], 1.0)), "do not match"),
        ((Periodic("bottom"), lambda x: np.isclose(x[1], 1.0) & (x[0] < 0.5 + 1e-9)), "whole"),
        ((Periodic("bottom"), lambda x: np.isclose(x[1], 1.0) | np.isclose(x[0], 1.0)), "one side"),
        ((Periodic("bottom", rate=1.0), lambda x: np.isclose(x[1], 1.0)), "sliding pair needs"),
        ((Periodic("bottom", pairing="exact"), lambda x: np.isclose(x[1], 1.0)), "'exact' must"),
    ],
)
def test_periodic_parts_that_do_not_match(top, message):
    """A partner that is no Paired part, half a side, a bent part, a sliding pair alone, an
    unknown pairing."""
    p = Parameters(problem="periodic-channel", fluid=(4, 4), steady=True).validate()
    with pytest.raises(ConfigError, match=message):
        DLMSolver(p, MPI.COMM_WORLD, setup=_channel_setup(MPI.COMM_WORLD, top))


def test_bad_frame_one_line(tempdir, capsys):
    """A frame smaller than the particle: exit 2, one line naming it, nothing written."""
    out = tempdir / "out"
    args = ["run", "--problem", "shear-frame", "--frame", "0.15x1", "--output", str(out)]
    assert main(args) == 2
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "frame = 0.15x1: smaller than the particle" in err[0], err
    assert not out.exists()


@pytest.mark.skip_in_parallel
def test_bad_frame_exit_code(tmp_path):
    """The same from the shell: exit status 2, no traceback."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "fsi_dlm", "run", "--problem", "shear-frame", "--frame", "0.1x0.1"]
    r = subprocess.run([*cmd, "--output", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_empty_frame_run_and_checkpoint(tempdir):
    """A timed run of the empty frame: the shift of every step is in the checkpoint's state,
    and a resumed run picks it up (it must agree with the shift at the checkpoint's time)."""
    gamma, dt = 0.5, 0.35
    p = Parameters(
        problem="shear-frame", fluid=(6, 6), particles=0, shear_rate=gamma, dt=dt, t_end=2 * dt
    ).validate()
    summary = run_case(p, tempdir / "run", MPI.COMM_WORLD, write_fields=False)
    assert summary["converged"] and summary["steps"] == 2
    # the bulk stress of the empty frame: sigma_xy = eta gamma (eta = 1), N1 = 0, exactly
    bulk = summary["bulk"]
    assert bulk["t"] == pytest.approx([dt, 2 * dt])
    assert np.allclose(bulk["sigma_xy"], gamma, rtol=0, atol=1e-12)
    assert np.allclose(bulk["eta_eff"], 1.0, rtol=0, atol=1e-12)
    assert np.allclose(bulk["N1"], 0.0, rtol=0, atol=1e-12)
    with np.load(tempdir / "run" / "checkpoint.npz") as z:
        state = json.loads(bytes(z["state"]).decode())
    assert state["periodic_shifts"] == pytest.approx([0.0, np.mod(gamma * 2 * dt, 1.0)], abs=1e-12)
    p2 = Parameters(
        problem="shear-frame", fluid=(6, 6), particles=0, shear_rate=gamma, dt=dt, t_end=3 * dt
    ).validate()
    again = run_case(p2, tempdir / "run", MPI.COMM_WORLD, write_fields=False, resume=True)
    assert again["converged"] and again["steps"] == 3 and again["resumed_from_step"] == 2
    assert len(again["bulk"]["t"]) == 3  # the record continues from the checkpoint's


def test_stiff_disk_intrinsic_viscosity(tempdir):
    """A stiff disk (Ca = 1e-5) in the 1 x 1 frame: (eta_eff / eta - 1) / phi within 5 % of 2,
    the 2D dilute limit of rigid disks (intrinsic viscosity 2; the images add O(phi^2)).

    Measured: 2.05 at phi = 0.0304 (the meshed disk's area) on 32 x 32 cells (2.22 on 16 x 16).
    """
    p = Parameters(
        problem="shear-frame", fluid=(32, 32), E=3e5, dt=0.02, t_end=0.06, particles=1
    ).validate()
    summary = run_case(p, tempdir / "stiff", MPI.COMM_WORLD, write_fields=False)
    phi = summary["particles"][0]["area"][0]  # the frame's area is 1
    slope = (summary["bulk"]["eta_eff"][-1] - 1.0) / phi
    assert slope == pytest.approx(2.0, rel=0.05), slope
    assert abs(summary["bulk"]["N1"][-1]) < 0.05 * phi  # zero for a rigid disk


def _bar_row(center: float) -> tuple[dict, dict]:
    """The periodic row of bars (D_SV, steady) with the bar at ``center``: the displacement
    and the velocity keyed by the coordinates relative to the bar (all ranks)."""
    p = Parameters(
        problem="periodic-channel",
        fluid=(16, 16),
        solid=(2, 8),
        bars=1,
        bar_center=center,
        E=1e3,
        steady=True,
        set="D_SV",
    ).validate()
    solver = DLMSolver(p, MPI.COMM_WORLD)
    assert solver.run().converged
    comm, out = solver.comm, []
    for f, skip in ((solver.solids[0].u, False), (solver.v, True)):
        V = f.function_space
        n = V.dofmap.index_map.size_local
        xy = V.tabulate_dof_coordinates()[:n, :2]
        vals = f.x.array[: 2 * n].reshape(n, 2)
        keep = xy[:, 0] < 1 - 1e-9 if skip else np.ones(n, dtype=bool)  # x = L: the slaves
        rel = np.mod(xy[keep, 0] - center, 1.0)
        local = {
            (round(a * 640) % 640, round(b * 640)): v
            for a, b, v in zip(rel, xy[keep, 1], vals[keep])
        }
        merged = {}
        for part in comm.allgather(local):
            merged.update(part)
        out.append(merged)
    return out[0], out[1]


def test_periodic_row_of_bars_translation_invariant():
    """The bar at x = 0.5 and at 0.875 (its cells then hold the slave dofs of x = L: the
    coupling rows and the fluid-stress columns go through P): the same displacement and
    velocity relative to the bar, to round-off (the meshes match: 0.375 is 6 fluid cells)."""
    u1, v1 = _bar_row(0.5)
    u2, v2 = _bar_row(0.875)
    assert u1.keys() == u2.keys() and v1.keys() == v2.keys()
    du = max(np.abs(u1[k] - u2[k]).max() for k in u1)
    dv = max(np.abs(v1[k] - v2[k]).max() for k in v1)
    umax = max(np.abs(u).max() for u in u1.values())
    assert umax > 1e-3  # the bar bends
    assert du < 1e-12 * max(umax, 1.0) and dv < 1e-10


def test_frame_particle_stays_at_the_centre(tempdir):
    """A stiff free disk at the centre of the sliding frame: point symmetry holds it at rest.

    The frame (its images shifted by s(t)) and the shear are symmetric under
    x -> -x about the disk's centre, so the disk cannot move (Stokes flow);
    it turns at about -gamma / 2 (Jeffery's unbounded rate; the images at
    phi = 0.03 change it little). Pinning the corner node without the shift to
    the zero mean (``Fluid.mean_velocity``) drifted it by 7e-4 in y in 0.2 shear times.
    """
    p = Parameters(
        problem="shear-frame", fluid=(16, 16), E=3e3, dt=0.02, t_end=0.1, particles=1
    ).validate()
    summary = run_case(p, tempdir / "disk", MPI.COMM_WORLD, write_fields=False)
    assert summary["converged"] and summary["steps"] == 5
    track = summary["particles"][0]
    x, y = track["centroid"][-1]
    assert abs(x) < 1e-8 and abs(y) < 1e-8, (x, y)
    assert track["omega"][-1] == pytest.approx(-0.5, abs=0.01)


def _disk_run(tempdir, name: str, center_y: float) -> dict:
    p = Parameters(
        problem="shear-frame",
        fluid=(16, 16),
        E=3e5,
        dt=0.05,
        t_end=0.3,
        particles=1,
        center_y=center_y,
    ).validate()
    summary = run_case(p, tempdir / name, MPI.COMM_WORLD, write_fields=False)
    assert summary["converged"] and summary["steps"] == 6
    return summary


def test_stiff_disk_across_the_sliding_boundary(tempdir):
    """A stiff disk (Ca = 1e-5) straddling the top side (centre y = 0.4375, radius 0.1: up to
    y = 0.5375) moves as the centred one, translated and carried by the shear.

    Lees-Edwards frames are invariant under a shift in y with the boost gamma dy, so the
    disk moves at (gamma y_c, 0), turns and stresses the suspension as at the centre. Its
    points beyond the top are evaluated at their images (x - s, y - H) with the jump
    (gamma H, 0). Measured (16 x 16): x velocity 0.43747 (0.4375), |v_y| <= 2.6e-3,
    omega -0.509..-0.498, eta_eff within 1.2e-3 of the centred disk's.
    """
    gamma, yc = 1.0, 0.4375  # 7 fluid cells: the disk sits on the fluid mesh as at the centre
    centred = _disk_run(tempdir, "centred", 0.0)
    across = _disk_run(tempdir, "across", yc)
    track = across["particles"][0]
    c, t = np.array(track["centroid"]), np.array(track["t"])
    assert c[0, 1] + 0.1 > 0.5  # it straddles the top
    v = np.diff(c, axis=0) / np.diff(t)[:, None]
    assert np.abs(v[:, 0] - gamma * yc).max() < 1e-3 * gamma * yc  # continuous, carried
    assert np.abs(v[:, 1]).max() < 1e-2 * gamma * yc
    assert np.allclose(track["omega"][1:], -0.5, atol=0.02)
    e0, e1 = np.array(centred["bulk"]["eta_eff"]), np.array(across["bulk"]["eta_eff"])
    assert np.abs(e1 - e0).max() < 0.05 * (e0.mean() - 1.0)


BAD_PROBLEM = """
import numpy as np
from fsi_dlm.problems import Boundary, NoSlip, Paired, Param, Periodic, Setup, rectangle_fluid

NAME = "bad-periodic"
DESCRIPTION = "a periodic outlet paired with the wall"
PARAMETERS = [Param("fluid", "4x4", "fluid mesh", kind="mesh")]


def build(p, comm):
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (1.0, 1.0)),
        p.fluid,
        [
            Boundary("wall", Paired(), lambda x: np.isclose(x[1], 0.0)),
            Boundary("outlet", Periodic("wall"), lambda x: np.isclose(x[0], 1.0)),
            Boundary("rest", NoSlip(), lambda x: np.isclose(x[0], 0.0) | np.isclose(x[1], 1.0)),
        ],
    )
    return Setup(fluid, [])
"""


def test_periodic_parts_do_not_match_cli(tempdir, capsys):
    """A problem file pairing the outlet with the bottom wall: exit 2, one line, nothing written."""
    path = tempdir / "bad_periodic.py"
    if MPI.COMM_WORLD.rank == 0:
        path.write_text(BAD_PROBLEM)
    MPI.COMM_WORLD.Barrier()
    out = tempdir / "out"
    assert main(["run", "--problem", str(path), "--steady", "--output", str(out)]) == 2
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "periodic parts 'outlet' and 'wall' do not match" in err[0], err
    assert not out.exists()


def test_periodic_couette_poiseuille():
    """A moving top wall (U, 0) on the periodic channel: u = U y + G y (1 - y) / (2 eta) exactly
    (the prescribed velocity lifted through the reduced system)."""
    comm = MPI.COMM_WORLD
    U, G, eta = 0.8, 1.5, 0.7
    fluid = rectangle_fluid(
        comm,
        ((0.0, 0.0), (2.0, 1.0)),
        (8, 4),
        [
            Boundary("bottom", NoSlip(), lambda x: np.isclose(x[1], 0.0)),
            Boundary("top", Velocity((U, 0.0)), lambda x: np.isclose(x[1], 1.0)),
            Boundary("inlet", Paired(), lambda x: np.isclose(x[0], 0.0)),
            Boundary("outlet", Periodic("inlet"), lambda x: np.isclose(x[0], 2.0)),
        ],
        eta=eta,
        body_force=(G, 0.0),
    )
    p = Parameters(problem="periodic-channel", steady=True).validate()
    solver = DLMSolver(p, comm, setup=Setup(fluid, []))
    solver.update_coupling()
    solver.solve(True)
    exact = lambda x: np.vstack([U * x[1] + G / (2 * eta) * x[1] * (1 - x[1]), 0 * x[1]])  # noqa: E731
    err, p_max = _error(solver, exact)
    assert err < 1e-10 and p_max < 1e-10


def test_frame_resume_with_particle(tempdir):
    """A disk across the sliding top, 4 steps at once and 2 + 2 resumed from the checkpoint
    (the shift and the bulk record in its state): the same trajectory and eta_eff to 1e-10."""
    kw = dict(problem="shear-frame", fluid=(16, 16), E=3e4, dt=0.05, center_y=0.4375)
    comm = MPI.COMM_WORLD
    a = run_case(Parameters(**kw, t_end=0.2).validate(), tempdir / "a", comm, write_fields=False)
    run_case(Parameters(**kw, t_end=0.1).validate(), tempdir / "b", comm, write_fields=False)
    b = run_case(
        Parameters(**kw, t_end=0.2).validate(), tempdir / "b", comm, write_fields=False, resume=True
    )
    assert b["resumed_from_step"] == 2 and b["steps"] == 4
    ca, cb = np.array(a["particles"][0]["centroid"]), np.array(b["particles"][0]["centroid"])
    assert ca.shape == cb.shape == (5, 2)
    assert np.abs(ca - cb).max() < 1e-10
    assert np.abs(np.subtract(a["bulk"]["eta_eff"], b["bulk"]["eta_eff"])).max() < 1e-10
