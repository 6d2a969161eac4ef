# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""A free particle in shear, in physical time: finite strain, diagnostics, resume, parallel.

References: exact properties. The incompressible neo-Hookean solid with Q1
displacement and P0 pressure keeps each cell's area (``det F = 1`` holds per
cell exactly under the 2 x 2 Gauss rule), so the particle's area is
conserved to the Newton tolerance while it turns; the paper's linear solid
(``div u = 0``) is not rotation-invariant and loses area (measured: 30 % in
one third of a turn) and stiffens until it nearly stops turning. A stiff disk
turns at nearly ``-gamma / 2`` (slower between walls). Resumed and parallel
runs must equal the uninterrupted serial one. Small meshes keep it fast;
the full cases are in ``python -m fsi_dlm study particle``.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import json

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.cli import main

COMM = MPI.COMM_WORLD
SMALL = ["--problem", "shear-particle", "--fluid", "24x12", "--radius", "0.15", "--dt", "0.1"]


def _run(tempdir, name: str, *args: str) -> dict:
    out = tempdir / name
    assert main(["run", *SMALL, *args, "--no-fields", "--output", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    path = tmp_path_factory.mktemp("particles")
    path = type(path)(COMM.bcast(str(path), root=0))
    return {m: _run(path, m, "--t-end", "2", "--solid-model", m) for m in ("neo-hookean", "linear")}


def test_neo_hookean_conserves_area_while_turning(runs):
    p = runs["neo-hookean"]["particles"][0]
    area = np.array(p["area"])
    assert np.max(np.abs(area / area[0] - 1)) < 1e-8  # measured 3e-11
    omega = np.array(p["omega"][1:])
    assert np.all((omega > -0.5) & (omega < -0.4))  # measured -0.465 at the end
    assert np.max(np.abs(p["centroid"])) < 1e-10  # the symmetric flow keeps it in place
    # a stiff disk (Ca = 1e-3) stays nearly round: D of the order of Ca
    assert 0 < p["D"][-1] < 5e-3


def test_linear_solid_fails_under_rotation(runs):
    """The paper's linear solid loses area and stops turning: why finite strain is needed."""
    p = runs["linear"]["particles"][0]
    area = np.array(p["area"])
    assert np.max(np.abs(area / area[0] - 1)) > 0.05  # measured 0.30
    assert p["omega"][-1] > -0.3  # measured -0.15: spurious strain resists the rotation


def test_summary_and_csv(runs, tmp_path):
    s = runs["neo-hookean"]
    assert s["converged"] and s["steps"] == 20
    p = s["particles"][0]
    assert p["name"] == "particle" and len(p["t"]) == 21 and p["t"][-1] == pytest.approx(2.0)


def test_resume_equals_uninterrupted(tempdir):
    full = _run(tempdir, "full", "--t-end", "0.6")
    out = tempdir / "part"
    base = ["run", *SMALL, "--no-fields", "--checkpoint-every", "1"]
    assert main([*base, "--t-end", "0.3", "--output", str(out)]) == 0
    assert main(["run", "--resume", str(out), "--t-end", "0.6"]) == 0
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["resumed_from_step"] == 3 and resumed["steps"] == 6
    a, b = full["particles"][0], resumed["particles"][0]
    assert a["t"] == pytest.approx(b["t"], abs=1e-12)
    for k in ("theta", "area"):
        assert np.max(np.abs(np.subtract(a[k], b[k]))) <= 1e-10 * np.max(np.abs(a[k])), k
    assert np.max(np.abs(np.subtract(a["D"], b["D"]))) <= 1e-10  # D ~ 1e-3: absolute
    assert full["solids"][0]["max_displacement"] == pytest.approx(
        resumed["solids"][0]["max_displacement"], rel=1e-10
    )


@pytest.mark.skipif(COMM.size == 1, reason="compares a parallel run with a serial one")
def test_parallel_equals_serial(runs, tempdir):
    """The 20-step neo-Hookean run on all ranks equals the same run on one rank to 1e-8."""
    from fsi_dlm.problems.parameters import Parameters
    from fsi_dlm.simulation.case import run_case

    values = {"problem": "shear-particle", "fluid": "24x12", "radius": 0.15, "dt": 0.1}  # SMALL
    p = Parameters(**values, t_end=2.0, solid_model="neo-hookean").validate()
    serial = run_case(p, tempdir / f"serial{COMM.rank}", MPI.COMM_SELF, write_fields=False)
    a, b = runs["neo-hookean"]["particles"][0], serial["particles"][0]
    assert len(a["t"]) == len(b["t"]) == 21
    # theta of a disk's nearly isotropic second moments is defined modulo pi only, and at
    # t = 0 (the mesh's own round-off anisotropy) not at all: round-off starts the unwrapped
    # angle elsewhere (measured: 1.09 apart at t = 0, then pi + 1e-11)
    d = np.subtract(a["theta"], b["theta"])[1:]
    assert np.max(np.abs(d - np.pi * np.round(d / np.pi))) <= 1e-8
    assert np.max(np.abs(np.subtract(a["area"], b["area"]))) <= 1e-8 * max(b["area"])
    assert np.nanmax(np.abs(np.subtract(a["omega"], b["omega"]))) <= 1e-8
    assert np.max(np.abs(np.subtract(a["centroid"], b["centroid"]))) <= 1e-8
    assert np.max(np.abs(np.subtract(a["D"], b["D"]))) <= 1e-8


def test_soft_transient_is_first_order_in_dt(tempdir):
    """Backward Euler: D of a soft disk early in its transient converges at first order in dt.

    Ca = 0.2 (E = 15), at t = 0.2 (its Kelvin-Voigt relaxation time is of the order of
    Ca / gamma), dt = 0.04, 0.02, 0.01: the observed order from the two differences needs
    no reference value; the expectation (order 1) is the scheme's. Measured 0.94 here
    (0.93, 0.97, 0.98 at F(64x32) down to dt = 0.0025: ``study particle --parts dt-soft``).
    """
    soft = ["--problem", "shear-particle", "--fluid", "32x16", "--radius", "0.1", "--E", "15"]
    D = []
    for dt in ("0.04", "0.02", "0.01"):
        out = tempdir / f"soft-dt{dt}"
        argv = ["run", *soft, "--dt", dt, "--t-end", "0.2", "--no-fields", "--output", str(out)]
        assert main(argv) == 0
        p = json.loads((out / "summary.json").read_text())["particles"][0]
        assert p["t"][-1] == pytest.approx(0.2)
        D.append(p["D"][-1])
    d1, d2 = D[1] - D[0], D[2] - D[1]
    assert d1 > 0 and d2 > 0  # D grows towards its steady value; smaller steps lag less
    assert 0.7 < np.log2(d1 / d2) < 1.4  # measured 0.936


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--t-end", "0"], "t_end = 0.0: must be finite and positive"),
        (["--t-end", "1", "--aspect", "0.5", "--shape", "ellipse"], "aspect = 0.5"),
        (["--t-end", "1", "--radius", "0.6"], "must fit in the box"),
        (["--t-end", "1", "--radius", "-1"], "radius = -1.0"),
        (["--t-end", "1", "--solid-h", "0.5"], "larger than the shape"),
    ],
)
def test_bad_particle_input(args, message, tempdir, capsys):
    out = tempdir / "bad"
    assert main(["run", *SMALL, *args, "--output", str(out)]) == 2
    if COMM.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not out.exists()
