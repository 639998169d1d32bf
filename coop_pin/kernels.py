"""The compiled kernels: used when the install built them, unless COOP_PIN_PURE_PYTHON=1.

Each kernel has a numpy form beside it (the reference the tests hold it to); with the variable
set, or without a C compiler at install, the numpy forms run.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

PURE_PYTHON = os.environ.get("COOP_PIN_PURE_PYTHON") == "1"


def load(module: str) -> ModuleType | None:
    """The compiled module `module`, or None when it is not built or not wanted."""
    if PURE_PYTHON:
        return None
    try:
        return importlib.import_module(module)
    except ImportError:
        return None
