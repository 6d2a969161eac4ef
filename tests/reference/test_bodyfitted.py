# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The generic body-fitted reference (fsi_dlm.reference.bodyfitted) and ``compare``
(fsi_dlm.reference.compare).

Every result is global (the same on all ranks; gmsh meshes on rank 0 only),
so the file also passes under ``mpirun -n 2 python -m mpi4py -m pytest``.

Measured agreement on the channel-bar problem, generic triangle P2-P1 mesh of
size h against the structured Q2-Q1 reference (fsi_dlm.reference.channel_bar) at 40 cells
per unit length and against the shipped one (160 cells per unit length)::

    h          top-left |u|   vs 40     vs 160    max over y >= 0.05: vs 40   vs 160
    0.05       2.2140e-4      -0.98 %   -1.44 %   6.3 %                      6.5 %
    0.025      2.2335e-4      -0.11 %   -0.57 %   0.70 %                     1.0 %
    0.0125     2.2418e-4      +0.27 %   -0.20 %   0.59 %                     0.40 %

(the structured one at 40 is itself -0.46 % off at the corner). The force on
the bar at h = 0.025: (0.711160, -0.104178) against (0.711130, -0.104167) at
40; its y part is ``-0.1`` plus the bottom wall's reaction at the two corners,
of order ``h / 6`` as in the structured grid.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import json

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.cli import commands as cli
from fsi_dlm.reference.bodyfitted import solve
from fsi_dlm.reference.compare import compare, evaluate_p2
from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.spec.conditions import Boundary, Free, NoSlip, Pressure, Traction, Velocity
from fsi_dlm.spec.problem import Setup, Solid, rectangle_fluid
from fsi_dlm.geometry.meshes import side
from fsi_dlm.reference.channel_bar import solve_reference
from fsi_dlm.geometry.shapes import Rectangle

COMM = MPI.COMM_WORLD


def _solid(corners, name="bar", mu=1e5 / 3, mesh_corners=None, pinned="base"):
    shape = Rectangle(corners, (4, 10), name=name)
    sm = Rectangle(mesh_corners or corners, (4, 10), name=name).mesh(COMM)
    return Solid(name, sm.mesh, mu, sm.facet_tags, sm.parts, pinned=pinned, shape=shape)


def _channel_bar(**kw) -> Setup:
    """The paper's channel and bar, as fsi_dlm/problems/channel_bar.py builds them."""
    wall = lambda x: np.isclose(x[1], 0.0) | np.isclose(x[1], 1.0)  # noqa: E731
    fluid = rectangle_fluid(
        COMM,
        ((0.0, 0.0), (1.0, 1.0)),
        (10, 10),  # only its bounding box matters
        [
            Boundary("inlet", Pressure(1.0), side(0, 0.0)),
            Boundary("outlet", Free(), side(0, 1.0)),
            Boundary("wall", NoSlip(), wall),
        ],
    )
    return Setup(fluid, [_solid(((0.4, 0.0), (0.6, 0.5)), **kw)])


@pytest.fixture(scope="module")
def generic():
    return solve(_channel_bar(), 0.025, COMM)


def test_channel_bar_matches_structured_reference(generic):
    structured = solve_reference(Parameters().validate(), 40, COMM)
    side_ = structured["left_side"]
    y, du = np.asarray(side_["y"]), np.asarray(side_["du"])
    (bar,) = generic["solids"]
    u, inside = evaluate_p2(bar.points, bar.cells, bar.displacement, np.c_[np.full_like(y, 0.4), y])
    assert inside.min() > -1e-9  # the left side is in the reference solid
    mag = np.linalg.norm(u, axis=1)
    # measured: top-left -0.11 %, max over y >= 0.05 0.70 %, force x +4e-5
    assert mag[-1] / du[-1] - 1 == pytest.approx(0.0, abs=0.005)
    keep = y >= 0.05
    assert np.max(np.abs(mag[keep] / du[keep] - 1)) < 0.015
    assert mag[0] == pytest.approx(0.0, abs=1e-15)  # pinned
    fx, fy = structured["force_on_bar"]["x"], structured["force_on_bar"]["y"]
    assert bar.force[0] == pytest.approx(fx, rel=1e-3)
    assert bar.force[1] == pytest.approx(fy, rel=0.01)
    assert bar.load[1] == pytest.approx(-0.1, rel=0.005)  # what the bar carries: -dp w / 2
    assert bar.max_displacement == pytest.approx(np.max(mag), rel=1e-12)
    assert generic["dofs"]["solids"] == bar.dofs > 0


