# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The generic body-fitted reference's results folder and command.

``python -m fsi_dlm reference --problem NAME_OR_FILE.py [problem options]
[--h H] [--h-solid H] [--orbit N] [--output DIR]`` builds the problem (a built-in name or
a ``.py`` file, see :mod:`fsi_dlm.problems`), solves its body-fitted reference
(:func:`fsi_dlm.reference.bodyfitted.solve`) and writes into ``DIR``:

* ``summary.json``: ``kind``, ``problem``, ``parameters`` (the problem's
  values), ``mesh`` (``h``, ``h_solid``, cells), ``dofs``, ``timings``, and
  ``solids``: per solid ``name``, ``dofs``, ``force`` (``x``, ``y``: the sum of
  the reaction forces at its surface nodes, those on the pinned part and on
  walls included), ``load`` (what the solid carries: the same without the
  pinned nodes, plus the body force), ``max_displacement`` (over its P2 nodes) and ``file``.
* ``solid_<name>.xdmf``/``.h5``: the reference solid (grid ``solid``) with
  ``displacement`` (vector P1: the P2 field at the vertices), readable as a
  run's solid files are; the ``.h5`` also holds the exact P2 field in group
  ``/P2``: ``points`` (n, 2) the P2 nodes, ``displacement`` (n, 2) and
  ``cells`` (cells, 6), node indices ordered ``v0, v1, v2, m12, m02, m01``
  (the vertices, then the midpoints of the edges opposite them), which
  :mod:`fsi_dlm.reference.compare` evaluates at a run's nodes.

