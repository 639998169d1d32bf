"""Build hook: compile the kernel with Cython.

The law's (`coop_pin/control/_law_kernel.pyx`); see `coop_pin/kernels.py`.
Without a C compiler the package installs as pure Python and the law runs its numpy form
(`SampledLaw.step_numpy`); set COOP_PIN_REQUIRE_KERNEL=1 (as `make` does) to fail instead.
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


class KernelBuildHook(BuildHookInterface):
    """Builds the extensions in place, so that wheels and editable installs both find them."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Compile the kernels for a wheel (editable or not) and list them as artifacts."""
        if self.target_name != "wheel":
            return
        try:
            built = self._compile()
        except Exception as error:  # no compiler, no headers: the numpy law still works
            if os.environ.get("COOP_PIN_REQUIRE_KERNEL") == "1":
                raise
            print(f"coop-pin: kernels not compiled ({error}); numpy forms in use", file=sys.stderr)
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        build_data["artifacts"].extend(built)

    def _compile(self) -> list[str]:
        root = Path(self.root)
        return compile_kernels(root, KERNELS, str(root / "build" / "kernel"))


def compile_kernels(root: Path, kernels: Sequence[str], build_temp: str) -> list[str]:
    """Compile the kernels (paths under `root`, no ".pyx") in place; the built files from root.

    Needs Cython, setuptools and numpy (the build environment's, or a development venv's).
    """
    import numpy
    from Cython.Build import cythonize
    from setuptools import Distribution, Extension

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
    distribution = Distribution({"ext_modules": modules})
    command = distribution.get_command_obj("build_ext")
    command.inplace = True
    command.build_temp = build_temp
    cwd = os.getcwd()
    os.chdir(root)  # in place: the built files land beside their sources, paths from root
    try:
        command.ensure_finalized()
        command.run()
        return [os.path.relpath(command.get_ext_fullpath(e.name)) for e in extensions]
    finally:
        os.chdir(cwd)
