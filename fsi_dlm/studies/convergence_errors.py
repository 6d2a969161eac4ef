# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The errors of a DLM/FD profile against the body-fitted one, and their observed rates.

Errors of ``|u|`` along the bar's left side, for each mesh pair (``r`` is the
body-fitted ``|u|`` interpolated linearly, ``np.interp``, at the DLM node
heights ``y_i``; the body-fitted grid is the finer one), by
:func:`profile_errors`:

- ``top_left``: signed relative error ``(|u| - r) / r`` at the top-left
  corner ``(x_c - w/2, h_b)``;
- ``max``: the largest ``|(|u| - r)| / r`` over the nodes where
  ``r >= 5 %`` of the body-fitted top-left value (:data:`SIGNIFICANT`):
  near the pinned base ``|u|`` vanishes and a relative error means nothing;
- ``l2``: ``sqrt(int (|u| - r)^2 dy / int r^2 dy)`` over the whole side,
  the trapezoid rule on the DLM nodes.

Observed rates (:func:`convergence_rates`): the least-squares slope of
``log |error|`` against ``log h_f`` (``h_f`` the fluid cell size) over all
pairs and over the finer half of them, and the pairwise rates
``log(e_{k-1} / e_k) / log(h_{k-1} / h_k)``.
"""

import math
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["METRICS", "SIGNIFICANT", "convergence_rates", "pair_rates", "profile_errors"]

#: The maximum relative error is taken where the reference ``|u|`` is at
#: least this fraction of its top-left value.
SIGNIFICANT = 0.05

#: Errors reported for each pair (keys of :func:`profile_errors`), with labels.
METRICS: dict[str, str] = {
    "top_left": "top-left",
    "max": f"max (r >= {SIGNIFICANT:.0%} of top)",
    "l2": "relative L2",
}


def profile_errors(
    side: dict[str, list[float]],
    reference: dict[str, list[float]],
    significant: float = SIGNIFICANT,
) -> dict[str, float]:
    """Errors of a DLM left-side profile of ``|u|`` against the body-fitted one.

    Args:
        side: DLM profile with lists ``y`` and ``du`` (sorted by ``y``).
        reference: Body-fitted profile with lists ``y`` and ``du``.
        significant: The maximum is taken over the nodes where the
            reference is at least this fraction of its top value.

    Returns:
        ``top_left`` (signed relative error at the top node), ``max``
        (largest absolute relative error over the significant nodes),
        ``max_y`` (where), ``l2`` (relative L2 error, trapezoid rule on the
        DLM nodes), ``points`` (significant nodes), ``top_left_du`` and
        ``reference_top_left_du``.
    """
    y = np.asarray(side["y"], dtype=float)
    du = np.asarray(side["du"], dtype=float)
    ry = np.asarray(reference["y"], dtype=float)
    rdu = np.asarray(reference["du"], dtype=float)
    if y.size < 2 or ry.size < 2:
        raise ValueError("a profile needs at least two nodes")
    r = np.interp(y, ry, rdu)
    top = float(rdu[-1])
    keep = r >= significant * top
    rel = np.abs(du[keep] - r[keep]) / r[keep]
    k = int(np.argmax(rel)) if rel.size else 0
    l2 = math.sqrt(np.trapezoid((du - r) ** 2, y) / np.trapezoid(r**2, y))
    return {
        "top_left": float((du[-1] - r[-1]) / r[-1]),
        "max": float(rel[k]) if rel.size else 0.0,
        "max_y": float(y[keep][k]) if rel.size else float("nan"),
        "l2": float(l2),
        "points": int(np.count_nonzero(keep)),
        "top_left_du": float(du[-1]),
        "reference_top_left_du": float(r[-1]),
    }


def convergence_rates(h: npt.ArrayLike, error: npt.ArrayLike) -> dict[str, Any]:
    """Observed rates of ``|error|`` against the mesh size ``h``.

    Args:
        h: Mesh sizes, decreasing.
        error: Errors (their absolute values are used).

    Returns:
        ``fit`` (least-squares slope of ``log |e|`` against ``log h`` over all
        points), ``fit_fine`` (the same over the finer half, at least three
        points; ``None`` with fewer than four points), ``pairwise`` (one rate
        per consecutive pair, ``None`` where an error is zero) and
        ``monotone`` (every refinement reduced ``|e|``).
    """
    h = np.asarray(h, dtype=float)
    e = np.abs(np.asarray(error, dtype=float))

    def slope(hh: npt.NDArray, ee: npt.NDArray) -> float | None:
        ok = ee > 0
        if np.count_nonzero(ok) < 2:
            return None
        return float(np.polyfit(np.log(hh[ok]), np.log(ee[ok]), 1)[0])

    pairwise: list[float | None] = []
    for k in range(1, h.size):
        if e[k] > 0 and e[k - 1] > 0 and h[k] != h[k - 1]:
            pairwise.append(float(math.log(e[k - 1] / e[k]) / math.log(h[k - 1] / h[k])))
        else:
            pairwise.append(None)
    n_fine = max(3, (h.size + 1) // 2)
    return {
        "fit": slope(h, e),
        "fit_fine": slope(h[-n_fine:], e[-n_fine:]) if h.size >= 4 else None,
        "fine_points": int(min(n_fine, h.size)),
        "pairwise": pairwise,
        "monotone": bool(np.all(np.diff(e) < 0)),
    }


def pair_rates(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Rates per metric over the converged pairs; pairwise rates also go into the rows."""
    ok = [r for r in rows if "l2_error" in r]
    out: dict[str, Any] = {}
    for key in METRICS:
        col = "top_left_error" if key == "top_left" else f"{key}_error"
        if len(ok) < 2:
            out[key] = None
            continue
        rate = convergence_rates([r["h_f"] for r in ok], [r[col] for r in ok])
        out[key] = rate
        for r, pw in zip(ok, [None, *rate["pairwise"]], strict=True):
            r[f"rate_{key}"] = pw
    return out
