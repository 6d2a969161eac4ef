# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Run parameters: defaults (the paper's base case), validation, TOML files.

Validation happens here, on every rank, before any collective work starts,
so that a bad value gives one clear message and no half-written results.
"""

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["SETS", "SOLVERS", "ConfigError", "Parameters", "load_toml", "parse_mesh"]

#: The four sets of Table 1: (multipliers over the whole solid, fluid stress in the solid).
SETS: dict[str, tuple[bool, bool]] = {
    "B_V": (False, False),
    "D_V": (True, False),
    "D_SV": (True, True),
    "B_SV": (False, True),
}


#: Linear solver strategies (see :data:`fsi_dlm.solver.SOLVER_OPTIONS`).
SOLVERS = ("lu", "reuse", "blr")


class ConfigError(ValueError):
    """A parameter value that breaks a rule; the message names both."""


def parse_mesh(text: str, name: str = "mesh") -> tuple[int, int]:
    """Parse ``"NXxNY"`` into two positive integers.

    Args:
        text: The mesh string, e.g. ``"50x50"``.
        name: The option name, for the error message.

    Returns:
        ``(nx, ny)``.

    Raises:
        ConfigError: If the string is not two positive integers joined by ``x``.
    """
    if isinstance(text, (tuple, list)) and len(text) == 2:
        parts = [str(t) for t in text]
    else:
        parts = str(text).lower().split("x")
    ok = len(parts) == 2 and all(p.strip().isdigit() for p in parts)
    if ok:
        nx, ny = (int(p) for p in parts)
        ok = nx > 0 and ny > 0
    if not ok:
        raise ConfigError(
            f"{name} = {text!r}: expected two positive integers as NXxNY, e.g. '50x50'"
        )
    return nx, ny


@dataclasses.dataclass
class Parameters:
    """Every parameter of a run; defaults are the paper's base case (section 5.1).

    Attributes:
        fluid: Fluid mesh cells ``(nx, ny)`` over the channel.
        solid: Solid mesh cells ``(mx, my)`` over the bar.
        set: One of the sets of Table 1: ``B_V``, ``D_V``, ``D_SV``, ``B_SV``.
        dp: Pressure drop between inlet and outlet.
        E: Young's modulus of the solid (nu = 0.5, mu = E/3).
        eta: Fluid viscosity.
        dt: Pseudo-time step of eq. (9).
        tol: Convergence tolerance on t_c (eq. 30).
        max_steps: Pseudo-time steps (or steady fixed-point passes) allowed.
        steady: Solve the fixed point directly instead of pseudo-time stepping.
        solver: Linear solver strategy: ``lu`` (factorise every step),
            ``reuse`` (an earlier factorisation preconditions a Krylov solve,
            refactorised when needed) or ``blr`` (as ``reuse`` with MUMPS
            block low-rank compression, for large meshes).
        geometry_update: Move the multiplier (and Gauss) points with the solid
            after each step, as the paper does. False keeps them at the
            undeformed positions: the linearised problem, the one the
            body-fitted reference solves.
        length: Channel length L.
        height: Channel height H.
        bar_center: x of the bar's bottom centre.
        bar_width: Bar width w.
        bar_height: Bar height h_b.
    """

    fluid: tuple[int, int] = (50, 50)
    solid: tuple[int, int] = (5, 25)
    set: str = "D_V"
    dp: float = 1.0
    E: float = 1.0e5
    eta: float = 1.0
    dt: float = 1.0e-3
    tol: float = 1.0e-5
    max_steps: int = 500
    steady: bool = False
    geometry_update: bool = True
    solver: str = "reuse"
    length: float = 1.0
    height: float = 1.0
    bar_center: float = 0.5
    bar_width: float = 0.2
    bar_height: float = 0.5

    @property
    def mu(self) -> float:
        """Shear modulus ``E / (2 (1 + nu)) = E / 3`` (eq. 7)."""
        return self.E / 3.0

    @property
    def distributed(self) -> bool:
        """Multipliers over the whole solid (D) rather than its boundary (B)."""
        return SETS[self.set][0]

    @property
    def fluid_stress(self) -> bool:
        """Fluid stress inside the solid, the I and P blocks (SV sets)."""
        return SETS[self.set][1]

    @property
    def bar_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Lower-left and upper-right corners of the undeformed bar."""
        x0 = self.bar_center - 0.5 * self.bar_width
        return (x0, 0.0), (x0 + self.bar_width, self.bar_height)

    def validate(self) -> "Parameters":
        """Check every rule; raise :class:`ConfigError` naming the first bad value.

        Returns:
            ``self``, with mesh strings parsed and numbers converted.
        """
        self.fluid = parse_mesh(self.fluid, "fluid")
        self.solid = parse_mesh(self.solid, "solid")
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver = {self.solver!r}: must be one of {', '.join(SOLVERS)}")
        if self.set not in SETS:
            raise ConfigError(f"set = {self.set!r}: must be one of {', '.join(SETS)}")
        for name in ("dp", "E", "eta", "dt", "tol", "length", "height", "bar_width", "bar_height"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ConfigError(f"{name} = {value!r}: must be a number") from None
            if not math.isfinite(value) or value <= 0.0:
                raise ConfigError(f"{name} = {value!r}: must be finite and positive")
            setattr(self, name, value)
        try:
            self.bar_center = float(self.bar_center)
        except (TypeError, ValueError):
            raise ConfigError(f"bar_center = {self.bar_center!r}: must be a number") from None
        if not math.isfinite(self.bar_center):
            raise ConfigError(f"bar_center = {self.bar_center!r}: must be finite")
        if isinstance(self.max_steps, str) and self.max_steps.strip().isdigit():
            self.max_steps = int(self.max_steps)
        if not isinstance(self.max_steps, int) or isinstance(self.max_steps, bool):
            raise ConfigError(f"max_steps = {self.max_steps!r}: must be a positive integer")
        self.max_steps = int(self.max_steps)
        if self.max_steps < 1:
            raise ConfigError(f"max_steps = {self.max_steps!r}: must be a positive integer")
        (x0, _), (x1, y1) = self.bar_box
        if x0 <= 0.0 or x1 >= self.length:
            raise ConfigError(
                f"bar_center = {self.bar_center}, bar_width = {self.bar_width}: the bar "
                f"[{x0:g}, {x1:g}] must lie strictly inside the channel (0, {self.length:g})"
            )
        if y1 >= self.height:
            raise ConfigError(
                f"bar_height = {self.bar_height}: must be below the channel height {self.height:g}"
            )
        for name in ("steady", "geometry_update"):
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise ConfigError(f"{name} = {value!r}: must be true or false")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML/JSON-ready dictionary (mesh sizes as ``"NXxNY"``)."""
        d = dataclasses.asdict(self)
        d["fluid"] = f"{self.fluid[0]}x{self.fluid[1]}"
        d["solid"] = f"{self.solid[0]}x{self.solid[1]}"
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "configuration") -> "Parameters":
        """Build from a dictionary, refusing unknown keys.

        Args:
            d: Keys are field names (``-`` accepted for ``_``).
            source: Where the dictionary came from, for the error message.

        Raises:
            ConfigError: On an unknown key or a bad value.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        clean = {}
        for key, value in d.items():
            k = key.replace("-", "_")
            if k not in names:
                raise ConfigError(
                    f"{source}: unknown key {key!r}; known keys are {', '.join(sorted(names))}"
                )
            clean[k] = value
        return cls(**clean).validate()


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration file into a dictionary.

    The file may hold the keys at the top level or under a ``[run]`` table.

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
        extra = [k for k in data if k != "run"]
        if extra:
            raise ConfigError(f"config = {str(p)!r}: unknown table or key {extra[0]!r}")
        data = data["run"]
    return data
