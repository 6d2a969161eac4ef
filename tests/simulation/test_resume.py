"""Interruption and resume: SIGTERM/SIGINT write a checkpoint; --resume finishes the same run.

The resumed run must end with the profile of an uninterrupted run (1e-10
relative), also when it resumes on a different number of processes. These
tests start their own processes (``mpirun``), so they run in serial only.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

CASE = ["--fluid", "20x20", "--solid", "2x10", "--dt", "1e-4", "--no-fields"]
MPIRUN = str(Path(sys.executable).parent / "mpirun")


def command(n):
    base = [sys.executable, "-m", "fsi_dlm", "run"]
    return base if n == 1 else [MPIRUN, "-n", str(n), *base]


def profile(folder):
    s = json.loads((folder / "summary.json").read_text())
    assert s["converged"], s["reason"]
    return s


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "run"
    subprocess.run([*command(1), *CASE, "--output", str(out), "--quiet"], check=True, timeout=600)
    return profile(out)


def interrupt(out, n, sig, after_step=40):
    """Start a run on n processes, send sig once it has passed after_step; return its log."""
    log = out.parent / f"{out.name}.log"
    with log.open("w") as f:
        proc = subprocess.Popen(
            [*command(n), *CASE, "--checkpoint-every", "5", "--output", str(out)],
            stdout=f,
            stderr=subprocess.STDOUT,
        )
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if f"step {after_step:4d}" in log.read_text():
            break
        time.sleep(0.05)
    assert proc.poll() is None, log.read_text()
    proc.send_signal(sig)
    rc = proc.wait(timeout=120)
    return rc, log.read_text()


@pytest.mark.skip_in_parallel
@pytest.mark.parametrize(
    ("n_run", "n_resume", "sig"), [(2, 1, signal.SIGTERM), (1, 2, signal.SIGINT)]
)
def test_interrupt_and_resume(n_run, n_resume, sig, uninterrupted, tmp_path):
    out = tmp_path / "run"
    rc, log = interrupt(out, n_run, sig)
    assert rc in (128 + sig, -sig) or rc == 128 + sig, log
    assert "checkpoint written" in log and "Traceback" not in log
    assert (out / "checkpoint.npz").exists() and not (out / "summary.json").exists()
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]  # nothing half-written
    subprocess.run([*command(n_resume), "--resume", str(out), "--quiet"], check=True, timeout=600)
    resumed = profile(out)
    assert resumed["resumed_from_step"] >= 40
    assert resumed["steps"] == uninterrupted["steps"]
    for k in ("ux", "uy", "eps11", "eps22"):
        a, b = np.asarray(resumed["left_side"][k]), np.asarray(uninterrupted["left_side"][k])
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b)), k
    # t_c at the end is an increment 1e5 times smaller than the first; the Krylov
    # tolerance (1e-10 of the whole system) shows in it at about 1e-5 relative
    np.testing.assert_allclose(resumed["tc"], uninterrupted["tc"], rtol=1e-4)


@pytest.mark.skip_in_parallel
def test_resume_refuses_new_parameters(tmp_path):
    out = tmp_path / "run"
    subprocess.run(
        [*command(1), *CASE, "--max-steps", "2", "--output", str(out), "--quiet"], timeout=600
    )
    r = subprocess.run(
        [*command(1), "--resume", str(out), "--dp", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 2 and "only --max-steps and --t-end may change" in r.stderr
