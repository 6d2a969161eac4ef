# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Run parameters: the engine's options and a problem's values, validation, TOML files.

Validation happens here, on every rank, before any collective work starts,
so that a bad value gives one clear message and no half-written results.
"""

import math
import tomllib
from pathlib import Path
from typing import Any

from fsi_dlm.errors import ConfigError
from fsi_dlm.spec.problem import SETS

__all__ = [
    "DEFAULT_PROBLEM",
    "ENGINE_DEFAULTS",
    "SOLVERS",
    "Parameters",
    "load_toml",
]


#: Linear solver strategies (see :data:`fsi_dlm.engine.solver_options.SOLVER_OPTIONS`).
SOLVERS = ("lu", "reuse", "blr")


#: The engine's options, common to every problem: name -> default.
ENGINE_DEFAULTS: dict[str, Any] = {
    "set": "D_V",
    "dt": 1.0e-3,
    "tol": 1.0e-5,
    "max_steps": 500,
    "steady": False,
    "geometry_update": True,
    "solver": "reuse",
    "t_end": None,
    "steady_tol": None,
}

#: The problem a run solves when none is named.
DEFAULT_PROBLEM = "channel-bar"


class Parameters:
    """Every parameter of a run: the engine's options and the problem's values.

    The engine's options (:data:`ENGINE_DEFAULTS`) are attributes; so are the
    problem's parameters (declared by the problem module's ``PARAMETERS``,
    e.g. ``fluid``, ``dp``, ``bar_width`` for ``channel-bar``), read from
    :attr:`values` or, when not given, their defaults. Keyword arguments that
    are not engine options go to :attr:`values`; :meth:`validate` checks
    them against the problem.

    Attributes:
        problem: A built-in problem's name (``python -m fsi_dlm problems``)
            or the path of a problem file.
        set: One of the sets of Table 1: ``B_V``, ``D_V``, ``D_SV``, ``B_SV``
            (each solid's default multiplier distribution and fluid stress).
        dt: Pseudo-time step of eq. (9).
        tol: Convergence tolerance on t_c (eq. 30).
        max_steps: Pseudo-time steps (or steady fixed-point passes) allowed.
        steady: Solve the fixed point directly instead of pseudo-time stepping.
        solver: Linear solver strategy: ``lu`` (factorise every step),
            ``reuse`` (an earlier factorisation preconditions a Krylov solve,
            refactorised when needed) or ``blr`` (as ``reuse`` with MUMPS
            block low-rank compression, for large meshes).
        t_end: Physical time to run to (time-dependent runs: free particles);
            None for the paper's pseudo-time stepping to a steady state.
        steady_tol: In physical time, stop early once every free solid's shape
            and orientation (Taylor deformation ``D`` and angle ``theta``)
            change by less than this per unit time; None runs to ``t_end``.
        geometry_update: Move the multiplier (and Gauss) points with the solid
            after each step, as the paper does. False keeps them at the
            undeformed positions: the linearised problem, the one the
            body-fitted reference solves.
        values: The problem's parameter values given so far.
    """

    def __init__(self, problem: str = DEFAULT_PROBLEM, **kwargs: Any):
        self.problem = str(problem)
        for name, default in self.engine_defaults().items():
            setattr(self, name, kwargs.pop(name, default))
        self.values: dict[str, Any] = dict(kwargs)

    def engine_defaults(self) -> dict[str, Any]:
        """The engine's defaults, with those the problem module overrides (its ``ENGINE_DEFAULTS``).

        A free particle, for instance, runs in physical time by default
        (``t_end``) with a time step of its own.
        """
        return {**ENGINE_DEFAULTS, **getattr(self.module(), "ENGINE_DEFAULTS", {})}

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name in ("values", "problem"):
            raise AttributeError(name)
        values = self.__dict__.get("values", {})
        if name in values:
            return values[name]
        for param in self.module().PARAMETERS:
            if param.name == name:
                from fsi_dlm.spec.params import check_value

                return check_value(param, param.default) if param.default is not None else None
        raise AttributeError(f"{type(self).__name__} of problem {self.problem!r} has no {name!r}")

    def __repr__(self) -> str:
        return f"Parameters({', '.join(f'{k}={v!r}' for k, v in self.to_dict().items())})"

    def module(self):
        """The problem module (:func:`fsi_dlm.problems.load`)."""
        from fsi_dlm.problems import loader as problems

        return problems.load(self.problem)

    @property
    def mu(self) -> float:
        """Shear modulus ``E / (2 (1 + nu)) = E / 3`` (eq. 7) of a problem with ``E``."""
        return self.E / 3.0

    @property
    def distributed(self) -> bool:
        """Multipliers over the whole solid (D) rather than its boundary (B)."""
        return SETS[self.set][0]

    @property
    def fluid_stress(self) -> bool:
        """Fluid stress inside the solid, the I and P blocks (SV sets)."""
        return SETS[self.set][1]

    def build(self, comm):
        """The problem's :class:`fsi_dlm.spec.problem.Setup` for these values (collective)."""
        return self.module().build(self, comm)

    def validate(self, source: str = "configuration") -> "Parameters":
        """Check every rule; raise :class:`ConfigError` naming the first bad value.

        Returns:
            ``self``, with every problem value present and converted.
        """
        from fsi_dlm.problems import loader as problems

        if self.solver not in SOLVERS:
            raise ConfigError(f"solver = {self.solver!r}: must be one of {', '.join(SOLVERS)}")
        if self.set not in SETS:
            raise ConfigError(f"set = {self.set!r}: must be one of {', '.join(SETS)}")
        for name in ("dt", "tol"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ConfigError(f"{name} = {value!r}: must be a number") from None
            if not math.isfinite(value) or value <= 0.0:
                raise ConfigError(f"{name} = {value!r}: must be finite and positive")
            setattr(self, name, value)
        if isinstance(self.max_steps, str) and self.max_steps.strip().isdigit():
            self.max_steps = int(self.max_steps)
        if not isinstance(self.max_steps, int) or isinstance(self.max_steps, bool):
            raise ConfigError(f"max_steps = {self.max_steps!r}: must be a positive integer")
        self.max_steps = int(self.max_steps)
        if self.max_steps < 1:
            raise ConfigError(f"max_steps = {self.max_steps!r}: must be a positive integer")
        for name in ("steady", "geometry_update"):
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise ConfigError(f"{name} = {value!r}: must be true or false")
        if self.t_end is not None:
            try:
                self.t_end = float(self.t_end)
            except (TypeError, ValueError):
                raise ConfigError(f"t_end = {self.t_end!r}: must be a number") from None
            if not math.isfinite(self.t_end) or self.t_end <= 0.0:
                raise ConfigError(f"t_end = {self.t_end!r}: must be finite and positive")
            if self.steady:
                raise ConfigError("t_end and steady: a run is either timed or steady, not both")
        if self.steady_tol is not None:
            try:
                self.steady_tol = float(self.steady_tol)
            except (TypeError, ValueError):
                raise ConfigError(f"steady_tol = {self.steady_tol!r}: must be a number") from None
            if not math.isfinite(self.steady_tol) or self.steady_tol <= 0.0:
                raise ConfigError(f"steady_tol = {self.steady_tol!r}: must be finite and positive")
        module = problems.load(self.problem)
        self.values = problems.resolve(module, self.values, source)
        from fsi_dlm.physics import polymer

        polymer.validate(self)  # --fluid-model, --wi, --beta: every problem has them
        check = getattr(module, "validate", None)
        if check is not None:
            check(self)
        return self

    def _problem_values(self) -> dict[str, Any]:
        from fsi_dlm.problems import loader as problems

        return problems.plain(self.module(), self.values)

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-ready dictionary: ``problem``, the engine's options, the problem's values.

        Mesh sizes are written as ``"NXxNY"``, paths as strings, unset paths
        left out.
        """
        return {
            "problem": self.problem,
            **self._engine_values(),
            **self._problem_values(),
        }

    def _engine_values(self) -> dict[str, Any]:
        """The engine's options, unset ones (``t_end = None``) left out."""
        return {k: getattr(self, k) for k in ENGINE_DEFAULTS if getattr(self, k) is not None}

    def to_toml_dict(self) -> dict[str, Any]:
        """As :meth:`to_dict`, with the problem's name and values in a ``problem`` table."""
        return {
            **self._engine_values(),
            "problem": {"name": self.problem, **self._problem_values()},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "configuration") -> "Parameters":
        """Build from a dictionary and validate.

        Args:
            d: Engine options and problem values at the top level, or the
                problem's name and values in a ``problem`` table (as
                :meth:`to_toml_dict` writes); ``-`` accepted for ``_``.
            source: Where the dictionary came from, for the error message.

        Raises:
            ConfigError: On an unknown key or a bad value.
        """
        d = dict(d)
        prob = d.pop("problem", DEFAULT_PROBLEM)
        values: dict[str, Any] = {}
        if isinstance(prob, dict):
            prob = dict(prob)
            name = prob.pop("name", DEFAULT_PROBLEM)
            values.update({k.replace("-", "_"): v for k, v in prob.items()})
        else:
            name = prob
        engine = {}
        for key, value in d.items():
            k = key.replace("-", "_")
            (engine if k in ENGINE_DEFAULTS else values)[k] = value
        return cls(problem=name, **engine, **values).validate(source)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration file into a dictionary.

    The file may hold the keys at the top level or under a ``[run]`` table;
    a ``[problem]`` table holds the problem's ``name`` and its parameters.

    Raises:
        ConfigError: If the file is missing, unreadable or not valid TOML.
    """
    p = Path(path)
    try:
        with p.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config = {str(p)!r}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"config = {str(p)!r}: cannot be read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"config = {str(p)!r}: not valid TOML ({e})") from None
    if "run" in data and isinstance(data["run"], dict):
        extra = [k for k in data if k not in ("run", "problem")]
        if extra:
            raise ConfigError(f"config = {str(p)!r}: unknown table or key {extra[0]!r}")
        data = {**data["run"], **({"problem": data["problem"]} if "problem" in data else {})}
    return data
