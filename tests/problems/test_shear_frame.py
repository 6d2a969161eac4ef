"""Suspensions in the sliding bi-periodic frame: ``shear-frame --particles N``.

Several free particles, each its own solid, repelled from each other and
from their periodic images by the collision force of Glowinski et al. (Int.
J. Multiphase Flow 25, 1999) as a uniform body force. References: two disks
on colliding streamlines pass each other with a gap and leave on streamlines
further apart than they came (the irreversible cross-stream displacement of
a collision with a short-range repulsion, da Cunha and Hinch, J. Fluid Mech.
309, 1996); the bulk stress does not depend on which image of a particle its
mesh sits at (Lees-Edwards invariance: the fluid sees the same points);
overlap stops the run; bad input is refused in one line, exit 2.
"""

from mpi4py import MPI

import numpy as np
import pytest

from fsi_dlm.cli import main
from fsi_dlm.diagnostics.bulk import bulk_stress
from fsi_dlm.diagnostics.particles import measure
from fsi_dlm.engine.solver import DLMSolver
from fsi_dlm.problems import shear_frame
from fsi_dlm.problems.parameters import Parameters


def _pair(at, **kw) -> tuple[DLMSolver, object]:
    p = Parameters(problem="shear-frame", particles=2, radius=0.1, **kw).validate()
    setup = shear_frame.build(p, MPI.COMM_WORLD, at=np.asarray(at, dtype=float))
    return DLMSolver(p, MPI.COMM_WORLD, setup=setup), setup.forces


def test_two_disks_collide_and_pass_without_overlap():
    """Disks at (-0.13, 0.06) and (0.13, -0.06), radius 0.1, on streamlines 0.12 apart (less
    than a diameter): they meet, pass each other (x order reversed) with a gap, and leave on
    streamlines further apart. Measured (16 x 16, dt = 0.1, t = 2.6): closest gap 0.058
    (within the repulsion's range 0.094), y separation 0.12 -> 0.25."""
    solver, forces = _pair([[-0.13, 0.06], [0.13, -0.06]], fluid=(16, 16), E=3e4, dt=0.1, t_end=2.6)
    result = solver.run()
    assert result.converged, result.reason
    c = np.array([measure(b.u)["centroid"] for b in solver.solids])
    assert c[0, 0] > c[1, 0]  # they passed each other
    assert c[0, 1] - c[1, 1] > 0.2  # and left on streamlines further apart than the 0.12
    assert 0.0 < forces.closest < forces.rho  # no contact, and the repulsion acted
    solver.close()


def test_bulk_stress_independent_of_the_image():
    """A repelling pair 0.22 apart across the top side, the upper disk's mesh at (0, 0.55)
    (above the frame) or at its image (0, -0.45): the same bulk stress (the interparticle
    force's virial with the nearest-image separation; without the correction the two
    differed by F_y H / |Omega| in sigma_yy)."""
    bulk = []
    for y in (0.55, -0.45):
        solver, _ = _pair([[0.0, 0.33], [0.0, y]], fluid=(16, 16), E=3e4, dt=0.02, t_end=0.02)
        assert solver.run().converged
        assert np.abs(solver.solids[0].force.value).max() > 0  # they repel
        bulk.append(bulk_stress(solver))
        solver.close()
    assert np.abs(bulk[0] - bulk[1]).max() < 1e-8 * np.abs(bulk[0]).max()


def test_overlap_stops_the_run():
    """Disks at (0, 0.45) and (0, -0.45) overlap through the top side (their images 0.1
    apart, radii 0.1): the run stops before its first step, saying which and why."""
    solver, _ = _pair([[0.0, 0.45], [0.0, -0.45]], fluid=(16, 16), dt=0.02, t_end=0.04)
    result = solver.run()
    assert not result.converged and result.steps == 0
    assert "'particle1' and 'particle2' overlap" in result.reason
    solver.close()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--particles", "4", "--area-fraction", "0.7"],
            "area_fraction = 0.7: must be in (0, 0.6]",
        ),
        (["--particles", "4", "--area-fraction", "0"], "area_fraction = 0.0: must be"),
        (
            ["--particles", "4", "--area-fraction", "0.2", "--radius", "0.1"],
            "radius = 0.1: inconsistent with area_fraction = 0.2",
        ),
        (["--particles", "3", "--radius", "0.3"], "after 20000 tries"),
        (["--particles", "2", "--radius", "0.6"], "smaller than a particle"),
        (["--particles", "-1"], "particles = -1"),
        (["--particles", "0", "--area-fraction", "0.1"], "given with particles = 0"),
    ],
)
def test_bad_suspension_one_line(tempdir, capsys, args, message):
    """Bad particle counts, area fractions and sizes: exit 2, one line, nothing written."""
    out = tempdir / "out"
    assert main(["run", "--problem", "shear-frame", *args, "--output", str(out)]) == 2
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("particles", ["1", "2"])
def test_negative_seed_refused(tempdir, capsys, particles):
    """``--seed -5``: exit 2 and one line naming the value, before anything is written (numpy's
    generator would refuse it only when placing two or more particles, in a traceback)."""
    out = tempdir / "out"
    args = ["run", "--problem", "shear-frame", "--particles", particles, "--seed", "-5"]
    assert main([*args, "--output", str(out)]) == 2
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("fsi_dlm: error: seed = -5: "), err
    assert not out.exists()


