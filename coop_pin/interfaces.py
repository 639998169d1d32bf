"""What the closed loops need of a plant and of a controller, written down once.

A plant (coop-pin's Pinocchio closed chain, MuJoCo, or a user's own) is anything with the members
of `Plant`; a controller (the paper's law, a baseline, a user's own) anything with those of
`Controller`. The sampled loop (`coop_pin.simulate.simulate_sampled`) calls, every control
period T, in this order:

1. ``plant.measure()``: each robot's readings at the instant ``plant.t``, with the torques of
   the previous period still applied (the force a wrist sensor reads then);
2. ``plant.ground_truth()``, when the plant has it: the true state at the same instant, for
   the log only;
3. ``controller.update(q, wrench, desired, t=t)`` for every robot: the torque from its own
   readings;
4. ``plant.set_torques(torques)``, then ``plant.advance(round(T / plant.dt))``: the torques are
   held (zero-order hold) while the plant takes its steps.

Members a plant or a controller may also have are named in each class's docstring. A member
that raises inside the loop ends the run "failed" with every sample before it (the result's
`fault` names the error, the sample and the time; `coop_pin.simulate.RunFault`).

Units are SI; wrenches are [fx, fy, fz, mx, my, mz], the force and moment exerted ON the robot BY
the object at the robot's grasp point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin


class RobotMeasurement(NamedTuple):
    """One robot's sensor readings at a sample instant (never a joint velocity).

    Attributes:
        t: Time of the readings [s].
        q: Encoder joint positions [rad or m].
        wrench_in_world: Wrench on the robot by the object at the grasp point, world axes
            [fx, fy, fz, mx, my, mz] (zero moment for a point grasp) [N, N m]. A sensor that
            reads in its own axes: give its reading to the controller with `frame="sensor"`.
    """

    t: float
    q: np.ndarray
    wrench_in_world: np.ndarray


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
    """A simulated (or real) world of robots holding one object: what the loop needs of it.

    Five members, plain arrays in and out (`examples/own_plant.py` is one in 20 lines). A
    plant may also have, and the loop and `coop_pin.experiments` then use:

    - ``reset(q, v)``: start from the combined state (robots in scene order, then the object's
      root joint), called by the experiment with its initial state;
    - ``ground_truth() -> GroundTruth``: the true state after `measure`, for the log (without
      it the log keeps the readings, and the metrics that need the truth are null);
    - ``applied_torques() -> list of arrays``: the torques held after the last `set_torques`,
      once saturated at the actuators' limits (without it: what it was given).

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

    def set_torques(self, torques: Sequence[np.ndarray]) -> None:
        """Hold each robot's joint torques [N m] until the next call."""
        ...

    def advance(self, steps: int = 1) -> None:
        """Take `steps` plant steps with the held torques."""
        ...


@runtime_checkable
class Controller(Protocol):
    """One robot's controller: its own readings in, its joint torques out.

    `examples/own_controller.py` is one in 15 lines. A controller may also have
    ``log_layout() -> {name: shape}`` and ``log_values() -> [arrays]`` (its own signals of the
    last `update`, in that order): the log then keeps them beside the common ones (q, tau,
    wrench, desired).

    Attributes:
        name: The robot's name (the log's prefix of its columns).
    """

    name: str

    def reset(self, q: np.ndarray, t: float = 0.0) -> None:
        """Start at encoder reading `q` at time `t` [s]; required before the first `update`."""
        ...

    def update(
        self, q: np.ndarray, wrench: np.ndarray, desired: RobotDesired, *, t: float
    ) -> np.ndarray:
        """The joint torques [N m] from the readings of the sample at time `t` [s].

        `wrench`: on the robot by the object at its grasp point, world axes [N, N m]. The
        paper's law (`DecentralizedController`) also takes the wrench in its sensor's axes
        (`frame="sensor"`), integrates a late sample over its true interval, and refuses an
        early or repeated one (`cp.errors.SampleTimingError`) or a bad reading
        (`cp.errors.MeasurementError`) without changing its state (docs/hardware.md).
        """
        ...
