# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm study particle``: a free particle in shear and in elongation.

The cases (each a :func:`fsi_dlm.simulation.case.run_case` folder ``DIR/cases/<id>/``, read back
when its ``summary.json`` holds the same parameters, continued from its checkpoint
when it was interrupted) and the body-fitted references (``python -m fsi_dlm
reference --problem ...`` through :func:`fsi_dlm.cli.commands`, ``DIR/references/<id>/``):

``disk``        stiff disk (Ca = 1e-3, radius 0.1, box 2x1) at three fluid meshes: mean
                ``omega`` over a window against the body-fitted torque-free rate, rate;
``disk-dt``     the same disk at smaller dt over a shorter time: the order in dt of its
                rate and the rate extrapolated to dt = 0 at each mesh;
``ellipse``     stiff ellipse (aspect 2, semi-major 0.15) over a full turn: period against
                the body-fitted orbit and Jeffery (1922), centroid drift;
``dt``          the ellipse's angle at a fixed time for several dt: order in time;
``dt-soft``     a soft disk's deformation D early in its transient (t ~ its relaxation
                time) for dt halved four times: the order in dt of a quantity that the
                time error dominates (backward Euler: first order);
``soft``        soft disks, Ca = 0.025 ... 0.2 in the box 2x1: steady D / Ca and angle;
``soft-box``    Ca = 0.025 in the box 4x2 at the same cell size (the small-Ca limit);
``aspect``      stiff ellipses of other aspect ratios (1.5, 3, 4) over a quarter turn with the
                problem's defaults (dt, solid mesh size): period against the body-fitted
                orbit (the defaults must hold without tuning per case);
``elongation``  a disk in planar elongation (Ca_e = 0.01), boxes 1, 2, 4: D against the
                body-fitted linearised deformation, D / (2 Ca_e) -> 1.

``--quick`` runs tiny versions (coarse meshes, short times; no full turn) in well under
a minute; ``--parts`` selects some of the groups above. Writes ``DIR/particle.json``
(every number), ``particle_*.csv`` and the figures ``particle_*.png``
(:mod:`fsi_dlm.studies.particle_figures`) into ``--figures`` (default ``DIR``), with
``particle_study.json`` (the same record) there when that is another folder.
"""

import argparse
import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fsi_dlm.errors import ConfigError
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import atomic_write_bytes, csv_bytes, read_json
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.reference import command as reference_command
from fsi_dlm.simulation.case import Interrupted, run_case, setup_logging
from fsi_dlm.studies.particle_cases import ELLIPSE, ELONG, PARTS, SHEAR, SIZES, STIFF_E

__all__ = [
    "PARTS",
    "SIZES",
    "Case",
    "add_arguments",
    "main",
    "parse_parts",
    "plan",
    "run_particle_study",
]

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of the study.

    Attributes:
        id: Folder name under ``DIR/cases``.
        group: Part of the study it belongs to (a :data:`PARTS` name).
        values: Parameters (``Parameters.from_dict``).
        info: What the analysis needs to know (mesh label, Ca, box, dt).
        fields: Write the final fields (and a time series every ``save_every`` steps).
        save_every: XDMF time series every N steps (0: none).
    """

    id: str
    group: str
    values: dict[str, Any]
    info: dict[str, Any]
    fields: bool = False
    save_every: int = 0


def _shear(fluid: str, t_end: float, **kw) -> dict[str, Any]:
    return {"problem": SHEAR, "box": kw.pop("box", "2x1"), "fluid": fluid, "t_end": t_end, **kw}


