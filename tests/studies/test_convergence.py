# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``convergence`` command (fsi_dlm.studies.convergence): DLM/FD against body-fitted.

The small study runs three pairs at the paper's mesh ratio (solid cells twice
the fluid cells), F(30x30)/S(3x15), F(60x60)/S(6x30), F(90x90)/S(9x45), steady
D_V on the linearised problem, against the body-fitted solver at 40 cells per
unit length. Measured (serial; the DLM/FD and reference results do not depend
on the partition)::

    pair                top-left   max (r >= 5 % top)   L2       rate L2
    F(30x30)/S(3x15)    -3.04 %    10.6 % (y = 0.067)   3.40 %
    F(60x60)/S(6x30)    -2.34 %     6.2 % (y = 0.050)   2.29 %   0.57
    F(90x90)/S(9x45)    -1.58 %     3.4 % (y = 0.044)   1.46 %   1.10
    fitted rates: top-left 0.57, max 1.01, L2 0.75

Every error falls at each refinement, so the test asserts that, and a fitted
L2 rate above 0.5. The paper's coarsest pair F(20x20)/S(2x10) is left out:
its top-left error (-1.8 % here, -2.3 % against 160 cells/unit) is smaller
than at F(30x30)/S(3x15) by a cancellation (the error changes sign between
F(10x10) and F(20x20)), so the top-left error is not monotone there.
"""

import fsi_dlm  # noqa: F401, I001  (first: loads dolfinx_solver before dolfinx/petsc4py)

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from fsi_dlm.cli import commands as cli
from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.studies.convergence import parse_pairs
from fsi_dlm.studies.convergence_errors import convergence_rates, profile_errors
from fsi_dlm.studies.convergence_outputs import CSV_COLUMNS, markdown_table
from fsi_dlm.studies.convergence_reference import load_reference

MESHES = "30x30/3x15,60x60/6x30,90x90/9x45"


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory) -> Path:
    comm = MPI.COMM_WORLD
    path = Path(comm.bcast(str(tmp_path_factory.mktemp("convergence")), root=0))
    if comm.rank == 0:
        path.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    assert convergence(path, "--reference-cells", "40") == 0
    return path


def convergence(out: Path, *args: str) -> int:
    """The convergence command on the test's mesh pairs, quietly; its exit code."""
    return cli.main(["convergence", "--output", str(out), "--meshes", MESHES, *args, "--quiet"])


def _read(path: Path):
    return json.loads(path.read_text())


def test_errors_fall(study_dir):
    record = _read(study_dir / "convergence.json")
    rows = record["pairs"]
    assert [r["pair"] for r in rows] == ["F30x30_S3x15", "F60x60_S6x30", "F90x90_S9x45"]
    assert all(r["status"] == "converged" for r in rows)
    assert record["parameters"]["steady"] and not record["parameters"]["geometry_update"]
    assert record["parameters"]["set"] == "D_V"
    assert record["reference"]["cells_per_unit"] == 40
    for key in ("top_left", "max", "l2"):
        col = "top_left_error" if key == "top_left" else f"{key}_error"
        e = np.abs([r[col] for r in rows])
        assert np.all(np.diff(e) < 0), (key, e)
        assert record["rates"][key]["monotone"]
    # measured: L2 3.40 %, 2.29 %, 1.46 %; fitted rate 0.75
    assert record["rates"]["l2"]["fit"] > 0.5
    assert 0.005 < abs(rows[-1]["top_left_error"]) < 0.03
    assert rows[0]["max_error"] < 0.2
    assert all(r["top_left_error"] < 0 for r in rows)  # the DLM/FD bar is too stiff here
    assert rows[1]["rate_l2"] == pytest.approx(record["rates"]["l2"]["pairwise"][0])


