"""The compiled kernels, loaded here and nowhere else.

Two small Cython modules are built at install (`hatch_build.py`); each speeds up one step that
has a numpy form beside it (the readable reference the tests hold it to):

| kernel | what it computes | its numpy form |
|---|---|---|
| `law` | the vector algebra of one sample of the law | `SampledLaw.step_numpy` |
| `step` | the CF4 and semi-implicit Euler plant steps' arithmetic | `LieGroupRK4.step_numpy`, ... |

A kernel stays only where it saves more than about 5 % of a closed-loop step
(`python benchmarks/kernels.py`): the law's saves about half the step, the plant step's 5-8 %;
compiled residual norms and log rows saved 2-3 us of 80-150 us and were removed.

`COOP_PIN_PURE_PYTHON=1` runs every numpy form; `COOP_PIN_NO_KERNELS=law` only the named ones.
Without a C compiler at install, the numpy forms run.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

PURE_PYTHON = os.environ.get("COOP_PIN_PURE_PYTHON") == "1"
_MODULES = {"law": "coop_pin.control._law_kernel", "step": "coop_pin.plant._step_kernel"}
_OFF = {name.strip() for name in os.environ.get("COOP_PIN_NO_KERNELS", "").split(",") if name}
_loaded: dict[str, ModuleType | None] = {}


def kernel(name: str) -> ModuleType | None:
    """The compiled kernel `name` (see the table above), or None when not built or not wanted."""
    if name not in _MODULES:
        raise KeyError(f"no kernel '{name}'; kernels: {', '.join(_MODULES)}")
    if name not in _loaded:
        _loaded[name] = None if PURE_PYTHON or name in _OFF else _import(_MODULES[name])
    return _loaded[name]


def _import(module: str) -> ModuleType | None:
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


def built() -> dict[str, bool]:
    """Which kernels this process uses."""
    return {name: kernel(name) is not None for name in _MODULES}
