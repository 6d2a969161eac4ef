# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Positive-definiteness of the Oldroyd-B conformation tensor ``c = I + (lambda / eta_p) tau``.

The conformation of an Oldroyd-B fluid is symmetric positive definite in the
exact solution (it is the second moment of the dumbbells' end-to-end vector);
a discrete ``tau`` whose ``c`` has an eigenvalue ``<= 0`` somewhere has lost
that, the usual first sign of the high-Weissenberg-number breakdown (Fattal
and Kupferman, JNNFM 123, 2004). :func:`smallest_eigenvalue` evaluates the
smallest eigenvalue of ``c`` at every stress DOF (2x2 symmetric, closed
form: ``(a + d) / 2 - sqrt(((a - d) / 2)^2 + b^2)``), reduced over the
processes with the place ``(x, y)`` of the minimum; a
:class:`ConformationMonitor` keeps the least value of a run, logs a warning
(where, when and the value) the first time in each step that ``c`` is not
positive definite, and gives the record for ``summary.json``
(:meth:`ConformationMonitor.as_dict`).
"""

import logging
import math
from typing import Any

from mpi4py import MPI

import numpy as np

from dolfinx import fem

__all__ = ["ConformationMonitor", "min_eigenvalues", "smallest_eigenvalue"]

logger = logging.getLogger(__name__)

#: At most this many entries in the list of steps where ``c`` was not positive definite.
LIMIT = 20


def min_eigenvalues(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of the symmetric 2x2 matrices ``[[a, b], [b, d]]`` (vectorised)."""
    return 0.5 * (a + d) - np.hypot(0.5 * (a - d), b)


def _components(tau: fem.Function) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(xx, xy, yy, coordinates)`` of ``tau`` at the owned nodes of its (Lagrange) space."""
    V = tau.function_space
    bs = V.dofmap.index_map_bs
    n = V.dofmap.index_map.size_local
    t = tau.x.array.reshape(-1, bs)[:n]
    if bs == 3:  # symmetric element: xx, xy, yy
        xx, xy, yy = t[:, 0], t[:, 1], t[:, 2]
    elif bs == 4:  # full tensor: xx, xy, yx, yy (symmetrised)
        xx, xy, yy = t[:, 0], 0.5 * (t[:, 1] + t[:, 2]), t[:, 3]
    else:
        raise ValueError(f"tau: a 2x2 tensor field expected, block size {bs}")
    return xx, xy, yy, V.tabulate_dof_coordinates()[:n, :2]


def smallest_eigenvalue(
    tau: fem.Function, lam: float, eta_p: float
) -> tuple[float, list[float] | None]:
    """Least eigenvalue of ``c = I + (lam / eta_p) tau`` over the stress DOFs, and where.

    Args:
        tau: Polymer stress, a 2x2 tensor Lagrange function (symmetric or full).
        lam: Relaxation time (0: ``c = I``).
        eta_p: Polymer viscosity (0: ``c = I``).

    Returns:
        ``(value, [x, y])``: the least eigenvalue over all processes and the node
        where it is attained (the lowest rank's on a tie; ``None`` on an empty mesh).

    Note:
        Collective.
    """
    comm = tau.function_space.mesh.comm
    xx, xy, yy, X = _components(tau)
    s = lam / eta_p if eta_p > 0.0 else 0.0
    local = (math.inf, None)
    if xx.size:
        e = min_eigenvalues(1.0 + s * xx, s * xy, 1.0 + s * yy)
        e = np.where(np.isfinite(e), e, -np.inf)  # a non-finite stress is not positive definite
        k = int(np.argmin(e))
        local = (float(e[k]), [float(X[k, 0]), float(X[k, 1])])
    found = comm.allgather(local)
    value = min(v for v, _ in found)
    at = next(x for v, x in found if v == value)
    return value, at


class ConformationMonitor:
    """The least eigenvalue of the conformation over a run, and where it stopped being SPD.

    Args:
        comm: The communicator (warnings are logged on its rank 0).
        label: What is monitored, for the log line (e.g. ``"DLM/FD polymer"``).

    Attributes:
        min_eigenvalue: Least eigenvalue of every check so far (None before the first).
        at: Where it was attained.
        when: At which step (the ``when`` of that check).
        last: ``(value, at)`` of the last check.
        not_positive_definite: The first check of each step where the least
            eigenvalue was ``<= 0``: ``when`` keys, ``at``, ``min_eigenvalue`` (at
            most :data:`LIMIT` entries; ``count`` has them all).
        count: Number of checks that found ``c`` not positive definite.
    """

    def __init__(self, comm: MPI.Comm, label: str = "polymer"):
        self.comm, self.label = comm, label
        self.min_eigenvalue: float | None = None
        self.at: list[float] | None = None
        self.when: dict[str, Any] = {}
        self.last: tuple[float, list[float] | None] | None = None
        self.not_positive_definite: list[dict[str, Any]] = []
        self.count = 0
        self._seen: list[dict[str, Any]] = []

    def check(self, tau: fem.Function, lam: float, eta_p: float, when: dict[str, Any]) -> float:
        """Check ``tau`` (collective); warn and record where ``c`` is not positive definite.

        Args:
            tau: Polymer stress.
            lam: Relaxation time.
            eta_p: Polymer viscosity.
            when: The step of this check, e.g. ``{"pass": 3, "Wi": 0.5}``,
                ``{"t": 0.2}``, ``{"Wi": 1.1}`` (one entry per distinct ``when``).

        Returns:
            The least eigenvalue.
        """
        value, at = smallest_eigenvalue(tau, lam, eta_p)
        self.last = (value, at)
        if self.min_eigenvalue is None or value < self.min_eigenvalue:
            self.min_eigenvalue, self.at, self.when = value, at, dict(when)
        if value <= 0.0:
            self.count += 1
            if dict(when) not in self._seen:
                self._seen.append(dict(when))
                if len(self.not_positive_definite) < LIMIT:
                    entry = {**when, "at": at, "min_eigenvalue": value}
                    self.not_positive_definite.append(entry)
                if self.comm.rank == 0:
                    step = ", ".join(f"{k} = {v:g}" for k, v in when.items()) or "now"
                    where = "nowhere" if at is None else f"(x, y) = ({at[0]:.6g}, {at[1]:.6g})"
                    logger.warning(
                        "%s: the conformation c = I + (lambda / eta_p) tau is not positive "
                        "definite at %s, %s: smallest eigenvalue %.6g",
                        self.label,
                        where,
                        step,
                        value,
                    )
        return value

    def as_dict(self) -> dict[str, Any]:
        """The record for ``summary.json``."""
        return {
            "min_eigenvalue": self.min_eigenvalue,
            "at": self.at,
            "when": self.when,
            "last": None
            if self.last is None
            else {"min_eigenvalue": self.last[0], "at": self.last[1]},
            "not_positive_definite": list(self.not_positive_definite),
            "not_positive_definite_checks": self.count,
        }