def test_placed_at_the_area_fraction():
    """``--particles 5 --area-fraction 0.2 --seed 3``: five solids at suspension.place's
    centres, their meshed area within 3 % below 0.2 (polygonal disks are a little smaller:
    0.194 with cells of 1.5 fluid cells on 32 x 32, 0.180 on 16 x 16)."""
    p = Parameters(
        problem="shear-frame", particles=5, area_fraction=0.2, seed=3, fluid=(32, 32)
    ).validate()
    setup = p.build(MPI.COMM_WORLD)
    assert [s.name for s in setup.solids] == [f"particle{i}" for i in range(1, 6)]
    assert setup.forces is not None and all(s.loaded for s in setup.solids)
    from dolfinx.fem import Function, functionspace

    area, centres = 0.0, []
    for s in setup.solids:
        u = Function(functionspace(s.mesh, ("Lagrange", 1, (2,))))
        m = measure(u)
        area += m["area"]
        centres.append(m["centroid"])
    expected = shear_frame.centres(p)
    assert np.allclose(centres, expected, atol=1e-10)
    assert 0.97 * 0.2 < area < 0.2, area


def test_suspension_resume(tempdir):
    """Four disks (phi = 0.3): three steps at once, or two and a resumed third: the same
    centroids and bulk stress (the forces are a function of the state; the shift is in it)."""
    from fsi_dlm.simulation.case import run_case

    kw = dict(problem="shear-frame", particles=4, area_fraction=0.3, seed=1, fluid=(16, 16))
    kw.update(E=3e4, dt=0.05)
    whole = run_case(
        Parameters(**kw, t_end=0.15).validate(), tempdir / "a", MPI.COMM_WORLD, write_fields=False
    )
    run_case(
        Parameters(**kw, t_end=0.1).validate(), tempdir / "b", MPI.COMM_WORLD, write_fields=False
    )
    again = run_case(
        Parameters(**kw, t_end=0.15).validate(),
        tempdir / "b",
        MPI.COMM_WORLD,
        write_fields=False,
        resume=True,
    )
    assert whole["converged"] and again["converged"] and again["steps"] == 3
    c1 = np.array([r["centroid"][-1] for r in whole["particles"]])
    c2 = np.array([r["centroid"][-1] for r in again["particles"]])
    assert np.abs(c1 - c2).max() < 1e-10
    e1, e2 = whole["bulk"]["eta_eff"], again["bulk"]["eta_eff"]
    assert len(e2) == 3 and np.allclose(e1, e2, rtol=0, atol=1e-9)


@pytest.mark.parametrize("nodes", ["eccentric", "arc"])
def test_frame_ellipse_node_spacing(nodes):
    """An ellipse in the frame is meshed as in ``shear-particle``: boundary nodes evenly in
    the eccentric angle by default, so its second moments keep the axes ratio exactly
    (tests/geometry/test_shapes.py; the arc-length spacing blunts the ends: -1 % at aspect 3)."""
    import ufl
    from dolfinx import fem

    kw = {} if nodes == "eccentric" else {"solid_nodes": "arc"}
    # solid_h: that of tests/geometry/test_shapes.py, where gmsh spaces the nodes as asked (on much
    # coarser meshes it spaces them only roughly so)
    p = Parameters(
        problem="shear-frame",
        particles=1,
        shape="ellipse",
        aspect=3.0,
        radius=0.15,
        solid_h=0.0234375,
        **kw,
    ).validate()
    shape = shear_frame.shape(p)
    assert shape.nodes == nodes
    sm = shape.mesh(MPI.COMM_WORLD)
    x = ufl.SpatialCoordinate(sm.mesh)  # the ellipse at the centre, its major axis along x
    dx = ufl.dx(domain=sm.mesh, metadata={"quadrature_degree": 4})
    m = [MPI.COMM_WORLD.allreduce(fem.assemble_scalar(fem.form(f * f * dx))) for f in x]
    ratio = float(np.sqrt(m[0] / m[1]))
    if nodes == "eccentric":
        assert ratio == pytest.approx(3.0, rel=1e-10)
    else:
        assert abs(ratio / 3.0 - 1.0) > 5e-3


def test_newton_steps_start_from_the_last_increments():
    """Four nearly rigid disks (Ca = 1e-3) on the Krylov path, 6 steps: after the first step,
    Newton's iteration starts from the last step's increments and stops at its fourth solve
    (measured 25 Newton solves, 39 Krylov iterations). From zero increments, or with the
    schedule's fourth solve (rtol 1e-3 ** 4 = 1.0000000000000002e-12) not counted as one at
    the loop's 1e-12, it took 30 and 72."""
    p = Parameters(
        problem="shear-frame",
        particles=4,
        area_fraction=0.2,
        seed=0,
        fluid=(16, 16),
        E=3e3,
        dt=0.05,
        t_end=0.3,
    ).validate()
    s = DLMSolver(p, MPI.COMM_WORLD)
    try:
        result = s.run()
        assert result.converged and result.steps == 6 and s.schur is None
        assert s.newton_iterations <= 5 + 4 * (result.steps - 1)
        assert s.krylov_iterations < 55
    finally:
        s.close()
