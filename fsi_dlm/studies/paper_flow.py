# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The shear-rate jump and the leakage near the bar (the ``flow`` study, Fig. 9).

The jump is measured on the converged state: :func:`flow_samples` rebuilds the
case from its checkpoint and solves it once more to recover the Q2 velocity,
whose gradient (exact in discontinuous Q2) is sampled along lines a quarter
fluid cell outside the bar's sides and top. The signal minus its moving
average over one period of the collocation pattern is the jump
(:func:`shear_jump`); its RMS and range are reported relative to the mean
shear rate on the line.
"""

import io
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

import ufl
from dolfinx import fem, geometry
from fsi_dlm.io import checkpoint
from fsi_dlm.io.files import atomic_write_bytes
from fsi_dlm.problems.channel_bar import bar_box
from fsi_dlm.problems.parameters import Parameters

__all__ = ["flow_samples", "shear_jump"]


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


def _gamma_of(g: np.ndarray) -> np.ndarray:
    """Shear rate ``sqrt(2 D:D)`` from velocity gradients, one flattened 2x2 per row."""
    g = g.reshape(-1, 2, 2)
    D = 0.5 * (g + g.transpose(0, 2, 1))
    return np.sqrt(2 * np.einsum("nij,nij->n", D, D))


def _sample_lines(
    params: Parameters,
    profile: dict[str, list[float]],
    per_period: int,
    grad: fem.Function,
    v: fem.Function,
    comm: MPI.Comm,
) -> tuple[dict[str, dict], list[np.ndarray]]:
    """The shear rate on each line of :func:`_lines`, and ``|v|`` on the bar boundary beside it.

    Returns:
        ``(lines, boundary)`` on rank 0: per line its samples and :func:`shear_jump`
        measures, and the ``|v|`` of each line at offset 0; empty elsewhere.

    Note:
        Collective.
    """
    out: dict[str, dict] = {}
    boundary = []
    for line, d in _lines(params, profile, per_period).items():
        g = _eval_points(grad, d["points"], comm)
        # the same positions on the bar boundary itself (offset 0)
        on = d["points"].copy()
        hf = (params.length / params.fluid[0], params.height / params.fluid[1])
        if line == "top":
            on[:, 1] -= hf[1] / 4
        else:
            on[:, 0] += hf[0] / 4 if line == "left" else -hf[0] / 4
        v_on = _eval_points(v, on, comm)
        if comm.rank == 0:
            gamma = _gamma_of(g)
            boundary.append(np.linalg.norm(v_on, axis=1))
            out[line] = {
                "along": d["along"],
                "period": d["period"],
                "collocation_spacing": d["spacing"],
                "offset": "h_f / 4 outside the deformed bar",
                "s": d["s"].tolist(),
                "gamma": gamma.tolist(),
                "v_boundary": np.linalg.norm(v_on, axis=1).tolist(),
                **shear_jump(d["s"], gamma, d["period"]),
            }
    return out, boundary


def _centre_line(
    params: Parameters, profile: dict[str, list[float]], v: fem.Function, comm: MPI.Comm
) -> tuple[np.ndarray, np.ndarray | None]:
    """Heights and fluid velocity on the vertical line through the bar's centre (midpoints).

    The line follows the bar's displacement up to its top. The velocity is
    gathered on rank 0 (None elsewhere).

    Note:
        Collective.
    """
    (x0, _), (x1, y1) = bar_box(params)
    m = 8 * params.fluid[1]
    ys = (np.arange(m) + 0.5) * params.height / m
    y_prof, ux_prof = np.asarray(profile["y"]), np.asarray(profile["ux"])
    xs = 0.5 * (x0 + x1) + np.where(ys <= y1, np.interp(ys, y_prof, ux_prof), 0.0)
    return ys, _eval_points(v, np.column_stack([xs, ys, 0 * ys]), comm)


def _leak(
    params: Parameters,
    profile: dict[str, list[float]],
    boundary: list[np.ndarray],
    ys: np.ndarray,
    v: np.ndarray,
) -> dict[str, float]:
    """What the multipliers let through: ``|v|`` on the bar boundary, flux through the bar.

    Args:
        params: The case's parameters.
        profile: Left-side profile (``uy`` at the top moves the bar's top).
        boundary: ``|v|`` on the bar boundary, per line (:func:`_sample_lines`).
        ys: Heights of the centre line's samples (:func:`_centre_line`), midpoint rule.
        v: Fluid velocity at those samples.
    """
    (_, _), (_, y1) = bar_box(params)
    inside = ys <= y1 + profile["uy"][-1]
    b = np.concatenate(boundary)
    return {
        "boundary_rms": float(np.sqrt(np.mean(b**2))),
        "boundary_max": float(b.max()),
        "flux_fraction": float(v[inside, 0].sum() / v[:, 0].sum()),
        "channel_flux": float(v[:, 0].sum() * params.height / ys.size),
    }


def _zoom_grid(
    params: Parameters,
    zoom_per_cell: int,
    grad: fem.Function,
    v: fem.Function,
    comm: MPI.Comm,
) -> dict[str, np.ndarray] | None:
    """Shear rate and velocity on a grid around the bar, points off the fluid cell edges.

    Returns:
        ``x``, ``y`` (the grid's lines), ``gamma``, ``vx``, ``vy`` (on the grid)
        on rank 0; None elsewhere.

    Note:
        Collective.
    """
    (x0, _), (x1, y1) = bar_box(params)
    hfx, hfy = params.length / params.fluid[0], params.height / params.fluid[1]
    margin = 0.1 * params.height
    zx, zy = (x0 - margin, x1 + margin), (0.0, y1 + margin)
    dx, dy = hfx / zoom_per_cell, hfy / zoom_per_cell
    gx = zx[0] + (np.arange(round((zx[1] - zx[0]) / dx)) + 0.5) * dx
    gy = zy[0] + (np.arange(round((zy[1] - zy[0]) / dy)) + 0.5) * dy
    X, Y = np.meshgrid(gx, gy)
    pts = np.column_stack([X.ravel(), Y.ravel(), 0 * X.ravel()])
    gz = _eval_points(grad, pts, comm)
    vz = _eval_points(v, pts, comm)
    if comm.rank != 0:
        return None
    return {
        "x": gx,
        "y": gy,
        "gamma": _gamma_of(gz).reshape(X.shape),
        "vx": vz[:, 0].reshape(X.shape),
        "vy": vz[:, 1].reshape(X.shape),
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
    lines, boundary = _sample_lines(params, profile, per_period, grad, solver.v, comm)
    ys, v = _centre_line(params, profile, solver.v, comm)
    zoom = _zoom_grid(params, zoom_per_cell, grad, solver.v, comm)
    out: dict[str, Any] = {"lines": lines, "leak": {}}
    if comm.rank == 0:
        out["leak"] = _leak(params, profile, boundary, ys, v)
        buf = io.BytesIO()
        np.savez(buf, **zoom)
        atomic_write_bytes(folder / "flow_zoom.npz", buf.getvalue())
    del grad, G
    solver.close()
    return comm.bcast(out, root=0)
