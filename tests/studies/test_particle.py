# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm study particle --quick``: structure, restart and physical bounds.

The quick study (every part but the 4x2 box) runs once for the module through the
command line; the tests check what its record says against physics, not against the
code's own earlier numbers: a free stiff disk turns at the body-fitted torque-free rate
(slower than the unbounded -gamma/2), a sheared box slows the ellipse's orbit relative
to Jeffery's, the time step hardly changes its angle, a soft disk's early D converges
at first order in dt (backward Euler), soft disks stretch towards
D = Ca near 45 degrees, a disk in elongation deforms as the linearised body-fitted
reference says and more in a smaller box; areas are conserved. Rerunning reads every
case back. Serial and ``mpirun -n 2``.
"""

import fsi_dlm  # noqa: F401, I001  (first: the wheel stack loads before dolfinx, petsc4py)

import itertools
import json
import math
from pathlib import Path

from mpi4py import MPI

import pytest

from fsi_dlm.cli import commands as cli
from fsi_dlm.studies.elastic_disk_theory import steady_state
from fsi_dlm.studies.particle_cases import PARTS, plan

COMM = MPI.COMM_WORLD
PARTS_RUN = "disk,disk-dt,elongation,soft,dt,ellipse,dt-soft"


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> tuple[Path, dict]:
    """The quick study's folder and record (run once for the module)."""
    path = Path(COMM.bcast(str(tmp_path_factory.mktemp("particle")) if COMM.rank == 0 else None))
    argv = ["study", "particle", "--quick", "--parts", PARTS_RUN, "--quiet"]
    assert cli.main([*argv, "--output", str(path / "study"), "--figures", str(path / "fig")]) == 0
    return path, json.loads((path / "study" / "particle.json").read_text())


