# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The figures of ``study suspension`` (:mod:`fsi_dlm.studies.suspension`), drawn on rank 0.

:func:`draw` returns the PNG of each part in the record
(``suspension_<part>.png``), from the record of
:func:`fsi_dlm.studies.suspension_analysis.analyse` and, for ``multi`` and
``frame``, the runs' summaries.
"""

import math

import numpy as np

from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.studies.runner import Case

__all__ = ["draw"]


def _png(fig) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _dilute_figure(record: dict) -> bytes:
    """``dilute``: ``eta_eff / eta - 1`` against ``phi``, the fit and the 2D dilute limit."""
    import matplotlib.pyplot as plt

    d = record["dilute"]
    phi = np.array([r["phi"] for r in d["rows"]])
    y = np.array([r["eta_eff"] - 1.0 for r in d["rows"]])
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(phi, y, "o", label=f"one stiff disk per frame, F({d['fluid']})")
    x = np.linspace(0, phi.max() * 1.1, 50)
    s = d["fit"]["slope_through_origin"]
    ax.plot(x, s * x, "-", label=f"fit through 0: slope {s:.3f}")
    ax.plot(x, 2 * x, "k--", label="2D dilute limit: 2 phi")
    ax.set_xlabel("area fraction phi (meshed disk)")
    ax.set_ylabel("eta_eff / eta - 1")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _ca_figure(record: dict) -> bytes:
    """``ca``: ``eta_eff`` against Ca, beside the dilute theory."""
    import matplotlib.pyplot as plt

    rows = record["ca"]["rows"]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx([r["Ca"] for r in rows], [r["eta_eff"] for r in rows], "o-", label="DLM/FD")
    ax.semilogx(
        [r["Ca"] for r in rows],
        [r["eta_eff_dilute_theory"] for r in rows],
        "k--",
        label="dilute theory (one disk, unbounded)",
    )
    ax.legend(fontsize=8)
    ax.set_xlabel("Ca = eta gamma / mu")
    ax.set_ylabel("eta_eff / eta")
    ax.set_title(f"elastic disk, phi = {rows[0]['phi']:.3f}, F({record['ca']['fluid']})")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _multi_figure(record: dict, cases: list[Case], summaries: dict[str, dict]) -> bytes:
    """``multi``: ``eta_eff(t)`` and three snapshots of the disks (equivalent ellipses)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    m = record["multi"]
    c = next(c for c in cases if c.group == "multi")
    s = summaries[c.id]
    p = Parameters.from_dict(c.values, source=c.id)
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), gridspec_kw={"width_ratios": [2, 1, 1, 1]})
    axes[0].plot(m["t"], m["eta_eff"])
    axes[0].set_xlabel("gamma t")
    axes[0].set_ylabel("eta_eff / eta")
    axes[0].set_title(f"{m['N']} disks, phi = {m['phi']:g}, F({m['fluid']})")
    axes[0].grid(alpha=0.3)
    t = np.array(s["particles"][0]["t"])
    L, H = p.frame
    for ax, frac in zip(axes[1:], (0.0, 0.5, 1.0), strict=True):
        k = round(frac * (len(t) - 1))
        shift = p.shift + p.shear_rate * H * t[k]
        for r in s["particles"]:
            x, y = r["centroid"][k]
            n = round(y / H)
            x, y = x - n * shift, y - n * H
            x = (x + L / 2) % L - L / 2
            # the ellipse of the same area and second moments: L / B = (1 + D) / (1 - D)
            req, D = math.sqrt(r["area"][k] / math.pi), r["D"][k]
            a, b = req * math.sqrt((1 + D) / (1 - D)), req * math.sqrt((1 - D) / (1 + D))
            for dx in (-L, 0.0, L):
                for dy, sx in ((-H, -shift), (0.0, 0.0), (H, shift)):
                    ax.add_patch(
                        Ellipse(
                            (x + dx + sx, y + dy),
                            2 * a,
                            2 * b,
                            angle=math.degrees(r["theta"][k]),
                            fc="tab:blue",
                            ec="k",
                            lw=0.5,
                        )
                    )
        ax.set_xlim(-L / 2, L / 2)
        ax.set_ylim(-H / 2, H / 2)
        ax.set_aspect("equal")
        ax.set_title(f"gamma t = {t[k]:.2f}")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return _png(fig)


