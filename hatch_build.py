"""Build hook: compile the law's kernel (`coop_pin/control/_law_kernel.pyx`) with Cython.

Without a C compiler the package installs as pure Python and the law runs its numpy form
(`SampledLaw.step_numpy`); set COOP_PIN_REQUIRE_KERNEL=1 (as `make` does) to fail instead.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

KERNEL = "coop_pin/control/_law_kernel"


class LawKernelBuildHook(BuildHookInterface):
    """Builds the extension in place, so that wheels and editable installs both find it."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Compile the kernel for a wheel (editable or not) and list it as an artifact."""
        if self.target_name != "wheel":
            return
        try:
            built = self._compile()
        except Exception as error:  # no compiler, no headers: the numpy law still works
            if os.environ.get("COOP_PIN_REQUIRE_KERNEL") == "1":
                raise
            print(
                f"coop-pin: law kernel not compiled ({error}); numpy form in use", file=sys.stderr
            )
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        build_data["artifacts"].append(built)

    def _compile(self) -> str:
        import numpy
        from Cython.Build import cythonize
        from setuptools import Distribution, Extension

        root = Path(self.root)
        extension = Extension(
            KERNEL.replace("/", "."),
            [str(root / f"{KERNEL}.pyx")],
            include_dirs=[numpy.get_include()],
            define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
            extra_compile_args=["-O3"],
        )
        distribution = Distribution({"ext_modules": cythonize([extension], quiet=True)})
        command = distribution.get_command_obj("build_ext")
        command.inplace = True
        command.build_temp = str(root / "build" / "kernel")
        cwd = os.getcwd()
        os.chdir(root)
        try:
            command.ensure_finalized()
            command.run()
        finally:
            os.chdir(cwd)
        return str(Path(command.get_ext_fullpath(extension.name)).relative_to(root))
