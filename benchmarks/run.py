# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Benchmark of the DLM/FD solver: cost per phase, scaling, and the cost floor.

Usage (from the repository root)::

    .venv/bin/python benchmarks/run.py                 # every default case
    .venv/bin/python benchmarks/run.py --quick         # the F(50x50) cases only
    .venv/bin/python benchmarks/run.py --cases s50 p50 # chosen cases
    .venv/bin/python benchmarks/run.py --list          # the cases

Each case runs in a fresh process (``python benchmarks/run.py --worker NAME``,
under ``mpirun -n N`` for the parallel case) so that the peak memory is the
case's own and the form compilation is measured, by default, with an empty
form cache. The worker runs the case through :func:`fsi_dlm.simulation.case.run_case`
(the code path of ``python -m fsi_dlm run``, fields and PNG included), then
frees the solver's factorisation and times one fresh MUMPS LU factorisation
plus solve of the final system (:meth:`DLMSolver.direct_solve_seconds`, the
cost floor) and the same with MUMPS' default options.

The driver writes ``results.json`` and ``results.md`` (see ``README.md`` in
this folder for every column).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: Phases of :class:`fsi_dlm.timing.Timings` that make up the solver's own time
#: (form compilation, checkpoints and output excluded).
SOLVER_PHASES = ("mesh", "assembly", "coupling", "collocation check", "factorisation", "solve")
#: Every phase, in table order.
PHASES = ("forms", *SOLVER_PHASES, "checkpoint", "output")

#: name -> case. ``np``: MPI processes; other keys are :class:`fsi_dlm.problems.Parameters` fields.
CASES: dict[str, dict[str, Any]] = {
    "s50": dict(fluid="50x50", solid="5x25", steady=True),
    "s100": dict(fluid="100x100", solid="10x50", steady=True),
    "s200": dict(fluid="200x200", solid="20x100", steady=True),
    "s400": dict(fluid="400x400", solid="40x200", steady=True),
    "p50": dict(fluid="50x50", solid="5x25", steady=False, dt=1e-3),
    "p100": dict(fluid="100x100", solid="10x50", steady=False, dt=1e-3),
    "p200": dict(fluid="200x200", solid="20x100", steady=False, dt=1e-3),
    "p50-lu": dict(fluid="50x50", solid="5x25", steady=False, dt=1e-3, solver="lu"),
    "s200-np2": dict(fluid="200x200", solid="20x100", steady=True, np=2),
    # not in the default set: the block low-rank variant of the biggest case
    "s400-blr": dict(fluid="400x400", solid="40x200", steady=True, solver="blr"),
    # not in the default set: a set with the fluid-stress blocks I, P (more coupling work)
    "p50-bsv": dict(fluid="50x50", solid="5x25", steady=False, dt=1e-3, set="B_SV"),
}
for _case in CASES.values():
    _case.setdefault("set", "D_V")
    _case.setdefault("solver", "reuse")
    _case.setdefault("np", 1)

#: Cases run ``--repeats`` times: the short ones (their ratios move by 10-20 % from run
#: to run) and the pair of the parallel speed-up (single runs gave 0.94 x to 1.4 x).
REPEATED_CASES = ["s50", "p50", "p50-lu", "s200", "s200-np2"]
DEFAULT_CASES = ["s50", "p50", "p50-lu", "s100", "p100", "s200", "p200", "s200-np2", "s400"]
QUICK_CASES = ["s50", "p50", "p50-lu"]
#: Size series for the exponent fits.
SERIES = {"steady": ["s50", "s100", "s200", "s400"], "pseudo-time": ["p50", "p100", "p200"]}

#: Targets of issue 8.
TARGET_STEADY = 2.0
TARGET_PSEUDO = 4.0
TARGET_COUPLING = 0.10
TARGET_PROFILE = 1e-8


