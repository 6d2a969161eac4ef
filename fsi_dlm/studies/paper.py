# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The ``study`` command: the parameter studies of the paper's section 5 (Figs. 2-9).

``python -m fsi_dlm study NAME --output DIR`` runs every case of one study
for the four sets of Table 1 and draws the paper's figures from them:

==============  ==========================================================  ===========
study           cases (each for B_V, D_V, D_SV, B_SV)                       figures
==============  ==========================================================  ===========
``mesh``        F(20x20)/S(2x10) ... F(60x60)/S(6x30), dp = 1, dt = 1e-3    2, 3, 4
``mesh-dp10``   the same at dp = 10                                         5
``dt``          dt = 0.1, 0.01, 0.001, 0.0001 at F(50x50)/S(5x25)           6
``ratio``       S(2x10) ... S(10x50), S(15x75), S(20x100) at F(50x50)       7, 8
``flow``        F(50x50)/S(5x25), fields written; shear rate, streamlines   9
==============  ==========================================================  ===========

Layout of ``DIR``:

- ``cases/<case-id>/``: one :func:`fsi_dlm.simulation.case.run_case` results folder per
  case (``summary.json``, ``config.toml``, ``checkpoint.npz``, fields for
  ``flow``). A case whose ``summary.json`` exists is read back, not
  recomputed; a case stopped by SIGINT/SIGTERM continues from its
  checkpoint. Rerunning the same command after Ctrl-C therefore goes on
  where it stopped.
- ``<study>_*.png``: the figures, four panels (a) B_V, (b) D_V, (c) D_SV,
  (d) B_SV as in the paper (or ``--figures DIR2``).
- ``<study>_cases.csv``: one row per case (status, steps, top-left ``|u|``,
  error against the body-fitted reference, wall time);
  ``<study>_profiles.csv``: the plotted left-side profiles;
  ``<study>.json``: all of it, with the derived conclusions (spread between
  sets, dt spread, refused cases, shear-rate jump).

Solids whose collocation points the fluid velocity cannot carry are refused
by the solver before factorising (:class:`fsi_dlm.fem.coupling.CollocationError`);
the study records them as ``collocation too dense`` and says so in the
figure legends.

The shear-rate jump (``flow``) is measured on the converged state: the case
is rebuilt from its checkpoint and solved once more to recover the Q2
velocity, whose gradient (exact in discontinuous Q2) is sampled along lines
a quarter fluid cell outside the bar's sides and top. The signal minus its
moving average over one period of the collocation pattern is the jump; its
RMS and range are reported relative to the mean shear rate on the line.

Every rank runs every case (collectively); rank 0 alone draws and writes
the tables, atomically.
"""

import argparse
import dataclasses
import io
import json
import logging
import math
import re
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

import ufl
from dolfinx import fem, geometry
from fsi_dlm import __version__
from fsi_dlm.errors import ConfigError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import atomic_write_bytes, csv_bytes, read_json
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference.base_profile import bodyfitted_base
from fsi_dlm.simulation.case import Interrupted, parse_petsc_options, run_case, setup_logging
from fsi_dlm.spec.problem import SETS

__all__ = [
    "STUDIES",
    "Case",
    "Study",
    "add_arguments",
    "case_id",
    "flow_samples",
    "main",
    "run_study",
    "shear_jump",
    "study_cases",
]

logger = logging.getLogger(__name__)

#: Panel letters of the paper's figures, by set (Table 1 order).
LETTERS = dict(zip(SETS, "abcd", strict=True))

#: Status of a case whose collocation the solver refused.
TOO_DENSE = "collocation too dense"

QUANTITY_LABELS = {
    "du": r"$|u| = \sqrt{u_x^2 + u_y^2}$",
    "eps11": r"$\varepsilon_{11}$",
    "eps22": r"$\varepsilon_{22}$",
}


@dataclasses.dataclass(frozen=True)
class Study:
    """One parameter study: its cases (per set) and figures.

    Attributes:
        name: Command-line name.
        title: What the figures show, in words.
        base: Parameter values common to every case.
        configs: One entry per curve: parameter overrides and ``label``.
        figures: ``(quantity, paper figure)`` for each profile figure.
        pseudo_time_only: The study is about dt, so ``--steady`` is refused.
        write_fields: Write the XDMF fields of every case (``flow``).
    """

    name: str
    title: str
    base: dict[str, Any]
    configs: tuple[dict[str, Any], ...]
    figures: tuple[tuple[str, str], ...] = ()
    pseudo_time_only: bool = False
    write_fields: bool = False


def _meshes(pairs, **extra) -> tuple[dict[str, Any], ...]:
    return tuple(
        {"label": f"F({f[0]}x{f[1]})/S({s[0]}x{s[1]})", "fluid": f, "solid": s, **extra}
        for f, s in pairs
    )


_MESH_PAIRS = [((n, n), (n // 10, n // 2)) for n in (20, 30, 40, 50, 60)]

#: The studies of the paper's section 5, by command-line name.
STUDIES: dict[str, Study] = {
    "mesh": Study(
        "mesh",
        "mesh convergence",
        {"dp": 1.0, "dt": 1e-3},
        _meshes(_MESH_PAIRS),
        (("du", "Fig. 2"), ("eps11", "Fig. 3"), ("eps22", "Fig. 4")),
    ),
    "mesh-dp10": Study(
        "mesh-dp10",
        "mesh convergence",
        {"dp": 10.0, "dt": 1e-3},
        _meshes(_MESH_PAIRS),
        (("du", "Fig. 5"),),
    ),
    "dt": Study(
        "dt",
        "pseudo-time step dependence",
        {"dp": 1.0, "fluid": (50, 50), "solid": (5, 25)},
        tuple({"label": f"dt = {dt:g}", "dt": dt} for dt in (0.1, 0.01, 0.001, 0.0001)),
        (("du", "Fig. 6"),),
        pseudo_time_only=True,
    ),
    "ratio": Study(
        "ratio",
        "solid/fluid mesh ratio",
        {"dp": 1.0, "dt": 1e-3, "fluid": (50, 50)},
        tuple({"label": f"S({m}x{5 * m})", "solid": (m, 5 * m)} for m in (2, 3, 4, 5, 10, 15, 20)),
        (("du", "Fig. 7"), ("eps22", "Fig. 8")),
    ),
    "flow": Study(
        "flow",
        "shear rate and streamlines",
        {"dp": 1.0, "dt": 1e-3, "fluid": (50, 50), "solid": (5, 25)},
        ({"label": "F(50x50)/S(5x25)"},),
        write_fields=True,
    ),
}


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of a study: a config for one set.

    Attributes:
        id: Folder name under ``DIR/cases/``; encodes every varied parameter.
        label: Legend label of the config (the same for the four sets).
        group: Index of the config in the study (one curve per panel).
        params: Validated parameters.
        write_fields: Write the XDMF fields.
    """

    id: str
    label: str
    group: int
    params: Parameters
    write_fields: bool = False