def plan(quick: bool, parts: list[str] | None = None) -> tuple[list[Case], dict[str, list[str]]]:
    """The cases and the reference command lines of the selected parts.

    Args:
        quick: The tiny version.
        parts: Names of :data:`PARTS` (default all).

    Returns:
        ``(cases, references)``, references by id as ``reference`` arguments.
    """
    parts = list(PARTS) if parts is None else parts
    z = SIZES[bool(quick)]
    cases: list[Case] = []
    refs: dict[str, list[str]] = {}
    disk = ["--problem", SHEAR, "--radius", "0.1", "--box", "2x1"]
    if "disk" in parts:
        meshes, t_end, _ = z["disk"]
        for m in meshes:
            v = _shear(m, t_end, shape="disk", radius=0.1, E=STIFF_E)
            cases.append(Case(f"disk-F{m}", "disk", v, {"fluid": m}))
    if "disk-dt" in parts:  # the same disk at smaller steps, over a shorter time
        by_mesh, t_end = z["disk_dt"]
        for m, dts in by_mesh.items():
            for dt in dts:
                v = _shear(m, t_end, dt=dt, shape="disk", radius=0.1, E=STIFF_E)
                cases.append(Case(f"disk-F{m}-dt{dt:g}-t{t_end:g}", "disk-dt", v, {"fluid": m}))
    if "disk" in parts or "disk-dt" in parts:
        refs["disk"] = disk + z["ref_disk"]
    mesh, t_turn = z["ellipse"]
    turn = Case(f"ellipse-F{mesh}", "ellipse", _shear(mesh, t_turn, **ELLIPSE), {"dt": 0.02})
    if "ellipse" in parts or "dt" in parts:
        cases.append(turn)
    if "ellipse" in parts:
        refs["orbit"] = [*disk[:2], "--box", "2x1", *_options(ELLIPSE), *z["ref_orbit"]]
    if "dt" in parts:
        dts, t_dt = z["dt"]
        for dt in dts:
            v = _shear(mesh, t_dt, dt=dt, **ELLIPSE)
            cases.append(Case(f"ellipse-F{mesh}-dt{dt:g}-t{t_dt:g}", "dt", v, {"dt": dt}))
    if "aspect" in parts:
        aspects, m, frac = z["aspect"]
        for r in aspects:
            t_end = round(frac * 2 * math.pi * (r + 1 / r), 1)
            e = {**ELLIPSE, "aspect": r}
            cases.append(
                Case(
                    f"ellipse-a{r:g}-F{m}-t{t_end:g}",
                    "aspect",
                    _shear(m, t_end, **e),
                    {"aspect": r},
                )
            )
            refs[f"orbit-a{r:g}"] = [*disk[:2], "--box", "2x1", "--fluid", m, *_options(e)]
            refs[f"orbit-a{r:g}"] += z["ref_orbit"]  # --fluid: the solid mesh size must fit
    if "dt-soft" in parts:  # the transient of a soft disk: D at a fixed early time
        ca, m, t_d, dts = z["dt_soft"]
        for dt in dts:
            v = _shear(m, t_d, dt=dt, shape="disk", radius=0.1, E=3.0 / ca)
            info = {"Ca": ca, "fluid": m, "dt": dt}
            cases.append(Case(f"soft-Ca{ca:g}-F{m}-dt{dt:g}-t{t_d:g}", "dt-soft", v, info))
    cas, mesh, t_soft, snap = z["soft"]
    if "soft" in parts:
        for ca in cas:
            # the shape relaxes over a time ~ Ca / gamma: Ca = 0.4 needs longer than 4
            t_end = t_soft if quick else max(t_soft, 20 * ca)
            v = _shear(mesh, t_end, shape="disk", radius=0.1, E=3.0 / ca)
            fields = ca == snap
            cases.append(
                Case(
                    f"soft-Ca{ca:g}-box2x1-F{mesh}",
                    "soft",
                    v,
                    {"Ca": ca, "box": "2x1", "fluid": mesh},
                    fields=fields,
                    save_every=10 if fields else 0,
                )
            )
    if "soft-box" in parts:
        ca, box, mesh, t_end = z["soft_box"]
        v = _shear(mesh, t_end, box=box, shape="disk", radius=0.1, E=3.0 / ca)
        info = {"Ca": ca, "box": box, "fluid": mesh}
        cases.append(Case(f"soft-Ca{ca:g}-box{box}-F{mesh}", "soft", v, info))
    if "elongation" in parts:
        boxes, per_unit, t_end, ref_boxes = z["elongation"]
        for L in boxes:
            n = per_unit * L
            v = {"problem": ELONG, "box": f"{L}x{L}", "fluid": f"{n}x{n}", "t_end": t_end}
            cases.append(Case(f"elong-box{L}x{L}-F{n}x{n}", "elongation", v, {"box": L}))
        for L in ref_boxes:  # --fluid: the problem's own solid mesh size must fit the disk
            box, n = f"{L}x{L}", per_unit * L
            h = f"{L / z['ref_elong']:g}"
            refs[f"elong-box{L}"] = ["--problem", ELONG, "--box", box, "--fluid", f"{n}x{n}"]
            refs[f"elong-box{L}"] += ["--h", h, *z["ref_elong_solid"]]
    return cases, refs


