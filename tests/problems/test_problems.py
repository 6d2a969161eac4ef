# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Problems as plug-ins: loading, options, several solids, gmsh solids, bad input.

References: the built-in channel-bar result (a gmsh mesh of the same bar must
reproduce it to round-off: the same discrete problem, nodes numbered
otherwise), a serial solve of the same problem (parallel results equal it to
round-off), and the problem files' own declarations. Every check compares
global quantities, so the file runs unchanged under ``mpirun -n 2``.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import json
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.problems.parameters import Parameters, load_toml
from fsi_dlm import problems
from fsi_dlm.cli import main
from fsi_dlm.errors import ConfigError
from fsi_dlm.diagnostics.profiles import left_side
from fsi_dlm.geometry.shapes import write_rectangle_msh
from fsi_dlm.engine.solver import DLMSolver

DEMOS = Path(__file__).resolve().parents[2] / "demos"
COMM = MPI.COMM_WORLD


def _write(path: Path, text: str) -> Path:
    if COMM.rank == 0:
        path.write_text(text)
    COMM.Barrier()
    return path


def _error(capsys) -> str:
    """The one line the command printed on stderr (rank 0; empty elsewhere)."""
    if COMM.rank != 0:
        return ""
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def _solve(params: Parameters, comm=COMM) -> DLMSolver:
    s = DLMSolver(params, comm)
    r = s.run()
    assert r.converged, r.reason
    return s


def _displacements(s: DLMSolver) -> list[np.ndarray]:
    """Each solid's nodal displacement, sorted by node coordinates (gathered on every rank)."""
    out = []
    for b in s.solids:
        n = b.W.dofmap.index_map.size_local
        x = np.concatenate(s.comm.allgather(b.W.tabulate_dof_coordinates()[:n, :2]))
        u = np.concatenate(s.comm.allgather(b.u.x.array.reshape(-1, 2)[:n]))
        out.append(u[np.lexsort((np.round(x[:, 1], 10), np.round(x[:, 0], 10)))])
    return out


# -- listing and options ---------------------------------------------------------------
def test_problems_command_lists_builtins(capsys):
    assert main(["problems"]) == 0
    if COMM.rank == 0:
        out = capsys.readouterr().out
        assert out.splitlines()[0].startswith("channel-bar")


def test_problem_options_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--problem", str(DEMOS / "two_bars.py"), "--help"])
    if COMM.rank == 0:
        out = capsys.readouterr().out
        assert "--solid-h" in out and "options of the problem 'two-bars'" in out
        assert "--bar-width" not in out  # the channel-bar's options are not offered