def case_id(p: Parameters) -> str:
    """Folder name of a case, e.g. ``F50x50-S5x25-dp1-dt0.001-D_V``."""
    mode = "steady" if p.steady else f"dt{p.dt:g}"
    return f"F{p.fluid[0]}x{p.fluid[1]}-S{p.solid[0]}x{p.solid[1]}-dp{p.dp:g}-{mode}-{p.set}"


def _study(name: str) -> Study:
    if name not in STUDIES:
        raise ConfigError(f"study = {name!r}: must be one of {', '.join(STUDIES)}")
    return STUDIES[name]


def _check_sets(sets) -> list[str]:
    sets = list(SETS) if sets is None else list(dict.fromkeys(sets))
    bad = [s for s in sets if s not in SETS]
    if bad or not sets:
        raise ConfigError(f"sets = {bad or sets!r}: each must be one of {', '.join(SETS)}")
    return [s for s in SETS if s in sets]  # paper order


def study_cases(
    name: str,
    sets: list[str] | None = None,
    steady: bool = False,
    configs: list[dict[str, Any]] | None = None,
) -> list[Case]:
    """The cases of a study, set by set (so the first set's times predict the rest).

    Args:
        name: A key of :data:`STUDIES`.
        sets: Sets to run (default: all four, in Table 1 order).
        steady: Solve the fixed point directly instead of pseudo-time stepping.
        configs: Replace the study's configs (parameter overrides with an
            optional ``label``), e.g. a reduced version for tests.

    Raises:
        ConfigError: On an unknown study or set, a bad parameter, or
            ``steady`` for a study about the pseudo-time step.
    """
    study = _study(name)
    sets = _check_sets(sets)
    if steady and study.pseudo_time_only:
        raise ConfigError(
            f"study {name!r} compares pseudo-time steps: --steady would make every case the same"
        )
    configs = list(study.configs if configs is None else configs)
    if not configs:
        raise ConfigError(f"study {name!r}: no cases to run")
    cases = []
    for set_ in sets:
        for k, cfg in enumerate(configs):
            cfg = dict(cfg)
            label = cfg.pop("label", None)
            values = {**study.base, **cfg, "set": set_, "steady": bool(steady)}
            params = Parameters.from_dict(values, source=f"study {name!r}")
            if label is None:
                label = case_id(params).rsplit("-", 1)[0]
            cases.append(Case(case_id(params), label, k, params, study.write_fields))
    ids = [c.id for c in cases]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"study {name!r}: two configs give the same case")
    return cases


# -- running ---------------------------------------------------------------------------
class _StepTag(logging.Filter):
    """Prefix the solver's per-step log lines with the case number."""

    def __init__(self, tag: str):
        super().__init__()
        self.tag = tag

    def filter(self, record: logging.LogRecord) -> bool:
        record.msg = f"[{self.tag}] {record.msg}"
        return True


def _idle_barrier(comm: MPI.Comm, poll: float = 0.01) -> None:
    """A barrier that sleeps while it waits (a busy wait slows rank 0 on few cores)."""
    req = comm.Ibarrier()
    while not req.Test():
        time.sleep(poll)


def _exists(paths: list[Path], comm: MPI.Comm) -> bool:
    ok = all(p.exists() for p in paths) if comm.rank == 0 else None
    return bool(comm.bcast(ok, root=0))


def _fields_present(folder: Path) -> list[Path]:
    return [folder / n for n in ("fluid.h5", "solid_deformed.h5", checkpoint.FILENAME)]


def _status(summary: dict[str, Any]) -> str:
    if summary.get("converged"):
        return "converged"
    if str(summary.get("reason", "")).startswith(TOO_DENSE):
        return TOO_DENSE
    return "not converged"


def _guess_cost(p: Parameters) -> float:
    """Rough relative cost: fluid cells times expected steps (for the time-left estimate)."""
    steps = 4.0 if p.steady else 3.0 + 0.02 / p.dt
    return p.fluid[0] * p.fluid[1] * steps


def _run_or_load(
    case: Case,
    folder: Path,
    comm: MPI.Comm,
    petsc_options: dict[str, str] | None,
    checkpoint_every: int,
) -> tuple[dict[str, Any], bool]:
    """The summary of a case: read back if complete, else run (or resumed) now.

    Returns:
        ``(summary, reused)``.

    Raises:
        ConfigError: If the folder holds another case's results.
        Interrupted: On SIGINT/SIGTERM, after the case's checkpoint is written.
    """
    summary = read_json(folder / "summary.json", comm)
    expected = case.params.to_dict()
    if summary is not None:
        if not _same_parameters(summary.get("parameters") or {}, expected):
            raise ConfigError(
                f"{folder}: holds a case with other parameters than {case.id}; "
                "remove the folder or use another --output"
            )
        needs = _fields_present(folder) if case.write_fields and summary["converged"] else []
        if _exists(needs, comm):
            return summary, True
    resume = summary is None and _exists([folder / checkpoint.FILENAME], comm)
    if resume:
        resume = _same_parameters(_config_of(folder, comm) or {}, expected)
        if resume and comm.rank == 0:
            logger.info("continuing %s from its checkpoint", case.id)
    summary = run_case(
        case.params,
        folder,
        comm,
        petsc_options=petsc_options,
        checkpoint_every=checkpoint_every,
        write_fields=case.write_fields,
        resume=resume,
    )
    return summary, False


