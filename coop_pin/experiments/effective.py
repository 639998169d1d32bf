"""The scene as an experiment runs it: found postures, every robot's gains, the uncertainty.

The plant step, integrator, MuJoCo grasp settings and control period are the run's too.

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
from ..scene import ControlSpec, PlantSpec, SceneSpec, UncertaintySpec
from .built import Experiment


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
    policy's with every override applied, per robot; the uncertainty, `[plant]` and `[control]`
    are the resolved ones.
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
    uncertainty = UncertaintySpec(
        parameter_scale=float(config.parameter_scale),  # type: ignore[arg-type]
        friction_estimate=float(config.friction_estimate),  # type: ignore[arg-type]
        object_offset=tuple(config.object_offset or ()),
        redundant_offset=float(config.redundant_offset),  # type: ignore[arg-type]
        object_mass_scale=float(config.object_mass_scale),  # type: ignore[arg-type]
        object_com_offset=tuple(config.object_com_offset or (0.0, 0.0, 0.0)),  # type: ignore[arg-type]
        object_inertia_scale=float(config.object_inertia_scale),  # type: ignore[arg-type]
        object_urdf=config.object_urdf or "",
    )
    plant = PlantSpec(
        dt=config.plant.step,
        integrator=str(config.plant.integrator),
        mujoco_solref=tuple(config.mujoco_solref or STIFF_SOLREF),
        mujoco_solimp=tuple(config.mujoco_solimp or STIFF_SOLIMP),
    )
    return dataclasses.replace(
        spec,
        robots=tuple(robots),
        gains={},
        uncertainty=uncertainty,
        plant=plant,
        control=ControlSpec(period=config.period),
    )
