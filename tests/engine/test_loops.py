# The pseudo-time loop's growth of a step too slow for its budget (fsi_dlm.engine.loops): the rule
# itself on made-up t_c histories, then a soft flap in a lid-driven cavity (demos/flap_in_cavity.py)
# that the paper's dt alone does not converge in max_steps, against its own --steady solution
# (the fixed point does not depend on dt: the two must agree to the loop's tolerance), and the
# paper's bar, whose default run takes no growth.

import json
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from fsi_dlm.cli import main
from fsi_dlm.engine.loops import BUDGET_FRACTION, GROWTH_WINDOW, slow_contraction

COMM = MPI.COMM_WORLD
FLAP = Path(__file__).resolve().parents[2] / "demos" / "flap_in_cavity.py"


def _history(rate: float, steps: int = GROWTH_WINDOW + 1) -> list[float]:
    return [rate**k for k in range(steps)]


def test_slow_contraction_rule():
    tol, budget = 1e-5, 500
    # 0.97 a step: log(1e-5) / log(0.97) = 378 steps in all, past half of 500
    assert slow_contraction(_history(0.97), 0, tol, budget) == pytest.approx(0.97)
    assert np.log(tol) / np.log(0.97) > BUDGET_FRACTION * budget
    assert slow_contraction(_history(0.97), 0, tol, 1000) is None  # it fits in 1000 steps
    assert slow_contraction(_history(0.97)[:-1], 0, tol, budget) is None  # too few steps
    # the paper's bar: about 0.66 a step at dt = 1e-3 and 0.946 at dt = 1e-4 (206 steps):
    # both fit in half of the default 500 steps, so neither grows
    assert slow_contraction(_history(0.66), 0, tol, budget) is None
    assert slow_contraction(_history(0.946), 0, tol, budget) is None
    assert slow_contraction(_history(1.01), 0, tol, budget) is None  # not falling
    # only the steps at the current dt count: a growth at step 3 restarts the window
    assert slow_contraction([1.0, 0.5, 0.25, *_history(0.97)], 3, tol, budget) is not None
    assert slow_contraction([1.0, 0.5, 0.25, *_history(0.97)[:-1]], 3, tol, budget) is None


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("loops") if COMM.rank == 0 else None
    return Path(COMM.bcast(str(path) if path else None, root=0))


def _run(folder: Path, name: str, *options: str, rc: int = 0) -> dict:
    out = folder / name
    argv = ["run", "--problem", str(FLAP), "--fluid", "20x20", "--solid", "1x10"]
    assert main([*argv, *options, "--no-fields", "--quiet", "--output", str(out)]) == rc
    return json.loads((out / "summary.json").read_text())


def test_soft_flap_converges_by_growing_the_step(folder):
    steady = _run(folder, "steady", "--steady")
    pseudo = _run(folder, "pseudo")
    assert steady["converged"] and pseudo["converged"]
    assert steady["dt_growth"] == []
    growth = pseudo["dt_growth"]
    assert growth and growth[-1][1] > 10 * pseudo["parameters"]["dt"]
    assert pseudo["steps"] < pseudo["parameters"]["max_steps"]
    # at the paper's dt alone t_c falls by ~0.995 a step (its first steps): log(1e-5) /
    # log(0.995) ~ 2000 steps, four times the default max_steps
    tc = pseudo["tc"]
    rate = (tc[GROWTH_WINDOW] / tc[0]) ** (1 / GROWTH_WINDOW)
    assert np.log(pseudo["parameters"]["tol"]) / np.log(rate) > pseudo["parameters"]["max_steps"]
    # a run stopped short says what to do, --steady included (exit 3: not converged)
    short = _run(folder, "short", "--max-steps", "20", rc=3)
    assert not short["converged"] and "--steady" in short["reason"]
    # the same fixed point: the flap's side profile agrees to the loop's tolerance (1e-5 of
    # the largest displacement, with a margin for the steady passes' own tolerance)
    a, b = (np.array(s["solids"][0]["profile"]["du"]) for s in (pseudo, steady))
    assert np.max(np.abs(a - b)) <= 1e-4 * np.max(np.abs(b))


def test_paper_bar_takes_no_growth(folder):
    out = folder / "bar"
    argv = ["run", "--fluid", "20x20", "--solid", "2x10", "--no-fields", "--quiet"]
    assert main([*argv, "--output", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] and summary["dt_growth"] == []


def test_resumed_flap_keeps_its_grown_step(folder):
    # the checkpoint holds dt and its growths: a run stopped after 20 steps and resumed
    # continues from the grown step with the growths it had, and ends at the uninterrupted
    # run's fixed point (the later growths may differ: the budget was 20 steps before the
    # interruption, 500 after), within the loop's tolerance (1e-5) of the largest displacement
    whole = _run(folder, "whole")
    short = _run(folder, "resumed", "--max-steps", "20", rc=3)
    out = folder / "resumed"
    assert main(["run", "--resume", str(out), "--max-steps", "500", "--no-fields", "--quiet"]) == 0
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["resumed_from_step"] == 20 and len(short["dt_growth"]) >= 2
    assert resumed["dt_growth"][: len(short["dt_growth"])] == short["dt_growth"]
    assert resumed["converged"] and resumed["steps"] < whole["parameters"]["max_steps"]
    a, b = (np.array(s["solids"][0]["profile"]["du"]) for s in (resumed, whole))
    assert np.max(np.abs(a - b)) <= 1e-5 * np.max(np.abs(b))
