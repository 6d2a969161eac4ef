# summary.json's linear_solver record (fsi_dlm.simulation.summary): which strategy ran, its
# factorisations, Krylov iterations and linear solves (so that iterations per solve is their
# ratio), the preconditioner's set-up seconds and the peak memory. Checked against what each
# path must do: the paper's linear bar solves once per pseudo-time step; a neo-Hookean particle
# at least once per physical-time step (Newton's iterates), on the Schur path with no Krylov
# iteration at all.

import json

from fsi_dlm.cli import main


def _summary(tempdir, *argv: str) -> dict:
    out = tempdir / "out"
    assert main(["run", *argv, "--no-fields", "--quiet", "--output", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_pseudo_time_solves_once_a_step(tempdir):
    s = _summary(tempdir, "--fluid", "20x20", "--solid", "2x10")
    ls = s["linear_solver"]
    assert ls["strategy"] == "reuse" and ls["factorisations"] == 1
    assert ls["linear_solves"] == s["steps"]
    # the first solve is the factorisation's direct one; the others take about one iteration
    assert 0 < ls["krylov_iterations"] <= 2 * ls["linear_solves"]
    assert 0.0 < ls["setup_s"] <= s["timings"]["total_s"]
    assert ls["peak_memory_mb"] > 10.0


def test_newton_on_the_schur_path_counts_its_solves(tempdir):
    s = _summary(tempdir, "--problem", "shear-particle", "--fluid", "32x16", "--t-end", "0.1")
    ls = s["linear_solver"]
    assert s["steps"] == 5 and ls["linear_solves"] >= 2 * s["steps"]  # >= 2 Newton iterates
    assert ls["krylov_iterations"] == 0
