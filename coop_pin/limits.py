"""What the desired motion asks of each joint, against the URDF's limits (`coop-pin check`).

Along the desired motion each robot i must give, by (1) solved for tau with the desired signals
(theory §7, item 12),

    tau_i = M_i(q_d) ddq_d + C_i(q_d, dq_d) dq_d + D_i dq_d + G_i(q_d) - J_i'(q_d) lambda_di,

its inverse dynamics along its desired joint path plus the torque that holds the desired wrench
lambda_di on the robot by the object at its grasp point (world axes, the frame's
LOCAL_WORLD_ALIGNED Jacobian). A joint whose |tau| passes its effort limit would saturate while
tracking exactly: the payload is too heavy (or the motion too fast) for the arms. The desired
joint positions and velocities are compared with the position and velocity limits too (a
converted `continuous` joint has no position limit; a velocity limit of 0, absent or infinite
is none).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .errors import LimitExceeded
from .interfaces import RobotDesired
from .scene import Scene, friction_vector


class JointDemand(NamedTuple):
    """One robot's largest demand along the motion, on the joint nearest its effort limit.

    Attributes:
        robot: The robot's name.
        torque_peak: Per joint, the largest |tau| of the motion [N m or N].
        joint: The joint whose peak is the largest share of its limit (or the largest peak
            when no joint is limited).
        peak: That joint's peak [N m or N].
        limit: Its effort limit (inf: unlimited).
    """

    robot: str
    torque_peak: np.ndarray
    joint: str
    peak: float
    limit: float


def holding_torques(
    scene: Scene, i: int, desired: RobotDesired, data: pin.Data | None = None
) -> np.ndarray:
    """Robot i's joint torques that follow `desired` exactly while it holds its desired wrench.

    (1) solved for tau with q, dq, ddq and lambda the desired ones (theory §7, item 12).
    """
    robot = scene.robots[i]
    model = robot.model
    data = data or model.createData()
    q, dq = desired.q, desired.dq
    start = scene.robot_v_index[i]
    friction = friction_vector(scene)[start : start + robot.nq]
    tau = pin.rnea(model, data, q, dq, desired.ddq) + friction * dq
    jacobian = pin.computeFrameJacobian(
        model, data, q, robot.grasp_frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    return tau - jacobian.T @ desired.wrench


def check_joint_limits(
    scene: Scene,
    times: Sequence[float] | np.ndarray,
    path: Sequence[Sequence[RobotDesired]],
    torque_limits: bool = True,
) -> list[JointDemand]:
    """Each robot's torque demand along `path` (one tuple of RobotDesired per time).

    Raises:
        LimitExceeded: The first (in time) joint whose desired position leaves its range, whose
            desired speed passes its velocity limit, or whose torque passes its effort limit
            (when the plant saturates at them, `torque_limits`): names robot, joint, value,
            limit and time.
    """
    demands = []
    for i, robot in enumerate(scene.robots):
        model, data = robot.model, robot.model.createData()
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        limit, speed_limit = robot.effort_limits, robot.velocity_limits
        peak = np.zeros(robot.nq)
        for t, sample in zip(times, path, strict=True):
            q = sample[i].q
            _check_range(robot.name, robot.joint_names, q, lower, upper, float(t))
            _check_speed(robot.name, robot.joint_names, sample[i].dq, speed_limit, float(t))
            tau = np.abs(holding_torques(scene, i, sample[i], data))
            over = np.flatnonzero(tau > limit)
            if over.size and torque_limits:
                j = int(over[0])
                name = robot.joint_names[j]
                raise LimitExceeded(robot.name, name, "torque", tau[j], limit[j], float(t))
            np.maximum(peak, tau, out=peak)
        share = np.where(np.isfinite(limit), peak / limit, 0.0)
        worst = int(np.argmax(share)) if share.any() else int(np.argmax(peak))
        name = robot.joint_names[worst]
        demands.append(JointDemand(robot.name, peak, name, float(peak[worst]), limit[worst]))
    return demands


def _check_range(
    robot: str,
    joints: Sequence[str],
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    t: float,
) -> None:
    """Raise `LimitExceeded` for the first joint of q outside [lower, upper]."""
    outside = np.flatnonzero((q < lower) | (q > upper))
    if outside.size:
        j = int(outside[0])
        bound = lower[j] if q[j] < lower[j] else upper[j]
        raise LimitExceeded(robot, joints[j], "position", float(q[j]), float(bound), t)


def _check_speed(
    robot: str, joints: Sequence[str], dq: np.ndarray, limit: np.ndarray, t: float
) -> None:
    """Raise `LimitExceeded` for the first joint of dq faster than its velocity limit."""
    over = np.flatnonzero(np.abs(dq) > limit)
    if over.size:
        j = int(over[0])
        raise LimitExceeded(robot, joints[j], "velocity", float(abs(dq[j])), float(limit[j]), t)


def describe_demands(demands: Sequence[JointDemand]) -> list[str]:
    """One report line per robot: its joint nearest its effort limit, and the share it uses."""
    lines = []
    for d in demands:
        if np.isfinite(d.limit):
            lines.append(
                f"  {d.robot}: torques along the motion within the effort limits ({d.joint} "
                f"needs up to {d.peak:.3g} of {d.limit:.3g} N m, {d.peak / d.limit:.0%})"
            )
        else:
            lines.append(
                f"  {d.robot}: no effort limits in the URDF ({d.joint} needs up to "
                f"{d.peak:.3g} N m along the motion)"
            )
    return lines
