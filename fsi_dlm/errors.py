# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The errors every layer may raise: a bad value given by the user.

This module is the ground of the package: it imports nothing of fsi_dlm, so
that the physics, the geometry and the problems can reject a bad value without
depending on the command line, which turns a :class:`ConfigError` into one
line on standard error and exit status 2.
"""

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """A parameter value that breaks a rule; the message names both."""