def _same_parameters(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Parameter dictionaries equal, a key missing in one counting as its default.

    So a results folder written before a new (defaulted) parameter existed
    still matches.
    """
    if not a or not b:
        return False
    defaults = Parameters().to_dict()
    keys = set(a) | set(b)
    return all(a.get(k, defaults.get(k)) == b.get(k, defaults.get(k)) for k in keys)


def _config_of(folder: Path, comm: MPI.Comm) -> dict[str, Any] | None:
    """The parameters of ``folder/config.toml`` (rank 0 reads), or None."""
    import tomllib

    data = None
    if comm.rank == 0:
        try:
            data = Parameters.from_dict(
                tomllib.loads((folder / "config.toml").read_text())
            ).to_dict()
        except (OSError, ValueError, ConfigError):
            data = None
    return comm.bcast(data, root=0)


def _fmt_s(s: float) -> str:
    s = max(0.0, s)
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def run_study(
    name: str,
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    sets: list[str] | None = None,
    steady: bool = False,
    configs: list[dict[str, Any]] | None = None,
    figures_dir: Path | None = None,
    petsc_options: dict[str, str] | None = None,
    checkpoint_every: int = 10,
    draw: bool = True,
) -> dict[str, Any]:
    """Run (or read back) every case of a study, then write its tables and figures.

    Args:
        name: A key of :data:`STUDIES`.
        outdir: Study folder; cases go to ``outdir/cases/<case-id>/``.
        comm: Communicator; every rank runs every case.
        sets: Sets to run (default all four).
        steady: Steady mode for every case (refused for ``dt``).
        configs: Replace the study's configs (see :func:`study_cases`).
        figures_dir: Where the PNGs and tables go (default ``outdir``).
        petsc_options: Extra solver options for :func:`fsi_dlm.simulation.case.run_case`.
        checkpoint_every: Checkpoint every N pseudo-time steps.
        draw: Draw the PNGs (tables are always written).

    Returns:
        The study record (also ``<study>.json``), the same on every rank.

    Raises:
        ConfigError: On bad input.
        Interrupted: On SIGINT/SIGTERM; rerun to continue.

    Note:
        Collective.
    """
    study = _study(name)
    cases = study_cases(name, sets, steady, configs)
    outdir = Path(outdir)
    figures_dir = Path(figures_dir) if figures_dir is not None else outdir
    if comm.rank == 0:
        (outdir / "cases").mkdir(parents=True, exist_ok=True)
        figures_dir.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    t0 = time.perf_counter()
    n = len(cases)
    walls: dict[str, float] = {}
    results = []
    solver_logger = logging.getLogger("fsi_dlm.engine.solver")
    for k, case in enumerate(cases, start=1):
        folder = outdir / "cases" / case.id
        if comm.rank == 0:
            left = _time_left(cases[k - 1 :], cases, walls)
            logger.info(
                "study %s: case %d of %d, %s (set %s, %s): elapsed %s%s",
                name,
                k,
                n,
                case.id,
                case.params.set,
                case.label,
                _fmt_s(time.perf_counter() - t0),
                f", about {_fmt_s(left)} left" if left is not None else "",
            )
        tag = _StepTag(f"{name} {k}/{n}")
        solver_logger.addFilter(tag)
        try:
            summary, reused = _run_or_load(case, folder, comm, petsc_options, checkpoint_every)
        finally:
            solver_logger.removeFilter(tag)
        if not reused and comm.rank == 0:  # samples of an earlier run of this case are stale
            for stale in ("flow_samples.json", "flow_zoom.npz"):
                (folder / stale).unlink(missing_ok=True)
        comm.Barrier()
        wall = float(comm.bcast(summary["timings"].get("total_s", 0.0), root=0))
        walls[case.id] = wall
        extra = {}
        if name == "flow" and summary["converged"]:
            samples = _flow_samples_cached(case, folder, summary, comm)
            extra = {"shear_jump": samples["lines"], "leak": samples["leak"]}
        results.append((case, summary, reused, extra))
        if comm.rank == 0:
            top = summary.get("top_left", {})
            logger.info(
                "study %s: case %d of %d %s: %s%s, %d %s, top-left |u| = %s, %.1f s",
                name,
                k,
                n,
                "read back" if reused else "done",
                "converged" if summary["converged"] else "not solved",
                "" if summary["converged"] else f": {summary['reason'][:110]}...",
                summary["steps"],
                "passes" if case.params.steady else "steps",
                f"{top['du']:.5e}" if "du" in top else "-",
                wall,
            )
    record = None
    error = None
    if comm.rank == 0:
        try:
            record = _record(study, cases, results, steady, comm.size)
            record["wall_s"] = {
                "this_run": round(time.perf_counter() - t0, 3),
                "cases_sum": round(sum(walls.values()), 3),
            }
            record["files"] = _write_outputs(record, outdir, figures_dir, draw)
            logger.info(
                "study %s finished in %s (cases' own wall time %s); figures and tables in %s",
                name,
                _fmt_s(record["wall_s"]["this_run"]),
                _fmt_s(record["wall_s"]["cases_sum"]),
                figures_dir,
            )
        except Exception as e:  # passed to every rank, so that none waits forever
            logger.exception("study %s: writing the tables or figures failed", name)
            error = f"{type(e).__name__}: {e}"
    _idle_barrier(comm)
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"study {name}: {error}")
    return comm.bcast(record, root=0)


def _time_left(remaining: list[Case], cases: list[Case], walls: dict[str, float]) -> float | None:
    """Seconds left: a finished case of the same config if any, else cost-scaled mean."""
    if not walls:
        return None
    done = [c for c in cases if c.id in walls]
    rate = sum(walls[c.id] for c in done) / max(sum(_guess_cost(c.params) for c in done), 1e-30)
    total = 0.0
    for c in remaining:
        same = [walls[d.id] for d in done if d.group == c.group]
        total += same[-1] if same else rate * _guess_cost(c.params)
    return total


# -- the shear-rate jump (Fig. 9) ------------------------------------------------------
def _period(h_solid: float, h_fluid: float) -> float:
    """Period of the collocation pattern on a line: lcm of solid and fluid spacing."""
    a = Fraction(h_solid).limit_denominator(100000)
    b = Fraction(h_fluid).limit_denominator(100000)
    lcm = Fraction(
        math.lcm(a.numerator * b.denominator, b.numerator * a.denominator),
        a.denominator * b.denominator,
    )
    return float(lcm)


def _lines(p: Parameters, profile: dict[str, list[float]], per_period: int) -> dict[str, dict]:
    """Sampling lines a quarter fluid cell outside the left side, the right side and the top.

    The lines follow the bar's displacement (left-side profile) so that their
    distance to the deformed bar stays ``h_f / 4``. Samples are offset by half
    a sample spacing from the collocation points, so none lies on a fluid cell
    edge.
    """
    (x0, _), (x1, y1) = bar_box(p)
    hfx, hfy = p.length / p.fluid[0], p.height / p.fluid[1]
    hsx, hsy = p.bar_width / p.solid[0], p.bar_height / p.solid[1]
    ys, ux = np.asarray(profile["y"]), np.asarray(profile["ux"])
    uy = np.asarray(profile["uy"])
    out = {}
    P = _period(hsy, hfy)
    a = math.ceil(0.2 * p.bar_height / P - 1e-9) * P
    b = math.floor(0.8 * p.bar_height / P + 1e-9) * P
    m = round((b - a) / P) * per_period
    s = a + (np.arange(m) + 0.5) * P / per_period
    shift = np.interp(s, ys, ux)
    for side, x, sign in (("left", x0, -1.0), ("right", x1, 1.0)):
        pts = np.column_stack([x + sign * hfx / 4 + shift, s + np.interp(s, ys, uy), 0 * s])
        out[side] = {"s": s, "points": pts, "period": P, "spacing": hsy, "along": "y"}
    P = _period(hsx, hfx)
    m = round(p.bar_width / P) * per_period
    s = x0 + (np.arange(m) + 0.5) * P / per_period
    pts = np.column_stack([s + ux[-1], np.full_like(s, y1 + hfy / 4 + uy[-1]), 0 * s])
    out["top"] = {"s": s, "points": pts, "period": P, "spacing": hsx, "along": "x"}
    return out


def _eval_points(f: fem.Function, x: np.ndarray, comm: MPI.Comm) -> np.ndarray | None:
    """Values of ``f`` at ``x`` (same on every rank), gathered on rank 0 (None elsewhere).

    Each rank evaluates the points in the cells it owns; a point found on more
    than one rank is taken from the lowest.

    Note:
        Collective.
    """
    msh = f.function_space.mesh
    tdim = msh.topology.dim
    n_own = msh.topology.index_map(tdim).size_local
    tree = geometry.bb_tree(msh, tdim, entities=np.arange(n_own, dtype=np.int32))
    cand = geometry.compute_collisions_points(tree, x)
    cells = geometry.compute_colliding_cells(msh, cand, x)
    idx = np.array([i for i in range(x.shape[0]) if len(cells.links(i))], dtype=np.int64)
    cell = np.array([cells.links(i)[0] for i in idx], dtype=np.int32)
    vals = f.eval(x[idx], cell) if idx.size else np.zeros((0, f.function_space.value_size))
    got = comm.gather((idx, vals), root=0)
    if comm.rank != 0:
        return None
    out = np.full((x.shape[0], f.function_space.value_size), np.nan)
    for i, v in reversed(got):  # lowest rank written last, so it wins
        out[i] = v
    return out


def shear_jump(s: np.ndarray, gamma: np.ndarray, period: float) -> dict[str, Any]:
    """The oscillation of a shear-rate signal about its moving average over one period.

    Args:
        s: Sample positions, uniform, an even number ``N`` per ``period``.
        gamma: Shear rate at ``s``.
        period: Period of the collocation pattern.

    Returns:
        ``mean`` (shear rate), ``rms`` and ``range`` (max - min) of the
        residual, both also in % of the mean (``rms_pct``, ``range_pct``),
        and the residual ``s_res, residual`` (half a period shorter at each end).
    """
    ds = float(s[1] - s[0])
    N = round(period / ds)
    w = np.ones(N + 1)
    w[[0, -1]] = 0.5  # trapezoidal window: exactly one period, so a periodic part averages out
    w /= N
    trend = np.convolve(gamma, w, mode="valid")
    res = gamma[N // 2 : N // 2 + trend.size] - trend
    core = gamma[N // 2 : N // 2 + trend.size]
    mean = float(np.mean(core))
    rms = float(np.sqrt(np.mean(res**2)))
    rng = float(res.max() - res.min())
    return {
        "mean": mean,
        "rms": rms,
        "range": rng,
        "rms_pct": 100 * rms / mean,
        "range_pct": 100 * rng / mean,
        "s_res": s[N // 2 : N // 2 + trend.size].tolist(),
        "residual": res.tolist(),
    }


def flow_samples(
    params: Parameters,
    folder: Path,
    profile: dict[str, list[float]],
    comm: MPI.Comm = MPI.COMM_WORLD,
    per_period: int = 16,
    zoom_per_cell: int = 8,
) -> dict[str, Any]:
    """Shear rate and velocity of the converged fluid near the bar, sampled exactly.

    The case is rebuilt from ``folder/checkpoint.npz`` (the converged solid
    state) and solved once at its deformed configuration to recover the Q2
    velocity; its gradient is interpolated exactly into discontinuous Q2 and
    evaluated at the sample points of :func:`_lines`. Also measured: the
    leakage the multipliers leave, i.e. the fluid velocity on the bar's
    boundary (zero at the collocation points; the bar is at rest at
    convergence) and the fraction of the channel's flux that passes through
    the bar's vertical centre line. The shear rate and velocity on a regular
    grid around the bar go to ``folder/flow_zoom.npz`` (for the zoom figure).

    Returns:
        ``lines``: per line ``s``, ``gamma`` and the :func:`shear_jump`
        measures; ``leak``: ``boundary_rms``, ``boundary_max`` (of ``|v|``)
        and ``flux_fraction`` (on every rank).

    Note:
        Collective.
    """
    from fsi_dlm.engine.solver import DLMSolver

    solver = DLMSolver(params, comm)
    checkpoint.load(folder / checkpoint.FILENAME, solver.u, solver.ps)
    solver.update_coupling()
    solver.solve(params.steady)
    G = fem.functionspace(solver.fluid_mesh, ("DG", 2, (2, 2)))
    grad = fem.Function(G)
    grad.interpolate(fem.Expression(ufl.grad(solver.v), G.element.interpolation_points))

    def gamma_of(g: np.ndarray) -> np.ndarray:
        g = g.reshape(-1, 2, 2)
        D = 0.5 * (g + g.transpose(0, 2, 1))
        return np.sqrt(2 * np.einsum("nij,nij->n", D, D))

    out: dict[str, Any] = {"lines": {}, "leak": {}}
    lines = _lines(params, profile, per_period)
    boundary = []
    for line, d in lines.items():
        g = _eval_points(grad, d["points"], comm)
        # the same positions on the bar boundary itself (offset 0)
        on = d["points"].copy()
        (x0, _), (x1, y1) = bar_box(params)
        hf = (params.length / params.fluid[0], params.height / params.fluid[1])
        if line == "top":
            on[:, 1] -= hf[1] / 4
        else:
            on[:, 0] += hf[0] / 4 if line == "left" else -hf[0] / 4
        v = _eval_points(solver.v, on, comm)
        if comm.rank == 0:
            gamma = gamma_of(g)
            boundary.append(np.linalg.norm(v, axis=1))
            out["lines"][line] = {
                "along": d["along"],
                "period": d["period"],
                "collocation_spacing": d["spacing"],
                "offset": "h_f / 4 outside the deformed bar",
                "s": d["s"].tolist(),
                "gamma": gamma.tolist(),
                "v_boundary": np.linalg.norm(v, axis=1).tolist(),
                **shear_jump(d["s"], gamma, d["period"]),
            }
    # flux through the bar: the vertical line through its centre, midpoint rule
    (x0, _), (x1, y1) = bar_box(params)
    m = 8 * params.fluid[1]
    ys = (np.arange(m) + 0.5) * params.height / m
    y_prof, ux_prof = np.asarray(profile["y"]), np.asarray(profile["ux"])
    xs = 0.5 * (x0 + x1) + np.where(ys <= y1, np.interp(ys, y_prof, ux_prof), 0.0)
    v = _eval_points(solver.v, np.column_stack([xs, ys, 0 * ys]), comm)
    # zoom grid around the bar, sample points off the fluid cell edges
    hfx, hfy = params.length / params.fluid[0], params.height / params.fluid[1]
    margin = 0.1 * params.height
    zx, zy = (x0 - margin, x1 + margin), (0.0, y1 + margin)
    dx, dy = hfx / zoom_per_cell, hfy / zoom_per_cell
    gx = zx[0] + (np.arange(round((zx[1] - zx[0]) / dx)) + 0.5) * dx
    gy = zy[0] + (np.arange(round((zy[1] - zy[0]) / dy)) + 0.5) * dy
    X, Y = np.meshgrid(gx, gy)
    pts = np.column_stack([X.ravel(), Y.ravel(), 0 * X.ravel()])
    gz = _eval_points(grad, pts, comm)
    vz = _eval_points(solver.v, pts, comm)
    if comm.rank == 0:
        inside = ys <= y1 + profile["uy"][-1]
        b = np.concatenate(boundary)
        out["leak"] = {
            "boundary_rms": float(np.sqrt(np.mean(b**2))),
            "boundary_max": float(b.max()),
            "flux_fraction": float(v[inside, 0].sum() / v[:, 0].sum()),
            "channel_flux": float(v[:, 0].sum() * params.height / m),
        }
        buf = io.BytesIO()
        np.savez(
            buf,
            x=gx,
            y=gy,
            gamma=gamma_of(gz).reshape(X.shape),
            vx=vz[:, 0].reshape(X.shape),
            vy=vz[:, 1].reshape(X.shape),
        )
        atomic_write_bytes(folder / "flow_zoom.npz", buf.getvalue())
    del grad, G
    solver.close()
    return comm.bcast(out, root=0)


def _flow_samples_cached(
    case: Case, folder: Path, summary: dict[str, Any], comm: MPI.Comm
) -> dict[str, Any]:
    path = folder / "flow_samples.json"
    data = read_json(path, comm)
    if data is None or not _exists([folder / "flow_zoom.npz"], comm):
        data = flow_samples(case.params, folder, summary["left_side"], comm)
        if comm.rank == 0:
            atomic_write_bytes(path, (json.dumps(data) + "\n").encode())
        comm.Barrier()
    return data


# -- the record and its derived numbers ------------------------------------------------
def _reference(dp: float) -> dict[str, Any]:
    ref = bodyfitted_base()
    return {"y": ref["y"], "du": [dp * v for v in ref["du"]], "scale": dp}


def _errors(profile: dict[str, list[float]], ref: dict[str, Any]) -> tuple[float, float]:
    """Top-left error and worst error along the side, % of the reference top value."""
    y, du = np.asarray(profile["y"]), np.asarray(profile["du"])
    r = np.interp(y, ref["y"], ref["du"])
    top = ref["du"][-1]
    return 100 * (du[-1] / top - 1), 100 * float(np.max(np.abs(du - r))) / top


def _dependent(reason: str) -> str | None:
    """``"800 of 2400"`` from a collocation refusal's reason (None otherwise)."""
    m = re.search(r"(\d+) of the (\d+) multiplier constraints", reason)
    return f"{m.group(1)} of {m.group(2)}" if m else None


def _spread(values: list[float]) -> float:
    v = np.asarray(values)
    return float(100 * (v.max() - v.min()) / abs(v.mean()))


def _record(study, cases, results, steady, mpi_size) -> dict[str, Any]:
    dp = cases[0].params.dp
    ref = _reference(dp)
    rows = []
    for case, summary, reused, extra in results:
        p = case.params
        status = _status(summary)
        prof = summary.get("left_side", {})
        top = summary.get("top_left", {})
        err_top = err_side = None
        if status != TOO_DENSE and prof.get("y"):
            err_top, err_side = _errors(prof, _reference(p.dp))
        row = {
            "case": case.id,
            "set": p.set,
            "label": case.label,
            "group": case.group,
            "fluid": f"{p.fluid[0]}x{p.fluid[1]}",
            "solid": f"{p.solid[0]}x{p.solid[1]}",
            "dp": p.dp,
            "dt": p.dt,
            "steady": p.steady,
            "status": status,
            "converged": bool(summary["converged"]),
            "reason": summary.get("reason", ""),
            "steps": int(summary["steps"]),
            "top_du": top.get("du"),
            "top_ux": top.get("ux"),
            "top_uy": top.get("uy"),
            "err_top_pct": err_top,
            "err_side_pct": err_side,
            "wall_s": float(summary["timings"].get("total_s", 0.0)),
            "reused": reused,
            "unknowns": summary.get("dofs", {}).get("total"),
            "multiplier_points": summary.get("dofs", {}).get("multiplier_points"),
            "dependent_constraints": _dependent(summary.get("reason", "")),
            "profile": {k: prof.get(k, []) for k in ("y", "ux", "uy", "du", "eps11", "eps22")},
        }
        row.update(extra)
        rows.append(row)
    record = {
        "study": study.name,
        "title": _title(study, rows),
        "paper_figures": [f for _, f in study.figures] or ["Fig. 9"],
        "fsi_dlm": __version__,
        "mpi_size": mpi_size,
        "steady": steady,
        "sets": list(dict.fromkeys(r["set"] for r in rows)),
        "reference": {
            "source": "fsi_dlm.reference.base_profile.bodyfitted_base() (dp = 1), "
            + (f"scaled by dp = {dp:g} (the problem is linear to ~2 %)" if dp != 1 else "as is"),
            "top_du": ref["du"][-1],
        },
        "cases": rows,
    }
    record["conclusions"] = _conclusions(study, rows)
    return record


def _title(study: Study, rows: list[dict]) -> str:
    """The study's title with the parameters common to all its cases."""
    parts = []
    for key, fmt in (
        ("fluid", "F({})"),
        ("solid", "S({})"),
        ("dp", "dp = {:g}"),
        ("dt", "dt = {:g}"),
    ):
        values = {r[key] for r in rows}
        if len(values) == 1 and not (key == "dt" and rows[0]["steady"]):
            parts.append(fmt.format(values.pop()))
    if parts[:2] and parts[0].startswith("F") and parts[1].startswith("S"):
        parts[:2] = [f"{parts[0]}/{parts[1]}"]
    return ", ".join([study.title, *parts])


def _by_group(rows):
    groups: dict[int, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    return [groups[k] for k in sorted(groups)]


def _conclusions(study: Study, rows: list[dict]) -> dict[str, Any]:
    c: dict[str, Any] = {}
    spreads = []
    for g in _by_group(rows):
        ok = [r for r in g if r["converged"]]
        entry = {
            "label": g[0]["label"],
            "top_du": {r["set"]: r["top_du"] for r in ok},
            "err_top_pct": {r["set"]: r["err_top_pct"] for r in ok},
            "err_side_pct": {r["set"]: r["err_side_pct"] for r in ok},
            "status": {r["set"]: r["status"] for r in g},
        }
        if len(ok) >= 2:
            entry["set_spread_pct"] = _spread([r["top_du"] for r in ok])
        spreads.append(entry)
    c["per_config"] = spreads
    values = [e["set_spread_pct"] for e in spreads if "set_spread_pct" in e]
    c["max_set_spread_pct"] = max(values) if values else None
    c["too_dense"] = sorted({r["label"] for r in rows if r["status"] == TOO_DENSE})
    c["not_converged"] = sorted(r["case"] for r in rows if r["status"] == "not converged")
    if study.name == "dt":
        per_set = {}
        for s in dict.fromkeys(r["set"] for r in rows):
            ok = [r for r in rows if r["set"] == s and r["converged"]]
            if len(ok) >= 2:
                du = np.array([r["profile"]["du"] for r in ok])
                per_set[s] = {
                    "top_du": {f"{r['dt']:g}": r["top_du"] for r in ok},
                    "steps": {f"{r['dt']:g}": r["steps"] for r in ok},
                    "top_spread_pct": _spread([r["top_du"] for r in ok]),
                    "profile_spread_pct": float(
                        100 * np.max(du.max(axis=0) - du.min(axis=0)) / np.abs(du).max()
                    ),
                }
        c["dt_spread"] = per_set
        c["max_dt_spread_pct"] = max((v["top_spread_pct"] for v in per_set.values()), default=None)
    if study.name == "flow":
        jumps = {r["set"]: r["shear_jump"] for r in rows if "shear_jump" in r}
        summary = {
            s: {line: {k: v[k] for k in ("mean", "rms_pct", "range_pct")} for line, v in j.items()}
            for s, j in jumps.items()
        }
        ratios = {}
        for b, d in (("B_V", "D_V"), ("B_SV", "D_SV")):
            if b in jumps and d in jumps:
                ratios[f"{b}/{d}"] = {
                    line: {
                        "rms": jumps[b][line]["rms"] / jumps[d][line]["rms"],
                        "range": jumps[b][line]["range"] / jumps[d][line]["range"],
                    }
                    for line in jumps[b]
                }
        c["shear_jump"] = summary
        c["shear_jump_ratio_B_over_D"] = ratios
        leaks = {r["set"]: r["leak"] for r in rows if "leak" in r}
        c["leak"] = leaks
        c["leak_ratio_B_over_D"] = {
            f"{b}/{d}": {k: leaks[b][k] / leaks[d][k] for k in ("boundary_rms", "flux_fraction")}
            for b, d in (("B_V", "D_V"), ("B_SV", "D_SV"))
            if b in leaks and d in leaks
        }
    return c


# -- tables and figures ----------------------------------------------------------------
CASE_COLUMNS = (
    "case",
    "set",
    "label",
    "fluid",
    "solid",
    "dp",
    "dt",
    "steady",
    "status",
    "steps",
    "top_du",
    "err_top_pct",
    "err_side_pct",
    "wall_s",
    "unknowns",
    "multiplier_points",
    "dependent_constraints",
    "reused",
    "reason",
)


def _write_outputs(record: dict, outdir: Path, figures_dir: Path, draw: bool) -> list[str]:
    """Tables (CSV, JSON) and figures of a study, rank 0 only; returns the file names."""
    name = record["study"]
    files = {}
    files[f"{name}_cases.csv"] = csv_bytes(record["cases"], CASE_COLUMNS)
    prof_rows = []
    for r in record["cases"]:
        p = r["profile"]
        for i in range(len(p["y"])):
            prof_rows.append(
                {"case": r["case"], "set": r["set"], "label": r["label"]}
                | {k: p[k][i] for k in ("y", "ux", "uy", "du", "eps11", "eps22")}
            )
    files[f"{name}_profiles.csv"] = csv_bytes(
        prof_rows, ("case", "set", "label", "y", "ux", "uy", "du", "eps11", "eps22")
    )
    if name == "flow":
        line_rows = []
        for r in record["cases"]:
            for line, d in r.get("shear_jump", {}).items():
                res = dict(zip(np.round(d["s_res"], 12), d["residual"], strict=True))
                for s, g, v in zip(d["s"], d["gamma"], d["v_boundary"], strict=True):
                    line_rows.append(
                        {"case": r["case"], "set": r["set"], "line": line, "s": s, "gamma": g}
                        | {"residual": res.get(round(s, 12)), "v_boundary": v}
                    )
        files["flow_shear_lines.csv"] = csv_bytes(
            line_rows, ("case", "set", "line", "s", "gamma", "residual", "v_boundary")
        )
    if draw:
        import matplotlib

        matplotlib.use("Agg")
        study = STUDIES[name]
        for quantity, fig in study.figures:
            files[f"{name}_{quantity}.png"] = _profile_figure(record, quantity, fig)
        if name == "flow":
            files["flow.png"] = _flow_figure(record, outdir)
            files["flow_zoom.png"] = _flow_zoom_figure(record, outdir)
            files["flow_shear_lines.png"] = _shear_lines_figure(record)
    names = [*files, f"{name}.json"]
    record["files"] = names
    for fname, data in files.items():
        atomic_write_bytes(figures_dir / fname, data)
    atomic_write_bytes(figures_dir / f"{name}.json", (json.dumps(record, indent=1) + "\n").encode())
    return names


def _png(fig) -> bytes:
    """The figure as a small PNG: 110 dpi, quantised to a 256-colour palette."""
    import matplotlib.pyplot as plt
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    buf.seek(0)
    with Image.open(buf) as im:
        small = im.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT)
    out = io.BytesIO()
    small.save(out, format="PNG", optimize=True)
    return out.getvalue()


def _panels(sets: list[str], size: tuple[float, float] = (5.0, 4.0), **kw):
    """A figure with one panel per set: 2 x 2 for four sets, else one row."""
    import matplotlib.pyplot as plt

    rows, cols = (2, 2) if len(sets) == 4 else (1, len(sets))
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(size[0] * cols, size[1] * rows),
        sharex=True,
        sharey=True,
        squeeze=False,
        **kw,
    )
    return fig, list(axes.flat)