def _options(values: dict[str, Any]) -> list[str]:
    """Problem values as ``reference`` options: ``{"aspect": 2.0}`` -> ``--aspect 2``."""
    return [
        w
        for k, v in values.items()
        for w in (f"--{k.replace('_', '-')}", v if isinstance(v, str) else f"{v:g}")
    ]


# -- running ----------------------------------------------------------------------------
def _plain(d: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(d))


def _files_present(folder: Path, case: Case) -> bool:
    names = ["fluid.h5", "solid_deformed.h5"] + (["series_solid.h5"] if case.save_every else [])
    return all((folder / n).exists() for n in names)


def _same_parameters(stored: Any, expected: dict[str, Any], problem: str) -> bool:
    """Whether a stored run's parameters are ``expected``.

    A parameter the stored run does not name (a problem parameter added
    since, e.g. ``shear-frame``'s ``sliding_pairing``) matches when
    ``expected`` holds its default: a new parameter's default keeps the
    behaviour from before it.
    """
    if not isinstance(stored, dict) or stored == expected:
        return isinstance(stored, dict)
    if set(stored) - set(expected):
        return False
    defaults = _plain(Parameters(problem=problem).to_dict())
    missing = set(expected) - set(stored)
    if any(k not in defaults or defaults[k] != expected[k] for k in missing):
        return False
    return all(stored[k] == expected[k] for k in stored)


def _run_or_load(case: Case, folder: Path, comm: MPI.Comm) -> tuple[dict[str, Any], bool]:
    """The case's summary: read back when done with these parameters, else run (or resume)."""
    params = Parameters.from_dict(case.values, source=f"particle study case {case.id}")
    expected = _plain(params.to_dict())
    summary = read_json(folder / "summary.json", comm)
    if summary is not None:
        if not _same_parameters(summary.get("parameters"), expected, params.problem):
            raise ConfigError(
                f"{folder}: holds a run with other parameters than case {case.id}; "
                "remove the folder or use another --output"
            )
        ok = (not case.fields or _files_present(folder, case)) if comm.rank == 0 else None
        if comm.bcast(ok, root=0):
            return summary, True
    resume = None
    if comm.rank == 0:
        resume = summary is None and (folder / checkpoint.FILENAME).exists()
        stamp = read_json(folder / "study_case.json", MPI.COMM_SELF)
        resume = resume and _same_parameters(stamp, expected, params.problem)
        if not resume:  # what a checkpoint left here belongs to
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(folder / "study_case.json", json.dumps(expected).encode())
    resume = bool(comm.bcast(resume, root=0))
    if resume:
        logger.info("continuing %s from its checkpoint", case.id)
    summary = run_case(
        params,
        folder,
        comm,
        checkpoint_every=10,
        save_every=case.save_every,
        write_fields=case.fields,
        resume=resume,
    )
    return summary, False


def _reference(name: str, argv: list[str], folder: Path, comm: MPI.Comm, quiet: bool) -> dict:
    """The body-fitted reference ``name``: read back when its arguments match, else computed."""
    stamp = read_json(folder / "study_args.json", comm)
    summary = read_json(folder / "summary.json", comm)
    if summary is not None and stamp == argv:
        return summary
    logger.info("reference %s: python -m fsi_dlm reference %s", name, " ".join(argv))
    rc = reference_command.run([*argv, "--output", str(folder), *(["--quiet"] if quiet else [])])
    setup_logging(quiet, False, comm)
    if rc != 0:
        raise RuntimeError(f"reference {name} failed with exit code {rc}")
    if comm.rank == 0:
        atomic_write_bytes(folder / "study_args.json", json.dumps(argv).encode())
    comm.Barrier()
    return read_json(folder / "summary.json", comm)


