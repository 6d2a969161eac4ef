# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The body-fitted reference of a free particle (fsi_dlm.reference.particle).

Every result is global (gmsh meshes on rank 0 only), so the file also passes
under ``mpirun -n 2 python -m mpi4py -m pytest``; there the last test also
compares a COMM_WORLD run with one on COMM_SELF.

Measured (radius 0.1, aspect 2 for the ellipse; h far, h_solid at the particle)::

    disk, box 2x1 (walls at +-0.5): omega* = -0.488456 (h 0.1, 0.02), -0.488415
        (0.05, 0.01), -0.488401 (0.025, 0.005), -0.488398 (0.02, 0.0025)
    disk, box 4x4 (0.2, 0.01): -0.5000003; T1 = -0.12575 (-4 pi eta a^2 = -0.12566)
    ellipse, box 8x8 (0.4, 0.005): omega*(0) = -0.19984, omega*(pi/2) = -0.80016
        (Jeffery -0.2, -0.8); box 16x16: omega*(0) = -0.20008
    elongation, radius 0.2, h_solid 0.02: D / (2 Ca_e) = 1.7380 (box 1), 1.1387 (2),
        1.0326 (4), 1.0081 (8), 1.0022 (16): down to 1, about as (radius / box)^2
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import json
import math

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.cli import commands as cli
from fsi_dlm.reference.particle import jeffery_omega, orbit, torque_free
from fsi_dlm.reference.particle_deformation import deformation
from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.problems import elongation_particle, shear_particle

COMM = MPI.COMM_WORLD


def _shear(comm=COMM, **kw):
    values = {"box": "4x4", "fluid": "8x8", "solid_h": 0.02, **kw}
    p = Parameters(problem="shear-particle", **values).validate()
    return p, p.build(comm)


def _elongation(box, comm=COMM):
    p = Parameters(problem="elongation-particle", box=box, fluid="8x8", solid_h=0.05).validate()
    return p, p.build(comm)


def test_disk_in_a_big_box_turns_at_half_the_shear_rate():
    _, setup = _shear()
    r = torque_free(setup, 0.2, COMM, h_solid=0.01)
    assert r["omega"] == pytest.approx(-0.5, rel=0.01)
    T0, T1 = r["torque_coefficients"]
    assert T1 == pytest.approx(-4 * math.pi * 0.1**2, rel=0.01)  # a rotating cylinder
    assert T0 == pytest.approx(0.5 * T1, rel=0.01)
    assert np.abs(r["force"]).max() < 1e-4 * abs(T1) / 0.1  # by symmetry


def test_disk_between_walls_is_slower_and_converges():
    _, setup = _shear(box="2x1")
    coarse, fine = (torque_free(setup, h, COMM, h_solid=h / 5)["omega"] for h in (0.05, 0.025))
    for omega in (coarse, fine):
        assert -0.5 + 0.005 < omega < -0.45
    assert abs(coarse - fine) < 1e-4  # measured 1.4e-5


@pytest.fixture(scope="module")
def jeffery_orbit():
    p, setup = _shear(box="8x8", shape="ellipse")
    return p, orbit(setup, 6, 0.4, COMM, h_solid=0.005)


def test_ellipse_rate_against_jeffery(jeffery_orbit):
    _, o = jeffery_orbit
    assert o["phi"] == pytest.approx([(k + 0.5) * math.pi / 6 for k in range(6)])
    want = jeffery_omega(o["phi"], 0.1, 0.05, 1.0)
    assert np.allclose(o["omega"], want, rtol=0.02, atol=0)


def test_orbit_period_against_jeffery(jeffery_orbit):
    p, o = jeffery_orbit
    assert shear_particle.jeffery_period(p) == pytest.approx(2 * math.pi * 2.5)
    # the midpoint rule on Jeffery's own rate with 6 angles is 0.27 % short, with 8 0.03 %
    assert o["period"] == pytest.approx(shear_particle.jeffery_period(p), rel=0.01)
    with pytest.raises(ConfigError, match="orbit"):
        orbit(_shear()[1], 0, 0.4, COMM)