# ------------------------------------------------------------------------------------
# worker: one case, in its own process
# ------------------------------------------------------------------------------------
def _rss_mb() -> float:
    """Peak resident memory of this process so far, MB (``ru_maxrss`` is KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker(
    name: str, result_path: Path, outdir: Path, petsc_options: str, baseline_repeats: int
) -> int:
    """Run case ``name``; rank 0 writes its record to ``result_path``."""
    t_start = time.perf_counter()
    importlib.import_module("fsi_dlm")  # first: loads dolfinx_solver before dolfinx/petsc4py
    from mpi4py import MPI
    from petsc4py import PETSc

    import dolfinx
    import fsi_dlm.simulation.case as fr
    from fsi_dlm import __version__
    from fsi_dlm.diagnostics.profiles import left_side
    from fsi_dlm.engine.solver import DLMSolver
    from fsi_dlm.problems.channel_bar import bar_box
    from fsi_dlm.problems.parameters import Parameters
    from fsi_dlm.simulation.command import parse_petsc_options

    comm = MPI.COMM_WORLD
    t_imported = time.perf_counter()
    case = {k: v for k, v in CASES[name].items() if k != "np"}
    params = Parameters.from_dict(case, source=f"benchmark case {name}")

    class Probe(DLMSolver):
        """The solver of :func:`run_case`, kept for the baseline, with a per-step log."""

        instance: Probe | None = None

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            Probe.instance = self
            self.step_log: list[dict[str, float]] = []
            self._mark: tuple[float, dict[str, float]] | None = None

        def close(self) -> None:
            """Kept open: the floor below needs the solver (the worker's process ends after)."""

        def update_coupling(self) -> None:
            self._mark = (time.perf_counter(), dict(self.timings.seconds))
            super().update_coupling()

        def solve(self, steady: bool, guess_ratio: float = 0.0) -> None:
            super().solve(steady, guess_ratio)
            t0, before = self._mark
            rec = {
                k: self.timings.seconds.get(k, 0.0) - before.get(k, 0.0)
                for k in ("coupling", "collocation check", "assembly", "factorisation", "solve")
            }
            rec["step"] = time.perf_counter() - t0
            self.step_log.append(rec)

    fr.DLMSolver = Probe
    opts = parse_petsc_options(petsc_options) if petsc_options else None
    comm.Barrier()
    t0 = time.perf_counter()
    summary = fr.run_case(params, outdir, comm, petsc_options=opts, write_fields=True)
    comm.Barrier()
    run_s = time.perf_counter() - t0
    rss_run = _rss_mb()
    solver = Probe.instance

    # the cost floor: free the solver's factorisation first (memory), then one
    # fresh factorisation + solve of the final system, as the library measures it
    solver.ksp.reset()
    repeats = [solver.direct_solve_seconds() for _ in range(max(1, baseline_repeats))]
    # the median repeat (by factorisation + solve): one disturbed timing does not move it
    base_fact, base_solve = sorted(repeats, key=sum)[len(repeats) // 2]
    default = _default_mumps_baseline(solver, PETSc, MPI)
    rss_all = _rss_mb()

    timings = {k: comm.allreduce(solver.timings.seconds.get(k, 0.0), op=MPI.MAX) for k in PHASES}
    solver_total = comm.allreduce(
        sum(solver.timings.seconds.get(k, 0.0) for k in SOLVER_PHASES), op=MPI.MAX
    )
    # per-step times, maximum over ranks
    logs = comm.allgather(solver.step_log)
    steps_log = [{k: max(lg[i][k] for lg in logs) for k in rec} for i, rec in enumerate(logs[0])]
    x_left = bar_box(params)[0][0]
    profile = left_side(solver.u, x_left)
    peak_run = comm.allreduce(rss_run, op=MPI.SUM)
    peak_all = comm.allreduce(rss_all, op=MPI.SUM)
    if comm.rank == 0:
        record = {
            "case": name,
            "np": comm.size,
            "parameters": params.to_dict(),
            "converged": summary["converged"],
            "reason": summary["reason"],
            "steps": summary["steps"],
            "dofs": summary["dofs"],
            "linear_solver": summary["linear_solver"],
            "timings": timings,
            "solver_total_s": solver_total,
            "run_case_s": run_s,
            "startup_s": t_imported - t_start,
            "baseline": {
                "direct_solve_seconds": {"factorisation_s": base_fact, "solve_s": base_solve},
                "direct_solve_repeats": repeats,
                "mumps_defaults": default,
            },
            "peak_rss_mb": peak_run,
            "peak_rss_with_baseline_mb": peak_all,
            "step_log": steps_log,
            "left_side": profile,
            "top_left_du": profile["du"][-1] if profile["du"] else None,
            "versions": {
                "fsi_dlm": __version__,
                "dolfinx": dolfinx.__version__,
                "petsc": ".".join(str(v) for v in PETSc.Sys.getVersion()),
                "python": platform.python_version(),
            },
        }
        result_path.write_text(json.dumps(record, indent=1))
    return 0


def floor_worker(name: str, result_path: Path, petsc_options: str) -> int:
    """The cold floor of case ``name``: the first factorisation + solve of a fresh process.

    The solver's own factorisation is the first one of its process, which
    pays for MUMPS' start-up and for memory the process has not touched yet;
    the floor measured after the run (:meth:`DLMSolver.direct_solve_seconds`)
    reuses that memory. Here a new process builds the same solver and its
    system at the undeformed points (the same sizes and, but for the points'
    cells, the same sparsity) and times one factorisation + solve of it, the
    first in the process.
    """
    importlib.import_module("fsi_dlm")
    from mpi4py import MPI

    from fsi_dlm.engine.solver import DLMSolver
    from fsi_dlm.problems.parameters import Parameters
    from fsi_dlm.simulation.command import parse_petsc_options

    comm = MPI.COMM_WORLD
    case = {k: v for k, v in CASES[name].items() if k != "np"}
    params = Parameters.from_dict(case, source=f"benchmark case {name}")
    opts = parse_petsc_options(petsc_options) if petsc_options else None
    solver = DLMSolver(params, comm, petsc_options=opts)
    solver.update_coupling()
    fact, solve = solver.direct_solve_seconds()
    if comm.rank == 0:
        result_path.write_text(json.dumps({"factorisation_s": fact, "solve_s": solve}))
    return 0


def _default_mumps_baseline(solver, PETSc, MPI) -> dict[str, float]:
    """Fresh MUMPS LU + solve of the final system with PETSc's and MUMPS' default options.

    :meth:`DLMSolver.direct_solve_seconds` uses the solver's own MUMPS options
    (QAMD ordering, ICNTL(7) = 6), which make one factorisation several times
    cheaper here; this is the floor a user gets from
    ``-pc_type lu -pc_factor_mat_solver_type mumps`` alone (METIS ordering).
    """
    comm = solver.comm
    A, b = solver.system(solver.params.steady)
    x = A.createVecRight()
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix("fsi_dlm_bench_default_")
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    ksp.setOperators(A)
    comm.Barrier()
    t0 = time.perf_counter()
    ksp.getPC().setUp()
    t1 = time.perf_counter()
    ksp.solve(b, x)
    t2 = time.perf_counter()
    out = {
        "factorisation_s": comm.allreduce(t1 - t0, op=MPI.MAX),
        "solve_s": comm.allreduce(t2 - t1, op=MPI.MAX),
    }
    for obj in (ksp, x, b, A):
        obj.destroy()
    return out


# ------------------------------------------------------------------------------------
# driver
# ------------------------------------------------------------------------------------
def _count_modules(cache_dir: Path) -> int:
    """Compiled form modules in a dolfinx JIT cache folder."""
    return sum(1 for _ in cache_dir.glob("*.so")) if cache_dir.is_dir() else 0


def _default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fenics"


def _mpirun() -> str:
    cand = Path(sys.executable).parent / "mpirun"
    return str(cand) if cand.exists() else (shutil.which("mpirun") or "mpirun")


def run_one(
    name: str, scratch: Path, form_cache: str, petsc_options: str, baseline_repeats: int
) -> dict[str, Any]:
    """Run one case in a fresh process; return its record (with driver-side data)."""
    case = CASES[name]
    cdir = scratch / name
    if cdir.exists():
        shutil.rmtree(cdir)
    cdir.mkdir(parents=True)
    if form_cache == "cold":
        cache = cdir / "jit-cache"
        (cdir / "dolfinx_jit_options.json").write_text(json.dumps({"cache_dir": str(cache)}))
    else:
        cache = _default_cache_dir()
    before = _count_modules(cache)
    result = cdir / "record.json"
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", name]
    cmd += ["--result", str(result), "--outdir", str(cdir / "out")]
    cmd += ["--baseline-repeats", str(baseline_repeats)]
    if petsc_options:
        cmd += ["--petsc-options", petsc_options]
    if case["np"] > 1:
        cmd = [_mpirun(), "-n", str(case["np"]), *cmd]
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    load0 = os.getloadavg()
    print(f"[bench] {name}: {' '.join(cmd)}", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cdir, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    (cdir / "stdout.txt").write_text(proc.stdout)
    (cdir / "stderr.txt").write_text(proc.stderr)
    if proc.returncode != 0 or not result.exists():
        tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
        print(f"[bench] {name}: FAILED (exit {proc.returncode})\n{tail}", flush=True)
        return {"case": name, "failed": True, "exit_code": proc.returncode, "stderr_tail": tail}
    rec = json.loads(result.read_text())
    compiled = _count_modules(cache) - before
    # the cold floor, in a fresh process of its own (same form cache, now warm)
    floor = cdir / "floor.json"
    fcmd = [sys.executable, str(Path(__file__).resolve()), "--floor-worker", name]
    fcmd += ["--result", str(floor)]
    if petsc_options:
        fcmd += ["--petsc-options", petsc_options]
    if case["np"] > 1:
        fcmd = [_mpirun(), "-n", str(case["np"]), *fcmd]
    fproc = subprocess.run(fcmd, cwd=cdir, env=env, capture_output=True, text=True)
    if fproc.returncode == 0 and floor.exists():
        rec["baseline"]["cold"] = json.loads(floor.read_text())
    else:
        print(f"[bench] {name}: cold floor FAILED (exit {fproc.returncode})", flush=True)
    rec["form_cache"] = {
        "mode": form_cache,
        "dir": "fresh per case" if form_cache == "cold" else str(cache),
        "modules_compiled": compiled,
        "state": "cold" if compiled > 0 else "warm",
    }
    rec["wall_s"] = wall
    rec["load_before"] = list(load0)
    rec["load_after"] = list(load1)
    _derive(rec)
    print(
        f"[bench] {name}: {rec['steps']} steps, {rec['dofs']['total']} unknowns, "
        f"solver {rec['solver_total_s']:.2f} s, ratio {rec['ratio']:.2f}, "
        f"peak {rec['peak_rss_mb']:.0f} MB, wall {wall:.1f} s, load {load0[0]:.1f}",
        flush=True,
    )
    return rec


def _derive(rec: dict[str, Any]) -> None:
    """Ratios and shares computed from a worker's record."""
    b = rec["baseline"]["direct_solve_seconds"]
    floor = b["factorisation_s"] + b["solve_s"]
    rec["baseline_s"] = floor
    rec["ratio"] = rec["solver_total_s"] / floor
    cold = rec["baseline"].get("cold")
    if cold:
        rec["baseline_cold_s"] = cold["factorisation_s"] + cold["solve_s"]
        rec["ratio_cold"] = rec["solver_total_s"] / rec["baseline_cold_s"]
    default = rec["baseline"].get("mumps_defaults")
    if default:
        rec["baseline_default_s"] = default["factorisation_s"] + default["solve_s"]
        rec["ratio_default"] = rec["solver_total_s"] / rec["baseline_default_s"]
    log = rec["step_log"]
    shares = [r["coupling"] / r["step"] for r in log if r["step"] > 0]
    total_step = sum(r["step"] for r in log)
    rec["coupling"] = {
        "per_step_s": rec["timings"]["coupling"] / max(1, len(log)),
        "share_of_steps": sum(r["coupling"] for r in log) / total_step if total_step else 0.0,
        "max_step_share": max(shares) if shares else 0.0,
        "median_step_share": sorted(shares)[len(shares) // 2] if shares else 0.0,
        "share_of_solver_total": rec["timings"]["coupling"] / rec["solver_total_s"],
    }
    rec["step_s"] = {
        "mean": total_step / max(1, len(log)),
        "median": sorted(r["step"] for r in log)[len(log) // 2] if log else 0.0,
    }


def _slope(xs: list[float], ys: list[float]) -> float | None:
    """Least-squares slope of log(y) against log(x); None with fewer than two usable points."""
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x > 0 and y > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx


def fits(records: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Exponent of each phase against the total unknowns, per size series."""
    out = {}
    for series, names in SERIES.items():
        recs = [records[n] for n in names if n in records and not records[n].get("failed")]
        if len(recs) < 2:
            continue
        n = [r["dofs"]["total"] for r in recs]
        quantities = {p: [r["timings"][p] for r in recs] for p in PHASES}
        quantities["solver total"] = [r["solver_total_s"] for r in recs]
        quantities["coupling per step"] = [r["coupling"]["per_step_s"] for r in recs]
        quantities["step (mean)"] = [r["step_s"]["mean"] for r in recs]
        quantities["baseline factorisation"] = [
            r["baseline"]["direct_solve_seconds"]["factorisation_s"] for r in recs
        ]
        quantities["baseline solve"] = [
            r["baseline"]["direct_solve_seconds"]["solve_s"] for r in recs
        ]
        quantities["factorisation (one)"] = [
            r["timings"]["factorisation"] / max(1, r["linear_solver"]["factorisations"])
            for r in recs
        ]
        quantities["solve per iteration"] = [
            r["timings"]["solve"] / max(1, r["linear_solver"]["krylov_iterations"]) for r in recs
        ]
        quantities["FGMRES iterations"] = [r["linear_solver"]["krylov_iterations"] for r in recs]
        quantities["peak memory"] = [r["peak_rss_mb"] for r in recs]
        out[series] = {
            "cases": [r["case"] for r in recs],
            "unknowns": n,
            "exponents": {k: _slope(n, v) for k, v in quantities.items()},
        }
    return out


def profile_difference(a: dict[str, Any], b: dict[str, Any]) -> float:
    """max |a - b| / max |b| over the ux, uy columns of two left-side profiles."""
    num = den = 0.0
    for key in ("ux", "uy"):
        for x, y in zip(a["left_side"][key], b["left_side"][key]):
            num = max(num, abs(x - y))
            den = max(den, abs(y))
    if len(a["left_side"]["y"]) != len(b["left_side"]["y"]):
        return math.inf
    return num / den if den else num


def _cold_target(add, r: dict[str, Any], what: str, limit: float) -> None:
    """The same ratio target against the cold floor (a fresh process's first factorisation)."""
    if "ratio_cold" not in r:
        return
    cold = r["baseline"]["cold"]
    add(
        f"{what} total <= {limit:g} x one factorisation + solve, the floor measured cold "
        "(the first factorisation of a fresh process, as the solver's own is)",
        r["ratio_cold"] <= limit,
        f"{r['ratio_cold']:.2f} x ({r['solver_total_s']:.2f} s / "
        f"{cold['factorisation_s']:.2f} + {cold['solve_s']:.2f} s)",
    )


def targets(records: dict[str, dict[str, Any]], fit: dict[str, Any]) -> list[dict[str, Any]]:
    """Issue 8's targets, each with the measured numbers and met / not met."""
    ok = {n: r for n, r in records.items() if not r.get("failed")}
    out: list[dict[str, Any]] = []

    def add(target: str, met: bool | None, value: str) -> None:
        out.append({"target": target, "met": met, "measured": value})

    if "s50" in ok:
        r = ok["s50"]
        add(
            f"steady F(50x50)/S(5x25) total <= {TARGET_STEADY:g} x one factorisation + solve",
            r["ratio"] <= TARGET_STEADY,
            f"{r['ratio']:.2f} x ({r['solver_total_s']:.2f} s / {r['baseline_s']:.2f} s); "
            f"{r.get('ratio_default', float('nan')):.2f} x the floor with MUMPS' default options",
        )
        _cold_target(add, r, "steady F(50x50)/S(5x25)", TARGET_STEADY)
    if "p50" in ok:
        r = ok["p50"]
        lu = ok.get("p50-lu")
        extra = ""
        if lu:
            extra = (
                f"; solver=lu (refactorise every step): {lu['ratio']:.1f} x "
                f"({lu['steps']} steps, {lu['linear_solver']['factorisations']} factorisations)"
            )
        add(
            f"pseudo-time F(50x50)/S(5x25) dt = 1e-3 total <= {TARGET_PSEUDO:g} x one "
            "factorisation + solve",
            r["ratio"] <= TARGET_PSEUDO,
            f"{r['ratio']:.2f} x ({r['solver_total_s']:.2f} s / {r['baseline_s']:.2f} s, "
            f"{r['steps']} steps, {r['linear_solver']['factorisations']} factorisation(s), "
            f"{r['linear_solver']['krylov_iterations']} FGMRES iterations); "
            f"{r.get('ratio_default', float('nan')):.2f} x the floor with MUMPS' default "
            f"options{extra}",
        )
        _cold_target(add, r, "pseudo-time F(50x50)/S(5x25) dt = 1e-3", TARGET_PSEUDO)
        if lu:
            d = profile_difference(lu, r)
            add(
                f"solver=lu and solver=reuse give the same converged left-side profile "
                f"(<= {TARGET_PROFILE:g} relative)",
                d <= TARGET_PROFILE,
                f"max |u_lu - u_reuse| / max |u_reuse| = {d:.2e} "
                f"({lu['steps']} vs {r['steps']} steps)",
            )
    shares = {n: r["coupling"] for n, r in ok.items()}
    if shares:
        worst_total = max(s["share_of_steps"] for s in shares.values())
        worst_step = max(s["max_step_share"] for s in shares.values())
        detail = ", ".join(
            f"{n} {100 * s['share_of_steps']:.1f} % (worst step {100 * s['max_step_share']:.1f} %)"
            for n, s in shares.items()
        )
        add(
            f"coupling build <= {100 * TARGET_COUPLING:g} % of a step's time at every size",
            worst_total <= TARGET_COUPLING,
            f"coupling time / step time: {detail}; worst case {100 * worst_total:.1f} %, "
            f"worst single step {100 * worst_step:.1f} %",
        )
    for series, f in fit.items():
        e = f["exponents"]
        one = e.get("factorisation (one)")
        base = e.get("baseline factorisation")
        if one is None or base is None:
            continue
        # one factorisation's exponent (the solver's own, or the floor's, whichever is
        # larger), with 0.05 of slack for timing noise
        limit = max(one, base)
        phases = [p for p in (*SOLVER_PHASES, "output", "checkpoint") if e.get(p) is not None]
        faster = [p for p in phases if e[p] > limit + 0.05]
        add(
            f"{series}: no phase grows faster with the unknowns than the factorisation",
            not faster,
            f"one factorisation: exponent {one:.2f} in the solver, {base:.2f} for the floor; "
            + ", ".join(f"{p} {e[p]:.2f}" for p in phases)
            + (f"; faster: {', '.join(faster)}" if faster else "")
            + f" (FGMRES iterations {e['FGMRES iterations']:.2f}, solve per iteration "
            f"{e['solve per iteration']:.2f})",
        )
    for name in ("s400", "s400-blr"):
        if name in records:
            r = records[name]
            if r.get("failed"):
                add(
                    f"F(400x400)/S(40x200) steady ({CASES[name]['solver']}) within memory",
                    False,
                    f"failed (exit {r['exit_code']}): {r['stderr_tail'][-300:]}",
                )
            else:
                add(
                    f"F(400x400)/S(40x200) steady ({r['parameters']['solver']}) within memory",
                    r["converged"] and r["peak_rss_with_baseline_mb"] < _mem_total_mb(),
                    f"{r['dofs']['total']} unknowns, solver {r['solver_total_s']:.1f} s "
                    f"(wall {r['wall_s']:.1f} s), peak {r['peak_rss_mb']:.0f} MB "
                    f"({r['peak_rss_with_baseline_mb']:.0f} MB with the baseline) of "
                    f"{_mem_total_mb():.0f} MB, ratio {r['ratio']:.2f}",
                )
    if "s200" in ok and "s200-np2" in ok:
        a, b = ok["s200"], ok["s200-np2"]
        add(
            "mpirun -n 2 speed-up at F(200x200)/S(20x100) (steady)",
            None,
            f"solver total {a['solver_total_s']:.2f} s -> {b['solver_total_s']:.2f} s: "
            f"{a['solver_total_s'] / b['solver_total_s']:.2f} x; factorisation "
            f"{a['timings']['factorisation'] / b['timings']['factorisation']:.2f} x, solve "
            f"{a['timings']['solve'] / b['timings']['solve']:.2f} x, baseline "
            f"{a['baseline_s'] / b['baseline_s']:.2f} x; wall {a['wall_s']:.1f} s -> "
            f"{b['wall_s']:.1f} s" + _repeat_speedups(a, b),
        )
    return out


def _repeat_speedups(a: dict[str, Any], b: dict[str, Any]) -> str:
    """The speed-up of the medians of repeated runs, and its range, if both were repeated."""
    ta = sorted(r["solver_total_s"] for r in a.get("repeats", []))
    tb = sorted(r["solver_total_s"] for r in b.get("repeats", []))
    if not ta or not tb:
        return ""
    med = ta[len(ta) // 2] / tb[len(tb) // 2]
    return (
        f"; over {len(ta)} and {len(tb)} runs: medians {ta[len(ta) // 2]:.2f} s -> "
        f"{tb[len(tb) // 2]:.2f} s, {med:.2f} x (range {ta[0] / tb[-1]:.2f}-"
        f"{ta[-1] / tb[0]:.2f} x)"
    )


def _mem_total_mb() -> float:
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 1024.0
    return math.nan  # pragma: no cover


def git_state() -> dict[str, Any]:
    """The commit measured, and whether the library had uncommitted changes."""

    def git(*a: str) -> str:
        try:
            out = subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True)
            return out.stdout
        except OSError:  # pragma: no cover
            return ""

    dirty = git("status", "--porcelain", "--", "fsi_dlm", "forms")
    return {
        "commit": git("rev-parse", "HEAD").strip(),
        "subject": git("log", "-1", "--format=%s").strip(),
        "library_uncommitted": [line[3:] for line in dirty.splitlines() if line.strip()],
    }


def machine() -> dict[str, Any]:
    """What the benchmark ran on."""
    info: dict[str, Any] = {
        "nproc": os.cpu_count(),
        "memory_total_mb": round(_mem_total_mb()),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }
    try:
        info["debian_version"] = Path("/etc/debian_version").read_text().strip()
    except OSError:
        pass
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return info


def _fmt(x: float | None, nd: int = 2) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


def write_markdown(data: dict[str, Any], path: Path) -> None:
    """The Markdown table of a benchmark run."""
    recs = [r for r in data["cases"] if not r.get("failed")]
    failed = [r for r in data["cases"] if r.get("failed")]
    m = data["machine"]
    lines = [
        "# fsi_dlm benchmark results",
        "",
        f"Written by `{data['command']}` on {data['date']} "
        f"(whole benchmark {data['wall_s']:.0f} s wall).",
        "",
        f"Machine: {m.get('cpu', '?')}, {m['nproc']} cores, {m['memory_total_mb'] / 1024:.1f} GiB, "
        f"Debian {m.get('debian_version', '?')}; dolfinx {data['versions'].get('dolfinx')}, "
        f"PETSc {data['versions'].get('petsc')}, MUMPS 5.8.2 (inside the PyPI wheel), "
        f"Python {m['python']}. The 1-minute load average before/after each case is in the "
        "last table (about 1 means the case's own process only; more means other jobs shared "
        "the cores): absolute times move with the load, the ratios (both sides measured in "
        "the case's own process) less so. See `benchmarks/README.md` for the analysis.",
        "",
        f"Form cache: {data['form_cache']}; see the `forms` column and the last table.",
        "",
        f"Code: commit {data['git']['commit'][:10]} ({data['git']['subject']})"
        + (
            f", with uncommitted changes to {', '.join(data['git']['library_uncommitted'])}"
            if data["git"]["library_uncommitted"]
            else ""
        )
        + ".",
        "",
        "## Unknowns",
        "",
        "| case | np | fluid / solid | mode | solver | v | p | u | p_s | lambda | total | "
        "steps | factorisations | FGMRES its |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in recs:
        d, p, ls = r["dofs"], r["parameters"], r["linear_solver"]
        mode = "steady" if p["steady"] else f"dt={p['dt']:g}"
        lines.append(
            f"| {r['case']} | {r['np']} | F({p['fluid']})/S({p['solid']}) | {mode} | "
            f"{p['solver']} | {d['fluid_velocity']} | {d['fluid_pressure']} | "
            f"{d['solid_displacement']} | {d['solid_pressure']} | {d['multipliers']} | "
            f"{d['total']} | {r['steps']}{'' if r['converged'] else ' (not converged)'} | "
            f"{ls['factorisations']} | {ls['krylov_iterations']} |"
        )
    lines += [
        "",
        "## Wall time per phase (seconds, maximum over ranks)",
        "",
        "| case | forms | mesh | coupling | colloc. check | assembly | factorisation | solve | "
        "checkpoint | output | **solver total** | floor: LU + solve | **ratio** | cold floor | "
        "ratio (cold floor) | ratio (MUMPS defaults floor) | peak MB | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in recs:
        t = r["timings"]
        b = r["baseline"]["direct_solve_seconds"]
        lines.append(
            f"| {r['case']} | {_fmt(t['forms'])} | {_fmt(t['mesh'])} | {_fmt(t['coupling'])} | "
            f"{_fmt(t['collocation check'], 3)} | {_fmt(t['assembly'])} | "
            f"{_fmt(t['factorisation'])} | {_fmt(t['solve'])} | {_fmt(t['checkpoint'])} | "
            f"{_fmt(t['output'])} | **{_fmt(r['solver_total_s'])}** | "
            f"{_fmt(b['factorisation_s'])} + {_fmt(b['solve_s'])} | **{_fmt(r['ratio'])}** | "
            f"{_fmt(r.get('baseline_cold_s'))} | {_fmt(r.get('ratio_cold'))} | "
            f"{_fmt(r.get('ratio_default'))} | {r['peak_rss_mb']:.0f} | {r['wall_s']:.1f} |"
        )
    lines += [
        "",
        "## Coupling build against a step",
        "",
        "| case | coupling per step s | mean step s | share of all steps | median step share | "
        "worst step share |",
        "|---|---|---|---|---|---|",
    ]
    for r in recs:
        c = r["coupling"]
        lines.append(
            f"| {r['case']} | {c['per_step_s']:.4f} | {r['step_s']['mean']:.3f} | "
            f"{100 * c['share_of_steps']:.1f} % | {100 * c['median_step_share']:.1f} % | "
            f"{100 * c['max_step_share']:.1f} % |"
        )
    if data["fits"]:
        names = [
            *PHASES,
            "solver total",
            "coupling per step",
            "step (mean)",
            "factorisation (one)",
            "baseline factorisation",
            "baseline solve",
            "solve per iteration",
            "FGMRES iterations",
            "peak memory",
        ]
        series = list(data["fits"])
        lines += [
            "",
            "## Exponents: slope of log(quantity) against log(total unknowns)",
            "",
            "| quantity | "
            + " | ".join(f"{s} ({', '.join(data['fits'][s]['cases'])})" for s in series)
            + " |",
            "|---|" + "---|" * len(series),
        ]
        for q in names:
            cells = [_fmt(data["fits"][s]["exponents"].get(q)) for s in series]
            bold = q in ("factorisation (one)", "baseline factorisation")
            label = f"**{q}**" if bold else q
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## Targets", "", "| target | met | measured |", "|---|---|---|"]
    for t in data["targets"]:
        met = {True: "met", False: "**not met**", None: "(reported)"}[t["met"]]
        lines.append(f"| {t['target']} | {met} | {t['measured']} |")
    lines += [
        "",
        "## Runs",
        "",
        "| case | load before | load after | form cache | modules compiled | startup s | "
        "peak MB with baseline |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in recs:
        fc = r["form_cache"]
        lines.append(
            f"| {r['case']} | {r['load_before'][0]:.2f} | {r['load_after'][0]:.2f} | "
            f"{fc['state']} | {fc['modules_compiled']} | {r['startup_s']:.1f} | "
            f"{r['peak_rss_with_baseline_mb']:.0f} |"
        )
    rep = [r for r in recs if r.get("repeats")]
    if rep:
        lines += [
            "",
            "## Repeated cases",
            "",
            "Each run in a fresh process; the tables above show the run with the median ratio.",
            "",
            "| case | solver total s | floor s | ratio | ratio (cold floor) | "
            "ratio (MUMPS defaults) |",
            "|---|---|---|---|---|---|",
        ]
        for r in rep:
            runs = r["repeats"]

            def col(k: str, nd: int = 2, runs=runs) -> str:
                return ", ".join(_fmt(x.get(k), nd) for x in runs)

            lines.append(
                f"| {r['case']} | {col('solver_total_s')} | {col('baseline_s', 3)} | "
                f"{col('ratio')} | {col('ratio_cold')} | {col('ratio_default')} |"
            )
    for r in failed:
        lines += ["", f"Case {r['case']} FAILED (exit {r['exit_code']}):", "", "```"]
        lines += [r["stderr_tail"], "```"]
    path.write_text("\n".join(lines) + "\n")


def _median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run with the median ratio (its own columns, consistent), with every run's numbers."""
    ok = [r for r in runs if not r.get("failed")]
    if not ok:
        return runs[0]
    chosen = sorted(ok, key=lambda r: r["ratio"])[len(ok) // 2]
    if len(runs) > 1:
        chosen["repeats"] = [
            {
                k: r.get(k)
                for k in ("solver_total_s", "baseline_s", "ratio", "ratio_cold", "ratio_default")
            }
            for r in ok
        ]
    return chosen


def driver(args: argparse.Namespace) -> int:
    """Run the cases, fit, check the targets, write the tables."""
    names = args.cases or (QUICK_CASES if args.quick else DEFAULT_CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        print(f"benchmark: unknown case(s) {', '.join(unknown)}; see --list", file=sys.stderr)
        return 2
    full = not args.cases and not args.quick
    out = args.out or (HERE if full else HERE / "_runs")
    out.mkdir(parents=True, exist_ok=True)
    (HERE / "_runs").mkdir(exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="cases-", dir=HERE / "_runs"))
    t0 = time.perf_counter()
    records: dict[str, dict[str, Any]] = {}
    for name in names:
        runs = []
        for i in range(args.repeats if name in REPEATED_CASES else 1):
            runs.append(
                run_one(name, scratch, args.form_cache, args.petsc_options, args.baseline_repeats)
            )
        records[name] = _median_run(runs)
    wall = time.perf_counter() - t0
    fit = fits(records)
    ok = [r for r in records.values() if not r.get("failed")]
    data = {
        "command": " ".join(["python", "benchmarks/run.py", *sys.argv[1:]]),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "wall_s": wall,
        "machine": machine(),
        "git": git_state(),
        "versions": ok[0]["versions"] if ok else {},
        "form_cache": (
            "cold: an empty dolfinx JIT cache for every case, so `forms` is a full "
            "compilation (the output phase also compiles the post-processing forms)"
            if args.form_cache == "cold"
            else "warm: the user's dolfinx JIT cache (`forms` is loading compiled modules)"
        ),
        "cases": list(records.values()),
        "fits": fit,
        "targets": targets(records, fit),
    }
    (out / "results.json").write_text(json.dumps(data, indent=1) + "\n")
    write_markdown(data, out / "results.md")
    if not args.keep:
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"[bench] wrote {out / 'results.md'} and {out / 'results.json'} ({wall:.0f} s)")
    for t in data["targets"]:
        met = {True: "met", False: "NOT MET", None: "--"}[t["met"]]
        print(f"[bench] {met:8s} {t['target']}: {t['measured']}")
    return 1 if any(r.get("failed") for r in records.values()) else 0


def rewrite(path: Path) -> int:
    """Recompute the derived numbers of a results.json; rewrite it and results.md beside it."""
    data = json.loads(path.read_text())
    records = {r["case"]: r for r in data["cases"]}
    for r in records.values():
        if not r.get("failed"):
            _derive(r)
    data["fits"] = fits(records)
    data["targets"] = targets(records, data["fits"])
    path.write_text(json.dumps(data, indent=1) + "\n")
    write_markdown(data, path.with_suffix(".md"))
    print(f"[bench] rewrote {path} and {path.with_suffix('.md')}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="benchmarks/run.py", description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", metavar="NAME", help="cases to run (see --list)")
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK_CASES)}")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument(
        "--out",
        type=Path,
        help="folder for results.md/results.json (default: benchmarks/ for the full set, "
        "benchmarks/_runs/ for --quick or --cases)",
    )
    parser.add_argument(
        "--form-cache",
        choices=("cold", "warm"),
        default="cold",
        help="cold: an empty JIT cache per case (default); warm: the user's cache",
    )
    parser.add_argument(
        "--petsc-options", default="", help="extra solver options, as for python -m fsi_dlm run"
    )
    parser.add_argument(
        "--baseline-repeats",
        type=int,
        default=3,
        metavar="N",
        help="time the fresh factorisation + solve N times and use the median (default 3)",
    )
    parser.add_argument("--keep", action="store_true", help="keep the per-case folders")
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="runs of each of the F(50x50) cases and of s200, s200-np2 (the table shows the "
        "run with the median ratio; every run is in the last table); default 3",
    )
    parser.add_argument(
        "--rewrite",
        type=Path,
        metavar="JSON",
        help="recompute the fits and targets of a results.json and rewrite it and its .md",
    )
    parser.add_argument("--worker", metavar="NAME", help=argparse.SUPPRESS)
    parser.add_argument("--floor-worker", metavar="NAME", help=argparse.SUPPRESS)
    parser.add_argument("--result", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--outdir", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.list:
        for name, case in CASES.items():
            tag = "default" if name in DEFAULT_CASES else "extra"
            tag += ", quick" if name in QUICK_CASES else ""
            print(f"{name:10s} {tag:16s} {case}")
        return 0
    if args.rewrite:
        return rewrite(args.rewrite)
    if args.floor_worker:
        return floor_worker(args.floor_worker, args.result, args.petsc_options)
    if args.worker:
        return worker(
            args.worker, args.result, args.outdir, args.petsc_options, args.baseline_repeats
        )
    return driver(args)


if __name__ == "__main__":
    sys.exit(main())
