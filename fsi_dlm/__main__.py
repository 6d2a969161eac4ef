# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""``python -m fsi_dlm``: the command line."""

import sys

from fsi_dlm.cli import main

if __name__ == "__main__":
    sys.exit(main())
