"""What a controller believes about its robot's parameters at the start: theta_hat(0).

The law knows M (Assumption 3) and adapts the Coriolis, gravity and friction parameters from an
initial estimate. `Belief` says where that estimate comes from: the true model's inertias scaled
by `parameter_scale` (Section V: the true robot is 0.7 times the nominal one, so the nominal
estimate is the true one times 1/0.7, a 43 % error), or a URDF of the same robot as the
controller believes it; and the initial friction estimate. `Belief.exact()` starts from the
true parameters, and says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import SceneError
from ..robots import load_robot
from ..scene import Scene, friction_vector
from ..scene.spec import NOMINAL_SCALE
from .regressor import PinocchioRegressor


def scaled_model(model: pin.Model, factor: float) -> pin.Model:
    """A copy of `model` with every mass and rotational inertia multiplied by `factor`."""
    scaled = model.copy()
    for j in range(1, scaled.njoints):
        inertia = scaled.inertias[j]
        scaled.inertias[j] = pin.Inertia(
            inertia.mass * factor, inertia.lever, inertia.inertia * factor
        )
    return scaled


@dataclass(frozen=True)
class Belief:
    """The controllers' initial parameter estimates.

    Attributes:
        parameter_scale: theta_hat(0) from the true model's inertias times this (1: exact;
            the default 1/0.7 is Section V's nominal model, a 43 % error).
        sources: Per robot, a URDF of the same robot as its controller believes it (its C/G
            parameters give theta_hat(0)); overrides `parameter_scale`; empty (or "" for a
            robot): use the scale.
        friction_estimate: Initial viscous friction estimate of every joint [N m s/rad].
    """

    parameter_scale: float = NOMINAL_SCALE
    sources: tuple[str, ...] = ()
    friction_estimate: float = 0.0

    def __post_init__(self) -> None:
        if not all(isinstance(source, str) for source in self.sources):
            raise SceneError("belief sources must be URDF paths, one per robot")
        if not (np.isfinite(self.parameter_scale) and self.parameter_scale > 0):
            raise SceneError(f"parameter_scale must be > 0, got {self.parameter_scale}")
        if not (np.isfinite(self.friction_estimate) and self.friction_estimate >= 0):
            raise SceneError(f"friction_estimate must be >= 0, got {self.friction_estimate}")

    @classmethod
    def exact(cls) -> Belief:
        """theta_hat(0) = theta: the controllers start from the true C/G parameters."""
        return cls(parameter_scale=1.0)

    def initial_estimate(self, scene: Scene, i: int, regressor: PinocchioRegressor) -> np.ndarray:
        """theta_hat(0) of robot i's controller (base C/G parameters, then friction)."""
        if self.sources:
            if len(self.sources) != len(scene.robots):
                raise SceneError(
                    f"belief sources: {len(self.sources)} given, one per robot needed "
                    f"({len(scene.robots)})"
                )
        if self.sources and self.sources[i]:
            believed = _belief_model(scene, i, self.sources[i])
        else:
            believed = scaled_model(scene.robots[i].model, self.parameter_scale)
        return regressor.parameters(believed, self.friction_estimate)


def true_parameters(scene: Scene, i: int, regressor: PinocchioRegressor) -> np.ndarray:
    """Theta of robot i's true plant: its base C/G parameters and its true viscous friction."""
    start, robot = scene.robot_v_index[i], scene.robots[i]
    friction = friction_vector(scene)[start : start + robot.nq]
    return regressor.parameters(robot.model, friction)


def _belief_model(scene: Scene, i: int, source: str) -> pin.Model:
    """Robot i loaded from `source` at its scene placement (the controller's belief)."""
    spec, robot = scene.spec.robots[i], scene.robots[i]
    belief = load_robot(
        source,
        name=robot.name,
        grasp_frame=spec.grasp_frame,
        base_placement=robot.base_placement,
        locked_joints=spec.locked_joints,
        package_dirs=spec.package_dirs or None,
        gravity=scene.spec.gravity,
    )
    if belief.model.nq != robot.nq or belief.joint_names != robot.joint_names:
        raise SceneError(
            f"robot '{robot.name}': the belief URDF {source} has joints {belief.joint_names}, "
            f"the plant's are {robot.joint_names}; it must describe the same robot"
        )
    return belief.model