def _profile_figure(record: dict, quantity: str, paper_fig: str) -> bytes:
    """Four panels (a-d, one per set): ``quantity`` along the left side, one curve per case."""
    import matplotlib.pyplot as plt

    sets = record["sets"]
    groups = sorted({r["group"] for r in record["cases"]})
    cmap = plt.get_cmap("viridis")
    colours = {g: cmap(0.9 * i / max(1, len(groups) - 1)) for i, g in enumerate(groups)}
    markers = "osD^vP*X"
    styles = ["-", "--", "-.", ":"]
    fig, axes = _panels(sets)
    dp = record["cases"][0]["dp"]
    ref = _reference(dp)
    scale = {"du": 1.0, "eps11": 1.0, "eps22": 1.0}[quantity]
    for ax, s in zip(axes, sets, strict=True):
        rows = [r for r in record["cases"] if r["set"] == s]
        for r in rows:
            g = r["group"]
            if r["status"] == TOO_DENSE:
                ax.plot(
                    [],
                    [],
                    ls="none",
                    marker="x",
                    color=colours[g],
                    label=f"{r['label']}: not solved ({r['dependent_constraints']} dependent)",
                )
                continue
            p = r["profile"]
            if not p["y"]:
                continue
            label = r["label"]
            if record["study"] == "dt":
                label += f", {r['steps']} steps"
            if quantity == "du" and r["err_top_pct"] is not None:
                label += f" ({r['err_top_pct']:+.1f} % at top)"
            if r["status"] != "converged":
                label += f" [{r['status']}]"
            ax.plot(
                p["y"],
                np.asarray(p[quantity]) * scale,
                ls=styles[g % len(styles)],
                marker=markers[g % len(markers)],
                ms=3.5,
                lw=1.2,
                color=colours[g],
                label=label,
            )
        if quantity == "du":
            lab = "body-fitted reference"
            if dp != 1:
                lab = f"body-fitted (dp = 1) x {dp:g} (linear to ~2 %)"
            ax.plot(ref["y"], ref["du"], "k:", lw=1.6, label=lab, zorder=5)
        ax.set_title(f"({LETTERS[s]}) {s}")
        spread = record["conclusions"].get("dt_spread", {}).get(s)
        if spread is not None and quantity == "du":
            ax.text(
                0.97,
                0.04,
                f"spread over dt: top-left {spread['top_spread_pct']:.1e} %, "
                f"side {spread['profile_spread_pct']:.1e} %",
                ha="right",
                fontsize=8,
                transform=ax.transAxes,
            )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left" if quantity == "du" else "best", framealpha=0.85)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    for ax in axes:
        ax.set_xlabel("y along the left side of the bar")
        ax.set_ylabel(QUANTITY_LABELS[quantity])
        ax.label_outer()
    if any(r["status"] == TOO_DENSE for r in record["cases"]):
        fig.text(
            0.5,
            0.005,
            "x = not solved: collocation too dense. The solver refuses the case before "
            "factorising: 'N of M dependent' of the multiplier constraints\nare linearly "
            "dependent on the Q2 fluid velocity, so the system would be singular "
            "(the extreme form of the paper's locking, section 5.4).",
            ha="center",
            va="bottom",
            fontsize=8,
        )
    mode = "steady mode" if record["steady"] else "pseudo-time"
    fig.suptitle(
        f"{paper_fig} of the paper: {record['title']} ({mode}); E = 1e5, nu = 0.5",
        fontsize=11,
    )
    dense = any(r["status"] == TOO_DENSE for r in record["cases"])
    fig.tight_layout(rect=(0, 0.04 if dense else 0, 1, 1))
    return _png(fig)


