"""The scene as an experiment runs it: found postures, every robot's gains, the uncertainty.

Every table of settings (`[run]`, `[uncertainty]`, `[plant]`, `[control]`, `[sensors]`) holds
the values the run used.

`effective_spec(experiment)` is a `SceneSpec` with every value the run uses written out
(defaults included): `coop-pin describe --toml` prints it as a file that runs the same.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..control.decentralized import DecentralizedController
from ..control.gains import Gains
from ..plant.mujoco import STIFF_SOLIMP, STIFF_SOLREF
from ..scene import SceneSpec
from ..scene.spec import SETTING_TABLES
from .built import Experiment
from .config import OVERRIDES, ExperimentConfig, value_at


def gain_value(matrix: np.ndarray | float) -> Any:
    """A gain as the scene file writes it: a number (times I), a diagonal list, or a matrix."""
    array = np.asarray(matrix, dtype=float)
    if array.ndim == 0:
        return float(array)
    diagonal = np.diag(array)
    if not np.array_equal(array, np.diag(diagonal)):
        return array.tolist()
    if diagonal.size and np.all(diagonal == diagonal[0]):
        return float(diagonal[0])
    return diagonal.tolist()


def gains_table(gains: Gains) -> dict[str, Any]:
    """Every gain of a robot as scene-file values."""
    return {f.name: gain_value(getattr(gains, f.name)) for f in dataclasses.fields(gains)}


def effective_spec(experiment: Experiment) -> SceneSpec:
    """The experiment's scene with its start postures, each robot's gains and its uncertainty.

    The postures are the ones found (or given) on the desired path at t = 0; the gains are the
    policy's with every override applied, per robot; the tables of settings are the resolved
    ones.
    """
    spec, config = experiment.scene.spec, experiment.config
    postures = experiment.desired.start_postures()
    robots = []
    for i, robot in enumerate(spec.robots):
        controller = experiment.controllers[i]
        gains = (
            gains_table(controller.gains) if isinstance(controller, DecentralizedController) else {}
        )
        belief = config.belief_sources[i] if config.belief_sources else robot.belief_urdf
        posture = tuple(float(q) for q in postures[i].q)
        robots.append(dataclasses.replace(robot, posture=posture, gains=gains, belief_urdf=belief))
    tables = {name: _resolved_table(spec, config, name) for name in SETTING_TABLES}
    tables["plant"] = dataclasses.replace(
        tables["plant"],
        mujoco_solref=tuple(config.mujoco_solref or STIFF_SOLREF),
        mujoco_solimp=tuple(config.mujoco_solimp or STIFF_SOLIMP),
    )
    return dataclasses.replace(spec, robots=tuple(robots), gains={}, **tables)


def _resolved_table(spec: SceneSpec, config: ExperimentConfig, name: str) -> Any:
    """The scene's `[name]` table with the values the resolved `config` runs (`OVERRIDES`)."""
    if name == "sensors":
        return config.plant.sensors
    values = {}
    for setting, path in OVERRIDES.items():
        table, _, key = setting.partition(".")
        if table == name:
            values[key] = value_at(config, path)
    return dataclasses.replace(getattr(spec, name), **values)
