"""The compiled parts, loaded here and nowhere else: the law's kernel and the compiled loop.

- The law's kernel, a small Cython module (`control/_law_kernel.pyx`): the vector algebra of one
  sample of the law, with its numpy form beside it (`SampledLaw.step_numpy`, the readable
  reference the tests hold it to). Its array checks (`_arrays.pxd`) and Cholesky factorization
  (`_dense.pxd`) are written out for it. The Python loop runs it (your own plant, MuJoCo).
- The compiled loop (`_compiled_loop.cpp`, `coop_pin.compiled_loop`): the sampled loop of
  coop-pin's plant and the paper's law in C++ on the installed `pin`, and the plant's step that
  `Plant.advance` takes when it is built. `loop_module()` loads it and refuses a build for
  another `pin` (`CompiledLoopMismatch`); `python_loop()` switches it off for a block of code.

Both are built at install (`hatch_build.py`). `python benchmarks/kernels.py` switches them off
and times the loop, the plan and the whole command. `COOP_PIN_PURE_PYTHON=1` runs every Python
form; `COOP_PIN_NO_KERNELS=law` or `=loop` only the named ones off. Without a compiler at
install, the Python forms run.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import ModuleType
from typing import Any, Protocol, cast

import numpy as np

Array = np.ndarray

PURE_PYTHON = os.environ.get("COOP_PIN_PURE_PYTHON") == "1"
_MODULES = {
    "law": "coop_pin.control._law_kernel",
}
_OFF = {name.strip() for name in os.environ.get("COOP_PIN_NO_KERNELS", "").split(",") if name}
_loaded: dict[str, ModuleType | None] = {}


def kernel(name: str) -> ModuleType | None:
    """The compiled kernel `name` (above), or None when not built or not wanted."""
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


LOOP_MODULE = "coop_pin._compiled_loop"
REBUILD = "reinstall coop-pin (make clean && make, or pip install --force-reinstall coop-pin)"
_loop: list[ModuleType | None] = []  # loaded once: [] not yet, [None] not built or off


def loop_module() -> ModuleType | None:
    """The compiled loop's module (`coop_pin.compiled_loop`), or None: not built, or off.

    Raises:
        CompiledLoopMismatch: It was built against another `pin` version than the installed one
            (or does not load with it).
    """
    if not _loop:
        _loop.append(None if PURE_PYTHON or switched_off("loop") else _load_loop())
    return _loop[0]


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
    """Which kernels this process uses."""
    return {name: kernel(name) is not None for name in _MODULES}


class LawKernel(Protocol):
    """One robot's compiled sampled law (`control/_law_kernel.pyx`): a sample is three calls."""

    def observe(
        self, q: Array, qh: Array, ph: Array, q_d: Array, dq_d: Array, ddq_d: Array
    ) -> Array:
        """dq_o (13), keeping z, qh+, a, c and ph's part for the next calls."""
        ...

    def relative_rotation(self, R: Array, R_d: Array) -> Array:
        """R R_d' (3 x 3), whose log3 is the task's rotation error."""
        ...

    def reference(
        self, J6: Array, Jd6: Array, position: Array, position_d: Array, rotation_log: Array,
        dp_d: Array, ddp_d: Array, DF: Array, force: Array, force_d: Array, dq_o: Array,
    ) -> Array:  # fmt: skip
        """dq_r (11), keeping Dp, ddq_r_hat (17) and the force error (15)."""
        ...

    def torque(
        self, regressor_full: Array, M: Array, q: Array, DF: Array, force_d: Array,
        theta_hat: Array, previous: Any,
    ) -> tuple[Array, ...]:  # fmt: skip
        """(tau (22), theta_hat (47), qh+, ph+ (25), DF+ (15), z, Dp, Y, carry)."""
        ...


def law_kernel() -> Callable[..., LawKernel] | None:
    """The compiled law's class (`LawKernel(n, o, rows, ...)`), or None."""
    module = kernel("law")
    return None if module is None else cast(Callable[..., LawKernel], module.LawKernel)
