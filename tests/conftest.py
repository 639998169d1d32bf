"""Session fixtures: the built-in scenes are built once."""

import numpy as np
import pytest

from coop_pin.scene import build_scene, panda_pair_scene, paper_scene


@pytest.fixture(scope="session")
def paper():
    return build_scene(paper_scene())


@pytest.fixture(scope="session")
def panda_pair():
    return build_scene(panda_pair_scene())


@pytest.fixture()
def rng():
    return np.random.default_rng(20051212)
