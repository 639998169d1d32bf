"""Session fixtures: the built-in scenes are built once; no result is kept between tests.

The cache of results by content (`coop_pin.cache`) is off for the suite, and for the commands its
tests run: a test that replaces a function of the package must see it run. `test_cache.py` turns
it on, in a temporary folder.
"""

import importlib.util
import os
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

os.environ["COOP_PIN_CACHE"] = "off"  # before coop_pin reads it (it reads it at each use)

from coop_pin.scene import build_scene, panda_pair_scene, paper_scene  # noqa: E402


@pytest.fixture(scope="session")
def paper():
    return build_scene(paper_scene())


@pytest.fixture(scope="session")
def panda_pair():
    return build_scene(panda_pair_scene())


@pytest.fixture()
def rng():
    return np.random.default_rng(20051212)


EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load_example(name: str) -> ModuleType:
    """The module of examples/NAME.py (its `__main__` part does not run)."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
