"""What the closed loops need of a plant and of a controller, written down once.

A plant (coop-pin's Pinocchio closed chain, MuJoCo, or a user's own) is anything with the members
of `Plant`; a controller (the paper's law, a baseline, a user's own) anything with those of
`Controller`. The sampled loop (`coop_pin.simulate.simulate_sampled`) calls, every control
period T, in this order:

1. ``plant.measure()``: each robot's readings at the instant ``plant.t``, with the torques of
   the previous period still applied (the force a wrist sensor reads then);
2. ``plant.ground_truth()``: the true state at the same instant, for the log only (None: the
   log keeps the measurements);
3. ``controller.update(q, wrench, desired, t=t)`` for every robot: the torque from its own
   readings;
4. ``plant.set_torques(torques)``, then ``plant.advance(round(T / plant.dt))``: the torques are
   held (zero-order hold) while the plant takes its steps.

A plant may also have ``applied_torques()``: each robot's torques it holds after step 4, once
saturated at its actuators' limits (coop-pin's plants clip at the URDF's effort limits); the log
then keeps them beside the commanded ones. A plant without it is taken to apply what it is
given.

Units are SI; wrenches are [fx, fy, fz, mx, my, mz], the force and moment exerted ON the robot BY
the object at the robot's grasp point.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin


class RobotMeasurement(NamedTuple):
    """One robot's sensor readings at a sample instant (never a joint velocity).

    Attributes:
        t: Time of the readings [s].
        q: Encoder joint positions [rad or m].
        wrench_in_world: Wrench on the robot by the object at the grasp point, world axes
            [fx, fy, fz, mx, my, mz] (zero moment for a point grasp) [N, N m].
        sensor_placement: Placement of the grasp (sensor) frame in the world at this instant.
    """

    t: float
    q: np.ndarray
    wrench_in_world: np.ndarray
    sensor_placement: pin.SE3

    @property
    def wrench_in_sensor(self) -> np.ndarray:
        """The same wrench in the sensor frame's axes: (R' f, R' m)."""
        return self.wrench_in_world.reshape(2, 3).dot(self.sensor_placement.rotation).ravel()


class GroundTruth(NamedTuple):
    """The true state of a plant at one instant, for logs and analysis (never for a controller).

    Attributes:
        joint_positions: Every robot's joint positions, concatenated in robot order [rad or m].
        joint_velocities: The same for the joint velocities [rad/s or m/s].
        wrenches: True wrench on each robot by the object at its grasp point, world axes (m x 6).
        object_pose: Object root pose in the world: position xyz [m], quaternion xyzw.
        object_velocity: Object root velocity, world axes: linear (of the root origin) [m/s],
            angular [rad/s].
        residual_position: Per grasp, how far the grasp is open: distance of the two points
            (point grasp) or norm of log6 of the relative placement (weld) [m, rad].
        residual_velocity: Per grasp, the norm of the relative velocity [m/s, rad/s].
    """

    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    wrenches: np.ndarray
    object_pose: np.ndarray
    object_velocity: np.ndarray
    residual_position: np.ndarray
    residual_velocity: np.ndarray


class RobotDesired(NamedTuple):
    """One robot's desired signals at one instant.

    Attributes:
        q, dq, ddq: Desired joint positions, velocities, accelerations.
        target: Desired placement of the grasp frame (world).
        dp, ddp: Desired grasp-frame velocity and acceleration on the task axes (O).
        force: Desired wrench on the robot by the object on the task axes (O) [N, N m].
        wrench: The same as a world-axes 6-vector (zeros off the task axes).
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    target: pin.SE3
    dp: np.ndarray
    ddp: np.ndarray
    force: np.ndarray
    wrench: np.ndarray


@runtime_checkable
class Plant(Protocol):
    """A simulated (or real) world of robots holding one object.

    Attributes:
        t: Current time [s].
        dt: The plant's own step [s]; a control period is a whole number of steps.
    """

    t: float

    @property
    def dt(self) -> float:
        """The plant step [s]."""
        ...

    def measure(self) -> Sequence[RobotMeasurement]:
        """Every robot's readings at `t`, with the held torques applied."""
        ...

    def ground_truth(self) -> GroundTruth | None:
        """The true state at `t` (after `measure`), or None when the plant does not expose it."""
        ...

    def set_torques(self, torques: Sequence[np.ndarray]) -> None:
        """Hold each robot's joint torques [N m] until the next call."""
        ...

    def advance(self, steps: int = 1) -> None:
        """Take `steps` plant steps with the held torques."""
        ...


@runtime_checkable
class Controller(Protocol):
    """One robot's controller: its own readings in, its joint torques out.

    `log_layout` names the controller's own signals that the log keeps beside the common ones
    (q, tau, wrench, desired); `log_values` gives them after each `update`, in that order.
    """

    name: str

    def reset(self, q: np.ndarray, t: float = 0.0) -> None:
        """Start at encoder reading `q` at time `t` [s]; required before the first `update`."""
        ...

    def update(
        self,
        q: np.ndarray,
        wrench: np.ndarray,
        desired: RobotDesired,
        *,
        frame: str = "world",
        t: float | None = None,
    ) -> np.ndarray:
        """The joint torques [N m] for the readings of one sample."""
        ...

    def log_layout(self) -> Mapping[str, tuple[int, ...]]:
        """Name -> shape of each signal `log_values` returns."""
        ...

    def log_values(self) -> Sequence[np.ndarray]:
        """The signals of the last `update`, in `log_layout`'s order."""
        ...