def test_parts_by_tag_equal_parts_by_marker(generic):
    """Boundary parts given only by the DLM fluid mesh's facet tags: the same solution."""
    import dataclasses

    setup = _channel_bar()
    fluid = setup.fluid
    fluid.boundaries = [dataclasses.replace(b, marker=None) for b in fluid.boundaries]
    (bar,) = solve(setup, 0.025, COMM)["solids"]
    (ref,) = generic["solids"]
    assert np.allclose(
        bar.displacement, ref.displacement, rtol=0, atol=1e-12 * ref.max_displacement
    )


def test_couette_flow_is_exact():
    """Moving lid, inlet profile, outlet traction, no solid: P2-P1 holds v = U y / H exactly."""
    U, H, eta = 3.0, 1.0, 2.0
    fluid = rectangle_fluid(
        COMM,
        ((0.0, 0.0), (2.0, H)),
        (4, 2),
        [
            Boundary("bottom", NoSlip(), side(1, 0.0)),
            Boundary("top", Velocity((U, 0.0)), side(1, H)),
            Boundary("inlet", Velocity(lambda x: np.stack([U * x[1] / H, 0 * x[1]])), side(0, 0)),
            Boundary("outlet", Traction((0.0, eta * U / H)), side(0, 2.0)),
        ],
        eta=eta,
    )
    result = solve(Setup(fluid, []), 0.25, COMM)
    v, p = result["velocity"], result["pressure"]
    x = v.function_space.tabulate_dof_coordinates()
    err = np.abs(v.x.array.reshape(-1, 2) - np.c_[U * x[:, 1] / H, 0 * x[:, 1]]).max()
    assert COMM.allreduce(err, op=MPI.MAX) < 1e-10
    assert COMM.allreduce(np.abs(p.x.array).max(), op=MPI.MAX) < 1e-10


def test_buoyancy_on_a_pinned_block():
    """Closed box, gravity: the force is g |S| up; with the body force on the solid, u = 0."""
    g = 2.0
    box = rectangle_fluid(
        COMM,
        ((0.0, 0.0), (1.0, 1.0)),
        (2, 2),
        [Boundary("walls", NoSlip(), lambda x: np.full(x.shape[1], True))],
        body_force=(0.0, -g),
    )
    setup = Setup(box, [_solid(((0.4, 0.3), (0.6, 0.5)), name="block", mu=10.0)])
    neutral = solve(setup, 0.1, COMM)
    (block,) = neutral["solids"]
    assert block.force[0] == pytest.approx(0.0, abs=1e-12)
    assert block.force[1] == pytest.approx(g * 0.04, rel=1e-10)
    # the pressure (zero mean: no natural boundary) is hydrostatic
    p = neutral["pressure"]
    y = p.function_space.tabulate_dof_coordinates()[:, 1]
    y_mean = (0.5 - 0.04 * 0.4) / 0.96
    assert COMM.allreduce(np.abs(p.x.array + g * (y - y_mean)).max(), op=MPI.MAX) < 1e-10
    (lifted,) = solve(setup, 0.1, COMM, solid_body_force=False)["solids"]
    assert lifted.max_displacement > 1e-4  # measured 8.2e-4
    assert block.max_displacement < 1e-10 * lifted.max_displacement


