# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Wall-clock time per phase, reported in ``summary.json``.

Each phase is also a ``dolfinx.common.Timer`` (``~FSI: <phase>``), so
``dolfinx.common.list_timings`` shows it beside dolfinx's own timers.
"""

import contextlib
import time
from collections.abc import Iterator

from dolfinx import common

__all__ = ["Timings"]


class Timings:
    """Accumulated seconds per named phase (rank-local wall time)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.counts: dict[str, int] = {}
        self._start = time.perf_counter()

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Time the enclosed block under ``name``."""
        t0 = time.perf_counter()
        with common.Timer(f"~FSI: {name}"):
            try:
                yield
            finally:
                self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
                self.counts[name] = self.counts.get(name, 0) + 1

    def as_dict(self) -> dict[str, float]:
        """Seconds per phase plus ``total_s`` since construction."""
        d = {k: round(v, 6) for k, v in self.seconds.items()}
        d["total_s"] = round(time.perf_counter() - self._start, 6)
        return d
