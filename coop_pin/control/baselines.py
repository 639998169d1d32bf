"""A classic law to compare the paper's against, written to the `Controller` protocol.

`JointPDController`: joint-space PD on the desired joint motion, gravity compensation on the
nominal (believed) model, and the desired wrench fed forward through J':

    tau = Kp (q_d - q) + Kd (dq_d - dq_f) + G_hat(q) - J' lambda_d

(the wrench the robot must exert on the object is the opposite of lambda_d, the wrench on the
robot by the object). It has no velocity sensor either: dq_f is the encoders' backward
difference, filtered by a first-order low-pass of time constant `velocity_filter`. It does not
adapt and ignores the measured wrench (no force feedback), which is what the paper's law adds.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import ControllerNotReset, MeasurementError
from ..geometry import axes_index
from ..interfaces import RobotDesired
from ..robots import RobotModel


class JointPDController:
    """Joint PD + gravity compensation (nominal model) + J' feedforward of the desired wrench.

    Args:
        robot: The robot as the controller believes it (its gravity torque is compensated).
        task_axes: The grasp's task axes (rows of the world-aligned 6D frame Jacobian).
        stiffness: Kp per joint or one value [N m/rad].
        damping: Kd per joint or one value [N m s/rad].
        control_period: T [s].
        velocity_filter: Time constant of the velocity estimate's low-pass [s].
    """

    def __init__(
        self,
        robot: RobotModel,
        task_axes: tuple[int, ...] | list[int],
        stiffness: float | np.ndarray,
        damping: float | np.ndarray,
        control_period: float = 1e-3,
        velocity_filter: float = 5e-3,
    ) -> None:
        n = robot.nq
        self.name, self.robot, self.model = robot.name, robot, robot.model
        self.data = robot.model.createData()
        self.rows = axes_index(task_axes)
        self.Kp = np.broadcast_to(np.asarray(stiffness, dtype=float), (n,)).copy()
        self.Kd = np.broadcast_to(np.asarray(damping, dtype=float), (n,)).copy()
        self.dt = float(control_period)
        self.smoothing = self.dt / (self.dt + velocity_filter)  # discrete first-order low-pass
        self._q_last: np.ndarray | None = None
        self.velocity = np.zeros(n)

    def reset(self, q: np.ndarray, t: float = 0.0) -> None:
        """Start at encoder reading q (velocity estimate 0)."""
        self._q_last = np.array(q, dtype=float)
        self.velocity = np.zeros(self.robot.nq)

    def update(
        self,
        q: np.ndarray,
        wrench: np.ndarray,
        desired: RobotDesired,
        *,
        frame: str = "world",
        t: float | None = None,
    ) -> np.ndarray:
        """The torque for this sample's encoder reading (the wrench is not fed back)."""
        if self._q_last is None:
            raise ControllerNotReset(self.name)
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not math.isfinite(q.dot(q)):
            raise MeasurementError(f"controller of robot '{self.name}': q must be finite, n values")
        difference = (q - self._q_last) / self.dt
        self.velocity = self.velocity + self.smoothing * (difference - self.velocity)
        self._q_last = q.copy()
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q)
        pin.computeJointJacobians(self.model, self.data, q)
        J = pin.getFrameJacobian(
            self.model, self.data, self.robot.grasp_frame_id, pin.LOCAL_WORLD_ALIGNED
        )[self.rows]
        return (
            self.Kp * (desired.q - q)
            + self.Kd * (desired.dq - self.velocity)
            + gravity
            - J.T.dot(desired.force)
        )

    def log_layout(self) -> dict[str, tuple[int, ...]]:
        """The velocity estimate is the one signal of its own the log keeps."""
        return {"dq_f": (self.robot.nq,)}

    def log_values(self) -> list[np.ndarray]:
        """The filtered velocity estimate of the last `update`."""
        return [self.velocity.copy()]
