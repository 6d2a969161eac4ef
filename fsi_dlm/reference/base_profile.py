# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""The body-fitted reference profile shipped with the package (``data/``).

See ``fsi_dlm/reference/data/README.md`` for its source: an independent computation
with another finite element library on a conforming mesh.
"""

import json
from importlib import resources
from typing import Any

__all__ = ["bodyfitted_base"]


def bodyfitted_base() -> dict[str, Any]:
    """Steady left-side profile of the base case (``y, ux, uy, du``, ``force_on_bar``)."""
    text = resources.files("fsi_dlm.reference").joinpath("data/bodyfitted_base.json").read_text()
    return json.loads(text)
