"""The per-robot controllers of a scene, built without any plant.

`make_controllers(scene, config, q0)` gives one `DecentralizedController` per robot: its own
model (M known), its grasp's task axes, the gains of `config.policy`, the regressor, theta_hat(0)
of `config.belief`, reset at the robot's joints in `q0`. Any plant can then drive them
(coop-pin's, MuJoCo's, a real robot's): see `coop_pin.interfaces` for what `update` takes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import SceneError
from ..scene import Scene
from .baselines import JointPDController
from .belief import Belief, scaled_model
from .decentralized import (
    MAX_SAMPLE_INTERVAL,
    TIMING_TOLERANCE,
    DecentralizedController,
    check_sample_clock,
    checked_sensor_rotation,
)
from .policies import GAIN_POLICIES, GainPolicy, InertiaScaledGains
from .regressor import PinocchioRegressor


@dataclass(frozen=True)
class ControllerConfig:
    """How the controllers of a scene are made.

    Attributes:
        policy: Gain policy (`PaperGains`, `InertiaScaledGains` or any object with the same
            `gains` method).
        belief: Initial parameter estimates (default: Section V's nominal model, a 43 % error).
        adaptation: False sets Gamma = 0 (the non-adaptive baseline).
        control_period: Sample period T of the discrete observer and adaptation [s].
        compiled: Run `update` through the compiled kernel (None: when it was built).
        timing_tolerance: A sample within this fraction of T of its instant is on time
            (`DecentralizedController`; docs/hardware.md).
        max_sample_interval: The longest gap since the last sample a controller integrates,
            in control periods; a longer one is refused (call `reset`).
        sensor_rotations: Robot name -> its wrist sensor's axes in the grasp frame (3 x 3
            rotation), for wrenches given with `frame="sensor"`; a robot not named has its
            sensor's axes along the grasp frame's. Kept as nested tuples.
    """

    policy: GainPolicy = field(default_factory=InertiaScaledGains)
    belief: Belief = field(default_factory=Belief)
    adaptation: bool = True
    control_period: float = 1e-3
    compiled: bool | None = None
    timing_tolerance: float = TIMING_TOLERANCE
    max_sample_interval: float = MAX_SAMPLE_INTERVAL
    sensor_rotations: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.control_period) and self.control_period > 0):
            raise SceneError(f"control_period must be > 0 [s], got {self.control_period}")
        check_sample_clock(self.timing_tolerance, self.max_sample_interval)
        rotations = {}
        for name, rotation in dict(self.sensor_rotations).items():
            R = checked_sensor_rotation(rotation, name)
            rotations[name] = tuple(map(tuple, np.eye(3) if R is None else R.tolist()))
        object.__setattr__(self, "sensor_rotations", rotations)

    @classmethod
    def for_scene(cls, scene: Scene, **settings) -> ControllerConfig:
        """The configuration with the gain policy the scene names (`SceneSpec.gain_policy`)."""
        name = scene.spec.gain_policy
        if name not in GAIN_POLICIES:
            raise SceneError(f"gain policy '{name}' unknown; use one of {sorted(GAIN_POLICIES)}")
        settings.setdefault("policy", GAIN_POLICIES[name]())
        return cls(**settings)


def make_controllers(
    scene: Scene,
    config: ControllerConfig,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    t0: float = 0.0,
) -> list[DecentralizedController]:
    """One controller per robot of `scene`, reset at its joints of the combined `q0`.

    Args:
        scene: The built scene.
        config: Gains, belief, adaptation, control period, sample clock, sensor mountings.
        q0: Combined initial configuration (robots first, as `coop_pin.geometry.consistent_state`
            returns it); each controller's gains that depend on the start (K = kappa M(q0)) and
            its observer start there (qh(0) = q(0)).
        v0: Combined initial velocity: when given, the observers start matched (ph(0) = dq(0));
            otherwise ph(0) = 0 (theory §4.7).
        t0: Time of the first sample [s].
    """
    names = [robot.name for robot in scene.robots]
    unknown = sorted(set(config.sensor_rotations) - set(names))
    if unknown:
        raise SceneError(
            f"sensor_rotations names robot(s) {unknown} the scene does not have; use {names}"
        )
    controllers = []
    for i, robot in enumerate(scene.robots):
        start = scene.robot_q_index[i]
        q_i = np.asarray(q0[start : start + robot.nq], dtype=float)
        axes = scene.grasps[i].task_axes
        regressor = PinocchioRegressor(robot.model)
        gains = config.policy.gains(robot, axes, regressor, q_i)
        if not config.adaptation:
            gains = gains.without_adaptation()
        controller = DecentralizedController(
            robot, axes, gains, regressor, config.belief.initial_estimate(scene, i, regressor),
            config.control_period, config.compiled, timing_tolerance=config.timing_tolerance,
            max_sample_interval=config.max_sample_interval,
            sensor_rotation=config.sensor_rotations.get(robot.name),
        )  # fmt: skip
        v_start = scene.robot_v_index[i]
        ph = None if v0 is None else v0[v_start : v_start + robot.nq]
        controller.reset(q_i, t0, ph=ph)
        controllers.append(controller)
    return controllers


def make_pd_controllers(
    scene: Scene,
    q0: np.ndarray,
    belief: Belief | None = None,
    bandwidth: float = 20.0,
    control_period: float = 1e-3,
) -> list[JointPDController]:
    """The classic baseline per robot: joint PD, gravity compensation on the believed model.

    Kp = w^2 diag M(q0) and Kd = 2 w diag M(q0) (critically damped joints of bandwidth w
    [rad/s]); the gravity model is the belief's (`Belief.parameter_scale`; sources are not
    read here).
    """
    belief = belief or Belief()
    controllers = []
    for i, robot in enumerate(scene.robots):
        start = scene.robot_q_index[i]
        q_i = np.asarray(q0[start : start + robot.nq], dtype=float)
        inertia = np.diag(pin.crba(robot.model, robot.model.createData(), q_i)).copy()
        believed = replace(robot, model=scaled_model(robot.model, belief.parameter_scale))
        controller = JointPDController(
            believed, scene.grasps[i].task_axes, bandwidth**2 * inertia, 2 * bandwidth * inertia,
            control_period,
        )  # fmt: skip
        controller.reset(q_i)
        controllers.append(controller)
    return controllers