def test_bad_setups():
    def setup(*solids):
        return Setup(_channel_bar().fluid, list(solids))

    with pytest.raises(ConfigError, match="'bar': is not pinned"):
        solve(setup(_solid(((0.4, 0.0), (0.6, 0.5)), pinned=None)), 0.1, COMM)
    shapeless = _solid(((0.4, 0.0), (0.6, 0.5)))
    shapeless.shape = None
    with pytest.raises(ConfigError, match="'bar': has no shape"):
        solve(setup(shapeless), 0.1, COMM)
    with pytest.raises(ConfigError, match="overlap"):
        solve(
            setup(_solid(((0.4, 0.0), (0.6, 0.5))), _solid(((0.5, 0.0), (0.7, 0.5)), "b")),
            0.1,
            COMM,
        )
    with pytest.raises(ConfigError, match="'bar': not inside"):
        solve(setup(_solid(((0.9, 0.0), (1.2, 0.5)))), 0.1, COMM)
    moved = _solid(((0.4, 0.0), (0.6, 0.5)), mesh_corners=((0.4, 0.1), (0.6, 0.5)))
    with pytest.raises(ConfigError, match="pinned part 'base'"):
        solve(setup(moved), 0.1, COMM)


# -- the commands ---------------------------------------------------------------------------
def test_reference_command_and_compare(tempdir):
    out = tempdir / "ref"
    args = ["reference", "--problem", "channel-bar", "--h", "0.1", "--output", str(out), "--quiet"]
    assert cli.main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["problem"] == "channel-bar" and summary["parameters"]["dp"] == 1.0
    assert summary["mesh"]["h"] == 0.1
    (bar,) = summary["solids"]
    assert bar["name"] == "bar" and bar["file"] == "solid_bar.h5" and bar["dofs"] > 0
    assert bar["force"]["x"] > 0.5 and bar["max_displacement"] > 1e-4
    assert (out / "solid_bar.xdmf").is_file()
    # a reference compared with itself: the P1 vertex values are the P2 field there
    assert cli.main(["compare", str(out), str(out)]) == 0
    (same,) = json.loads((out / "compare.json").read_text())["solids"]
    assert same["name"] == "bar" and same["max_rel"] < 1e-12
    assert cli.main(["reference", "--dp", "2", "--problem", "channel-bar"]) == 2
    assert cli.main(["reference", "--h", "0.1"]) == 2
    assert cli.main(["reference", "--problem"]) == 2
    assert cli.main(["reference", "--problem", "channel-bar", "--h", "-1"]) == 2


def _field(x):
    """A quadratic field: P2 holds it exactly."""
    return np.c_[x[:, 0] ** 2 + 0.5 * x[:, 1], x[:, 0] * x[:, 1] - 0.2]


