"""The command line: bad input refused in words, numerical failure reported, records kept.

Each bad input must give exit code 2, one message naming the value and the
rule, and write nothing. In-process calls of ``fsi_dlm.cli.commands`` run on all
MPI ranks (the command is collective); the subprocess checks of the exit
code and the absence of a traceback run in serial.
"""

import json
import subprocess
import sys

from mpi4py import MPI

import pytest

from fsi_dlm.cli import main

TINY = ["--fluid", "10x10", "--solid", "1x5", "--no-fields", "--quiet"]

BAD = [
    (["--fluid", "5x"], "fluid = '5x'"),
    (["--fluid", "0x25"], "fluid = '0x25'"),
    (["--solid", "-5x25"], "solid = '-5x25'"),
    (["--solid", "5x25x3"], "solid = '5x25x3'"),
    (["--dp", "0"], "dp = 0.0: must be finite and positive"),
    (["--dp", "nan"], "dp = nan: must be finite and positive"),
    (["--E", "-1e5"], "E = -100000.0: must be finite and positive"),
    (["--eta", "inf"], "eta = inf: must be finite and positive"),
    (["--dt", "0"], "dt = 0.0"),
    (["--tol", "-1e-5"], "tol = -1e-05"),
    (["--dt", "abc"], "dt = 'abc': must be a number"),
    (["--length", "0"], "length = 0.0"),
    (["--max-steps", "0"], "max_steps = 0"),
    (["--max-steps", "2.5"], "max_steps = '2.5'"),
    (["--bar-center", "0.95"], "must lie strictly inside the channel"),
    (["--bar-width", "0"], "bar_width = 0.0"),
    (["--bar-height", "1.5"], "bar_height = 1.5: must be below the channel height"),
    (["--bar-height", "-0.5"], "bar_height = -0.5"),
    (["--set", "X_V"], "set = 'X_V': must be one of B_V, D_V, D_SV, B_SV"),
    (["--solver", "cg"], "solver = 'cg'"),
    (["--config", "no/such/file.toml"], "no such file"),
    (["--petsc-options", "ksp_view"], "petsc-options = 'ksp_view'"),
]


@pytest.mark.parametrize(("args", "message"), BAD)
def test_bad_input(args, message, tempdir, capsys):
    out = tempdir / "out"
    assert main(["run", *TINY, *args, "--output", str(out)]) == 2
    if MPI.COMM_WORLD.rank == 0:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def _write(path, text):
    if MPI.COMM_WORLD.rank == 0:
        path.write_text(text)
    MPI.COMM_WORLD.Barrier()
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('fluid = "20x20"\nbogus = 1\n', "unknown key 'bogus'"),
        ("fluid = [20, 20\n", "not valid TOML"),
        ('dp = "big"\n', "dp = 'big': must be a number"),
        ("steady = 1\n", "steady = 1: must be true or false"),
    ],
)
def test_bad_config_file(text, message, tempdir, capsys):
    cfg = _write(tempdir / "bad.toml", text)
    out = tempdir / "out"
    assert main(["run", *TINY, "--config", str(cfg), "--output", str(out)]) == 2
    if MPI.COMM_WORLD.rank == 0:
        assert message in capsys.readouterr().err
    assert not out.exists()


def test_unreadable_config(tempdir, capsys):
    """A folder given as the configuration file cannot be read: said so."""
    assert main(["run", *TINY, "--config", str(tempdir), "--output", str(tempdir / "o")]) == 2
    if MPI.COMM_WORLD.rank == 0:
        assert "cannot be read" in capsys.readouterr().err


def test_config_file_and_override(tempdir):
    """Options override the file; the resolved configuration is written beside the results."""
    cfg = _write(tempdir / "run.toml", '[run]\nfluid = "20x20"\nsolid = "2x10"\ndp = 3.0\n')
    out = tempdir / "out"
    assert main(["run", *TINY, "--config", str(cfg), "--steady", "--output", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["fluid"] == "10x10"  # the option wins
    assert summary["parameters"]["dp"] == 3.0  # from the file
    # rerun from the written configuration: same answer
    out2 = tempdir / "out2"
    assert (
        main(
            [
                "run",
                "--no-fields",
                "--quiet",
                "--config",
                str(out / "config.toml"),
                "--output",
                str(out2),
            ]
        )
        == 0
    )
    again = json.loads((out2 / "summary.json").read_text())
    assert again["parameters"] == summary["parameters"]
    assert again["top_left"]["du"] == pytest.approx(summary["top_left"]["du"], rel=1e-10)


def test_existing_results_refused(tempdir, capsys):
    out = tempdir / "out"
    assert main(["run", *TINY, "--steady", "--output", str(out)]) == 0
    before = (out / "summary.json").read_text()
    assert main(["run", *TINY, "--steady", "--dp", "2", "--output", str(out)]) == 2
    if MPI.COMM_WORLD.rank == 0:
        assert "already holds results" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == before
    assert main(["run", *TINY, "--steady", "--dp", "2", "--overwrite", "--output", str(out)]) == 0


def test_not_converged_keeps_state(tempdir):
    """--max-steps too small: exit 3, summary says why, checkpoint kept for --resume."""
    out = tempdir / "out"
    assert main(["run", *TINY, "--max-steps", "3", "--output", str(out)]) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is False and summary["steps"] == 3
    assert "max_steps = 3" in summary["reason"]
    assert (out / "checkpoint.npz").exists()
    # continue with more steps allowed: converges from where it stopped
    assert main(["run", "--quiet", "--no-fields", "--resume", str(out), "--max-steps", "100"]) == 0
    done = json.loads((out / "summary.json").read_text())
    assert done["converged"] and done["resumed_from_step"] == 3 and done["steps"] > 3


def test_collocation_too_dense_reported(tempdir):
    out = tempdir / "out"
    args = ["--fluid", "10x10", "--solid", "4x20", "--no-fields", "--quiet", "--steady"]
    assert main(["run", *args, "--output", str(out)]) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["converged"] and "collocation too dense" in summary["reason"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--eta", "1e-300"], "NaN or Inf"),
        (["--petsc-options", "-mat_mumps_icntl_23 1 -mat_mumps_icntl_14 1"], "INFOG(1) = -19"),
    ],
)
def test_numerical_failure_in_words(args, message, tempdir):
    out = tempdir / "out"
    assert main(["run", *TINY, "--steady", *args, "--output", str(out)]) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["converged"] and message in summary["reason"]


@pytest.mark.skip_in_parallel
@pytest.mark.parametrize("args", [["--fluid", "5x"], ["--bar-center", "2"], ["--bogus"]])
def test_exit_code_and_no_traceback(args, tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "fsi_dlm", "run", *args, "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()
