# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The command line, ``python -m fsi_dlm <command>``: argv to a command, errors to exit codes.

:func:`main` (:mod:`fsi_dlm.cli.commands`) parses the arguments, dispatches to each
command's ``add_arguments``/``main`` (``run`` in :mod:`fsi_dlm.simulation`,
``reference`` and ``compare`` in :mod:`fsi_dlm.reference`, ``study`` and
``convergence`` in :mod:`fsi_dlm.studies`, ``problems``) and turns a
:class:`fsi_dlm.errors.ConfigError` into one line and exit status 2.

May import: every other package (it is the top layer). Nothing imports it.
"""

from fsi_dlm.cli.commands import main

__all__ = ["main"]