def _bar_exaggeration(umax: float, width: float) -> float:
    """A power of ten making the largest displacement about 5 % of the bar width."""
    return 10 ** round(math.log10(0.05 * width / umax)) if umax > 0 else 1.0


def _flow_figure(record: dict, outdir: Path) -> bytes:
    """Fig. 9 from the written files: shear rate, streamlines and the deformed bar, per set."""
    from matplotlib.path import Path as MplPath
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    from fsi_dlm.io.fields import read_h5_fields

    sets = record["sets"]
    data = {}
    for r in record["cases"]:
        if r["status"] == "converged":
            folder = outdir / "cases" / r["case"]
            fl = read_h5_fields(folder / "fluid.h5", ["velocity", "shear_rate"])
            so = read_h5_fields(folder / "solid_deformed.h5", ["displacement"])
            data[r["set"]] = (fl, so)
    umax = max(
        (float(np.linalg.norm(so["displacement"], axis=1).max()) for _, so in data.values()),
        default=0.0,
    )
    width = float(np.ptp(next(iter(data.values()))[1]["geometry"][:, 0])) if data else 1.0
    exag = _bar_exaggeration(umax, width)
    gmax = 0.0
    for fl, so in data.values():
        bar = MplPath(_outline_points(so, so["geometry"] - so["displacement"], 1.0))
        outside = ~bar.contains_points(fl["geometry"], radius=-1e-9)
        gmax = max(gmax, float(fl["shear_rate"][outside].max()))
    levels = np.linspace(0.0, gmax if gmax > 0 else 1.0, 25)
    fig, axes = _panels(sets, (4.6, 4.3), layout="constrained")
    cs = None
    for ax, s in zip(axes, sets, strict=True):
        ax.set_title(f"({LETTERS[s]}) {s}")
        ax.set_aspect("equal")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        if s not in data:
            ax.text(0.5, 0.5, "not converged", ha="center", transform=ax.transAxes)
            continue
        fl, so = data[s]
        q = fl["topology"]
        tri = Triangulation(
            fl["geometry"][:, 0],
            fl["geometry"][:, 1],
            np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]),
        )
        cs = ax.tricontourf(tri, fl["shear_rate"], levels=levels, cmap="turbo", extend="max")
        x_ref = so["geometry"] - so["displacement"]
        loop = _outline_points(so, x_ref, exag)
        gx, gy = np.meshgrid(np.linspace(0, 1, 120), np.linspace(0, 1, 120))
        vx = LinearTriInterpolator(tri, fl["velocity"][:, 0])(gx, gy)
        vy = LinearTriInterpolator(tri, fl["velocity"][:, 1])(gx, gy)
        inside = MplPath(loop).contains_points(np.c_[gx.ravel(), gy.ravel()]).reshape(gx.shape)
        vx = np.ma.masked_where(inside | np.ma.getmaskarray(vx), vx)
        vy = np.ma.masked_where(np.ma.getmaskarray(vx), vy)
        ax.streamplot(gx, gy, vx, vy, color="white", linewidth=0.6, density=1.3, arrowsize=0.7)
        ax.fill(*loop.T, color="0.8", zorder=3)
        ax.plot(*loop.T, "k-", lw=1.0, zorder=4)
        ax.plot(*_outline_points(so, x_ref, 0.0).T, "w:", lw=0.8, zorder=5)
    for ax in axes:
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.label_outer()
    if cs is not None:
        fig.colorbar(cs, ax=axes, shrink=0.8, label=r"shear rate $\sqrt{2 D:D}$ (vertex averages)")
    fig.suptitle(
        f"Fig. 9 of the paper: {record['title']}\n"
        f"bar: displacement x {exag:g} (max |u| = {umax:.2g}); dotted: undeformed",
        fontsize=10,
    )
    return _png(fig)


