# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The body-fitted reference solver (fsi_dlm.reference.channel_bar) against the shipped profile.

Every result is global (the same on all ranks), so the file passes unchanged
under ``mpirun -n 2 python -m mpi4py -m pytest tests/reference/test_channel_bar.py``;
there, ``test_parallel_equals_serial`` compares the distributed solve with a
serial one on each rank.

Tolerances come from the grid study against
``fsi_dlm/reference/data/bodyfitted_base.json`` (Taylor-Hood in both problems, measured
serial and with 2, 3, 5 ranks)::

    cells/unit   top-left |u|   error     max error, y >= 0.05   force x    force y
    20           2.2203e-4      -1.16 %   7.7 % (at y = 0.05)    -0.08 %    +7.2 %
    40           2.2359e-4      -0.46 %   0.91 %                 -0.03 %    +3.1 %
    80           2.2429e-4      -0.15 %   0.26 %                 -0.01 %    +1.0 %
    160          2.2463e-4      3e-8      3e-8                   3e-14      3e-13

(160 is the reference's own grid: it is reproduced to round-off.) The
y-force is ``-0.1 - 1/(6 N)`` exactly: the two bottom corners of the bar are
bar-surface nodes that also carry the bottom wall's pressure reaction over
their basis functions' support, ``(p(x0) + p(x1)) h / 6``, as in the
reference. With the Q2-P1disc fluid the top-left error is -0.49 % at 20.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import json

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.cli import commands as cli
from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.channel_bar import compare_with_reference, create_meshes, solve_reference
from fsi_dlm.reference.base_profile import bodyfitted_base


@pytest.fixture(scope="module")
def reference():
    return bodyfitted_base()


@pytest.fixture(scope="module")
def result40():
    return solve_reference(Parameters().validate(), 40, MPI.COMM_WORLD)


def _same_on_all_ranks(value) -> bool:
    text = json.dumps(value, sort_keys=True)
    return all(t == text for t in MPI.COMM_WORLD.allgather(text))


def test_profile_against_reference(result40, reference):
    side = result40["left_side"]
    assert len(side["y"]) == 2 * 40 * 0.5 + 1  # vertices and edge midpoints of Q2
    assert np.all(np.diff(side["y"]) > 0)
    assert side["y"][0] == pytest.approx(0.0, abs=1e-12)
    assert side["y"][-1] == pytest.approx(0.5)
    for k in ("ux", "uy", "du", "eps11", "eps22"):
        assert len(side[k]) == len(side["y"])
    assert side["du"][0] == pytest.approx(0.0, abs=1e-14)  # pinned
    err = compare_with_reference(result40, reference)
    # measured at 40 cells/unit: top-left -0.46 %, profile 0.91 %, force x -0.03 %, y +3.1 %
    assert abs(err["top_left"]) < 0.01
    assert err["max_profile"] < 0.02
    assert abs(err["force_x"]) < 1e-3
    assert result40["force_on_bar"]["y"] == pytest.approx(-0.1 - 1 / (6 * 40), rel=1e-6)
    # the pinned corners' share goes to the support: the solid carries the rest
    assert result40["load_on_solid"]["y"] == pytest.approx(-0.1, rel=1e-6)
    top = result40["top_left"]
    assert top["du"] == pytest.approx(side["du"][-1])
    assert top["ux"] > 0 and top["uy"] > 0  # pushed downstream, and up


def test_dofs_and_strains(result40):
    d = result40["dofs"]
    # Q2 nodes of the 41x41 grid minus those strictly inside or under the bar
    assert d["fluid_velocity"] == 2 * (81 * 81 - 15 * 40)
    assert d["fluid_pressure"] == 41 * 41 - 7 * 20
    assert d["solid_displacement"] == 2 * 17 * 41
    assert d["total"] == d["fluid"] + d["solid"]
    side = result40["left_side"]
    # incompressible: eps11 + eps22 ~ 0 away from the corners
    e11, e22, y = (np.asarray(side[k]) for k in ("eps11", "eps22", "y"))
    mid = (y > 0.1) & (y < 0.4)
    assert np.max(np.abs(e11[mid] + e22[mid])) < 0.05 * np.max(np.abs(e22[mid]))
    assert "total_s" in result40["timings"]


def test_results_global(result40):
    assert _same_on_all_ranks({k: result40[k] for k in ("left_side", "force_on_bar", "dofs")})


def test_parallel_equals_serial():
    params = Parameters().validate()
    par = solve_reference(params, 20, MPI.COMM_WORLD)
    ser = solve_reference(params, 20, MPI.COMM_SELF)
    assert par["dofs"] == ser["dofs"]
    for k in ("y", "ux", "uy", "du", "eps11", "eps22"):
        a, b = np.asarray(par["left_side"][k]), np.asarray(ser["left_side"][k])
        assert a.shape == b.shape
        assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(b)), k
    for c in ("x", "y"):
        assert par["force_on_bar"][c] == pytest.approx(ser["force_on_bar"][c], rel=1e-10)


