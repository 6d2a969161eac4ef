import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
#
# The confined-cylinder problem (fsi_dlm.problems.confined_cylinder): bad --wi/--beta,
# ``reference --problem confined-cylinder`` on a coarse mesh (K at Wi = 0 against the
# Newtonian benchmark 132.36; the continuation's K(Wi); K independent of R, U and eta at
# fixed Wi and beta, i.e. Wi = lambda U / R and K = F_x / (eta U) are the right scales),
# and a Newtonian fluid refusing Wi > 0. Serial and mpirun -n 2.

import itertools
import json
from pathlib import Path

from mpi4py import MPI

import pytest

from fsi_dlm.cli import commands as cli
from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.cylinder import continuation_path

H = 0.2  # cylinder mesh size of the test (in radii): 479 cells on the half channel
K_NEWTONIAN = 132.36  # Newtonian drag factor at blockage 0.5 (docs/viscoelastic-record.md)


@pytest.fixture
def outdir(tmp_path_factory) -> Path:
    comm = MPI.COMM_WORLD
    path = tmp_path_factory.mktemp("cc") if comm.rank == 0 else None
    return Path(comm.bcast(str(path) if path else None)) / "out"


def _reference(outdir: Path, *options: str) -> tuple[int, dict | None]:
    rc = cli.main(
        ["reference", "--problem", "confined-cylinder", "--quiet", "--output", str(outdir)]
        + list(options)
    )
    path = outdir / "summary.json"
    return rc, json.loads(path.read_text()) if path.exists() else None


@pytest.mark.parametrize(
    "options, word",
    [
        (["--wi", "-0.1"], "wi = -0.1"),
        (["--wi", "inf"], "wi = inf"),
        (["--beta", "0"], "beta = 0.0"),
        (["--beta", "1.01"], "beta = 1.01"),
        (["--h", "2"], "h = 2.0"),
        (["--orbit", "3"], "--orbit"),
    ],
)
def test_bad_input(outdir, capsys, options, word):
    rc, summary = _reference(outdir, *options)
    assert rc == 2 and summary is None
    assert not outdir.exists()
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0], err


def test_continuation_path():
    assert continuation_path(0.0) == [0.0]
    assert continuation_path(0.3) == [0.0, 0.1, 0.2, 0.3]
    assert continuation_path(0.25) == [0.0, 0.1, 0.2, 0.25]


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    comm = MPI.COMM_WORLD
    root = tmp_path_factory.mktemp("ccref") if comm.rank == 0 else None
    root = Path(comm.bcast(str(root) if root else None))
    base = _reference(root / "base", "--wi", "0.3", "--h", str(H))
    # the same flow in other units: R = 2, U = 0.5, eta = 3 (Wi = lambda U / R, K = F/(eta U))
    scaled = _reference(
        root / "scaled",
        *("--wi", "0.3", "--h", str(2 * H), "--radius", "2", "--velocity", "0.5", "--eta", "3"),
    )
    return base, scaled


def test_reference_summary(coarse):
    (rc, s), _ = coarse
    assert rc == 0 and s["converged"] and s["problem"] == "confined-cylinder"
    steps = s["continuation"]
    assert [r["Wi"] for r in steps] == [0.0, 0.1, 0.2, 0.3]
    assert s["drag_K"] == steps[-1]["K"] and s["Wi"] == 0.3 and s["beta"] == 0.59
    # Newtonian limit: the benchmark 132.36 (the coarse mesh is 0.06 % above it)
    assert abs(steps[0]["K"] / K_NEWTONIAN - 1) < 2e-3, steps[0]
    # elasticity lowers the drag over 0 <= Wi <= 0.6 at blockage 0.5 (M3: 132.36 -> 123.20)
    Ks = [r["K"] for r in steps]
    assert all(a > b for a, b in itertools.pairwise(Ks)), Ks
    assert 0.90 < Ks[-1] / Ks[0] < 0.97, Ks
    # the reaction and the boundary integral of sigma n agree on this mesh to 0.2 %
    assert abs(s["drag_K_integral"] / s["drag_K"] - 1) < 2e-3


def test_reference_scales(coarse):
    (_, s), (rc, t) = coarse
    assert rc == 0
    for a, b in zip(s["continuation"], t["continuation"], strict=True):
        assert abs(a["K"] / b["K"] - 1) < 1e-10, (a, b)  # measured 5e-14


def test_newtonian_refuses_wi():
    with pytest.raises(ConfigError, match=r"wi = 0\.2"):
        Parameters(problem="confined-cylinder", fluid_model="newtonian", wi=0.2).validate("test")


def test_newton_failure_exit_3(outdir, monkeypatch):
    from fsi_dlm.reference.viscoelastic import SteadyOldroydB

    real = SteadyOldroydB.solve
    monkeypatch.setattr(SteadyOldroydB, "solve", lambda self, Wi: Wi < 0.15 and real(self, Wi))
    rc, s = _reference(outdir, "--wi", "0.3", "--h", str(H))
    assert rc == 3 and not s["converged"]
    assert s["Wi"] == 0.1 and s["newton_failed_at"] == 0.2 and s["drag_K"] is None
    assert [r["Wi"] for r in s["continuation"]] == [0.0, 0.1]


def _run(root: Path, name: str, *options: str) -> dict:
    base = ["run", "--problem", "confined-cylinder", "--fluid", "64x16", "--steady"]
    base += ["--inlet-length", "4", "--outlet-length", "4", "--no-fields", "--quiet"]
    rc = cli.main([*base, "--output", str(root / name), *options])
    assert rc == 0
    return json.loads((root / name / "summary.json").read_text())