def test_elongation_deformation_approaches_twice_the_capillary_number():
    ratios = []
    for box in (1.0, 2.0, 4.0):
        p, setup = _elongation(f"{box:g}x{box:g}")
        r = deformation(setup, box / 20, COMM, h_solid=0.02)
        ca = elongation_particle.capillary(p)
        d = r["deformed"]
        ratios.append(d["D"] / (2 * ca))
        assert abs(r["omega"]) < 1e-4 and abs(d["theta"]) < 1e-3  # stretched along x
        assert abs(r["reference"]["D"]) < 1e-10  # the undeformed polygon is isotropic
        assert np.abs(d["centroid"]).max() < 1e-8
        assert np.abs(r["imbalance"]).max() < 1e-3 * abs(r["torque_coefficients"][1])
    errors = np.abs(np.array(ratios) - 1)
    assert np.all(np.diff(errors) < 0), ratios  # measured 1.738, 1.139, 1.033
    assert ratios[-1] == pytest.approx(1.0, abs=0.05)


def test_reference_command(tempdir):
    out = tempdir / "shear"
    args = ["reference", "--problem", "shear-particle", "--box", "2x1", "--fluid", "16x8"]
    args += ["--shape", "ellipse", "--angle", "0.5", "--solid-h", "0.05", "--h", "0.1"]
    assert cli.main(args + ["--orbit", "2", "--output", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["problem"] == "shear-particle" and s["parameters"]["shape"] == "ellipse"
    assert s["omega"] == pytest.approx(-s["torque_coefficients"][0] / s["torque_coefficients"][1])
    assert set(s["force"]) == {"x", "y"}
    (part,) = s["particles"]
    assert part["t"] == [0.0] and part["omega"] == [s["omega"]] and part["theta"] == [0.5]
    assert part["D"][0] == pytest.approx(1 / 3, rel=0.01)
    assert part["area"][0] == pytest.approx(math.pi * 0.1 * 0.05, rel=0.01)
    assert len(part["centroid"][0]) == 2
    o = s["orbit"]
    assert len(o["phi"]) == len(o["omega"]) == len(o["jeffery_omega"]) == 2
    assert o["period"] == pytest.approx(math.pi * sum(1 / abs(w) for w in o["omega"]))
    assert o["jeffery_period"] == pytest.approx(5 * math.pi)

    out = tempdir / "elongation"
    args = ["reference", "--problem", "elongation-particle", "--box", "2x2", "--fluid", "8x8"]
    assert cli.main(args + ["--solid-h", "0.05", "--h", "0.2", "--output", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["D_over_2Ca"] == pytest.approx(s["particles"][0]["D"][0] / (2 * s["capillary"]))
    assert 1.0 < s["D_over_2Ca"] < 1.3
    assert (out / "solid_particle.h5").exists()

    bad = ["reference", "--problem", "shear-particle", "--output", str(tempdir / "bad")]
    assert cli.main(bad + ["--orbit", "0"]) == 2
    assert cli.main(bad + ["--radius", "0.6"]) == 2
    assert cli.main(args + ["--orbit", "2", "--output", str(tempdir / "bad")]) == 2


@pytest.mark.skipif(COMM.size == 1, reason="compares a parallel run with a serial one")
def test_parallel_equals_serial():
    for comm in (COMM, MPI.COMM_SELF):
        _, setup = _shear(comm, box="2x1", shape="ellipse", angle=0.4)
        r = torque_free(setup, 0.1, comm, h_solid=0.01)
        _, setup = _elongation("2x2", comm)
        d = deformation(setup, 0.2, comm, h_solid=0.04)
        if comm is COMM:
            world = (r["omega"], *r["torque_coefficients"], d["deformed"]["D"])
    serial = (r["omega"], *r["torque_coefficients"], d["deformed"]["D"])
    assert np.allclose(world, serial, rtol=1e-8, atol=1e-12)