def _flow_zoom_figure(record: dict, outdir: Path) -> bytes:
    """Near the bar: the exact shear rate of the Q2 velocity, streamlines through the bar."""
    import matplotlib.colors as mcolors

    from fsi_dlm.io.fields import read_h5_fields

    sets = record["sets"]
    data = {}
    for r in record["cases"]:
        folder = outdir / "cases" / r["case"]
        if r["status"] == "converged" and (folder / "flow_zoom.npz").exists():
            with np.load(folder / "flow_zoom.npz") as z:
                zoom = {k: z[k] for k in z.files}
            so = read_h5_fields(folder / "solid_deformed.h5", ["displacement"])
            mask = read_h5_fields(folder / "solid.h5", ["carries_multiplier"])
            data[r["set"]] = (zoom, so, mask)
    if not data:
        raise RuntimeError("no flow_zoom.npz in the converged cases")
    gmax = max(float(np.percentile(z["gamma"], 99.5)) for z, _, _ in data.values())
    norm = mcolors.Normalize(0.0, gmax)
    fig, axes = _panels(sets, (3.6, 4.6), layout="constrained")
    im = None
    for ax, s in zip(axes, sets, strict=True):
        ax.set_title(f"({LETTERS[s]}) {s}")
        ax.set_aspect("equal")
        if s not in data:
            continue
        z, so, mask = data[s]
        im = ax.pcolormesh(z["x"], z["y"], z["gamma"], cmap="turbo", norm=norm, shading="nearest")
        ax.streamplot(
            z["x"], z["y"], z["vx"], z["vy"], color="w", linewidth=0.5, density=1.6, arrowsize=0.6
        )
        x_ref = so["geometry"] - so["displacement"]
        ax.plot(*_outline_points(so, x_ref, 1.0).T, "k-", lw=0.9)
        pts = mask["geometry"][mask["carries_multiplier"] > 0.5]
        ax.plot(*pts.T, "o", ms=2.2, mfc="k", mec="w", mew=0.4)
        ax.set_xlim(z["x"][0], z["x"][-1])
        ax.set_ylim(z["y"][0], z["y"][-1])
    for ax in axes:
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.label_outer()
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.6, extend="max", label=r"shear rate $\sqrt{2 D:D}$")
    fig.suptitle(
        f"Near the bar, {record['title']}\nshear rate of the Q2 velocity (8 x 8 samples per "
        "fluid cell),\nstreamlines (also inside the bar), multiplier points (dots)",
        fontsize=9,
    )
    return _png(fig)


