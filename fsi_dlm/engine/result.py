# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""What a solve returns (:class:`Result`) and how it fails (:class:`SolverError`)."""

from dataclasses import dataclass, field

__all__ = ["Result", "SolverError"]


class SolverError(RuntimeError):
    """A numerical failure, described in words (``reason``) with what to change."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclass
class Result:
    """Outcome of :meth:`DLMSolver.run`."""

    converged: bool
    steps: int
    tc: list[float] = field(default_factory=list)
    reason: str = ""
