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
(:meth:`ConformationMonitor.as_dict`). In the DLM/FD engine the stress lives in
the solids too (the fictitious fluid); given the nodes inside the solids
(:func:`inside_solids`) the monitor also keeps the least value outside them.
"""

import logging
import math
from typing import Any

from mpi4py import MPI

import numpy as np

from dolfinx import fem

__all__ = [
    "ConformationMonitor",
    "conformation_components",
    "inside_solids",
    "min_eigenvalues",
    "smallest_eigenvalue",
]

logger = logging.getLogger(__name__)

#: At most this many entries in the list of steps where ``c`` was not positive definite.
LIMIT = 20


def min_eigenvalues(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of the symmetric 2x2 matrices ``[[a, b], [b, d]]`` (vectorised)."""
    return 0.5 * (a + d) - np.hypot(0.5 * (a - d), b)


def conformation_components(
    xx: np.ndarray, xy: np.ndarray, yy: np.ndarray, lam: float, eta_p: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(c_xx, c_xy, c_yy)`` of ``c = I + (lambda / eta_p) tau`` (``c = I`` for ``eta_p = 0``)."""
    s = lam / eta_p if eta_p > 0.0 else 0.0
    return 1.0 + s * xx, s * xy, 1.0 + s * yy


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


def _least(e: np.ndarray, X: np.ndarray, comm: MPI.Comm) -> tuple[float, list[float] | None]:
    """The least of the values ``e`` at the points ``X`` over all processes, and where."""
    local = (math.inf, None)
    if e.size:
        k = int(np.argmin(e))
        local = (float(e[k]), [float(X[k, 0]), float(X[k, 1])])
    found = comm.allgather(local)
    value = min(v for v, _ in found)
    return value, next(x for v, x in found if v == value)


def _eigenvalues(tau: fem.Function, lam: float, eta_p: float) -> tuple[np.ndarray, np.ndarray]:
    """Least eigenvalue of ``c`` at the owned nodes (non-finite: ``-inf``), and the nodes."""
    xx, xy, yy, X = _components(tau)
    e = min_eigenvalues(*conformation_components(xx, xy, yy, lam, eta_p))
    return np.where(np.isfinite(e), e, -np.inf), X  # a non-finite stress is not SPD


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
    e, X = _eigenvalues(tau, lam, eta_p)
    return _least(e, X, tau.function_space.mesh.comm)


def inside_solids(tau: fem.Function, meshes) -> np.ndarray:
    """Which owned nodes of ``tau``'s space lie in a cell of one of the (undeformed) ``meshes``.

    Note:
        Collective: the nodes of all processes are tested against every process's cells.
    """
    from fsi_dlm.geometry.checks import _inside

    comm = tau.function_space.mesh.comm
    X = _components(tau)[3]
    counts = comm.allgather(X.shape[0])
    every = np.vstack(comm.allgather(X)) if sum(counts) else np.zeros((0, 2))
    found = np.zeros(every.shape[0], dtype=bool)
    for msh in meshes:
        found |= _inside(msh, every)
    start = sum(counts[: comm.rank])
    return found[start : start + X.shape[0]]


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

    def __init__(self, comm: MPI.Comm, label: str = "polymer", inside=None):
        self.comm, self.label = comm, label
        #: Boolean mask of the owned stress nodes inside a solid (the fictitious domain), or
        #: None: then :attr:`fluid` (the least eigenvalue outside the solids) is recorded too.
        self.inside = inside
        self.fluid: dict[str, Any] | None = None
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
        e, X = _eigenvalues(tau, lam, eta_p)
        value, at = _least(e, X, self.comm)
        inside_solid = None
        if self.inside is not None:
            out = ~self.inside
            v_f, at_f = _least(e[out], X[out], self.comm)
            last = {"min_eigenvalue": v_f, "at": at_f}
            if self.fluid is None or v_f < self.fluid["min_eigenvalue"]:
                self.fluid = {"min_eigenvalue": v_f, "at": at_f, "when": dict(when)}
            self.fluid["last"] = last
            inside_solid = bool(v_f > value)  # the least is in a solid's fictitious fluid
        self.last = (value, at)
        if self.min_eigenvalue is None or value < self.min_eigenvalue:
            self.min_eigenvalue, self.at, self.when = value, at, dict(when)
        if value <= 0.0:
            self.count += 1
            if dict(when) not in self._seen:
                self._seen.append(dict(when))
                if len(self.not_positive_definite) < LIMIT:
                    entry = {**when, "at": at, "min_eigenvalue": value}
                    if inside_solid is not None:
                        entry["inside_solid"] = inside_solid
                    self.not_positive_definite.append(entry)
                if self.comm.rank == 0:
                    step = ", ".join(f"{k} = {v:g}" for k, v in when.items()) or "now"
                    where = "nowhere" if at is None else f"(x, y) = ({at[0]:.6g}, {at[1]:.6g})"
                    if inside_solid:
                        where += " (inside a solid: the fictitious fluid)"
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
            **({} if self.inside is None else {"outside_solids": self.fluid}),
        }