def _frame_figure(record: dict, summaries: dict[str, dict]) -> bytes:
    """``frame``: ``eta_eff(t)`` of every frame and seed; the means against 1 / N."""
    import matplotlib.pyplot as plt

    f = record["frame"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
    sides = sorted({r["L"] for r in f["rows"]})
    colours = dict(zip(sides, plt.cm.viridis(np.linspace(0, 0.85, len(sides))), strict=True))
    for r in f["rows"]:
        b = summaries[r["id"]]["bulk"]
        label = f"L = {r['L']:g} (N = {r['N']})" if r["seed"] == 0 else None
        ax.plot(b["t"], b["eta_eff"], color=colours[r["L"]], lw=0.8, label=label)
    ax.axvline(f["mean_from_t"], color="k", lw=0.5, ls=":")
    ax.set_xlabel("gamma t")
    ax.set_ylabel("eta_eff / eta")
    ax.set_title(f"phi = {f['phi']:g}, every seed and frame (the same disks and cells)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for r in f["rows"]:
        if r["eta_eff_mean"] is not None:
            bx.plot(1.0 / r["N"], r["eta_eff_mean"], "o", color=colours[r["L"]], ms=4, alpha=0.6)
    g = [m for m in f["frames"] if m["eta_eff_mean"] is not None]
    bx.errorbar(
        [1.0 / m["N"] for m in g],
        [m["eta_eff_mean"] for m in g],
        yerr=[m["eta_eff_sem"] or 0.0 for m in g],
        fmt="ks-",
        capsize=3,
        label="mean over seeds (standard error)",
    )
    bx.set_xlabel("1 / N (N disks in the L x L frame)")
    bx.set_ylabel(f"mean eta_eff / eta, gamma t >= {f['mean_from_t']:g}")
    bx.set_xlim(left=0)
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _mesh_figure(record: dict) -> bytes:
    """``mesh``: ``eta_eff`` against the disk radius in fluid cells."""
    import matplotlib.pyplot as plt

    rows = record["mesh"]["rows"]
    k = [r["cells_per_radius"] for r in rows]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax.plot(k, [r["eta_eff"] for r in rows], "o-")
    ax.set_ylabel(f"eta_eff / eta at gamma t = {rows[0]['t']:g}")
    bx.plot(k, [r["eta_eff_minus_1_per_phi"] for r in rows], "s-")
    bx.set_ylabel("(eta_eff / eta - 1) / phi (meshed)")
    for a in (ax, bx):
        a.set_xlabel("disk radius in fluid cells")
        a.grid(alpha=0.3)
    ax.set_title(f"{record['mesh']['N']} disks, seed 0: the same configuration")
    fig.tight_layout()
    return _png(fig)


def draw(record: dict, cases: list[Case], summaries: dict[str, dict]) -> dict[str, bytes]:
    """The figures ``suspension_*.png`` of the parts in the record."""
    import matplotlib

    matplotlib.use("Agg")
    out = {}
    if "dilute" in record:
        out["suspension_dilute.png"] = _dilute_figure(record)
    if "ca" in record:
        out["suspension_ca.png"] = _ca_figure(record)
    if "multi" in record:
        out["suspension_multi.png"] = _multi_figure(record, cases, summaries)
    if "frame" in record:
        out["suspension_frame.png"] = _frame_figure(record, summaries)
    if "mesh" in record:
        out["suspension_mesh.png"] = _mesh_figure(record)
    return out
