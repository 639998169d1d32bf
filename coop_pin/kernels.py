"""The compiled part, loaded here and nowhere else: the compiled loop and the law's step.

One C++ module (`_compiled_loop.cpp`, built at install by `hatch_build.py`) holds
- the compiled loop (`coop_pin.compiled_loop`): the sampled loop of coop-pin's plant and the
  paper's law on the installed `pin`, and the plant's step that `Plant.advance` takes;
- the law's step (`LawStep`, `law_step()`): one sample of one robot's law, the same C++ as the
  compiled loop's, which `SampledLaw.step` calls in the Python loop (your own plant, MuJoCo,
  hardware). Its numpy form (`SampledLaw.step_numpy`) is the readable reference.

`loop_module()` loads the module and refuses a build for another `pin` (`CompiledLoopMismatch`);
`python_loop()` switches the compiled loop off for a block of code. `python
benchmarks/kernels.py` switches the parts off and times the loop, the plan and the whole
command. `COOP_PIN_PURE_PYTHON=1` runs every Python form; `COOP_PIN_NO_KERNELS=loop` or `=law`
only the named part off. Without a compiler at install, the Python forms run.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

PURE_PYTHON = os.environ.get("COOP_PIN_PURE_PYTHON") == "1"
_OFF = {name.strip() for name in os.environ.get("COOP_PIN_NO_KERNELS", "").split(",") if name}


LOOP_MODULE = "coop_pin._compiled_loop"
REBUILD = "reinstall coop-pin (make clean && make, or pip install --force-reinstall coop-pin)"
_loop: list[ModuleType | None] = []  # loaded once: [] not yet, [None] not built or off
_module: list[ModuleType | None] = []  # the module itself, whichever part is off


def loop_module() -> ModuleType | None:
    """The compiled loop's module (`coop_pin.compiled_loop`), or None: not built, or off.

    Raises:
        CompiledLoopMismatch: It was built against another `pin` version than the installed one
            (or does not load with it).
    """
    if not _loop:
        _loop.append(None if switched_off("loop") else _compiled())
    return _loop[0]


def law_step() -> type | None:
    """The compiled law's step (`LawStep(model, regressor_model, frame, axes, ...)`), or None.

    Raises:
        CompiledLoopMismatch: As `loop_module`.
    """
    module = None if switched_off("law") else _compiled()
    return None if module is None else module.LawStep


def _compiled() -> ModuleType | None:
    if not _module:
        _module.append(None if PURE_PYTHON else _load_loop())
    return _module[0]


def _load_loop() -> ModuleType | None:
    import pinocchio as pin  # first: the module links to the libraries its import loads

    from .errors import CompiledLoopMismatch

    try:
        loaded = importlib.import_module(LOOP_MODULE)
    except ModuleNotFoundError:
        return None  # installed without a compiler: the Python loop (`form` says so)
    except ImportError as e:  # built, but it does not load against this pin
        raise CompiledLoopMismatch(
            f"the compiled loop does not load with the installed pin {pin.__version__} ({e}); "
            f"{REBUILD}, or set COOP_PIN_NO_KERNELS=loop to run the Python loop"
        ) from None
    built = loaded.PINOCCHIO_VERSION
    if built != pin.__version__:
        raise CompiledLoopMismatch(
            f"the compiled loop was built against pin {built}, and pin {pin.__version__} is "
            f"installed; {REBUILD}, or set COOP_PIN_NO_KERNELS=loop to run the Python loop"
        )
    return loaded


@contextmanager
def python_loop() -> Iterator[None]:
    """Runs inside take the Python loop and its Python plant step (to compare the two forms)."""
    saved = list(_loop)
    _loop[:] = [None]
    try:
        yield
    finally:
        _loop[:] = saved


def switched_off(name: str) -> bool:
    """Whether COOP_PIN_NO_KERNELS names `name` ("law", or "loop": the compiled loop)."""
    return name in _OFF


def built() -> dict[str, bool]:
    """Which compiled parts this process uses."""
    return {"loop": loop_module() is not None, "law": law_step() is not None}
