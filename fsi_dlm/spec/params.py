# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The parameters of a problem: ``Param``, its ``KINDS``, and ``check_value``.

Each :class:`Param` of a problem's ``PARAMETERS`` becomes an option ``--name``
of ``python -m fsi_dlm run --problem ...`` and a key of the ``[problem]`` table
of the TOML configuration (:mod:`fsi_dlm.problems.loader`);
:func:`check_value` turns what the user gave (a string on the command line, a
TOML value) into the parameter's kind or raises
:class:`fsi_dlm.errors.ConfigError` naming the parameter and the value.
"""

import dataclasses
import math
from pathlib import Path
from typing import Any

from fsi_dlm.errors import ConfigError
from fsi_dlm.geometry.meshes import parse_mesh

__all__ = ["KINDS", "Param", "check_value"]


#: Kinds of :class:`Param` and what each accepts.
KINDS = {
    "float": "a number",
    "positive": "a positive number",
    "int": "an integer",
    "count": "a positive integer",
    "mesh": "two positive integers as NXxNY",
    "size": "two positive numbers as LxH",
    "bool": "true or false",
    "str": "a string",
    "path": "a file path",
    "choice": "one of the listed values",
}


@dataclasses.dataclass(frozen=True)
class Param:
    """A parameter of a problem.

    Attributes:
        name: Python name (``bar_width``); the option is ``--bar-width``.
        default: Default value (``None``: unset, allowed for ``path`` only).
        help: One line for ``--help``.
        kind: One of :data:`KINDS` (``positive`` by default).
        choices: Allowed values of a ``choice``.
    """

    name: str
    default: Any
    help: str
    kind: str = "positive"
    choices: tuple[str, ...] = ()

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Param {self.name!r}: unknown kind {self.kind!r}")

    @property
    def option(self) -> str:
        """The command-line option, ``--bar-width`` for ``bar_width``."""
        return "--" + self.name.replace("_", "-")


def check_value(param: Param, value: Any) -> Any:
    """``value`` converted to the parameter's kind.

    Raises:
        ConfigError: Naming the parameter and the value if it does not fit.
    """
    kind, name = param.kind, param.name
    what = "a number" if kind in ("float", "positive") else KINDS[kind]
    bad = ConfigError(f"{name} = {value!r}: must be {what}")
    if kind == "mesh":
        return parse_mesh(value, name)
    if kind == "size":
        parts = list(value) if isinstance(value, (list, tuple)) else str(value).lower().split("x")
        try:
            size = tuple(float(v) for v in parts)
        except ValueError:
            raise bad from None
        if len(size) != 2 or not all(math.isfinite(v) and v > 0 for v in size):
            raise bad
        return size
    if kind in ("float", "positive"):
        if isinstance(value, bool):
            raise bad
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise bad from None
        if not math.isfinite(x) or (kind == "positive" and x <= 0):
            raise ConfigError(
                f"{name} = {x!r}: must be finite" + (" and positive" if kind == "positive" else "")
            )
        return x
    if kind in ("int", "count"):
        if isinstance(value, bool):
            raise bad
        if isinstance(value, str) and value.strip().lstrip("-").isdigit():
            value = int(value)
        if not isinstance(value, int) or (kind == "count" and value < 1):
            raise bad
        return int(value)
    if kind == "bool":
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        if not isinstance(value, bool):
            raise bad
        return value
    if kind == "choice":
        if value not in param.choices:
            raise ConfigError(f"{name} = {value!r}: must be one of {', '.join(param.choices)}")
        return value
    if kind == "path":
        if value is None or value == "":
            return None
        return Path(str(value))
    return str(value)
