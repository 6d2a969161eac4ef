# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The figures of the paper's studies (Figs. 2-9), drawn on rank 0 from a study's record.

Profile figures (:func:`profile_figure`, Figs. 2-8): four panels (a) B_V,
(b) D_V, (c) D_SV, (d) B_SV as in the paper, one curve per config, with the
body-fitted reference; a case refused as too dense is named in the legend.
The ``flow`` study's (Fig. 9): the shear rate and streamlines with the
deformed bar (:func:`flow_figure`), a zoom near the bar
(:func:`flow_zoom_figure`) and the shear-rate jump along the sampling lines
(:func:`shear_lines_figure`). Each returns a small PNG's bytes.
"""

import io
import math
from pathlib import Path

import numpy as np

from fsi_dlm.spec.problem import SETS
from fsi_dlm.studies.paper_record import TOO_DENSE, reference_profile

__all__ = ["flow_figure", "flow_zoom_figure", "profile_figure", "shear_lines_figure"]

#: Panel letters of the paper's figures, by set (Table 1 order).
LETTERS = dict(zip(SETS, "abcd", strict=True))

QUANTITY_LABELS = {
    "du": r"$|u| = \sqrt{u_x^2 + u_y^2}$",
    "eps11": r"$\varepsilon_{11}$",
    "eps22": r"$\varepsilon_{22}$",
}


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


#: Line styles and markers of the configs (by group).
_STYLES = ["-", "--", "-.", ":"]
_MARKERS = "osD^vP*X"


def _case_curve(ax, r: dict, quantity: str, colour, scale: float, study: str) -> None:
    """One case's profile in its set's panel; a refused case gets a legend entry only."""
    g = r["group"]
    if r["status"] == TOO_DENSE:
        ax.plot(
            [],
            [],
            ls="none",
            marker="x",
            color=colour,
            label=f"{r['label']}: not solved ({r['dependent_constraints']} dependent)",
        )
        return
    p = r["profile"]
    if not p["y"]:
        return
    label = r["label"]
    if study == "dt":
        label += f", {r['steps']} steps"
    if quantity == "du" and r["err_top_pct"] is not None:
        label += f" ({r['err_top_pct']:+.1f} % at top)"
    if r["status"] != "converged":
        label += f" [{r['status']}]"
    ax.plot(
        p["y"],
        np.asarray(p[quantity]) * scale,
        ls=_STYLES[g % len(_STYLES)],
        marker=_MARKERS[g % len(_MARKERS)],
        ms=3.5,
        lw=1.2,
        color=colour,
        label=label,
    )


def _too_dense_note(fig) -> None:
    """The footnote explaining the cases refused as too dense."""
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


def profile_figure(record: dict, quantity: str, paper_fig: str) -> bytes:
    """Four panels (a-d, one per set): ``quantity`` along the left side, one curve per case."""
    import matplotlib.pyplot as plt

    sets = record["sets"]
    groups = sorted({r["group"] for r in record["cases"]})
    cmap = plt.get_cmap("viridis")
    colours = {g: cmap(0.9 * i / max(1, len(groups) - 1)) for i, g in enumerate(groups)}
    fig, axes = _panels(sets)
    dp = record["cases"][0]["dp"]
    ref = reference_profile(dp)
    scale = {"du": 1.0, "eps11": 1.0, "eps22": 1.0}[quantity]
    for ax, s in zip(axes, sets, strict=True):
        for r in (r for r in record["cases"] if r["set"] == s):
            _case_curve(ax, r, quantity, colours[r["group"]], scale, record["study"])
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
    dense = any(r["status"] == TOO_DENSE for r in record["cases"])
    if dense:
        _too_dense_note(fig)
    mode = "steady mode" if record["steady"] else "pseudo-time"
    fig.suptitle(
        f"{paper_fig} of the paper: {record['title']} ({mode}); E = 1e5, nu = 0.5",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.04 if dense else 0, 1, 1))
    return _png(fig)


def _bar_exaggeration(umax: float, width: float) -> float:
    """A power of ten making the largest displacement about 5 % of the bar width."""
    return 10 ** round(math.log10(0.05 * width / umax)) if umax > 0 else 1.0


def _flow_panel(ax, fl: dict, so: dict, levels: np.ndarray, exag: float):
    """One set's panel of Fig. 9: shear rate, streamlines, the deformed and undeformed bar.

    Returns:
        The shear rate's filled contours (for the colour bar).
    """
    from matplotlib.path import Path as MplPath
    from matplotlib.tri import LinearTriInterpolator, Triangulation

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
    return cs


def flow_figure(record: dict, outdir: Path) -> bytes:
    """Fig. 9 from the written files: shear rate, streamlines and the deformed bar, per set."""
    from matplotlib.path import Path as MplPath

    from fsi_dlm.io.readback import read_h5_fields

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
        cs = _flow_panel(ax, *data[s], levels, exag)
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


def flow_zoom_figure(record: dict, outdir: Path) -> bytes:
    """Near the bar: the exact shear rate of the Q2 velocity, streamlines through the bar."""
    import matplotlib.colors as mcolors

    from fsi_dlm.io.readback import read_h5_fields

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


def shear_lines_figure(record: dict) -> bytes:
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
