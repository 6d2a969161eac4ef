# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The cases of the paper's parameter studies (section 5, Figs. 2-9).

:data:`STUDIES` holds each study of ``python -m fsi_dlm study`` (the table in
:mod:`fsi_dlm.studies.paper`): the parameters common to its cases, one config
per curve and the paper's figures it draws. :func:`study_cases` turns a study
into its cases, one per config and set of Table 1, each named by
:func:`case_id` after every parameter it varies.
"""

import dataclasses
from typing import Any

from fsi_dlm.errors import ConfigError
from fsi_dlm.problems.parameters import Parameters
from fsi_dlm.spec.problem import SETS

__all__ = ["STUDIES", "Case", "Study", "case_id", "get_study", "study_cases"]


@dataclasses.dataclass(frozen=True)
class Study:
    """One parameter study: its cases (per set) and figures.

    Attributes:
        name: Command-line name.
        title: What the figures show, in words.
        base: Parameter values common to every case.
        configs: One entry per curve: parameter overrides and ``label``.
        figures: ``(quantity, paper figure)`` for each profile figure.
        pseudo_time_only: The study is about dt, so ``--steady`` is refused.
        write_fields: Write the XDMF fields of every case (``flow``).
    """

    name: str
    title: str
    base: dict[str, Any]
    configs: tuple[dict[str, Any], ...]
    figures: tuple[tuple[str, str], ...] = ()
    pseudo_time_only: bool = False
    write_fields: bool = False


def _meshes(pairs, **extra) -> tuple[dict[str, Any], ...]:
    return tuple(
        {"label": f"F({f[0]}x{f[1]})/S({s[0]}x{s[1]})", "fluid": f, "solid": s, **extra}
        for f, s in pairs
    )


_MESH_PAIRS = [((n, n), (n // 10, n // 2)) for n in (20, 30, 40, 50, 60)]

#: The studies of the paper's section 5, by command-line name.
STUDIES: dict[str, Study] = {
    "mesh": Study(
        "mesh",
        "mesh convergence",
        {"dp": 1.0, "dt": 1e-3},
        _meshes(_MESH_PAIRS),
        (("du", "Fig. 2"), ("eps11", "Fig. 3"), ("eps22", "Fig. 4")),
    ),
    "mesh-dp10": Study(
        "mesh-dp10",
        "mesh convergence",
        {"dp": 10.0, "dt": 1e-3},
        _meshes(_MESH_PAIRS),
        (("du", "Fig. 5"),),
    ),
    "dt": Study(
        "dt",
        "pseudo-time step dependence",
        {"dp": 1.0, "fluid": (50, 50), "solid": (5, 25)},
        tuple({"label": f"dt = {dt:g}", "dt": dt} for dt in (0.1, 0.01, 0.001, 0.0001)),
        (("du", "Fig. 6"),),
        pseudo_time_only=True,
    ),
    "ratio": Study(
        "ratio",
        "solid/fluid mesh ratio",
        {"dp": 1.0, "dt": 1e-3, "fluid": (50, 50)},
        tuple({"label": f"S({m}x{5 * m})", "solid": (m, 5 * m)} for m in (2, 3, 4, 5, 10, 15, 20)),
        (("du", "Fig. 7"), ("eps22", "Fig. 8")),
    ),
    "flow": Study(
        "flow",
        "shear rate and streamlines",
        {"dp": 1.0, "dt": 1e-3, "fluid": (50, 50), "solid": (5, 25)},
        ({"label": "F(50x50)/S(5x25)"},),
        write_fields=True,
    ),
}


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of a study: a config for one set.

    Attributes:
        id: Folder name under ``DIR/cases/``; encodes every varied parameter.
        label: Legend label of the config (the same for the four sets).
        group: Index of the config in the study (one curve per panel).
        params: Validated parameters.
        write_fields: Write the XDMF fields.
    """

    id: str
    label: str
    group: int
    params: Parameters
    write_fields: bool = False


def case_id(p: Parameters) -> str:
    """Folder name of a case, e.g. ``F50x50-S5x25-dp1-dt0.001-D_V``."""
    mode = "steady" if p.steady else f"dt{p.dt:g}"
    return f"F{p.fluid[0]}x{p.fluid[1]}-S{p.solid[0]}x{p.solid[1]}-dp{p.dp:g}-{mode}-{p.set}"


def get_study(name: str) -> Study:
    """The study ``name`` of :data:`STUDIES`.

    Raises:
        ConfigError: On an unknown name.
    """
    if name not in STUDIES:
        raise ConfigError(f"study = {name!r}: must be one of {', '.join(STUDIES)}")
    return STUDIES[name]


def _check_sets(sets) -> list[str]:
    sets = list(SETS) if sets is None else list(dict.fromkeys(sets))
    bad = [s for s in sets if s not in SETS]
    if bad or not sets:
        raise ConfigError(f"sets = {bad or sets!r}: each must be one of {', '.join(SETS)}")
    return [s for s in SETS if s in sets]  # paper order


def study_cases(
    name: str,
    sets: list[str] | None = None,
    steady: bool = False,
    configs: list[dict[str, Any]] | None = None,
) -> list[Case]:
    """The cases of a study, set by set (so the first set's times predict the rest).

    Args:
        name: A key of :data:`STUDIES`.
        sets: Sets to run (default: all four, in Table 1 order).
        steady: Solve the fixed point directly instead of pseudo-time stepping.
        configs: Replace the study's configs (parameter overrides with an
            optional ``label``), e.g. a reduced version for tests.

    Raises:
        ConfigError: On an unknown study or set, a bad parameter, or
            ``steady`` for a study about the pseudo-time step.
    """
    study = get_study(name)
    sets = _check_sets(sets)
    if steady and study.pseudo_time_only:
        raise ConfigError(
            f"study {name!r} compares pseudo-time steps: --steady would make every case the same"
        )
    configs = list(study.configs if configs is None else configs)
    if not configs:
        raise ConfigError(f"study {name!r}: no cases to run")
    cases = []
    for set_ in sets:
        for k, cfg in enumerate(configs):
            cfg = dict(cfg)
            label = cfg.pop("label", None)
            values = {**study.base, **cfg, "set": set_, "steady": bool(steady)}
            params = Parameters.from_dict(values, source=f"study {name!r}")
            if label is None:
                label = case_id(params).rsplit("-", 1)[0]
            cases.append(Case(case_id(params), label, k, params, study.write_fields))
    ids = [c.id for c in cases]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"study {name!r}: two configs give the same case")
    return cases
