# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm study viscoelastic``: the Oldroyd-B fluid against Wi (first version).

Two groups of cases (``--parts``), each a :func:`fsi_dlm.simulation.case.run_case` folder
``DIR/cases/<id>/`` (steady passes, no fields; read back when its
``summary.json`` holds the same parameters):

``cylinder``  the confined cylinder (blockage 0.5, beta = 0.59): the drag factor K
              against Wi, body-fitted (one ``reference --problem confined-cylinder``
              run, whose continuation gives K at every step of 0.1; folder
              ``DIR/references/cylinder``) and DLM/FD (``run --problem
              confined-cylinder``, the fixed cylinder, sets D_V and B_V) on the
              problem's default meshes;
``bar``       the paper's bar (``channel-bar``, default meshes) in an Oldroyd-B
              channel flow (beta = 0.59, ``Wi = lambda U / H`` with U the empty
              channel's mean velocity): top-left displacement ``|u|`` and the force
              on the bar against Wi for the four sets;
``particle``  a soft disk (``shear-particle``, radius 0.1, neo-Hookean, Ca = 0.1,
              box 2x1, beta = 0.59) in Oldroyd-B simple shear, physical time: its
              steady deformation D / Ca and angle theta against ``Wi = lambda gamma``,
              and the Newtonian run at the same mesh (which Wi = 0 must equal).

A case the staggered coupling does not converge (it diverges beyond some Wi) is a
result: its reason is recorded, its values are left out of the tables. ``--quick``
runs tiny versions (coarse meshes, Wi 0 and 0.2) in well under a minute, for a test.
Writes ``DIR/viscoelastic.json`` (every number) and, into ``--figures`` (default
``DIR``), ``viscoelastic_cylinder.csv``, ``viscoelastic_bar.csv`` and the figures
``viscoelastic_cylinder.png``, ``viscoelastic_bar.png`` (and with ``particle``
``viscoelastic_particle.csv``, ``viscoelastic_particle.png``).
"""

import argparse
import dataclasses
import json
import logging
import math
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

from fsi_dlm.errors import ConfigError
from fsi_dlm.io.files import atomic_write_bytes, csv_bytes, read_json
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.simulation.case import run_case
from fsi_dlm.studies.particle_analysis import history, soft_steady
from fsi_dlm.studies.runner import as_json, body_fitted_reference, run_study_command

__all__ = ["PARTS", "SIZES", "Case", "main", "plan", "run_viscoelastic_study"]

logger = logging.getLogger(__name__)

#: The groups of cases (``--parts``).
PARTS = ("cylinder", "bar", "particle")
SETS4 = ("D_V", "D_SV", "B_V", "B_SV")
#: Capillary number of the soft particle (``E = 3 / Ca`` with ``eta = gamma = 1``).
PARTICLE_CA = 0.1

#: Sizes of the study (``--quick``: tiny cases for a test).
SIZES: dict[bool, dict[str, Any]] = {
    False: {
        "cylinder_wi": (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
        "cylinder_sets": ("D_V", "B_V"),
        "cylinder": {},  # the problem's defaults: 320x32 on [-20R, 20R] x [-2R, 2R]
        "reference": [],  # its default mesh, h = 0.04 R
        "bar_wi": (0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
        "bar": {},  # the paper's F(50x50) / S(5x25)
        "particle_wi": (0.0, 0.1, 0.2, 0.4),
        "particle": {"fluid": "64x32", "t_end": 6.0},
    },
    True: {
        "cylinder_wi": (0.0, 0.2),
        "cylinder_sets": ("D_V", "B_V"),
        "cylinder": {"fluid": "64x32", "inlet_length": 4.0, "outlet_length": 4.0},
        "reference": ["--h", "0.2", "--inlet-length", "4", "--outlet-length", "4"],
        "bar_wi": (0.0, 0.2),
        "bar": {"fluid": "10x10", "solid": "2x10"},
        "particle_wi": (0.0, 0.2),
        "particle": {"fluid": "32x16", "t_end": 0.1},
    },
}


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of the study: ``values`` are its parameters (engine and problem)."""

    id: str
    part: str
    values: dict[str, Any]


def _wi_id(wi: float) -> str:
    return f"wi{wi:g}".replace(".", "p")


def plan(quick: bool = False, parts: list[str] | None = None) -> tuple[list[Case], list[str]]:
    """The cases and the reference's arguments (empty without ``cylinder``).

    Raises:
        ConfigError: On an unknown part.
    """
    parts = list(PARTS) if parts is None else parts
    bad = [p for p in parts if p not in PARTS]
    if bad or not parts:
        raise ConfigError(f"parts = {','.join(parts)!r}: each must be one of {', '.join(PARTS)}")
    z = SIZES[quick]
    cases: list[Case] = []
    ref: list[str] = []
    if "cylinder" in parts:
        for st in z["cylinder_sets"]:
            for wi in z["cylinder_wi"]:
                values = {"problem": "confined-cylinder", "set": st, "steady": True, "wi": wi}
                cases.append(
                    Case(f"cylinder-{st}-{_wi_id(wi)}", "cylinder", values | z["cylinder"])
                )
        ref = ["--problem", "confined-cylinder", "--wi", f"{max(z['cylinder_wi']):g}"]
        ref += z["reference"]
    if "bar" in parts:
        for st in SETS4:
            for wi in z["bar_wi"]:
                values = {"problem": "channel-bar", "set": st, "steady": True, "wi": wi}
                values |= {"fluid_model": "oldroyd-b", "beta": 0.59} | z["bar"]
                cases.append(Case(f"bar-{st}-{_wi_id(wi)}", "bar", values))
    if "particle" in parts:
        base = {"problem": "shear-particle", "E": 3.0 / PARTICLE_CA} | z["particle"]
        cases.append(Case("particle-newtonian", "particle", base | {"fluid_model": "newtonian"}))
        for wi in z["particle_wi"]:
            values = base | {"fluid_model": "oldroyd-b", "wi": wi, "beta": 0.59}
            cases.append(Case(f"particle-{_wi_id(wi)}", "particle", values))
    return cases, ref


# -- running ----------------------------------------------------------------------------
def _run_or_load(case: Case, folder: Path, comm: MPI.Comm) -> dict[str, Any]:
    """The case's summary: read back when it holds these parameters, else run."""
    params = Parameters.from_dict(case.values, source=f"viscoelastic study case {case.id}")
    summary = read_json(folder / "summary.json", comm)
    if summary is not None and summary.get("parameters") == as_json(params.to_dict()):
        return summary
    return run_case(params, folder, comm, checkpoint_every=0, write_fields=False)


def _row(case: Case, s: dict[str, Any]) -> dict[str, Any]:
    """What the tables need from a case's summary."""
    row = {"id": case.id, "set": case.values.get("set"), "Wi": case.values.get("wi", 0.0)}
    row["converged"] = bool(s["converged"])
    row["reason"] = None if s["converged"] else s.get("reason")
    row["passes"] = s.get("steps")
    ok = row["converged"]
    if case.part == "particle":
        return row | _particle_row(case, s)
    if case.part == "cylinder":
        row["K"] = s["drag_K"] if ok else None
    else:
        top = s["top_left"]
        row["top_left_u"] = math.hypot(top["ux"], top["uy"]) if ok else None
        row["Fx"], row["Fy"] = s["force_on_bar"] if ok else (None, None)
    return row


def _particle_row(case: Case, s: dict[str, Any]) -> dict[str, Any]:
    """The soft particle's D / Ca and angle: histories, and the means over the second half."""
    h, steady = soft_steady(history(s), PARTICLE_CA, float(case.values["t_end"]))
    lam = s["parameters"].get("wi", 0.0) / s["parameters"].get("shear_rate", 1.0)
    return {
        "model": case.values["fluid_model"],
        "Ca": PARTICLE_CA,
        "fluid": case.values["fluid"],
        "relaxation_time": lam,
        **steady,
        "history": {k: [float(x) for x in h[k]] for k in ("t", "DCa", "deg")},
    }


def _particle_changes(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each run's D / Ca and theta minus the Newtonian run's, step by step, over its window.

    The mesh makes D oscillate in time by a few per cent at F(64x32) (the solid's nodes
    passing over the fluid cells), the same in every run; the difference to the Newtonian
    run at the same times is the polymer's effect without it (``dD_over_Ca``,
    ``dtheta_deg``: mean, least and largest over the second half).
    """
    newt = next((r for r in rows if r["model"] == "newtonian" and r["converged"]), None)
    for r in rows:
        if newt is None or not r["converged"] or r["history"]["t"] != newt["history"]["t"]:
            continue
        t = np.asarray(r["history"]["t"])
        sel = (t > r["window"][0] + 1e-9) & (t <= r["window"][1] + 1e-9)
        for key, name in (("DCa", "dD_over_Ca"), ("deg", "dtheta_deg")):
            d = (np.asarray(r["history"][key]) - np.asarray(newt["history"][key]))[sel]
            r |= {
                name: float(d.mean()),
                f"{name}_min": float(d.min()),
                f"{name}_max": float(d.max()),
            }
    return rows


def run_viscoelastic_study(
    outdir: Path,
    comm: MPI.Comm = MPI.COMM_WORLD,
    *,
    quick: bool = False,
    parts: list[str] | None = None,
    figures_dir: Path | None = None,
    draw: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run (or read back) every case, write the record, tables and figures.

    Returns:
        The record (also ``outdir/viscoelastic.json``).

    Note:
        Collective.
    """
    outdir, figures = Path(outdir), Path(figures_dir) if figures_dir else Path(outdir)
    cases, ref_args = plan(quick, parts)
    rows = []
    for case in cases:
        logger.info("case %s", case.id)
        rows.append(_row(case, _run_or_load(case, outdir / "cases" / case.id, comm)))
    record: dict[str, Any] = {"quick": quick, "mpi_size": comm.size, "cases": rows}
    if ref_args:
        ref = body_fitted_reference(
            "cylinder", ref_args, outdir / "references" / "cylinder", comm, quiet
        )
        K_ref = {round(c["Wi"], 12): c["K"] for c in ref["continuation"]}
        record["reference"] = {"args": ref_args, "K": [[w, k] for w, k in K_ref.items()]}
        record["cylinder"] = [
            r | {"K_ref": K_ref.get(round(r["Wi"], 12))}
            for r in rows
            if r["id"].startswith("cylinder-")
        ]
        for r in record["cylinder"]:
            ok = r["K"] is not None and r["K_ref"] is not None
            r["error"] = r["K"] / r["K_ref"] - 1 if ok else None
    record["bar"] = [r for r in rows if r["id"].startswith("bar-")]
    record["particle"] = _particle_changes([r for r in rows if r["id"].startswith("particle-")])
    record["not_converged"] = [r["id"] for r in rows if not r["converged"]]
    if comm.rank == 0:
        outdir.mkdir(parents=True, exist_ok=True)
        figures.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(outdir / "viscoelastic.json", json.dumps(record, indent=1).encode())
        if "cylinder" in record:
            cols = ["set", "Wi", "K", "K_ref", "error", "passes", "converged"]
            atomic_write_bytes(
                figures / "viscoelastic_cylinder.csv", csv_bytes(record["cylinder"], cols)
            )
        if record["bar"]:
            cols = ["set", "Wi", "top_left_u", "Fx", "Fy", "passes", "converged"]
            atomic_write_bytes(figures / "viscoelastic_bar.csv", csv_bytes(record["bar"], cols))
        if record["particle"]:
            cols = ["model", "Wi", "relaxation_time", "Ca", "fluid", "D_over_Ca"]
            cols += ["D_over_Ca_min", "D_over_Ca_max", "D_over_Ca_last", "theta_deg"]
            cols += ["theta_deg_min", "theta_deg_max", "theta_deg_last", "omega"]
            cols += ["dD_over_Ca", "dD_over_Ca_min", "dD_over_Ca_max", "dtheta_deg"]
            cols += ["dtheta_deg_min", "dtheta_deg_max", "converged"]
            atomic_write_bytes(
                figures / "viscoelastic_particle.csv", csv_bytes(record["particle"], cols)
            )
        if draw:
            _figures(record, figures)
    comm.Barrier()
    return record


# -- figures ----------------------------------------------------------------------------
def _figures(record: dict[str, Any], folder: Path) -> None:
    """``viscoelastic_cylinder.png`` and ``viscoelastic_bar.png`` (rank 0, matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    marks = {"D_V": "o", "D_SV": "s", "B_V": "^", "B_SV": "v"}
    if "cylinder" in record:
        fig, (top, bot) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
        ref = record["reference"]["K"]
        top.plot(*zip(*ref, strict=True), "k-", label="body-fitted (DEVSS-G/SUPG, Newton)")
        for st in sorted({r["set"] for r in record["cylinder"]}):
            pts = [r for r in record["cylinder"] if r["set"] == st and r["K"] is not None]
            wi = [r["Wi"] for r in pts]
            top.plot(wi, [r["K"] for r in pts], marks[st], mfc="none", label=f"DLM/FD {st}")
            bot.plot(wi, [100 * r["error"] for r in pts], marks[st] + "-", mfc="none", label=st)
        bot.axhline(0.0, color="k", lw=0.8)
        for y in (-3, 3):
            bot.axhline(y, color="grey", ls=":", lw=0.8)
        top.set_ylabel("K = F_x / (eta U)")
        bot.set_ylabel("DLM/FD vs body-fitted (%)")
        bot.set_xlabel("Wi = lambda U / R")
        top.set_title("Confined cylinder (blockage 0.5, beta 0.59), Oldroyd-B")
        for ax in (top, bot):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(folder / "viscoelastic_cylinder.png", dpi=110)
        plt.close(fig)
    if record["bar"]:
        fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
        for st in SETS4:
            pts = [r for r in record["bar"] if r["set"] == st and r["converged"]]
            wi = [r["Wi"] for r in pts]
            left.plot(wi, [r["top_left_u"] for r in pts], marks[st] + "-", mfc="none", label=st)
            right.plot(wi, [r["Fx"] for r in pts], marks[st] + "-", mfc="none", label=st)
        left.set_ylabel("top-left |u|")
        right.set_ylabel("force on the bar, x")
        for ax in (left, right):
            ax.set_xlabel("Wi = lambda U / H")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle("The paper's bar in an Oldroyd-B channel flow (beta 0.59), steady")
        fig.tight_layout()
        fig.savefig(folder / "viscoelastic_bar.png", dpi=110)
        plt.close(fig)
    if record["particle"]:
        _particle_figure(record["particle"], folder, plt)


def _particle_figure(rows: list[dict[str, Any]], folder: Path, plt) -> None:
    """``viscoelastic_particle.png``: D / Ca and theta in time, and their steady values."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4))
    (dt_ax, dw_ax), (tt_ax, tw_ax) = axes
    for r in rows:
        if not r["converged"]:
            continue
        newtonian = r["model"] == "newtonian"
        label = "Newtonian" if newtonian else f"Wi = {r['Wi']:g}"
        style = {"color": "k", "ls": ":"} if newtonian else {}
        h = r["history"]
        dt_ax.plot(h["t"], h["DCa"], label=label, **style)
        tt_ax.plot(h["t"][1:], h["deg"][1:], label=label, **style)  # t = 0: a disk, no axis
    pts = [r for r in rows if r["converged"] and r["model"] != "newtonian"]
    wi = [r["Wi"] for r in pts]
    for ax, key in ((dw_ax, "D_over_Ca"), (tw_ax, "theta_deg")):
        lo = [r[key] - r[key + "_min"] for r in pts]
        hi = [r[key + "_max"] - r[key] for r in pts]
        ax.errorbar(wi, [r[key] for r in pts], yerr=[lo, hi], fmt="o-", mfc="none", capsize=3)
        for r in rows:
            if r["model"] == "newtonian" and r["converged"]:
                ax.axhline(r[key], color="k", ls=":", lw=0.8, label="Newtonian")
        ax.set_xlabel("Wi = lambda gamma")
        ax.legend(fontsize=8)
    dt_ax.set_ylabel("D / Ca")
    tt_ax.set_ylabel("theta (degrees)")
    tt_ax.set_xlabel("t gamma")
    dw_ax.set_ylabel("steady D / Ca")
    tw_ax.set_ylabel("steady theta (degrees)")
    dt_ax.legend(fontsize=8)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"Soft disk in Oldroyd-B shear (Ca = {rows[0]['Ca']:g}, beta 0.59, F({rows[0]['fluid']}));"
        " steady: mean over the second half, bars min..max",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(folder / "viscoelastic_particle.png", dpi=110)
    plt.close(fig)


# -- command line ----------------------------------------------------------------------
def main(args: argparse.Namespace) -> int:
    """Entry point of ``python -m fsi_dlm study viscoelastic``.

    Returns:
        0 when the study ran (a case that did not converge is recorded as a result),
        128 + signal number when interrupted (rerun the same command to continue).
    """
    record = run_study_command(
        args,
        "viscoelastic",
        PARTS,
        run_viscoelastic_study,
        draw=not args.no_figures,
        quiet=args.quiet,
    )
    if isinstance(record, int):
        return record
    if record["not_converged"]:
        logger.warning("not converged (recorded): %s", ", ".join(record["not_converged"]))
    return 0
