# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Sphinx configuration of the fsi_dlm guide and API reference (``make docs``).

The guide is the MyST markdown pages of this folder. The API reference is
generated from the docstrings: autosummary walks every module of ``fsi_dlm``
(and ``fsi_dlm.forms``, which lives in ``forms/``) recursively, so a new or
split module appears without editing this file; autodoc documents each
module's ``__all__``; napoleon reads the Google-style sections.

A name that a package or module re-exports (``fsi_dlm.problems.Boundary`` is
``fsi_dlm.spec.problem.Boundary``) is documented once, where it is defined;
the re-exporting page lists it in a table of public names that links there
(two descriptions of one object would make every unqualified reference to it,
such as the ``Raises: ConfigError:`` of many docstrings, ambiguous).
"""

import sys
from pathlib import Path

# The checkout being documented comes first (an installed fsi_dlm may be another one).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# fsi_dlm first: it loads dolfinx_solver (the PyPI wheel stack), which must be
# imported before dolfinx and petsc4py, which the documented modules import.
import fsi_dlm  # noqa: I001

import importlib
import inspect
import pkgutil
import types

__all__: list[str] = []

project = "fsi_dlm"
author = "fsi_dlm developers"
copyright = "2026, fsi_dlm developers"
release = fsi_dlm.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# _autosummary: the generated API pages (git-ignored, rebuilt by every build).
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "figures/*.md"]
templates_path = ["_templates"]

# MyST: $...$ math in the records, anchors for headings down to ### so that
# pages can link to sections ([text](particles-record.md#order-in-dt)).
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

# Google-style docstrings only. "Attributes:" sections become :ivar: fields of
# their class (not separate entries, which would clash with properties of the
# same name).
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True
napoleon_use_rtype = False

autosummary_generate = True
autosummary_imported_members = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_class_signature = "separated"

# With -n (nitpicky, not used by make docs yet): the other libraries' types have no
# inventory offline (no intersphinx), so only references into fsi_dlm are checked.
nitpick_ignore_regex = [
    ("py:.*", r"(numpy|dolfinx|ufl|basix|mpi4py|petsc4py|gmsh|h5py|PIL|matplotlib)(\..*)?"),
    ("py:.*", r"(pathlib|collections|argparse|types|typing|contextlib|enum|io)\..*"),
]

html_theme = "alabaster"
html_title = f"fsi_dlm {release}"
html_theme_options = {"description": "DLM/FD fluid-structure interaction on FEniCSx"}


def _modules() -> list[str]:
    """Every public module of fsi_dlm and fsi_dlm.forms, by name."""
    names = ["fsi_dlm", "fsi_dlm.forms"]
    for pkg in ("fsi_dlm", "fsi_dlm.forms"):
        path = importlib.import_module(pkg).__path__
        for info in pkgutil.walk_packages(path, pkg + "."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                names.append(info.name)
    return names


def _summary(obj: object) -> str:
    """The first sentence of an object's docstring, on one line."""
    doc = inspect.getdoc(obj) or ""
    first = doc.split("\n\n", 1)[0].replace("\n", " ").strip()
    return first.replace("|", "\\|")


def _reexports() -> dict[str, list[tuple[str, str, str]]]:
    """Module -> its re-exported public names: (name, target, summary).

    A name of a module's ``__all__`` is re-exported when it is a module, or a
    class or function defined in another module, or a value that another
    module's ``__all__`` also holds (the target is then that module's name).
    """
    loaded = {}
    for name in _modules():
        try:
            loaded[name] = importlib.import_module(name)
        except Exception:  # autosummary reports the failed import itself
            continue
    found: dict[str, list[tuple[str, str, str]]] = {}
    for name, module in loaded.items():
        rows = []
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr, None)
            if isinstance(obj, types.ModuleType):
                rows.append((attr, obj.__name__, _summary(obj)))
            elif inspect.isclass(obj) or inspect.isfunction(obj):
                if obj.__module__ != name:
                    rows.append((attr, f"{obj.__module__}.{obj.__qualname__}", _summary(obj)))
            else:
                homes = [
                    other
                    for other, m in loaded.items()
                    if other != name
                    and attr in getattr(m, "__all__", ())
                    and getattr(m, attr, None) is obj
                    and not hasattr(m, "__path__")
                ]
                if homes:
                    rows.append((attr, f"{homes[0]}.{attr}", ""))
        if rows:
            found[name] = rows
    return found


_REEXPORTS = _reexports()
# The templates (_templates/autosummary/module.rst) read these.
autosummary_context = {"reexports": _REEXPORTS}
#: a re-exported name -> where it is documented (fsi_dlm.problems.Boundary -> ...)
_ALIASES = {f"{m}.{name}": target for m, rows in _REEXPORTS.items() for name, target, _ in rows}


def _resolve_alias(app, env, node, contnode):
    """A reference to a re-exported name resolves to the name where it is defined.

    So the guide and the docstrings may write the public path
    (``{py:class}`fsi_dlm.problems.Boundary```) and get the link.
    """
    target = _ALIASES.get(node.get("reftarget", ""))
    if node.get("refdomain") != "py" or target is None:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(
        env, node["refdoc"], app.builder, node["reftype"], target, node, contnode
    )


def setup(app):
    """Resolve references to re-exported names (see :func:`_resolve_alias`)."""
    app.connect("missing-reference", _resolve_alias)