def test_files_written(study_dir):
    for name in ("convergence.json", "convergence.csv", "convergence.md", "convergence.png"):
        assert (study_dir / name).stat().st_size > 0, name
    assert (study_dir / "reference" / "summary.json").exists()
    for pid in ("F30x30_S3x15", "F60x60_S6x30", "F90x90_S9x45"):
        assert (study_dir / "cases" / pid / "summary.json").exists()
    with open(study_dir / "convergence.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == CSV_COLUMNS
    assert len(table) == 3
    record = _read(study_dir / "convergence.json")
    for row, r in zip(table, record["pairs"], strict=True):
        assert float(row["l2_error"]) == pytest.approx(r["l2_error"], rel=1e-5)
    md = (study_dir / "convergence.md").read_text()
    assert md == markdown_table(record)
    assert "F(90x90)/S(9x45)" in md
    assert (study_dir / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    texts = MPI.COMM_WORLD.allgather(json.dumps(record["pairs"], sort_keys=True))
    assert all(t == texts[0] for t in texts)


def test_rerun_reuses_pairs_and_shipped_reference(study_dir):
    before = _read(study_dir / "convergence.json")
    assert convergence(study_dir, "--reference-json", "--no-figure") == 0
    after = _read(study_dir / "convergence.json")
    assert all(r["reused"] for r in after["pairs"])
    assert after["reference"]["cells_per_unit"] == 160
    assert "shipped" in after["reference"]["source"]
    for a, b in zip(before["pairs"], after["pairs"], strict=True):
        assert a["top_left_du"] == b["top_left_du"]
        # the 40 cells/unit reference is 0.46 % below the shipped one at the top
        assert b["top_left_error"] == pytest.approx(a["top_left_error"] - 0.0046, abs=0.002)
    # put the first record back for the other tests, whatever their order
    assert convergence(study_dir, "--reference-cells", "40") == 0
    again = _read(study_dir / "convergence.json")
    assert again["reference"]["reused"]
    assert [r["l2_error"] for r in again["pairs"]] == [r["l2_error"] for r in before["pairs"]]


def test_profile_errors():
    y = np.linspace(0.0, 0.5, 11)
    ref = {"y": np.linspace(0.0, 0.5, 101).tolist(), "du": (np.linspace(0.0, 0.5, 101) ** 2)}
    ref["du"] = ref["du"].tolist()
    scaled = {"y": y.tolist(), "du": (0.97 * y**2).tolist()}
    e = profile_errors(scaled, ref)
    assert e["top_left"] == pytest.approx(-0.03)
    assert e["l2"] == pytest.approx(0.03)
    # r >= 5 % of the top value: y^2 >= 0.05 * 0.25, i.e. y >= 0.112 (8 of the 11 nodes)
    assert e["points"] == 8
    assert e["max"] == pytest.approx(0.03)
    bump = 0.97 * y**2
    bump[1] = 0.0  # a wrong node where |u| is tiny is left out of the maximum
    e = profile_errors({"y": y.tolist(), "du": bump.tolist()}, ref)
    assert e["max"] == pytest.approx(0.03)
    bump[5] *= 1.1
    e = profile_errors({"y": y.tolist(), "du": bump.tolist()}, ref)
    assert e["max_y"] == pytest.approx(0.25)


def test_convergence_rates():
    h = np.array([0.1, 0.05, 0.025, 0.0125])
    r = convergence_rates(h, 3.0 * h**2)
    assert r["fit"] == pytest.approx(2.0)
    assert r["fit_fine"] == pytest.approx(2.0)
    assert r["fine_points"] == 3
    assert r["pairwise"] == pytest.approx([2.0, 2.0, 2.0])
    assert r["monotone"]
    r = convergence_rates(h, [0.1, -0.2, 0.05, 0.01])  # absolute values
    assert not r["monotone"]
    assert r["pairwise"][0] == pytest.approx(-1.0)


def test_parse_pairs():
    assert parse_pairs("30x30/3x15, 20x20/2x10") == [((20, 20), (2, 10)), ((30, 30), (3, 15))]
    for bad, message in [
        ("20x20/2x10", "at least two"),
        ("20x20,30x30/3x15", "FLUID/SOLID"),
        ("20x20/2x10,20x20/2x10", "repeated"),
        ("20x20/2x10,30x0/3x15", "positive integers"),
    ]:
        with pytest.raises(ConfigError, match=message):
            parse_pairs(bad)


def test_shipped_reference_base_case_only(tempdir):
    with pytest.raises(ConfigError, match="base case"):
        load_reference(Parameters(dp=10.0).validate(), tempdir, MPI.COMM_WORLD, None)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--meshes", "20x20/2x10"], "at least two pairs"),
        (["--reference-cells", "7"], "grid line"),
        (["--reference-cells", "x"], "positive integer"),
        (["--set", "X_V"], "set = 'X_V'"),
        (["--reference-json", "--reference-cells", "40"], "not allowed with"),
        (["--steady", "--pseudo-time"], "not allowed with"),
    ],
)
def test_bad_input(args, message, tempdir, capsys):
    out = tempdir / "bad"
    assert cli.main(["convergence", "--output", str(out), *args]) == 2
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not out.exists()