def test_structure_and_files(study):
    """Every case ran to its end; the record, tables and figures are written."""
    path, rec = study
    cases, refs = plan(True, PARTS_RUN.split(","))
    assert [r["id"] for r in rec["cases"]] == [c.id for c in cases]
    assert all(r["status"] == "done" for r in rec["cases"])
    assert set(rec["references_args"]) == set(refs)
    assert rec["quick"] and rec["mpi_size"] == COMM.size
    for name in ("disk", "dt", "soft", "elongation", "cases", "ellipse", "dt_soft"):
        assert (path / "fig" / f"particle_{name}.csv").stat().st_size > 0
    for name in ("disk", "ellipse", "dt", "soft", "snapshot", "elongation", "dt_soft"):
        assert (path / "fig" / f"particle_{name}.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((path / "fig" / "particle_study.json").read_text())["disk"] == rec["disk"]


def test_stiff_disk_turns_at_the_torque_free_rate(study):
    """Mean omega near the body-fitted rate (slower than -1/2: walls), nearer at smaller dt."""
    d = study[1]["disk"]
    assert -0.5 < d["reference_omega"] < -0.45
    assert len(d["rows"]) == 3
    for row in d["rows"]:
        assert abs(row["rel_error"]) < 0.02
        assert row["area_change"] < 1e-8  # incompressible neo-Hookean: area kept
        assert row["centroid_drift"] < 1e-3  # the disk stays at the centre of the box
    ext = d["dt_extrapolation"]["meshes"]
    assert [m["fluid"] for m in ext] == [r["fluid"] for r in d["rows"]]
    assert 1.0 < ext[0]["dt_order"] < 3.0  # the rate's error falls with dt
    for m in ext[:2]:  # smaller dt, closer to the torque-free rate
        errors = [abs(p["rel_error"]) for p in m["by_dt"]]
        assert errors == sorted(errors, reverse=True)
        assert abs(m["rel_error_extrapolated"]) < errors[-1]


def test_ellipse_orbit_and_time_step(study):
    """The box slows the orbit; the rate follows the angle; dt hardly changes theta."""
    rec = study[1]
    e = rec["ellipse"]
    assert 1.0 < e["reference_period"] / e["jeffery_period"] < 1.3
    assert e["period"] is None  # t_end of the quick run is far from a turn
    omega = e["orbit"]["omega"]
    assert all(-0.8 < w < -0.1 for w in omega)  # between Jeffery's extremes, slowed
    slowest, fastest = max(omega), min(omega)  # along the flow, across it
    phi = e["orbit"]["phi"]
    assert abs(math.sin(phi[omega.index(fastest)])) > 0.9 > abs(math.sin(phi[omega.index(slowest)]))
    assert 0 < e["turned"] < 0.2 and e["area_change"] < 1e-8
    rows = rec["dt"]["rows"]
    assert [r["dt"] for r in rows] == sorted((r["dt"] for r in rows), reverse=True)
    # the stiff ellipse's angle hardly depends on dt (measured 2.6e-6 and 1.2e-5 rad, not
    # monotonic at this size: the order in dt is shown by the soft transient, dt-soft)
    assert max(abs(rows[1]["difference"]), abs(rows[2]["difference"])) < 1e-4


def test_soft_transient_order_in_dt(study):
    """D early in a soft disk's transient: first order in dt (backward Euler), extrapolated."""
    d = study[1]["dt_soft"]
    rows = d["rows"]
    assert [r["dt"] for r in rows] == [0.04, 0.02, 0.01] and d["time"] == 0.2
    assert 0.7 < d["D"]["orders"][-1] < 1.4  # measured 0.94
    errors = [abs(r["D_error"]) for r in rows]  # against Richardson's value from that order
    assert all(0.4 < e2 / e1 < 0.65 for e1, e2 in itertools.pairwise(errors))  # halved, ~halved


def test_soft_disks_stretch_towards_small_deformation(study):
    """D / Ca approaches 1 from below and theta 45 degrees; softer stretches relatively less."""
    rows = study[1]["soft"]["rows"]
    assert [r["Ca"] for r in rows] == [0.1, 0.2]
    for r in rows:
        assert 0.3 < r["D_over_Ca_last"] < 1.2
        assert 35.0 < r["theta_deg_last"] < 46.0
        assert r["area_change"] < 1e-8
        assert -0.55 < r["omega"] < -0.4  # the material turns at about -gamma/2
    assert rows[1]["D_over_Ca_last"] < rows[0]["D_over_Ca_last"]  # slower relaxation at Ca 0.2
    # beside each row, the exact unbounded steady state of the particle it models (sets V:
    # the fictitious fluid's viscosity inside, lam = 1)
    for r in rows:
        exact = steady_state(r["Ca"], 1.0)
        assert r["lam"] == 1.0
        assert r["D_over_Ca_theory"] == pytest.approx(exact.D_over_Ca, rel=1e-12)
        assert r["theta_theory"] == pytest.approx(exact.theta_deg, rel=1e-12)
        assert r["omega_theory"] == pytest.approx(-0.5, rel=1e-12)


def test_elongation_against_the_body_fitted_deformation(study):
    """Steady D within 5 % of the linearised reference; a smaller box deforms the disk more."""
    el = study[1]["elongation"]
    rows = el["rows"]
    for r in rows:
        assert abs(r["rel_diff"]) < 0.05
        assert r["stopped"] and "steady" in r["stopped"]
    assert rows[0]["box"] < rows[1]["box"] and rows[0]["D_over_2Ca"] > rows[1]["D_over_2Ca"] > 1
    assert [r["box"] for r in el["references"]] == [1, 2]


def test_rerun_reads_back_and_bad_parts(study):
    """The same command again recomputes nothing; an unknown part is one clear error."""
    path, _ = study
    argv = ["study", "particle", "--quick", "--parts", PARTS_RUN, "--quiet", "--no-figures"]
    assert cli.main([*argv, "--output", str(path / "study")]) == 0
    rec = json.loads((path / "study" / "particle.json").read_text())
    assert all(r["reused"] for r in rec["cases"])
    assert cli.main(["study", "particle", "--parts", "disk,cube", "--output", str(path)]) == 2
    assert "soft-box" in PARTS
