# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The errors every layer may raise: a bad value given by the user.

This module is the ground of the package: it imports nothing of fsi_dlm, so
that the physics, the geometry and the problems can reject a bad value without
depending on the command line, which turns a :class:`ConfigError` into one
line on standard error and exit status 2. :class:`ConfigErrorParser` is the
argument parser of every command (the command line's and those the program
runs itself), so that a bad option is such an error too.
"""

import argparse

__all__ = ["ConfigError", "ConfigErrorParser"]


class ConfigError(ValueError):
    """A parameter value that breaks a rule; the message names both."""


class ConfigErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are :class:`ConfigError` (one line, exit 2), not exits."""

    def error(self, message: str) -> None:
        """Raise the parser's error as a :class:`ConfigError` naming the command."""
        raise ConfigError(f"{self.prog}: {message}")
