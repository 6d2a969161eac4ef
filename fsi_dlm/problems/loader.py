# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Loading a problem by name or from a file, and the ``problems`` command (the built-in ones).

A problem module defines ``NAME``, ``DESCRIPTION``, ``PARAMETERS`` and
``build(p, comm)`` (see :mod:`fsi_dlm.spec.problem`). The built-in ones are
listed in :data:`BUILTIN`; any other ``.py`` file is loaded from its path.
Loading adds the fluid model's parameters (``fluid_model``, ``wi``, ``beta``:
:func:`fsi_dlm.physics.polymer.with_fluid_model`) to a module's ``PARAMETERS`` that
does not declare them.
"""

import importlib
import importlib.util
import sys
import traceback
from pathlib import Path
from types import ModuleType
from typing import Any

from fsi_dlm.errors import ConfigError
from fsi_dlm.spec.params import Param, check_value

__all__ = ["BUILTIN", "add_arguments", "describe", "load", "main", "plain", "resolve"]

#: Built-in problem name -> module.
BUILTIN: dict[str, str] = {
    "channel-bar": "fsi_dlm.problems.channel_bar",
    "shear-particle": "fsi_dlm.problems.shear_particle",
    "elongation-particle": "fsi_dlm.problems.elongation_particle",
    "confined-cylinder": "fsi_dlm.problems.confined_cylinder",
    "periodic-channel": "fsi_dlm.problems.periodic_channel",
    "shear-frame": "fsi_dlm.problems.shear_frame",
}

_loaded: dict[str, ModuleType] = {}

#: What a problem module must define, and what each is.
REQUIRED = {
    "NAME": "its name (a string)",
    "DESCRIPTION": "one line (a string)",
    "PARAMETERS": "a list of fsi_dlm.problems.Param",
    "build": "a function build(p, comm) -> fsi_dlm.problems.Setup",
}


def _from_file(path: Path) -> ModuleType:
    if not path.is_file():
        raise ConfigError(f"problem = {str(path)!r}: no such file")
    name = f"fsi_dlm_user_problem_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"problem = {str(path)!r}: cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as e:
        raise ConfigError(
            f"problem = {str(path)!r}: syntax error at line {e.lineno}: {e.msg}"
        ) from None
    except ConfigError:
        raise
    except Exception as e:
        tb = traceback.extract_tb(e.__traceback__)
        where = next((f for f in reversed(tb) if Path(f.filename) == path), None)
        line = f" at line {where.lineno}" if where else ""
        raise ConfigError(
            f"problem = {str(path)!r}: importing it failed{line}: {type(e).__name__}: {e}"
        ) from None
    sys.modules[name] = module
    return module


def load(name_or_path: str) -> ModuleType:
    """The problem module of a built-in name or a ``.py`` file.

    Raises:
        ConfigError: Unknown name (the known ones are listed), missing file,
            a file that does not import (where), or a module that lacks what
            a problem must define.
    """
    key = str(name_or_path)
    if key in _loaded:
        return _loaded[key]
    if key in BUILTIN:
        module = importlib.import_module(BUILTIN[key])
    elif key.endswith(".py") or "/" in key:
        module = _from_file(Path(key))
    else:
        raise ConfigError(
            f"problem = {key!r}: not a built-in problem ({', '.join(BUILTIN)}) nor a .py file"
        )
    missing = [k for k in REQUIRED if not hasattr(module, k)]
    if missing:
        raise ConfigError(
            f"problem = {key!r}: does not define {missing[0]} ({REQUIRED[missing[0]]})"
        )
    params = module.PARAMETERS
    if not isinstance(params, (list, tuple)) or not all(isinstance(p, Param) for p in params):
        raise ConfigError(f"problem = {key!r}: PARAMETERS must be a list of fsi_dlm.problems.Param")
    if not callable(module.build):
        raise ConfigError(f"problem = {key!r}: build must be a function build(p, comm)")
    from fsi_dlm.physics.polymer import with_fluid_model

    # every problem has --fluid-model, --wi, --beta (its own declaration, or the shared one)
    module.PARAMETERS = with_fluid_model(module.PARAMETERS, getattr(module, "NAME", key))
    _loaded[key] = module
    return module


def resolve(module: ModuleType, values: dict[str, Any], source: str = "configuration") -> dict:
    """Every parameter of ``module``: the given values (converted and checked), else defaults.

    Raises:
        ConfigError: On a key the problem does not declare (the known ones
            are listed) or a value of the wrong type.
    """
    declared = {p.name: p for p in module.PARAMETERS}
    out: dict[str, Any] = {}
    for key, value in values.items():
        k = key.replace("-", "_")
        if k not in declared:
            raise ConfigError(
                f"{source}: unknown key {key!r} for problem {module.NAME!r}; known keys are "
                f"{', '.join(sorted(declared))} and the run options"
            )
        out[k] = check_value(declared[k], value)
    for name, p in declared.items():
        if name not in out:
            out[name] = None if p.default is None else check_value(p, p.default)
    return out


def plain(module: ModuleType, values: dict[str, Any]) -> dict[str, Any]:
    """The problem's values (defaults filled in) as TOML/JSON-ready scalars, unset ones left out."""
    out = {}
    for p in module.PARAMETERS:
        v = values.get(p.name, p.default)
        if v is None:
            continue
        v = check_value(p, v)
        if p.kind == "mesh":
            v = f"{v[0]}x{v[1]}"
        elif p.kind == "size":
            v = f"{v[0]:g}x{v[1]:g}"
        elif p.kind == "path":
            v = str(v)
        out[p.name] = v
    return out


def describe() -> list[tuple[str, str]]:
    """``(name, description)`` of every built-in problem."""
    return [(name, load(name).DESCRIPTION) for name in BUILTIN]


def add_arguments(parser) -> None:
    """The ``problems`` command has no options."""


def main(args) -> int:
    """Entry point of ``python -m fsi_dlm problems``: one line per built-in problem."""
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        rows = describe()
        width = max(len(n) for n, _ in rows)
        for name, text in rows:
            print(f"{name:<{width}}  {text}")
        print("(or any problem file: python -m fsi_dlm run --problem path/to/problem.py)")
    return 0