def _outline_points(so: dict, x_ref: np.ndarray, exag: float) -> np.ndarray:
    """Closed boundary loop of the solid mesh at ``x_ref + exag * u``."""
    from fsi_dlm.io.picture import _outline

    loop = _outline(so["topology"])
    return (x_ref + exag * so["displacement"])[loop]


def _shear_lines_figure(record: dict) -> bytes:
    """The shear-rate jump: residual about the one-period moving average, per line and set."""
    import matplotlib.pyplot as plt

    rows = [r for r in record["cases"] if "shear_jump" in r]
    lines = ("left", "top", "right")
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.6), sharex="col")
    style = {
        "B_V": ("tab:red", "-", 1.8),
        "D_V": ("tab:blue", "-", 1.8),
        "D_SV": ("tab:cyan", ":", 1.4),
        "B_SV": ("tab:orange", ":", 1.4),
    }
    for j, line in enumerate(lines):
        top, bot = axes[0, j], axes[1, j]
        for r in rows:
            d = r["shear_jump"][line]
            c, ls, lw = style[r["set"]]
            top.plot(d["s"], d["gamma"], ls, color=c, lw=lw, label=r["set"])
            bot.plot(
                d["s_res"],
                d["residual"],
                ls,
                color=c,
                lw=lw,
                label=f"{r['set']}: RMS {d['rms']:.4f} ({d['rms_pct']:.0f} % of mean), "
                f"range {d['range']:.3f}",
            )
        if rows:
            d = rows[0]["shear_jump"][line]
            s0, s1 = d["s"][0], d["s"][-1]
            h = d["collocation_spacing"]
            ticks = np.arange(math.ceil(s0 / h - 1e-9), math.floor(s1 / h + 1e-9) + 1) * h
            for ax in (top, bot):
                for t in ticks:
                    ax.axvline(t, color="0.7", lw=0.5, zorder=0)
            along = d["along"]
        else:
            along = "s"
        where = {"left": "left of the left side", "right": "right of the right side"}
        top.set_title(f"{where.get(line, 'above the top')}, h_f/4 out", fontsize=10)
        top.set_ylabel("shear rate")
        bot.set_ylabel("minus moving average (1 period)")
        bot.set_xlabel(f"{along} (grey: collocation points)")
        top.legend(fontsize=7)
        bot.legend(fontsize=7)
        for ax in (top, bot):
            ax.grid(alpha=0.3)
    fig.suptitle(
        "Shear rate of the Q2 fluid velocity a quarter fluid cell outside the bar, "
        f"{record['title'].split(', ', 1)[-1]}\nbelow: minus its moving average over one "
        "period of the collocation pattern (the jump): its RMS and range (max - min)",
        fontsize=11,
    )
    fig.tight_layout()
    return _png(fig)


