import fsi_dlm  # noqa: F401, I001  (first: the wheel stack loads before dolfinx, petsc4py)

# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
#
# ``python -m fsi_dlm study viscoelastic --quick``: structure, files, and what physics and
# the body-fitted reference say (DLM/FD K within 3 % of the body-fitted K at Wi 0 and 0.2;
# elasticity lowers K; the four sets agree on the bar; the soft particle at Wi 0 is the
# Newtonian run, and deforms less at first at Wi 0.2). Serial and ``mpirun -n 2``.

import json
from pathlib import Path

from mpi4py import MPI

import pytest

from fsi_dlm.cli import commands as cli
from fsi_dlm.errors import ConfigError
from fsi_dlm.studies.viscoelastic import plan

COMM = MPI.COMM_WORLD


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> tuple[Path, dict]:
    path = Path(COMM.bcast(str(tmp_path_factory.mktemp("visco")) if COMM.rank == 0 else None))
    argv = ["study", "viscoelastic", "--quick", "--quiet"]
    assert cli.main([*argv, "--output", str(path / "study"), "--figures", str(path / "fig")]) == 0
    return path, json.loads((path / "study" / "viscoelastic.json").read_text())


def test_structure_and_files(study):
    path, rec = study
    cases, ref = plan(True)
    assert [r["id"] for r in rec["cases"]] == [c.id for c in cases]
    assert rec["not_converged"] == [] and rec["reference"]["args"] == ref
    for name in ("cylinder", "bar", "particle"):
        assert (path / "fig" / f"viscoelastic_{name}.csv").stat().st_size > 0
        assert (path / "fig" / f"viscoelastic_{name}.png").read_bytes()[:4] == b"\x89PNG"


def test_cylinder_against_body_fitted(study):
    """DLM/FD K within 3 % of the body-fitted K at the same Wi; K falls with Wi."""
    _, rec = study
    rows = rec["cylinder"]
    assert {(r["set"], r["Wi"]) for r in rows} == {(s, w) for s in ("D_V", "B_V") for w in (0, 0.2)}
    for r in rows:
        assert abs(r["error"]) < 0.03, r
    for st in ("D_V", "B_V"):
        K = {r["Wi"]: r["K"] for r in rows if r["set"] == st}
        assert K[0.2] < K[0.0], K


def test_bar_sets_agree(study):
    """The four sets give the same bar within 1 %; Wi 0.2 changes the force by < 1 %."""
    _, rec = study
    bar = rec["bar"]
    assert len(bar) == 8
    for wi in (0.0, 0.2):
        F = [r["Fx"] for r in bar if r["Wi"] == wi]
        u = [r["top_left_u"] for r in bar if r["Wi"] == wi]
        assert max(F) / min(F) - 1 < 0.01 and max(u) / min(u) - 1 < 0.01, (F, u)
    for st in ("D_V", "D_SV", "B_V", "B_SV"):
        F = {r["Wi"]: r["Fx"] for r in bar if r["set"] == st}
        assert 0 < abs(F[0.2] / F[0.0] - 1) < 0.01, F


def test_particle(study):
    """The soft disk: Oldroyd-B at Wi 0 is the Newtonian run (D and theta); at
    Wi 0.2 the polymer, starting from rest, first carries less stress: a smaller D."""
    _, rec = study
    rows = {r["id"]: r for r in rec["particle"]}
    assert set(rows) == {"particle-newtonian", "particle-wi0", "particle-wi0p2"}
    a, b, c = (rows[k]["history"] for k in ("particle-newtonian", "particle-wi0", "particle-wi0p2"))
    for key, tol in (("DCa", 1e-10), ("deg", 1e-8)):  # measured 2e-12 and 2e-10 (degrees)
        assert max(abs(x - y) for x, y in zip(a[key][1:], b[key][1:], strict=True)) < tol, key
    assert all(0 < d < n for d, n in zip(c["DCa"][1:], a["DCa"][1:], strict=True))
    assert rows["particle-wi0p2"]["relaxation_time"] == 0.2  # lambda = Wi / gamma


def test_rerun_reads_back(study, monkeypatch):
    path, rec = study
    from fsi_dlm.studies import viscoelastic as study_viscoelastic

    def refuse(*args, **kwargs):
        raise AssertionError("a case ran again")

    monkeypatch.setattr(study_viscoelastic, "run_case", refuse)
    argv = ["study", "viscoelastic", "--quick", "--quiet", "--no-figures"]
    assert cli.main([*argv, "--output", str(path / "study"), "--figures", str(path / "fig")]) == 0
    again = json.loads((path / "study" / "viscoelastic.json").read_text())
    assert again["cases"] == rec["cases"]


def test_bad_part():
    with pytest.raises(ConfigError, match="parts"):
        plan(True, ["drop"])
