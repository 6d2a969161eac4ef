# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Reduced versions of the paper's studies, through the same code as ``fsi_dlm study``.

Each test runs one study of :mod:`fsi_dlm.studies.paper` on small meshes (the
paper's coarsest pairs F(20x20)/S(2x10) and F(30x30)/S(3x15)), in steady
mode where the study is not about the pseudo-time step, and checks the
paper's conclusions (section 5) as numbers:

- the four sets agree (top-left ``|u|`` within 5 %), and lie near the
  body-fitted reference (within 10 %; dp = 10 scaled by 10);
- no pseudo-time step dependence (spread below 0.1 %);
- a solid finer than the fluid velocity can carry is reported as
  ``collocation too dense`` while the coarse one converges;
- the shear-rate jump at the boundary collocation points is larger with
  multipliers on the boundary only (B) than over the whole solid (D).

Runs in serial and under ``mpirun -n 2``.
"""

import fsi_dlm  # noqa: F401, I001  (first: the wheel stack loads before dolfinx, petsc4py)

import json
from pathlib import Path

from mpi4py import MPI

import pytest

from fsi_dlm.cli import commands as cli
from fsi_dlm.spec.problem import SETS
from fsi_dlm.errors import ConfigError
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.studies.paper import run_study
from fsi_dlm.studies.paper_cases import STUDIES, study_cases
from fsi_dlm.studies.paper_record import TOO_DENSE

COMM = MPI.COMM_WORLD
REF_TOP = bodyfitted_base()["du"][-1]
F20 = {"label": "F(20x20)/S(2x10)", "fluid": (20, 20), "solid": (2, 10)}
F30 = {"label": "F(30x30)/S(3x15)", "fluid": (30, 30), "solid": (3, 15)}


@pytest.fixture(scope="module")
def outdir(tmp_path_factory) -> Path:
    """One folder for the module, the same on every rank."""
    path = COMM.bcast(str(tmp_path_factory.mktemp("studies")) if COMM.rank == 0 else None)
    return Path(path)


@pytest.fixture(scope="module")
def mesh(outdir):
    return run_study("mesh", outdir / "mesh", steady=True, configs=[F20, F30], draw=False)


def test_mesh_sets_agree(mesh):
    """Paper 5.2: all four sets converge and agree; all near the body-fitted reference."""
    assert len(mesh["cases"]) == 8
    assert all(r["status"] == "converged" for r in mesh["cases"])
    c = mesh["conclusions"]
    assert c["max_set_spread_pct"] < 5.0
    for r in mesh["cases"]:
        assert abs(r["err_top_pct"]) < 10.0, r["case"]
        assert r["top_du"] == pytest.approx(REF_TOP, rel=0.10)


def test_mesh_tables(mesh, outdir):
    """The CSV and JSON tables hold one row per case."""
    if COMM.rank == 0:
        lines = (outdir / "mesh" / "mesh_cases.csv").read_text().splitlines()
        assert lines[0].startswith("case,set,label,fluid,solid")
        assert len(lines) == 1 + 8
        data = json.loads((outdir / "mesh" / "mesh.json").read_text())
        assert (
            data["conclusions"]["max_set_spread_pct"] == mesh["conclusions"]["max_set_spread_pct"]
        )
        assert (outdir / "mesh" / "mesh_profiles.csv").exists()


def test_restart_reads_cases_back(mesh, outdir):
    """A second run of the same study recomputes nothing and gives the same numbers."""
    again = run_study("mesh", outdir / "mesh", steady=True, configs=[F20, F30], draw=False)
    assert all(r["reused"] for r in again["cases"])
    assert [r["top_du"] for r in again["cases"]] == [r["top_du"] for r in mesh["cases"]]


def test_mesh_dp10_figure(outdir):
    """Paper 5.2, dp = 10: sets agree, ten times the dp = 1 reference; Fig. 5 is drawn."""
    r = run_study("mesh-dp10", outdir / "dp10", steady=True, configs=[F20], sets=["B_V", "D_V"])
    assert r["conclusions"]["max_set_spread_pct"] < 5.0
    for case in r["cases"]:
        assert case["top_du"] == pytest.approx(10 * REF_TOP, rel=0.10)
    if COMM.rank == 0:
        png = outdir / "dp10" / "mesh-dp10_du.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dt_no_dependence(outdir):
    """Paper 5.3: two pseudo-time steps give the same bar to 0.1 %."""
    configs = [{**F20, "label": f"dt = {dt:g}", "dt": dt} for dt in (0.1, 0.01)]
    r = run_study("dt", outdir / "dt", configs=configs, draw=False)
    c = r["conclusions"]
    assert set(c["dt_spread"]) == set(SETS)
    assert c["max_dt_spread_pct"] < 0.1
    assert c["max_set_spread_pct"] < 5.0
    for s in c["dt_spread"].values():
        assert s["profile_spread_pct"] < 0.1
        assert s["steps"]["0.1"] < s["steps"]["0.01"]


def test_ratio_too_dense_reported(outdir):
    """Paper 5.4: S(8x40) at F(20x20) is refused as too dense; S(2x10) converges."""
    configs = [
        {"label": "S(2x10)", "fluid": (20, 20), "solid": (2, 10)},
        {"label": "S(8x40)", "fluid": (20, 20), "solid": (8, 40)},
    ]
    r = run_study("ratio", outdir / "ratio", steady=True, configs=configs, draw=False)
    status = {(c["label"], c["set"]): c["status"] for c in r["cases"]}
    for s in SETS:
        assert status["S(2x10)", s] == "converged"
        assert status["S(8x40)", s] == TOO_DENSE
    assert r["conclusions"]["too_dense"] == ["S(8x40)"]
    assert r["conclusions"]["not_converged"] == []
    dense = [c for c in r["cases"] if c["status"] == TOO_DENSE]
    assert all("collocation too dense" in c["reason"] for c in dense)


def test_flow_shear_jump(outdir):
    """Paper 5.5: the shear-rate jump at the collocation points is larger for B than D."""
    r = run_study("flow", outdir / "flow", steady=True, configs=[F20])
    ratios = r["conclusions"]["shear_jump_ratio_B_over_D"]
    assert set(ratios) == {"B_V/D_V", "B_SV/D_SV"}
    for pair in ratios.values():
        for side in ("left", "right"):
            assert pair[side]["rms"] > 1.0
    for pair in r["conclusions"]["leak_ratio_B_over_D"].values():
        assert pair["flux_fraction"] > 1.0
    if COMM.rank == 0:
        for name in ("flow.png", "flow_zoom.png", "flow_shear_lines.png", "flow_shear_lines.csv"):
            assert (outdir / "flow" / name).stat().st_size > 0


def test_bad_input(outdir):
    """Bad study names, sets and --steady for the dt study are one-line errors (exit 2)."""
    with pytest.raises(ConfigError, match="study"):
        study_cases("nope")
    with pytest.raises(ConfigError, match="sets"):
        study_cases("mesh", sets=["X_V"])
    with pytest.raises(ConfigError, match="pseudo-time"):
        study_cases("dt", steady=True)
    assert cli.main(["study", "dt", "--steady", "--output", str(outdir / "bad")]) == 2
    assert cli.main(["study", "mesh", "--sets", "B_X", "--output", str(outdir / "bad")]) == 2


def test_definitions():
    """The full studies are the paper's (section 5)."""
    assert [c["solid"] for c in STUDIES["mesh"].configs] == [
        (n // 10, n // 2) for n in range(20, 61, 10)
    ]
    assert STUDIES["mesh-dp10"].base["dp"] == 10.0
    assert [c["dt"] for c in STUDIES["dt"].configs] == [0.1, 0.01, 0.001, 0.0001]
    cases = study_cases("ratio")
    assert len(cases) == 4 * len(STUDIES["ratio"].configs)
    assert {c.params.fluid for c in cases} == {(50, 50)}
    assert len({c.id for c in study_cases("mesh")}) == 20