A problem with a free solid (``pinned=None``: ``shear-particle``,
``elongation-particle``) gets the free-particle reference instead
(:mod:`fsi_dlm.reference.particle`; ``--h-solid`` defaults to a tenth of the
particle's smaller semi-axis): ``summary.json`` then has ``kind``, ``problem``,
``parameters``, ``mesh``, ``dofs``, ``timings``, ``omega`` (the torque-free
rate ``-T0 / T1`` of the rigid particle at its angle), ``torque_coefficients``
``[T0, T1]``, ``force`` (``x``, ``y``, at ``omega``: zero by symmetry),
``force_coefficients`` and ``particles``: one entry with ``name`` and, at the
one time ``t = [0.0]``, ``centroid``, ``area``, ``theta``, ``D`` and ``omega``.
For ``shear-particle`` those describe the rigid shape (``theta`` its angle);
``--orbit N`` adds ``orbit``: ``phi``, ``omega`` (at ``N`` angles of the
major axis over half a turn), ``period`` (midpoint rule), ``jeffery_period``
and ``jeffery_omega`` (unbounded). For ``elongation-particle`` they describe
the deformed disk of the linearised static deformation, with ``capillary``,
``D_over_2Ca``, ``D_reference`` (the undeformed mesh's), ``imbalance`` (the
load removed to balance it) and ``max_displacement``; ``solid_particle`` files
as above (``solids``) hold the displacement, rigid motion removed.

A problem module with a function ``reference(p, h, outdir, comm) -> exit code``
(``confined-cylinder``: the steady Oldroyd-B flow and its drag factor) gets
that reference instead, with its own ``summary.json``.

Everything after ``--problem`` belongs to the problem: its parameters (as
``python -m fsi_dlm run --problem`` takes them) and the mesh sizes; ``--h``
defaults to 1/40 of the fluid domain's larger side.
"""

import argparse
import logging
import math
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

from fsi_dlm.errors import ConfigError, ConfigErrorParser
from fsi_dlm.reference import cylinder
from fsi_dlm.reference.bodyfitted import solve
from fsi_dlm.reference.mesh import size_of
from fsi_dlm.reference.results import write_results
from fsi_dlm.timing import Timings

__all__ = [
    "DEFORMATION_PROBLEMS",
    "OWN_REFERENCES",
    "add_problem_options",
    "main_problem",
    "particle_reference",
]

logger = logging.getLogger(__name__)

KIND_PARTICLE = "body-fitted reference (free particle: torque-free rigid rotation, Stokes)"
KIND_DEFORMATION = "body-fitted reference (free particle: linearised static deformation)"
#: Free-particle problems whose reference is the static deformation (the others: the
#: torque-free rotation); a problem module may ask for it with ``REFERENCE = "deformation"``.
DEFORMATION_PROBLEMS = ("elongation-particle",)
#: Built-in problems with a body-fitted reference of their own:
#: ``reference(p, h, outdir, comm) -> exit code``.
OWN_REFERENCES = {"confined-cylinder": cylinder.reference}


# -- free particles -------------------------------------------------------------------------
def _wrap(angle: float) -> float:
    """``angle`` modulo pi, in ``(-pi/2, pi/2]``."""
    a = math.remainder(angle, math.pi)
    return math.pi / 2 if a == -math.pi / 2 else a


def particle_reference(
    module: Any,
    params: Any,
    setup: Any,
    h: float,
    h_solid: float | None,
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    orbit_n: int | None = None,
    timings: Timings | None = None,
) -> dict[str, Any]:
    """The reference of a free-particle problem (:mod:`fsi_dlm.reference.particle`).

    The static deformation for :data:`DEFORMATION_PROBLEMS` (or a problem module
    with ``REFERENCE = "deformation"``), else the torque-free rotation and, with
    ``orbit_n``, the orbit. ``h_solid`` defaults to ``min(h, b / 10)``, ``b`` the
    particle's smaller semi-axis. Writes ``outdir`` (collective); returns the summary.

    Raises:
        ConfigError: ``orbit_n`` for a deformation, or below 1.
    """
    from fsi_dlm import problems
    from fsi_dlm.reference import particle as bp
    from fsi_dlm.reference.particle_deformation import deformation

    t = timings if timings is not None else Timings()
    s = bp.particle(setup)
    if h_solid is None:
        h_solid = min(h, min(s.shape.a, s.shape.b) / 10)
    deform = (
        module.NAME in DEFORMATION_PROBLEMS or getattr(module, "REFERENCE", "") == "deformation"
    )
    if orbit_n is not None and deform:
        raise ConfigError(f"--orbit: a rotation study; {module.NAME!r} gets a static deformation")
    if orbit_n is not None and (isinstance(orbit_n, bool) or orbit_n < 1):
        raise ConfigError(f"--orbit = {orbit_n!r}: must be a positive integer")
    if deform:
        res = deformation(setup, h, comm, h_solid, t)
        shape, solids = res["deformed"], [res.pop("solid")]
    else:
        res = bp.torque_free(setup, h, comm, h_solid, t, keep=True)
        shape, solids = bp.moments(res["mesh_data"].solids[0][0]), []
        shape["theta"] = _wrap(s.shape.angle)  # the rigid shape's own; D is the polygon's
    extra = _rotation_extra(res, shape, s.name)
    if deform:
        extra.update(_deformation_extra(module, params, res, shape, solids[0]))
    if orbit_n is not None:
        extra["orbit"] = _orbit(module, params, setup, orbit_n, (h, h_solid), comm, t)
    times = t.as_dict()
    result = {
        "solids": solids,
        "mesh": res["mesh"],
        "dofs": res["dofs"],
        "timings": {k: comm.allreduce(x, op=MPI.MAX) for k, x in sorted(times.items())},
    }
    return write_results(
        outdir,
        result,
        comm,
        problem=module.NAME,
        parameters=problems.plain(module, params.values),
        kind=KIND_DEFORMATION if deform else KIND_PARTICLE,
        extra=extra,
    )


def _rotation_extra(res: dict[str, Any], shape: dict[str, Any], name: str) -> dict[str, Any]:
    """The summary's keys of the torque-free rotation, and ``particles`` (one, at ``t = 0``)."""
    entry = {
        "name": name,
        "t": [0.0],
        "centroid": [shape["centroid"]],
        "area": [shape["area"]],
        "theta": [shape["theta"]],
        "D": [shape["D"]],
        "omega": [res["omega"]],
    }
    return {
        "omega": res["omega"],
        "torque_coefficients": res["torque_coefficients"],
        "force": {"x": res["force"][0], "y": res["force"][1]},
        "force_coefficients": res["force_coefficients"],
        "particles": [entry],
    }


def _deformation_extra(
    module: Any, params: Any, res: dict[str, Any], shape: dict[str, Any], solid
) -> dict[str, Any]:
    """The summary's keys of the static deformation: ``D / (2 Ca)``, the imbalance ..."""
    ca = module.capillary(params) if hasattr(module, "capillary") else None
    imbalance = res["imbalance"]
    return {
        "capillary": ca,
        "D_over_2Ca": shape["D"] / (2 * ca) if ca else None,
        "D_reference": res["reference"]["D"],
        "imbalance": {"x": imbalance[0], "y": imbalance[1], "torque": imbalance[2]},
        "max_displacement": solid.max_displacement,
    }


def _orbit(
    module: Any,
    params: Any,
    setup: Any,
    n: int,
    sizes: tuple[float, float],
    comm: MPI.Comm,
    t: Timings,
) -> dict[str, Any]:
    """The orbit at ``n`` angles (:func:`fsi_dlm.reference.particle.orbit`) and Jeffery's.

    ``sizes`` is ``(h, h_solid)``; ``jeffery_period`` is the problem module's (or
    None), ``jeffery_omega`` the unbounded rate at the shear rate ``params.shear_rate``.
    """
    from fsi_dlm.reference import particle as bp

    h, h_solid = sizes
    s = bp.particle(setup)
    orb = bp.orbit(setup, n, h, comm, h_solid, t)
    jeffery = getattr(module, "jeffery_period", None)
    orb["jeffery_period"] = jeffery(params) if jeffery is not None else None
    gamma = getattr(params, "shear_rate", None)
    if gamma is not None:
        w = bp.jeffery_omega(orb["phi"], s.shape.a, s.shape.b, gamma)
        orb["jeffery_omega"] = [float(v) for v in w]
    return orb


# -- the command ----------------------------------------------------------------------------
def add_problem_options(parser: argparse.ArgumentParser, module: Any = None) -> None:
    """The options after ``--problem NAME``: the problem's parameters and the mesh sizes.

    Raises:
        ConfigError: If a parameter of the problem has the name of one of the
            reference's own options (``h``, ``h_solid``, ``output``, ``quiet``).
    """
    for q in module.PARAMETERS if module is not None else ():
        if q.name in ("h", "h_solid", "orbit", "output", "quiet", "help"):
            raise ConfigError(
                f"problem {module.NAME!r}: its parameter {q.name!r} has the name of an option "
                f"of the reference ({q.option}); rename it to compute a reference"
            )
        parser.add_argument(
            q.option,
            dest=q.name,
            default=argparse.SUPPRESS,
            metavar=q.name.upper(),
            help=f"{q.help} (default {q.default})",
        )
    parser.add_argument(
        "--h",
        type=str,
        default=argparse.SUPPRESS,
        metavar="H",
        help="mesh size of the fluid (default: 1/40 of the domain's size)",
    )
    parser.add_argument(
        "--h-solid",
        type=str,
        default=argparse.SUPPRESS,
        metavar="H",
        help="mesh size in and near the solids (default H; a free particle: a tenth of its "
        "smaller semi-axis, at most H)",
    )
    parser.add_argument(
        "--orbit",
        default=argparse.SUPPRESS,
        metavar="N",
        help="a free particle: its torque-free rate at N angles over half a turn, the period",
    )
    parser.add_argument("--output", type=Path, default=argparse.SUPPRESS, help="results folder")
    parser.add_argument(
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="log warnings and errors only",
    )


def _positive(text: Any, name: str) -> float:
    try:
        x = float(text)
    except (TypeError, ValueError):
        x = float("nan")
    if not np.isfinite(x) or x <= 0:
        raise ConfigError(f"{name} = {text!r}: must be a positive number")
    return x


def _count(text: Any, name: str) -> int:
    try:
        n = int(str(text))
    except ValueError:
        n = 0
    if n < 1:
        raise ConfigError(f"{name} = {text!r}: must be a positive integer")
    return n


def main_problem(args: argparse.Namespace, legacy: list[str]) -> int:
    """``python -m fsi_dlm reference --problem NAME [options]``; returns the exit code.

    Args:
        args: The ``reference`` command's arguments; ``args.problem`` holds
            the name and every word after it.
        legacy: The options of the channel reference without ``--problem``
            that were given (refused here).
    """
    comm = MPI.COMM_WORLD
    module, params, ns = _parse(args, legacy, comm)
    h_text = getattr(ns, "h", getattr(args, "h", None))
    h = None if h_text is None else _positive(h_text, "h")
    h_solid = _positive(ns.h_solid, "h-solid") if hasattr(ns, "h_solid") else None
    outdir = getattr(ns, "output", args.output)
    orbit_n = _count(ns.orbit, "--orbit") if hasattr(ns, "orbit") else None
    if orbit_n is not None and module.NAME in DEFORMATION_PROBLEMS:
        raise ConfigError(f"--orbit: a rotation study; {module.NAME!r} gets a static deformation")
    # a problem with its own reference: a built-in one's lives here, a user file's in the file
    own = OWN_REFERENCES.get(module.NAME) or getattr(module, "reference", None)
    if own is not None:
        for given, name in ((h_solid, "--h-solid"), (orbit_n, "--orbit")):
            if given is not None:
                raise ConfigError(f"{name}: not an option of the {module.NAME} reference")
        return own(params, h, outdir, comm)
    if params.values.get("wi", 0.0) > 0.0:
        raise ConfigError(
            f"wi = {params.values['wi']!r}: the body-fitted reference of {module.NAME} is "
            "Newtonian (Stokes); Wi = 0 only"
        )
    timings = Timings()
    setup = params.build(comm)
    if h is None:
        h = size_of(setup.fluid.mesh, comm) / 40
    if any(s.pinned is None for s in setup.solids):
        logger.info(
            "free-particle reference of %s: h = %g, %d process(es)", module.NAME, h, comm.size
        )
        summary = particle_reference(
            module, params, setup, h, h_solid, outdir, comm, orbit_n, timings
        )
        _log_particle(summary, outdir)
        return 0
    if orbit_n is not None:
        raise ConfigError("--orbit: for a free particle only; this problem's solids are pinned")
    logger.info("body-fitted reference of %s: h = %g, %d process(es)", module.NAME, h, comm.size)
    _pinned_reference(module, params, setup, (h, h_solid), outdir, comm, timings)
    return 0


def _parse(args: argparse.Namespace, legacy: list[str], comm: MPI.Comm) -> tuple:
    """The problem module, its validated values and the parsed words after ``--problem NAME``.

    Also sets up the log (warnings only with ``--quiet``; errors only off rank 0).
    """
    from fsi_dlm import problems
    from fsi_dlm.problems.parameters import Parameters

    words = list(args.problem or [])
    if not words or words[0].startswith("-"):
        raise ConfigError("--problem: needs a problem name or a .py file")
    if legacy:
        raise ConfigError(
            f"{legacy[0]}: is an option of the channel reference without --problem; give "
            "the problem's own options after --problem NAME"
        )
    module = problems.load(words[0])
    parser = ConfigErrorParser(prog=f"fsi_dlm reference --problem {words[0]}", allow_abbrev=False)
    add_problem_options(parser, module)
    ns = parser.parse_args(words[1:])
    quiet = getattr(ns, "quiet", args.quiet)
    logging.basicConfig(
        level=(logging.WARNING if quiet else logging.INFO) if comm.rank == 0 else logging.ERROR,
        format="%(asctime)s fsi_dlm: %(message)s",
        datefmt="%H:%M:%S",
        force=True,
    )
    values = {q.name: getattr(ns, q.name) for q in module.PARAMETERS if hasattr(ns, q.name)}
    params = Parameters(problem=words[0], **values).validate("command line")
    return module, params, ns


def _log_particle(summary: dict[str, Any], outdir: Path) -> None:
    """The log lines of a free-particle reference."""
    logger.info(
        "omega* = %.8g (T0 %.6g, T1 %.6g), force (%.3g, %.3g)%s; results in %s",
        summary["omega"],
        *summary["torque_coefficients"],
        summary["force"]["x"],
        summary["force"]["y"],
        f", D/(2 Ca) = {summary['D_over_2Ca']:.6g}" if "D_over_2Ca" in summary else "",
        outdir / "summary.json",
    )
    if "orbit" in summary:
        o = summary["orbit"]
        logger.info("orbit period %.8g (Jeffery %s)", o["period"], o["jeffery_period"])


def _pinned_reference(
    module: Any,
    params: Any,
    setup: Any,
    sizes: tuple[float, float | None],
    outdir: Path,
    comm: MPI.Comm,
    timings: Timings,
) -> None:
    """The reference of pinned solids (:func:`fsi_dlm.reference.bodyfitted.solve`), written."""
    from fsi_dlm import problems

    h, h_solid = sizes
    result = solve(setup, h, comm, h_solid=h_solid, timings=timings)
    summary = write_results(
        outdir, result, comm, problem=module.NAME, parameters=problems.plain(module, params.values)
    )
    for s in summary["solids"]:
        logger.info(
            "solid %s: %d unknowns, force (%.6g, %.6g), max |u| = %.6e",
            s["name"],
            s["dofs"],
            s["force"]["x"],
            s["force"]["y"],
            s["max_displacement"],
        )
    logger.info("%.1f s; results in %s", result["timings"]["total_s"], outdir / "summary.json")
