# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Small, atomic file writes of run records (JSON, TOML) on rank 0.

A file is written under a temporary name in the same folder and renamed
over the final name (``os.replace`` is atomic on POSIX), so a run killed at
any moment never leaves a half-written file under the final name.
"""

import csv
import io
import json
import logging
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mpi4py import MPI

__all__ = [
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "cannot_create",
    "csv_bytes",
    "idle_barrier",
    "on_root",
    "read_json",
    "to_toml",
]

logger = logging.getLogger(__name__)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp creates 0600; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str, comm: MPI.Comm = MPI.COMM_WORLD) -> None:
    """Write ``text`` atomically on rank 0 of ``comm``; every rank waits for it.

    Note:
        Collective.
    """
    if comm.rank == 0:
        atomic_write_bytes(path, text.encode())
    comm.Barrier()


def atomic_write_json(path: str | Path, data: Any, comm: MPI.Comm = MPI.COMM_WORLD) -> None:
    """Write ``data`` as indented JSON atomically on rank 0 (collective)."""
    atomic_write_text(path, json.dumps(data, indent=1) + "\n", comm)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(d: dict[str, Any], header: str = "") -> str:
    """A dictionary of scalars (and tables of scalars) as TOML text.

    ``tomllib`` reads TOML but does not write it; this writes the two levels
    a configuration has: top-level keys, then one ``[table]`` per dictionary value.
    """
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    lines += [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, table in d.items():
        if isinstance(table, dict):
            lines += ["", f"[{k}]"] + [f"{n} = {_toml_value(v)}" for n, v in table.items()]
    return "\n".join(lines) + "\n"


def csv_bytes(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> bytes:
    """A table of dictionaries as CSV: one row each, the given columns in order.

    Floats are written with 6 significant digits, ``None`` as an empty cell.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(
            [
                f"{v:.6g}" if isinstance(v, float) else "" if v is None else v
                for v in (r.get(k) for k in columns)
            ]
        )
    return buf.getvalue().encode()


def read_json(path: str | Path, comm: MPI.Comm = MPI.COMM_WORLD) -> Any:
    """``path`` read as JSON on rank 0 and broadcast (``None`` if missing or unreadable).

    Note:
        Collective.
    """
    data = None
    if comm.rank == 0:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError):
            data = None
    return comm.bcast(data, root=0)


def idle_barrier(comm: MPI.Comm, poll: float = 0.01) -> None:
    """A barrier that sleeps while it waits (MPI's busy wait would slow rank 0's drawing)."""
    req = comm.Ibarrier()
    while not req.Test():
        time.sleep(poll)


def on_root(comm: MPI.Comm, work, what: str) -> None:
    """Run ``work()`` on rank 0; raise its error on every rank (so that none waits forever).

    Note:
        Collective.
    """
    error = None
    if comm.rank == 0:
        try:
            work()
        except Exception as e:
            logger.exception(what)
            error = f"{type(e).__name__}: {e}"
    idle_barrier(comm)
    error = comm.bcast(error, root=0)
    if error is not None:
        raise RuntimeError(f"{what}: {error}")


def cannot_create(folder: str | Path) -> str | None:
    """Why the folder ``folder`` cannot be created (or written), or None; creates nothing.

    The nearest existing parent is tried with a temporary folder, which is
    removed at once.
    """
    folder = Path(folder)
    parent = next((q for q in [folder, *folder.absolute().parents] if q.exists()), None)
    if folder.exists() and not folder.is_dir():
        return "exists and is not a folder"
    if parent is None or not parent.is_dir():
        return f"{parent} is not a folder"
    try:
        tempfile.TemporaryDirectory(dir=parent).cleanup()
    except OSError as e:
        return f"{e.strerror or e} in {parent}"
    return None
