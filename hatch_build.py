"""Build hook: compile the law's kernel (Cython) and the compiled loop (C++ on Pinocchio).

The law's kernel (`coop_pin/control/_law_kernel.pyx`, see `coop_pin/kernels.py`) and the loop
(`coop_pin/_compiled_loop.cpp`, see `coop_pin/compiled_loop.py`), which includes the headers of
the `pin` wheel of the build's environment and links to its library: `make` builds in the
development venv itself (no build isolation), so that the loop is built against the `pin` that
runs it. The C++ needs Eigen's headers (`cmeel-eigen`), about 90 s and 3.5 GB of memory.

Without a compiler the package installs as pure Python: the law runs its numpy form
(`SampledLaw.step_numpy`) and runs take the Python loop; COOP_PIN_REQUIRE_KERNEL=1 (as `make`
sets) fails instead. COOP_PIN_SKIP_COMPILE=1 builds a pure-Python wheel on purpose.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

try:
    from hatchling.builders.hooks.plugin.interface import BuildHookInterface
except ImportError:  # outside a build: `compile_kernels` alone (benchmarks/against.py)
    BuildHookInterface = object  # type: ignore[assignment,misc]

KERNELS = [
    "coop_pin/control/_law_kernel",
]
LOOP = "coop_pin/_compiled_loop"


class KernelBuildHook(BuildHookInterface):
    """Builds the extensions in place, so that wheels and editable installs both find them."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Compile the kernels for a wheel (editable or not) and list them as artifacts."""
        if self.target_name != "wheel" or os.environ.get("COOP_PIN_SKIP_COMPILE") == "1":
            return
        try:
            built = self._compile()
        except Exception as error:  # no compiler, no headers: the numpy law still works
            if os.environ.get("COOP_PIN_REQUIRE_KERNEL") == "1":
                raise
            print(f"coop-pin: not compiled ({error}); the Python forms run", file=sys.stderr)
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        build_data["artifacts"].extend(built)

    def _compile(self) -> list[str]:
        root = Path(self.root)
        built = compile_kernels(root, KERNELS, str(root / "build" / "kernel"))
        return built + compile_loop(root, str(root / "build" / "loop"))


def compile_kernels(root: Path, kernels: Sequence[str], build_temp: str) -> list[str]:
    """Compile the kernels (paths under `root`, no ".pyx") in place; the built files from root.

    Needs Cython, setuptools and numpy (the build environment's, or a development venv's).
    """
    import numpy
    from Cython.Build import cythonize
    from setuptools import Extension

    extensions = [
        Extension(
            kernel.replace("/", "."),
            [str(root / f"{kernel}.pyx")],
            include_dirs=[numpy.get_include()],
            define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
            extra_compile_args=["-O3"],
        )
        for kernel in kernels
    ]
    modules = cythonize(extensions, quiet=True, include_path=[str(root)])  # `_arrays.pxd`
    return _build_in_place(root, modules, build_temp)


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
    extension = Extension(
        LOOP.replace("/", "."),
        [str(root / f"{LOOP}.cpp")],
        include_dirs=[str(prefix / "include"), str(eigen)],
        library_dirs=[str(prefix / "lib")],
        libraries=["pinocchio_default", f"boost_python{version}"],
        define_macros=[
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