# -- command line ----------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``study``."""
    from fsi_dlm.studies import particle as study_particle

    parser.add_argument(
        "name",
        choices=[*STUDIES, "particle", "viscoelastic", "suspension"],
        help="the study to run",
    )
    study_particle.add_arguments(parser)  # its --quick and --parts
    parser.add_argument(
        "--output",
        type=Path,
        default=argparse.SUPPRESS,
        help="study folder; cases go to OUTPUT/cases/<case-id>/ (default results/studies/NAME)",
    )
    parser.add_argument(
        "--figures",
        type=Path,
        default=argparse.SUPPRESS,
        help="where the PNG figures and CSV/JSON tables go (default: OUTPUT)",
    )
    parser.add_argument(
        "--steady",
        action="store_true",
        help="solve every case's fixed point directly (not for the dt study)",
    )
    parser.add_argument(
        "--sets",
        nargs="+",
        default=argparse.SUPPRESS,
        metavar="SET",
        help="sets of Table 1 to run: " + ", ".join(SETS) + " (default all)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=10,
        metavar="N",
        help="checkpoint each case every N pseudo-time steps",
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="write the tables but draw no PNGs"
    )
    parser.add_argument(
        "--petsc-options",
        default=argparse.SUPPRESS,
        help="PETSc options for the solver, as for 'run' (prefix fsi_dlm_ added; default none)",
    )
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    verbosity.add_argument("--verbose", action="store_true", help="log debug messages too")


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study``.

    Returns:
        0 when every case converged or was refused as too dense (a result of
        the ratio study); 3 when another case failed; 128 + signal number
        when interrupted (rerun the same command to continue).
    """
    if args.name == "particle":  # a free particle in shear and elongation, its own module
        from fsi_dlm.studies import particle as study_particle

        return study_particle.main(args)
    if args.name == "viscoelastic":  # Oldroyd-B: confined cylinder and bar against Wi
        from fsi_dlm.studies import viscoelastic as study_viscoelastic

        return study_viscoelastic.main(args)
    if args.name == "suspension":  # suspensions in the sliding frame, its own module
        from fsi_dlm.studies import suspension as study_suspension

        return study_suspension.main(args)
    comm = MPI.COMM_WORLD
    sets = None
    if getattr(args, "sets", None) is not None:
        sets = [s for item in args.sets for s in item.split(",") if s]
    output, figures = getattr(args, "output", None), getattr(args, "figures", None)
    petsc_options = parse_petsc_options(getattr(args, "petsc_options", "") or "")
    if args.checkpoint_every < 0:
        raise ConfigError(f"checkpoint-every = {args.checkpoint_every}: must be >= 0")
    outdir = output if output is not None else Path("results/studies") / args.name
    for name, folder in (("output", outdir), ("figures", figures)):
        bad = folder is not None and folder.exists() and not folder.is_dir()
        if comm.bcast(bad if comm.rank == 0 else None, root=0):
            raise ConfigError(f"{name} = {str(folder)!r}: exists and is not a folder")
    study_cases(args.name, sets, args.steady)  # validate before any work
    setup_logging(args.quiet, args.verbose, comm)
    try:
        record = run_study(
            args.name,
            outdir,
            comm,
            sets=sets,
            steady=args.steady,
            figures_dir=figures,
            petsc_options=petsc_options,
            checkpoint_every=args.checkpoint_every,
            draw=not args.no_figures,
        )
    except Interrupted as e:
        logger.warning(
            "interrupted by %s: finished cases and a checkpoint of the current one are in %s; "
            "rerun the same command to continue",
            e,
            outdir,
        )
        return 128 + e.signum
    except checkpoint.CheckpointError as e:
        raise ConfigError(str(e)) from None
    failed = record["conclusions"]["not_converged"]
    if failed:
        logger.error("study %s: not converged: %s", args.name, ", ".join(failed))
        return 3
    return 0