def run_particle_study(
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    quick: bool = False,
    parts: list[str] | None = None,
    figures_dir: Path | None = None,
    draw: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run (or read back) the cases and references, then write the record, tables, figures.

    Args:
        outdir: Study folder (``cases/``, ``references/``, ``particle.json``).
        comm: Communicator; every rank runs every case.
        quick: The tiny version (see :data:`SIZES`).
        parts: Groups of :data:`PARTS` to run (default all).
        figures_dir: Where the PNGs, CSVs and a copy of the record go (default ``outdir``).
        draw: Draw the figures.
        quiet: Log warnings only.

    Returns:
        The record (``particle.json``), the same on every rank.

    Raises:
        ConfigError: On a folder holding other parameters.
        Interrupted: On SIGINT/SIGTERM (rerun to continue).

    Note:
        Collective.
    """
    outdir = Path(outdir)
    figures_dir = Path(figures_dir) if figures_dir is not None else outdir
    cases, refs = plan(quick, parts)
    t0 = time.perf_counter()
    if comm.rank == 0:
        for d in (outdir / "cases", outdir / "references", figures_dir):
            d.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    references = {}
    for name, argv in refs.items():
        references[name] = _reference(name, argv, outdir / "references" / name, comm, quiet)
    summaries, rows = {}, []
    for k, case in enumerate(cases, start=1):
        logger.info(
            "study particle: case %d of %d, %s: elapsed %.0f s",
            k,
            len(cases),
            case.id,
            time.perf_counter() - t0,
        )
        summary, reused = _run_or_load(case, outdir / "cases" / case.id, comm)
        summaries[case.id] = summary
        wall = float(summary["timings"].get("total_s", 0.0))
        rows.append(
            {
                "id": case.id,
                "group": case.group,
                "status": "done" if summary["converged"] else "failed",
                "reason": summary.get("reason"),
                "steps": summary["steps"],
                "wall_s": wall,
                "reused": reused,
            }
        )
        logger.info(
            "study particle: %s %s: %s, %d steps, %.1f s",
            case.id,
            "read back" if reused else "done",
            rows[-1]["status"],
            summary["steps"],
            wall,
        )
    record, error = None, None
    if comm.rank == 0:
        try:
            from fsi_dlm.studies.particle_analysis import analyse

            record = analyse(cases, summaries, references, quick)
            record.update(mpi_size=comm.size, cases=rows, references_args=refs)
            record["wall_s"] = {
                "this_run": round(time.perf_counter() - t0, 2),
                "cases_sum": round(sum(r["wall_s"] for r in rows), 2),
                "references_sum": round(
                    sum(r.get("timings", {}).get("total_s", 0.0) for r in references.values()), 2
                ),
            }
            record["files"] = _write(record, cases, outdir, figures_dir, draw)
        except Exception as e:  # passed on, so that no rank waits forever
            logger.exception("study particle: the analysis or the figures failed")
            error = f"{type(e).__name__}: {e}"
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"study particle: {error}")
    record = comm.bcast(record, root=0)
    logger.info(
        "study particle finished in %.0f s; results in %s", record["wall_s"]["this_run"], outdir
    )
    return record


def _write(record: dict, cases: list[Case], outdir: Path, figures_dir: Path, draw: bool) -> list:
    """``particle.json`` in ``outdir``; tables, figures (and the record) in ``figures_dir``."""
    files = []

    def put(name: str, data: bytes, where: Path = figures_dir) -> None:
        atomic_write_bytes(where / name, data)
        files.append(str(where / name))

    from fsi_dlm.studies.particle_analysis import TABLES

    for part, (key, columns) in TABLES.items():
        if part in record:
            put(f"particle_{part}.csv", csv_bytes(record[part][key], columns))
    if "ellipse" in record:
        e = record["ellipse"]
        keys = [
            "period",
            "period_from_half_turn",
            "reference_period",
            "jeffery_period",
            "rel_error_reference",
            "rel_error_jeffery",
            "centroid_drift",
            "area_change",
        ]
        put(
            "particle_ellipse.csv",
            csv_bytes([{"quantity": k, "value": e[k]} for k in keys], ["quantity", "value"]),
        )
    put(
        "particle_cases.csv",
        csv_bytes(
            record["cases"], ["id", "group", "status", "steps", "wall_s", "reused", "reason"]
        ),
    )
    if draw:
        from fsi_dlm.studies import particle_figures as figs

        for name, data in figs.draw_all(record, cases, outdir).items():
            put(name, data)
    record["files"] = files + [str(outdir / "particle.json")]
    text = (json.dumps(record, indent=1) + "\n").encode()
    if figures_dir.resolve() != outdir.resolve():
        put("particle_study.json", text)
        record["files"] = files + [str(outdir / "particle.json")]
        text = (json.dumps(record, indent=1) + "\n").encode()
    atomic_write_bytes(outdir / "particle.json", text)
    return record["files"]


# -- command line -----------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options ``study particle`` adds to ``study`` (the others ignore them)."""
    parser.add_argument(
        "--quick",
        action="store_true",
        help="particle, viscoelastic: tiny cases, about a minute (a test)",
    )
    parser.add_argument(
        "--parts",
        default=argparse.SUPPRESS,
        metavar="P[,P...]",
        help="particle: the groups to run, of " + ", ".join(PARTS) + "; viscoelastic: "
        "cylinder, bar (default all)",
    )


def parse_parts(text: str | None, known: tuple[str, ...]) -> list[str] | None:
    """``--parts P[,P...]`` as a list (None: all), each checked against ``known``.

    Raises:
        ConfigError: An unknown or no part.
    """
    if not text:
        return None
    parts = [p for p in text.split(",") if p]
    if not parts or any(p not in known for p in parts):
        raise ConfigError(f"parts = {text!r}: each must be one of {', '.join(known)}")
    return parts


def run_study_command(
    args: argparse.Namespace,
    name: str,
    known: tuple[str, ...],
    run: Callable[..., dict[str, Any]],
    before: Callable[[bool, list[str] | None], Any] | None = None,
    **options: Any,
) -> dict[str, Any] | int:
    """The front shared by ``python -m fsi_dlm study particle|suspension|viscoelastic``.

    Parses ``--parts`` against ``known``, calls ``before(quick, parts)`` (a check that
    must fail before any logging is set up), sets up logging and runs ``run(outdir,
    comm, quick=..., parts=..., figures_dir=..., **options)`` with ``--output``
    (default ``results/studies/<name>``).

    Returns:
        The study's record, or 128 + the signal number when interrupted (rerun the same
        command to continue).
    """
    comm = MPI.COMM_WORLD
    parts = parse_parts(getattr(args, "parts", None), known)
    outdir = getattr(args, "output", None) or Path(f"results/studies/{name}")
    if before is not None:
        before(args.quick, parts)
    setup_logging(args.quiet, args.verbose, comm)
    try:
        return run(
            outdir,
            comm,
            quick=args.quick,
            parts=parts,
            figures_dir=getattr(args, "figures", None),
            **options,
        )
    except Interrupted as e:
        logger.warning("interrupted by %s: rerun the same command to continue", e)
        return 128 + e.signum


def failed_status(record: dict[str, Any], name: str) -> int:
    """0 when every case of the study ran to its end, else 3 (the failed cases logged)."""
    failed = [r["id"] for r in record["cases"] if r["status"] != "done"]
    if failed:
        logger.error("study %s: failed: %s", name, ", ".join(failed))
        return 3
    return 0


def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study particle``.

    Returns:
        0 when every case ran to its end, 3 when one failed, 128 + signal number when
        interrupted (rerun the same command to continue).
    """
    record = run_study_command(
        args,
        "particle",
        PARTS,
        run_particle_study,
        before=plan,
        draw=not args.no_figures,
        quiet=args.quiet,
    )
    return record if isinstance(record, int) else failed_status(record, "particle")