# -- loading errors ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "no such file"),
        ("NAME = 'x'\ndef build(p, comm:\n", "syntax error at line 2"),
        ("NAME = 'x'\nDESCRIPTION = 'y'\nPARAMETERS = []\n", "does not define build"),
        ("import no_such_module_here\n", "importing it failed at line 1"),
    ],
)
def test_bad_problem_file(text, message, tempdir, capsys):
    path = tempdir / "user_problem.py"
    if text is not None:
        _write(path, text)
    out = tempdir / "out"
    assert main(["run", "--problem", str(path), "--output", str(out)]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert message in err and str(path) in err, err
    assert not out.exists()


def test_unknown_problem_lists_known(capsys, tempdir):
    assert main(["run", "--problem", "no-such-problem", "--output", str(tempdir / "o")]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert "no-such-problem" in err and "channel-bar" in err


def test_problem_parameter_of_wrong_type(capsys, tempdir):
    args = ["run", "--problem", str(DEMOS / "two_bars.py"), "--solid-h", "fine"]
    assert main([*args, "--output", str(tempdir / "o")]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert "solid_h = 'fine': must be a number" in err


def _integer_parameters() -> list[tuple[str, str]]:
    """(problem, parameter) for every ``int`` parameter of the built-in problems."""
    found = []
    for name in problems.BUILTIN:
        found += [(name, q.name) for q in problems.load(name).PARAMETERS if q.kind == "int"]
    return found


@pytest.mark.parametrize(("problem", "name"), _integer_parameters())
def test_negative_integer_parameter_refused(problem, name, capsys, tempdir):
    """The built-ins' integer parameters (a count, a seed) refuse -5 in one line naming it,
    exit 2, before anything is written (numpy would refuse a negative seed in a traceback)."""
    out = tempdir / "o"
    option = "--" + name.replace("_", "-")
    assert main(["run", "--problem", problem, option, "-5", "--output", str(out)]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert err.startswith(f"fsi_dlm: error: {name} = -5: "), err
    assert not out.exists()


def test_problem_table_round_trip(tempdir):
    """config.toml holds the problem in a [problem] table; rerunning it resolves the same."""
    out = tempdir / "out"
    args = ["--fluid", "10x10", "--solid-h", "0.1", "--steady", "--no-fields"]
    assert main(["run", "--problem", str(DEMOS / "two_bars.py"), *args, "--output", str(out)]) == 0
    text = (out / "config.toml").read_text()
    assert "[problem]" in text and 'name = "' in text
    again = Parameters.from_dict(load_toml(out / "config.toml"))
    summary = json.loads((out / "summary.json").read_text())
    assert again.to_dict() == summary["parameters"]
    assert [s["name"] for s in summary["solids"]] == ["upstream", "downstream"]


# -- several solids, serial == parallel ----------------------------------------------------
@pytest.fixture(scope="module")
def two_bars():
    p = Parameters(problem=str(DEMOS / "two_bars.py"), fluid=(20, 20), solid_h=0.05, steady=True)
    return _solve(p.validate())


def test_two_bars_bend_downstream(two_bars):
    s = two_bars
    assert [b.name for b in s.solids] == ["upstream", "downstream"]
    tops = []
    for b, u in zip(s.solids, _displacements(s), strict=True):
        assert np.all(u[:, 0] > -1e-12), b.name  # pushed downstream
        tops.append(np.linalg.norm(u, axis=1).max())
    assert tops[0] > 2 * tops[1]  # the taller bar, in the stronger flow, moves more


@pytest.mark.skipif(COMM.size == 1, reason="compares a parallel run with a serial one")
def test_two_bars_parallel_equals_serial(two_bars):
    p = Parameters(problem=str(DEMOS / "two_bars.py"), fluid=(20, 20), solid_h=0.05, steady=True)
    serial = _solve(p.validate(), MPI.COMM_SELF)
    for a, b in zip(_displacements(two_bars), _displacements(serial), strict=True):
        assert np.max(np.abs(a - b)) < 1e-8 * np.max(np.abs(b))


def test_dome_converges_and_bends(capsys):
    p = Parameters(problem=str(DEMOS / "dome.py"), fluid=(20, 20), solid_h=0.1, steady=True)
    s = _solve(p.validate())
    (u,) = _displacements(s)
    assert np.linalg.norm(u, axis=1).max() > 0 and u[:, 0].max() > 0
    if COMM.size > 1:
        serial = _solve(p.validate(), MPI.COMM_SELF)
        (v,) = _displacements(serial)
        assert np.max(np.abs(u - v)) < 1e-8 * np.max(np.abs(v))


# -- a gmsh solid ---------------------------------------------------------------------------
def test_gmsh_bar_reproduces_builtin(tempdir):
    """A .msh of the paper's bar (same nodes, gmsh numbering) gives the built-in result."""
    msh = tempdir / "bar.msh"
    if COMM.rank == 0:
        write_rectangle_msh(msh, ((0.4, 0.0), (0.6, 0.5)), (2, 10))
    COMM.Barrier()
    for steady in (True, False):
        base = Parameters(fluid=(20, 20), solid=(2, 10), steady=steady).validate()
        ref = left_side(_solve(base).u, 0.4)
        p = Parameters(fluid=(20, 20), solid_mesh=str(msh), steady=steady).validate()
        got = left_side(_solve(p).u, 0.4)
        assert got["y"] == pytest.approx(ref["y"], abs=1e-12)
        for k in ("ux", "uy"):
            err = np.max(np.abs(np.subtract(got[k], ref[k]))) / np.max(np.abs(ref["du"]))
            assert err < 1e-10, (steady, k, err)


# -- bad input -------------------------------------------------------------------------------
OUTSIDE = """
import numpy as np
from fsi_dlm.problems import Boundary, Free, NoSlip, Param, Pressure, Rectangle, Setup, Solid
from fsi_dlm.problems import rectangle_fluid
NAME, DESCRIPTION, PARAMETERS = "bad", "bad solids", []
BOXES = {boxes}
def build(p, comm):
    fluid = rectangle_fluid(comm, ((0, 0), (1, 1)), (10, 10), [
        Boundary("in", Pressure(1.0), lambda x: np.isclose(x[0], 0)),
        Boundary("out", Free(), lambda x: np.isclose(x[0], 1)),
        Boundary("wall", NoSlip(), lambda x: np.isclose(x[1], 0) | np.isclose(x[1], 1))])
    solids = []
    for i, box in enumerate(BOXES):
        m = Rectangle(box, (2, 4), name=f"s{{i}}").mesh(comm)
        solids.append(Solid(f"s{{i}}", m.mesh, 1e4, m.facet_tags, m.parts, pinned="base"))
    return Setup(fluid, solids)
"""


@pytest.mark.parametrize(
    ("boxes", "message"),
    [
        ([((0.8, 0.0), (1.2, 0.5))], "solid 's0': node"),
        ([((0.2, 0.0), (0.4, 0.5)), ((0.3, 0.0), (0.5, 0.4))], "solids 's0' and 's1' overlap"),
    ],
)
def test_bad_solids(boxes, message, tempdir, capsys):
    path = _write(tempdir / "bad_solids.py", OUTSIDE.format(boxes=boxes))
    out = tempdir / "out"
    assert main(["run", "--problem", str(path), "--output", str(out)]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert message in err, err
    assert not out.exists()


def test_msh_without_base(tempdir, capsys):
    msh = tempdir / "nobase.msh"
    if COMM.rank == 0:
        import gmsh

        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("nobase")
        s = gmsh.model.occ.addRectangle(0.4, 0.0, 0, 0.2, 0.5)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [s], name="solid")
        gmsh.option.setNumber("Mesh.RecombineAll", 1)
        gmsh.model.mesh.generate(2)
        gmsh.write(str(msh))
        gmsh.finalize()
    COMM.Barrier()
    out = tempdir / "out"
    assert main(["run", "--solid-mesh", str(msh), "--output", str(out)]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert "base" in err and "nobase.msh" in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    "command",
    [["run", "--fluid", "10x10", "--solid", "2x10"], ["study", "mesh"], ["convergence"]],
)
def test_output_folder_that_cannot_be_created(command, capsys):
    assert main([*command, "--output", "/proc/x"]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert "output = '/proc/x': cannot be created" in err, err


def test_huge_mesh_refused_before_building(capsys, tempdir):
    out = tempdir / "o"
    assert main(["run", "--fluid", "100000x100000", "--output", str(out)]) == 2
    err = _error(capsys)
    if COMM.rank == 0:
        assert "fluid mesh 100000x100000" in err and "GB this machine has" in err, err
    assert not out.exists()


def test_loader_rejects_bad_parameters_list(tempdir):
    path = _write(
        tempdir / "p.py", "NAME='p'\nDESCRIPTION='d'\nPARAMETERS=[1]\ndef build(p, c): 0\n"
    )
    with pytest.raises(ConfigError, match="PARAMETERS must be a list"):
        problems.load(str(path))


GMSH_CHANNEL = """
import numpy as np
from fsi_dlm.problems import SETS, Free, NoSlip, Param, Pressure, Setup, Solid, msh_fluid, Rectangle
NAME, DESCRIPTION = "gmsh-channel", "the paper's channel read from a .msh file"
PARAMETERS = [Param("mesh_file", None, "the channel", kind="path")]
def build(p, comm):
    fluid = msh_fluid(comm, p.mesh_file, {"inlet": Pressure(1.0), "outlet": Free(),
                                          "wall": NoSlip()})
    m = Rectangle(((0.4, 0.0), (0.6, 0.5)), (2, 10), name="bar").mesh(comm)
    return Setup(fluid, [Solid("bar", m.mesh, 1e5 / 3, m.facet_tags, m.parts, pinned="base",
                               distributed=SETS[p.set][0], fluid_stress=SETS[p.set][1])])
"""


def _channel_msh(path: Path, n: int) -> None:
    """The unit square as n x n transfinite quadrilaterals (the nodes of create_rectangle)."""
    import gmsh

    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("channel")
    s = gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
    gmsh.model.occ.synchronize()
    curves = [c for _, c in gmsh.model.getBoundary([(2, s)], oriented=False)]
    parts = {"inlet": [], "outlet": [], "wall": []}
    for c in curves:
        x0, _, _, x1, _, _ = gmsh.model.getBoundingBox(1, c)  # boxes are padded by ~1e-7
        key = "inlet" if x1 < 1e-6 else "outlet" if x0 > 1 - 1e-6 else "wall"
        parts[key].append(c)
        gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
    for tag, (name, cs) in enumerate(parts.items(), start=1):
        gmsh.model.addPhysicalGroup(1, cs, tag=tag, name=name)
    gmsh.model.addPhysicalGroup(2, [s], tag=1, name="fluid")
    gmsh.model.mesh.setTransfiniteSurface(s)
    gmsh.model.mesh.setRecombine(2, s)
    gmsh.model.mesh.generate(2)
    gmsh.write(str(path))
    gmsh.finalize()


@pytest.mark.parametrize("set_", ["D_V", "B_SV"])
def test_gmsh_fluid_mesh_reproduces_builtin(set_, tempdir):
    """A .msh channel with the nodes of the built-in one gives the built-in result."""
    msh = tempdir / "channel.msh"
    if COMM.rank == 0:
        _channel_msh(msh, 20)
    COMM.Barrier()
    path = _write(tempdir / "gmsh_channel.py", GMSH_CHANNEL)
    ref = left_side(
        _solve(Parameters(fluid=(20, 20), solid=(2, 10), set=set_, steady=True).validate()).u, 0.4
    )
    p = Parameters(problem=str(path), mesh_file=str(msh), set=set_, steady=True).validate()
    got = left_side(_solve(p).u, 0.4)
    for k in ("ux", "uy"):
        assert np.max(np.abs(np.subtract(got[k], ref[k]))) < 1e-10 * np.max(ref["du"]), k


def test_gmsh_fluid_mesh_missing_group(tempdir):
    from fsi_dlm.problems import NoSlip, msh_fluid

    msh = tempdir / "channel.msh"
    if COMM.rank == 0:
        _channel_msh(msh, 4)
    COMM.Barrier()
    with pytest.raises(ConfigError, match="lid"):
        msh_fluid(COMM, msh, {"lid": NoSlip()})
