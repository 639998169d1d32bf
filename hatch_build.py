"""Build hook: compile coop-pin's C++ (`coop_pin/_compiled_loop.cpp`) on Pinocchio.

One module (see `coop_pin/kernels.py`): the compiled loop (`coop_pin/compiled_loop.py`) and the
law's step the Python loop calls (`SampledLaw.step`). It includes the headers of the `pin` wheel
of the build's environment and links to its library: `make` builds in the development venv
itself (no build isolation), so that it is built against the `pin` that runs it. It needs
Eigen's headers (`cmeel-eigen`) and numpy's, about 80 s and 3.4 GB of memory.

Without a compiler the package installs as pure Python: the law runs its numpy form
(`SampledLaw.step_numpy`) and runs take the Python loop; COOP_PIN_REQUIRE_KERNEL=1 (as `make`
sets) fails instead. COOP_PIN_SKIP_COMPILE=1 builds a pure-Python wheel on purpose.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

try:
    from hatchling.builders.hooks.plugin.interface import BuildHookInterface
except ImportError:  # outside a build
    BuildHookInterface = object  # type: ignore[assignment,misc]

LOOP = "coop_pin/_compiled_loop"


class KernelBuildHook(BuildHookInterface):
    """Builds the extensions in place, so that wheels and editable installs both find them."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Compile the C++ for a wheel (editable or not) and list it as an artifact."""
        if self.target_name != "wheel" or os.environ.get("COOP_PIN_SKIP_COMPILE") == "1":
            return
        try:
            built = self._compile()
        except Exception as error:  # no compiler, no headers: the Python forms still work
            if os.environ.get("COOP_PIN_REQUIRE_KERNEL") == "1":
                raise
            print(f"coop-pin: not compiled ({error}); the Python forms run", file=sys.stderr)
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        build_data["artifacts"].extend(built)

    def _compile(self) -> list[str]:
        root = Path(self.root)
        return compile_loop(root, str(root / "build" / "loop"))


def _build_in_place(root: Path, extensions: list, build_temp: str) -> list[str]:
    """Run build_ext in place: the built files beside their sources, paths from root."""
    from setuptools import Distribution

    command = Distribution({"ext_modules": extensions}).get_command_obj("build_ext")
    command.inplace = True
    command.build_temp = build_temp
    cwd = os.getcwd()
    os.chdir(root)
    try:
        command.ensure_finalized()
        command.run()
        return [os.path.relpath(command.get_ext_fullpath(e.name)) for e in extensions]
    finally:
        os.chdir(cwd)


def compile_loop(root: Path, build_temp: str) -> list[str]:
    """Compile the C++ loop in place against the environment's `pin`; the built file from root.

    Pinocchio's algorithms come from the wheel's `libpinocchio_default` (its explicit template
    instantiations), its models from the Python objects through the wheel's boost.python: the
    module is linked to both, and `import pinocchio` has loaded them before it is imported.
    """
    import numpy
    import pinocchio
    from setuptools import Extension

    prefix = Path(pinocchio.__file__).resolve().parents[4]  # .../cmeel.prefix
    eigen = prefix / "include" / "eigen3"
    if not (prefix / "include" / "pinocchio").is_dir() or not eigen.is_dir():
        raise RuntimeError(
            f"Pinocchio's or Eigen's headers are not under {prefix}/include (pip install "
            "cmeel-eigen, and pin from its wheel)"
        )
    version = f"{sys.version_info.major}{sys.version_info.minor}"
    include_dirs = [str(prefix / "include"), str(eigen), numpy.get_include()]
    macros = []
    mujoco = mujoco_headers()
    if mujoco is not None:  # the MuJoCo plant in the compiled loop too
        include_dirs.append(str(mujoco))
        macros.append(("COOP_PIN_WITH_MUJOCO", None))
    extension = Extension(
        LOOP.replace("/", "."),
        [str(root / f"{LOOP}.cpp")],
        include_dirs=include_dirs,
        library_dirs=[str(prefix / "lib")],
        libraries=["pinocchio_default", f"boost_python{version}", "dl"],
        define_macros=[
            *macros,
            ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),  # the wheel's instantiations
            ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),  # the wheel's own settings (its CMake config)
            ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
            ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
            ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
        ],
        extra_compile_args=["-std=c++17", "-O2", "-g0", "-ffp-contract=off", "-w"],
        extra_link_args=["-s"],
        language="c++",
    )
    return _build_in_place(root, [extension], build_temp)


def mujoco_headers() -> Path | None:
    """The include folder of the environment's mujoco wheel, or None without one.

    The compiled loop reads MuJoCo's structures through these headers and calls its functions
    from the library `import mujoco` loads (found by name at run time, not linked): a build
    without mujoco runs MuJoCo plants in the Python loop, and one for another MuJoCo version is
    refused at run time (`coop_pin.compiled_loop.form`).
    """
    import importlib.util

    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        return None
    include = Path(next(iter(spec.submodule_search_locations))) / "include"
    return include if (include / "mujoco" / "mujoco.h").is_file() else None