def test_linear_scaling(result40):
    # linear problem: u scales with dp / E, the force with dp
    r = solve_reference(Parameters(dp=2.0, E=2.0e5).validate(), 40, MPI.COMM_WORLD)
    assert np.allclose(r["left_side"]["du"], result40["left_side"]["du"], rtol=1e-9, atol=0)
    assert r["force_on_bar"]["x"] == pytest.approx(2 * result40["force_on_bar"]["x"], rel=1e-10)


def test_q2p1_fluid(reference):
    r = solve_reference(Parameters().validate(), 20, MPI.COMM_WORLD, fluid_element="Q2P1")
    assert r["dofs"]["fluid_pressure"] == 3 * (20 * 20 - 4 * 10)
    # measured: top-left -0.49 % at 20 cells/unit (Taylor-Hood: -1.16 %)
    assert abs(compare_with_reference(r, reference)["top_left"]) < 0.01


@pytest.mark.parametrize(
    "changes, cells",
    [
        ({"bar_center": 0.51}, 20),
        ({}, 5),
        ({"bar_height": 0.52}, 20),
        ({"length": 1.01}, 40),
        ({}, 0),
    ],
)
def test_not_aligned(changes, cells):
    params = Parameters(**changes).validate()
    with pytest.raises(ConfigError, match=r"grid line|positive integer"):
        create_meshes(MPI.COMM_WORLD, params, cells)
    with pytest.raises(ConfigError):
        solve_reference(params, cells, MPI.COMM_WORLD)


def test_unknown_element():
    with pytest.raises(ConfigError, match="fluid_element"):
        solve_reference(Parameters().validate(), 20, MPI.COMM_WORLD, fluid_element="P2P1")


def test_command(tempdir):
    rc = cli.main(
        ["reference", "--cells-per-unit", "20", "--output", str(tempdir / "ref"), "--quiet"]
    )
    assert rc == 0
    summary = json.loads((tempdir / "ref" / "summary.json").read_text())
    for key in (
        "converged",
        "parameters",
        "dofs",
        "mpi_size",
        "timings",
        "left_side",
        "force_on_bar",
        "top_left",
    ):
        assert key in summary
    assert summary["converged"] is True
    assert summary["mpi_size"] == MPI.COMM_WORLD.size
    assert summary["timings"]["total_s"] > 0
    assert Parameters.from_dict(summary["parameters"]).E == 1e5
    assert abs(summary["against_shipped_reference"]["top_left"]) < 0.02  # -1.16 % at 20
    assert sorted(p.name for p in (tempdir / "ref").iterdir()) == ["summary.json"]


def test_command_bad_input(tempdir):
    out = tempdir / "bad"
    assert (
        cli.main(
            ["reference", "--cells-per-unit", "20", "--bar-center", "0.51", "--output", str(out)]
        )
        == 2
    )
    assert cli.main(["reference", "--cells-per-unit", "x", "--output", str(out)]) == 2
    assert not (out / "summary.json").exists()
