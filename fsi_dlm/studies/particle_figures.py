# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The figures of ``study particle`` (:mod:`fsi_dlm.studies.particle`), drawn on rank 0.

:func:`draw_all` reads the runs' ``summary.json`` (particle histories) and, for the
snapshot, the written fields (``fluid.h5``: the velocity at the vertices of the
structured fluid mesh; ``series_solid.h5``: the solid displacement every few steps),
and returns the PNGs by name:

- ``particle_disk.png``: the stiff disk's rotation rate in time at each mesh against
  the body-fitted torque-free rate, and the error against the cell size;
- ``particle_ellipse.png``: the ellipse's angle in time and its rate against its angle,
  with the body-fitted orbit (``omega*(phi)`` integrated in time) and Jeffery's;
- ``particle_dt.png``: the angle at a fixed time against dt;
- ``particle_dt_soft.png``: a soft disk's D in time for each dt, and D at a fixed early
  time against dt (differences, error against the extrapolated value, first order);
- ``particle_soft.png``: ``D / Ca`` and the angle of the soft disks in time, and their
  late-time values against Ca;
- ``particle_snapshot.png``: the most deformed soft disk, streamlines, and a material
  line (the initial horizontal diameter moved with the displacement) at several times;
- ``particle_elongation.png``: ``D / (2 Ca_e)`` in time and against the box size.
"""

import io
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["body_fitted_angle", "draw_all", "jeffery_angle"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def _hist(outdir: Path, case) -> dict[str, np.ndarray]:
    import json

    from fsi_dlm.studies.particle_analysis import history

    return history(json.loads((outdir / "cases" / case.id / "summary.json").read_text()))


def jeffery_angle(t: np.ndarray, phi0: float, r: float, gamma: float = 1.0) -> np.ndarray:
    """Jeffery's (1922) angle of a rigid ellipse of aspect ``r`` in unbounded shear.

    ``tan phi = tan(psi) / r``, ``psi = psi0 - gamma r t / (r^2 + 1)``, unwrapped.
    """
    psi = math.atan2(r * math.sin(phi0), math.cos(phi0)) - gamma * r * t / (r * r + 1)
    return np.unwrap(np.arctan2(np.sin(psi), r * np.cos(psi)) - phi0, period=math.pi) + phi0


def body_fitted_angle(
    t: np.ndarray, phi0: float, phi_k: list[float], omega_k: list[float]
) -> np.ndarray:
    """The angle in time of the body-fitted orbit: ``dphi / dt = omega*(phi)``.

    ``1 / |omega*|`` at the equispaced angles ``phi_k`` (period ``pi``) is interpolated by
    its trigonometric series, integrated from ``phi0`` downwards, and the time inverted.
    """
    f = 1.0 / np.abs(np.asarray(omega_k))
    n = f.size
    c = np.fft.rfft(f) / n
    m = np.arange(c.size)
    w = np.where((m == 0) | ((n % 2 == 0) & (m == n // 2)), 1.0, 2.0)
    phi = np.linspace(phi0, phi0 - 2 * math.pi * (1 + t.max() / 10), 4000)
    g = (w * c * np.exp(2j * np.outer(phi - phi_k[0], m))).real.sum(axis=1)
    tau = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * -np.diff(phi))])
    return np.interp(t, tau, phi)


def _disk(rec: dict, cases: list, outdir: Path) -> bytes:
    plt = _plt()
    d = rec["disk"]
    ext = d.get("dt_extrapolation")
    fig, axes = plt.subplots(1, 3 if ext else 2, figsize=(15 if ext else 10, 4))
    a, b = axes[0], axes[-1]
    for c in [c for c in cases if c.group == "disk"]:
        h = _hist(outdir, c)
        a.plot(h["t"][1:], h["omega"][1:], lw=1, label=f"F({c.info['fluid']}), dt = 0.02")
    a.axhline(d["reference_omega"], color="k", lw=1.5, label="body-fitted torque-free")
    a.axhline(-0.5, color="k", ls=":", label="unbounded, -gamma/2")
    a.axvspan(*d["window"], color="0.9", zorder=0, label="averaging window")
    a.set(xlabel="t (1/gamma)", ylabel="omega", title="(a) stiff disk, Ca = 1e-3, box 2x1")
    a.legend(fontsize=8)
    hs = np.array([r["h"] for r in d["rows"]])
    es = np.abs([r["rel_error"] for r in d["rows"]])
    b.loglog(hs, es, "o-", label="dt = 0.02, mean over the window")
    if ext:
        m = ext["meshes"]
        ok = [r for r in m if r["rel_error_extrapolated"] is not None]
        b.loglog(
            [r["h"] for r in ok],
            np.abs([r["rel_error_extrapolated"] for r in ok]),
            "s-",
            label="extrapolated to dt = 0",
        )
        mid = axes[1]
        for k, r in enumerate(m):
            dts = [p["dt"] for p in r["by_dt"]]
            mid.plot(
                dts, [p["omega"] for p in r["by_dt"]], "o-", color=f"C{k}", label=f"F({r['fluid']})"
            )
            if r["omega_extrapolated"] is not None:
                mid.plot(
                    [0, dts[-1]],
                    [r["omega_extrapolated"], r["by_dt"][-1]["omega"]],
                    ":",
                    color=f"C{k}",
                )
                mid.plot([0], [r["omega_extrapolated"]], "s", color=f"C{k}")
        mid.axhline(d["reference_omega"], color="k", lw=1.5, label="body-fitted")
        w0, w1 = ext["window"]
        mid.set(
            xlabel="dt", ylabel=f"mean omega over {w0:.3g} < t <= {w1:.3g}", xlim=(-0.001, None)
        )
        mid.set_title("(b) against dt; squares: Richardson with the observed order", fontsize=10)
        mid.legend(fontsize=8)
    b.set(xlabel="fluid cell size h", ylabel="|relative error|")
    b.set_title(f"({'c' if ext else 'b'}) error of the mean omega", fontsize=10)
    b.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _ellipse(rec: dict, cases: list, outdir: Path) -> bytes:
    plt = _plt()
    e = rec["ellipse"]
    turn = next(c for c in cases if c.group == "ellipse")
    h = _hist(outdir, turn)
    r = turn.values["aspect"]
    orb = e["orbit"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    t = h["t"]
    a.plot(t, np.degrees(h["theta"]), lw=2, label=f"DLM/FD F({turn.values['fluid']})")
    bf = body_fitted_angle(t, e["theta0"], orb["phi"], orb["omega"])
    a.plot(t, np.degrees(bf), "k--", label="body-fitted orbit (box)")
    a.plot(t, np.degrees(jeffery_angle(t, e["theta0"], r)), "k:", label="Jeffery (unbounded)")
    a.set(xlabel="t (1/gamma)", ylabel="theta (degrees, unwrapped)")
    a.set_title(f"(a) stiff ellipse, aspect {r:g}: major axis angle", fontsize=10)
    a.legend(fontsize=8)
    mid = np.remainder(0.5 * (h["theta"][1:] + h["theta"][:-1]), math.pi)
    order = np.argsort(mid)
    b.plot(np.degrees(mid[order]), h["omega"][1:][order], lw=1.5, label="DLM/FD")
    b.plot(np.degrees(orb["phi"]), orb["omega"], "ks", ms=4, label="body-fitted omega*(phi)")
    p = np.linspace(0, math.pi, 200)
    jeff = -(r * r * np.sin(p) ** 2 + np.cos(p) ** 2) / (r * r + 1)
    b.plot(np.degrees(p), jeff, "k:", label="Jeffery")
    b.set(xlabel="phi (degrees, modulo 180)", ylabel="omega", title="(b) rate against angle")
    b.legend(fontsize=8)
    return _png(fig)


def _dt(rec: dict) -> bytes:
    plt = _plt()
    d = rec["dt"]
    rows = d["rows"]
    fig, a = plt.subplots(figsize=(5.5, 4))
    dts = np.array([r["dt"] for r in rows[:-1]])
    diff = np.abs([r["minus_smallest"] for r in rows[:-1]])
    a.loglog(dts, diff, "o-", label=f"|theta(dt) - theta(dt = {rows[-1]['dt']:g})|")
    a.loglog(dts, diff[0] * dts / dts[0], "k--", lw=1, label="first order")
    a.loglog(dts, diff[0] * (dts / dts[0]) ** 2, "k:", lw=1, label="second order")
    a.set(xlabel="dt", ylabel="difference (rad)")
    a.set_title(
        f"stiff ellipse, F({d['fluid']}): angle at t = {d['time']:g}\n"
        f"(it has turned by {d['turned_at_time']:.3f} rad)",
        fontsize=10,
    )
    a.legend(fontsize=8)
    return _png(fig)


def _dt_soft(rec: dict, cases: list, outdir: Path) -> bytes:
    plt = _plt()
    d = rec["dt_soft"]
    rows, T, ca = d["rows"], d["time"], d["Ca"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for c in sorted((c for c in cases if c.group == "dt-soft"), key=lambda c: -c.info["dt"]):
        h = _hist(outdir, c)
        a.plot(h["t"], h["D"] / ca, ".-", ms=3, lw=1, label=f"dt = {c.info['dt']:g}")
    if d["D"]["extrapolated"] is not None:
        a.plot([T], [d["D"]["extrapolated"] / ca], "k*", ms=9, label="extrapolated to dt = 0")
    a.axvline(T, color="0.7", lw=0.8)
    a.set(xlabel="t", ylabel="D / Ca")
    a.set_title(f"soft disk, Ca = {ca:g}, F({d['fluid']}): the transient", fontsize=10)
    a.legend(fontsize=8)
    dts = np.array([r["dt"] for r in rows])
    diff = np.abs([r["D_difference"] for r in rows[1:]])
    b.loglog(dts[1:], diff, "o-", label="|D(2 dt) - D(dt)| (at dt)")
    if d["D"]["extrapolated"] is not None:
        err = np.abs([r["D_error"] for r in rows])
        b.loglog(dts, err, "s-", label="|D(dt) - D extrapolated|")
    b.loglog(dts, diff[0] * dts / dts[1], "k--", lw=1, label="first order")
    b.loglog(dts, diff[0] * (dts / dts[1]) ** 2, "k:", lw=1, label="second order")
    orders = ", ".join(f"{p:.2f}" for p in d["D"]["orders"])
    from matplotlib.ticker import NullFormatter

    b.xaxis.set_minor_formatter(NullFormatter())
    b.set_xticks(dts, [f"{x:g}" for x in dts])
    b.set(xlabel="dt", ylabel=f"difference in D at t = {T:g}")
    b.set_title(f"observed orders of D(t = {T:g}): {orders}", fontsize=10)
    b.legend(fontsize=8)
    return _png(fig)


def _soft(rec: dict, cases: list, outdir: Path) -> bytes:
    plt = _plt()
    fig, ((a, b), (c, d)) = plt.subplots(2, 2, figsize=(11, 8))
    for case in [c for c in cases if c.group == "soft"]:
        h = _hist(outdir, case)
        ca = case.info["Ca"]
        label = f"Ca = {ca:g}, box {case.info['box']}"
        a.plot(h["t"], h["D"] / ca, lw=1, label=label)
        ok = h["D"] > 0.2 * ca  # the angle of a (nearly) round disk means nothing
        deg = np.degrees(np.remainder(h["theta"] + 0.5 * math.pi, math.pi) - 0.5 * math.pi)
        b.plot(h["t"][ok], deg[ok], lw=1, label=label)
    a.axhline(1, color="k", ls=":", label="small deformation: D = Ca")
    a.set(xlabel="t (1/gamma)", ylabel="D / Ca", title="(a) Taylor deformation in time")
    b.axhline(45, color="k", ls=":", label="small deformation: 45")
    b.set(xlabel="t (1/gamma)", ylabel="theta (degrees)", title="(b) angle of the long axis")
    for ax in (a, b):
        ax.legend(fontsize=7)
    for box, mark in (("2x1", "o-"), ("4x2", "s")):
        rows = [r for r in rec["soft"]["rows"] if r["box"] == box]
        if not rows:
            continue
        ca = np.array([r["Ca"] for r in rows])
        for ax, key in ((c, "D_over_Ca"), (d, "theta_deg")):
            mean = np.array([r[key] for r in rows])
            lo, hi = mean - [r[f"{key}_min"] for r in rows], [r[f"{key}_max"] for r in rows] - mean
            ax.errorbar(ca, mean, yerr=[lo, hi], fmt=mark, capsize=3, label=f"box {box}")
    c.axhline(1, color="k", ls=":", label="small deformation")
    d.axhline(45, color="k", ls=":", label="small deformation")
    window = "mean over the second half of each run (bars: least and largest)"
    c.set(xlabel="Ca", ylabel="D / Ca", xscale="log", title=f"(c) D / Ca: {window}")
    d.set(xlabel="Ca", ylabel="theta (degrees)", xscale="log", title="(d) theta: the same")
    c.title.set_fontsize(9)
    cas = sorted({r["Ca"] for r in rec["soft"]["rows"]})
    for ax in (c, d):
        ax.set_xticks(cas, [f"{x:g}" for x in cas])
        ax.minorticks_off()
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _grid_velocity(path: Path, window: tuple[float, float, float, float]):
    """The vertex velocity of a structured fluid mesh as arrays on its grid, cut to ``window``."""
    from fsi_dlm.io.readback import read_h5_fields

    f = read_h5_fields(path, ["velocity"])
    x, y = f["geometry"][:, 0], f["geometry"][:, 1]
    xs, ys = np.unique(np.round(x, 10)), np.unique(np.round(y, 10))
    i, j = np.searchsorted(xs, np.round(x, 10)), np.searchsorted(ys, np.round(y, 10))
    u = np.full((ys.size, xs.size, 2), np.nan)
    u[j, i] = f["velocity"]
    x0, x1, y0, y1 = window
    ci, cj = (xs >= x0) & (xs <= x1), (ys >= y0) & (ys <= y1)
    return xs[ci], ys[cj], u[np.ix_(cj, ci)]


def _series(path: Path) -> tuple[np.ndarray, np.ndarray, list[tuple[float, np.ndarray]]]:
    """Geometry, topology and ``(t, displacement)`` of every time of a solid series file."""
    import h5py

    with h5py.File(path, "r") as f:
        (grid,) = f["Mesh"].keys()
        X, cells = f[f"Mesh/{grid}/geometry"][:, :2], f[f"Mesh/{grid}/topology"][:]
        g = f["Function/displacement"]
        times = sorted((float(k.replace("_", ".", 1)), k) for k in g.keys())
        return X, cells, [(t, g[k][:, :2]) for t, k in times]


def _snapshot(rec: dict, cases: list, outdir: Path) -> bytes | None:
    import matplotlib.tri as mtri

    from fsi_dlm.io.picture import _outline

    plt = _plt()
    case = next((c for c in cases if c.group == "soft" and c.save_every), None)
    if case is None:
        return None
    folder = outdir / "cases" / case.id
    X, cells, series = _series(folder / "series_solid.h5")
    R = case.values["radius"]
    xs, ys, u = _grid_velocity(folder / "fluid.h5", (-3 * R, 3 * R, -2 * R, 2 * R))
    fig, ax = plt.subplots(figsize=(8, 5.6))
    speed = np.hypot(u[..., 0], u[..., 1])
    ax.streamplot(
        xs,
        ys,
        u[..., 0],
        u[..., 1],
        density=1.6,
        color=speed,
        cmap="Greys",
        linewidth=0.7,
        arrowsize=0.7,
    )
    tri = mtri.Triangulation(
        X[:, 0], X[:, 1], np.vstack([cells[:, [0, 1, 2]], cells[:, [0, 2, 3]]])
    )
    s = np.linspace(-0.97, 0.97, 81) * R
    t_end = case.values["t_end"]
    picks = [p for p in series if p[0] >= 0.25 * t_end - 1e-9]
    picks = [picks[k] for k in np.unique(np.linspace(0, len(picks) - 1, 4).round().astype(int))]
    loop = _outline(cells)
    colors = plt.cm.viridis(np.linspace(0, 0.85, len(picks)))
    for (t, disp), col in zip(picks, colors, strict=True):
        moved = X + disp
        ring = moved[np.append(loop, loop[0])]
        ax.plot(ring[:, 0], ring[:, 1], color=col, lw=1.2)
        ux = mtri.LinearTriInterpolator(tri, disp[:, 0])(s, 0 * s)
        uy = mtri.LinearTriInterpolator(tri, disp[:, 1])(s, 0 * s)
        ax.plot(s + ux, uy, color=col, lw=2.5, label=f"t = {t:.3g}")
    last = X + series[-1][1]
    ax.fill(*last[np.append(loop, loop[0])].T, color="C1", alpha=0.15, zorder=0)
    ca = 1.0 / (case.values["E"] / 3.0)
    ax.set_title(
        f"soft disk, Ca = {ca:g}, F({case.values['fluid']}): outline (steady) and the initial\n"
        "horizontal diameter moved with the material (turning), streamlines at the end",
        fontsize=10,
    )
    ax.set(xlabel="x", ylabel="y", aspect="equal", xlim=(xs[0], xs[-1]), ylim=(ys[0], ys[-1]))
    ax.legend(fontsize=8, loc="upper left", title="outline and material line")
    return _png(fig)


def _elongation(rec: dict, cases: list, outdir: Path) -> bytes:
    plt = _plt()
    rows = rec["elongation"]["rows"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    two_ca = {r["box"]: 2 * r["Ca_e"] for r in rows}
    for c in [c for c in cases if c.group == "elongation"]:
        h = _hist(outdir, c)
        label = f"box {c.info['box']}, F({c.values['fluid']})"
        a.plot(h["t"], h["D"] / two_ca[c.info["box"]], label=label)
    a.axhline(1, color="k", ls=":", label="unbounded small deformation")
    a.set(xlabel="t (1/rate)", ylabel="D / (2 Ca_e)", title="(a) disk in planar elongation")
    a.legend(fontsize=8)
    b.plot([r["box"] for r in rows], [r["D_over_2Ca"] for r in rows], "o-", label="DLM/FD")
    refs = rec["elongation"]["references"]
    b.plot(
        [r["box"] for r in refs],
        [r["D_over_2Ca"] for r in refs],
        "ks--",
        ms=5,
        label="body-fitted (linearised)",
    )
    b.axhline(1, color="k", ls=":")
    b.set(xlabel="box size L (disk radius 0.2)", ylabel="D / (2 Ca_e)")
    b.set_title("(b) steady D against the box")
    b.set_xscale("log", base=2)
    b.minorticks_off()
    b.set_xticks([r["box"] for r in refs], [str(r["box"]) for r in refs])
    b.legend(fontsize=8)
    return _png(fig)


def draw_all(record: dict[str, Any], cases: list, outdir: Path) -> dict[str, bytes]:
    """Every figure whose part is in ``record``, by file name (serial, rank 0)."""
    out: dict[str, bytes | None] = {}
    if "disk" in record:
        out["particle_disk.png"] = _disk(record, cases, outdir)
    if "ellipse" in record:
        out["particle_ellipse.png"] = _ellipse(record, cases, outdir)
    if "dt" in record and len(record["dt"]["rows"]) > 2:
        out["particle_dt.png"] = _dt(record)
    if "dt_soft" in record and len(record["dt_soft"]["rows"]) > 2:
        out["particle_dt_soft.png"] = _dt_soft(record, cases, outdir)
    if "soft" in record:
        out["particle_soft.png"] = _soft(record, cases, outdir)
        out["particle_snapshot.png"] = _snapshot(record, cases, outdir)
    if "elongation" in record:
        out["particle_elongation.png"] = _elongation(record, cases, outdir)
    return {k: v for k, v in out.items() if v is not None}