def _p2_square(n: int):
    """The unit square in 2 n^2 triangles with P2 nodes, cells ordered v0 v1 v2 m12 m02 m01."""
    k = 2 * n + 1
    idx = np.arange(k * k).reshape(k, k)  # [i, j]: x = i / 2n, y = j / 2n
    points = np.c_[np.repeat(np.arange(k), k), np.tile(np.arange(k), k)] / (2 * n)
    cells = []
    for i in range(0, 2 * n, 2):
        for j in range(0, 2 * n, 2):
            a, b, c, d = (i, j), (i + 2, j), (i + 2, j + 2), (i, j + 2)
            for v0, v1, v2 in ((a, b, c), (a, c, d)):
                mid = [
                    ((p[0] + q[0]) // 2, (p[1] + q[1]) // 2)
                    for p, q in ((v1, v2), (v0, v2), (v0, v1))
                ]
                cells.append([idx[v] for v in (v0, v1, v2, *mid)])
    return points, np.array(cells), _field(points)


def test_evaluate_p2_is_exact():
    points, cells, values = _p2_square(6)
    x = np.random.default_rng(1).random((200, 2))
    x = np.vstack([x, [[0.0, 0.0], [1.0, 1.0], [0.5, 1.0 + 1e-3]]])  # corners, just outside
    f, inside = evaluate_p2(points, cells, values, x)
    assert np.allclose(f, _field(x), rtol=0, atol=1e-12)
    assert inside[:-1].min() >= -1e-12 and -0.1 < inside[-1] < 0


def _write_h5(path, geometry, u, solid=None):
    import h5py

    with h5py.File(path, "w") as f:
        f["Mesh/solid/geometry"] = geometry
        f["Mesh/solid/topology"] = np.zeros((1, 4), dtype=np.int64)
        f["Function/displacement/0"] = np.c_[u, np.zeros(len(u))]
        if solid is not None:
            f.attrs["solid"] = solid


def _folders(tempdir, names=("bar",), run_names=None, shift=0.0):
    """A reference with the quadratic field per solid, and a run with one node 10 % off."""
    import h5py

    run, ref = tempdir / "run", tempdir / "ref"
    g = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5)), -1).reshape(-1, 2)
    u = _field(g)
    u[12] *= 1.1  # the centre node (0.5, 0.5)
    expected = 0.1 * np.linalg.norm(u[12] / 1.1) / np.linalg.norm(u, axis=1).max()
    if COMM.rank == 0:
        run.mkdir()
        ref.mkdir()
        points, cells, values = _p2_square(3)
        solids = [{"name": n, "file": f"solid_{n}.h5"} for n in names]
        (ref / "summary.json").write_text(json.dumps({"solids": solids}))
        for n in names:
            with h5py.File(ref / f"solid_{n}.h5", "w") as f:
                f["P2/points"], f["P2/cells"], f["P2/displacement"] = points, cells, values
        run_names = list(names) if run_names is None else run_names
        summary = {"solids": [{"name": n} for n in run_names]} if len(run_names) > 1 else {}
        (run / "summary.json").write_text(json.dumps(summary))
        if len(run_names) == 1:
            _write_h5(run / "solid.h5", g + shift, u)
        for k, n in enumerate(run_names if len(run_names) > 1 else []):
            _write_h5(run / (f"solid_{n}.h5" if k == 0 else f"solid_{k}.h5"), g + shift, u, n)
    COMM.Barrier()
    return run, ref, expected


def test_compare_known_difference(tempdir):
    run, ref, expected = _folders(tempdir)
    assert cli.main(["compare", str(run), str(ref)]) == 0
    (s,) = json.loads((run / "compare.json").read_text())["solids"]
    assert s["name"] == "bar" and s["nodes"] == 25
    assert s["max_rel"] == pytest.approx(expected, rel=1e-10)
    assert s["max_rel_vector"] == pytest.approx(expected, rel=1e-10)


def test_compare_several_solids(tempdir):
    # the second run file is found by its ``solid`` attribute only
    run, ref, expected = _folders(tempdir, names=("a", "b"))
    result = compare(run, ref)
    assert [s["name"] for s in result["solids"]] == ["a", "b"]
    assert all(s["max_rel"] == pytest.approx(expected, rel=1e-10) for s in result["solids"])


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("no run", "run = .*: no such folder"),
        ("no summary", "has no summary.json"),
        ("plain reference", "not a folder of `reference --problem`"),
        ("other names", "solid 'c' of the run: not in the reference"),
        ("moved", "lies outside the reference solid"),
        ("no file", "no file of solid 'b'"),
    ],
)
def test_compare_bad_input(tempdir, kind, message):
    run, ref, _ = _folders(
        tempdir,
        names=("a", "b") if kind in ("other names", "no file") else ("bar",),
        run_names=["a", "c"] if kind == "other names" else None,
        shift=2.0 if kind == "moved" else 0.0,
    )
    if COMM.rank == 0:
        if kind == "no summary":
            (run / "summary.json").unlink()
        if kind == "plain reference":
            (ref / "summary.json").write_text(json.dumps({"top_left": {}}))
        if kind == "no file":
            (run / "solid_1.h5").unlink()
    COMM.Barrier()
    with pytest.raises(ConfigError, match=message):
        compare(tempdir / "nothing" if kind == "no run" else run, ref)
    assert cli.main(["compare", str(tempdir / "nothing"), str(ref)]) == 2