def test_dlmfd_drag_factor(outdir):
    """``run``'s drag_K is the cylinder's force over eta U: the same for eta = 1 and 3."""
    a = _run(outdir, "eta1", "--wi", "0")
    b = _run(outdir, "eta3", "--wi", "0", "--eta", "3", "--E", "3e6")  # same deformation
    assert a["drag_K"] == a["solids"][0]["force"][0]
    assert abs(b["drag_K"] / a["drag_K"] - 1) < 1e-8, (a["drag_K"], b["drag_K"])


@pytest.mark.parametrize("set_", ["D_V", "B_V"])
def test_dlmfd_newtonian_drag(outdir, set_):
    """DLM/FD Newtonian K within 3 % of the body-fitted 132.36 at the default resolution.

    h = R/8 (128x32 on [-8R, 8R] x [-2R, 2R]); measured 132.58 (D_V, +0.17 %) and
    134.21 (B_V, +1.4 %). Every node of the cylinder, the pinned ones included, holds
    the fluid at rest: without the pinned nodes' multipliers K was 30 % low.
    """
    base = ["run", "--problem", "confined-cylinder", "--fluid", "128x32", "--steady"]
    base += ["--inlet-length", "8", "--outlet-length", "8", "--no-fields", "--quiet"]
    rc = cli.main([*base, "--fluid-model", "newtonian", "--set", set_, "--output", str(outdir)])
    assert rc == 0
    s = json.loads((outdir / "summary.json").read_text())
    assert abs(s["drag_K"] / K_NEWTONIAN - 1) < 0.03, s["drag_K"]
    d = s["dofs"]
    if set_ == "D_V":  # a multiplier at every solid node
        assert 2 * d["multiplier_points"] == d["solid_displacement"], d


def _drag(comm: MPI.Comm) -> float:
    from fsi_dlm.diagnostics.profiles import force_on_solid
    from fsi_dlm.engine.solver import DLMSolver

    p = Parameters(
        problem="confined-cylinder",
        fluid="32x16",
        inlet_length=4.0,
        outlet_length=4.0,
        steady=True,
        wi=0.3,
    ).validate("test")
    s = DLMSolver(p, comm)
    assert s.run().converged
    F = force_on_solid(s.solids[0].lam)[0]
    s.close()
    return F


@pytest.mark.skipif(MPI.COMM_WORLD.size == 1, reason="compares a parallel run with the serial one")
def test_dlmfd_parallel_equals_serial():
    """DLM/FD Oldroyd-B drag at Wi 0.3: the 2-rank run equals the serial one to 1e-8."""
    comm = MPI.COMM_WORLD
    parallel = _drag(comm)
    serial = _drag(MPI.COMM_SELF)  # on every rank (the cleanup of a solver is collective)
    assert abs(parallel / serial - 1) < 1e-8, (parallel, serial)  # measured 7e-16 at 128x32


def test_newton_failure_records(outdir, monkeypatch):
    """A real SNES failure (one Newton iteration allowed: Wi 0 converges, every Wi > 0
    fails): exit 3, each failed attempt's residual norms and reason, the conformation
    (c = I at Wi 0), and the last converged state's fields (v, p, tau) in fluid.xdmf."""
    import h5py
    import numpy as np

    from fsi_dlm.reference import viscoelastic

    monkeypatch.setitem(viscoelastic.NEWTON_OPTIONS, "snes_max_it", 1)
    rc, s = _reference(outdir, "--wi", "0.2", "--h", str(H))
    assert rc == 3 and not s["converged"] and s["Wi"] == 0.0 and s["newton_failed_at"] == 0.1
    tries = s["failed_attempts"]
    assert tries[0]["Wi"] == 0.1 and len(tries) == 7  # 0.1, 0.05, ..., 0.1 / 64 < 1e-3 stops
    for t in tries:
        assert t["reason"] == "DIVERGED_MAX_IT" and len(t["residuals"]) == 2, t
        assert t["residuals"][1] > 0
    assert s["residual_history"] == tries[-1]["residuals"]
    assert s["conformation"]["min_eigenvalue"] == 1.0  # lambda = 0: c = I
    assert s["fields_Wi"] == 0.0 and s["fields"] == "fluid.xdmf"
    if MPI.COMM_WORLD.rank == 0:
        text = (outdir / "fluid.xdmf").read_text()
        for name in ("velocity", "pressure", "polymer_stress", "conformation_min_eigenvalue"):
            assert f'Attribute Name="{name}"' in text, name
        with h5py.File(outdir / "fluid.h5") as f:
            u = f["Function/velocity/0"][:]
        assert np.isfinite(u).all() and 1.5 - 1e-9 < u[:, 0].max() < 4  # inflow peak 1.5 U


def test_body_fitted_not_positive_definite(outdir):
    """On the coarse mesh c stops being positive definite from Wi 0.6: reported where
    (the largest |c| deficit) and at which Wi; the Wi <= 0.5 steps are positive definite."""
    rc, s = _reference(outdir, "--wi", "0.6", "--h", str(H))
    assert rc == 0
    bad = s["conformation"]["not_positive_definite"]
    assert [e["Wi"] for e in bad] == [0.6], bad
    x, y = bad[0]["at"]
    assert bad[0]["min_eigenvalue"] < 0 and x * x + y * y >= 1 - 1e-9 and 0 <= y <= 2 + 1e-9
