"""Closed-chain gravity compensation: torques that hold robots and object still.

At rest the object needs  sum_i J_oi' lambda_i = -g_o(q_o)  (it feels -lambda_i through its grasp
frames), and robot i needs  tau_i = G_i(q_i) - J_i' lambda_i  ((1) with dq = ddq = 0). The
minimum-norm lambda (the grasp-matrix pseudo-inverse share, no internal force) is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..scene import Scene


@dataclass(frozen=True)
class HoldingSolution:
    """Torques per robot [N m] and the wrench each robot then feels (m x 6, world axes) [N, N m]."""

    torques: tuple[np.ndarray, ...]
    wrenches_in_world: np.ndarray


def _frame_jacobian(model: pin.Model, q: np.ndarray, frame: int, axes: list[int]) -> np.ndarray:
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[axes]


def gravity_compensation(scene: Scene, q: np.ndarray) -> HoldingSolution:
    """Torques that keep the closed chain at rest at the consistent configuration `q`."""
    obj = scene.object.model
    q_object = q[scene.object_q_index :]
    axes = [list(g.task_axes) for g in scene.grasps]
    grasp_map = np.vstack(
        [
            _frame_jacobian(obj, q_object, g.object_frame_id_in_object, a)
            for g, a in zip(scene.grasps, axes, strict=True)
        ]
    ).T
    gravity_object = pin.computeGeneralizedGravity(obj, obj.createData(), q_object)
    stacked = -np.linalg.pinv(grasp_map) @ gravity_object
    torques, wrenches, offset = [], np.zeros((len(scene.grasps), 6)), 0
    for i, (robot, a) in enumerate(zip(scene.robots, axes, strict=True)):
        lam = stacked[offset : offset + len(a)]
        offset += len(a)
        qi = q[scene.robot_q_index[i] : scene.robot_q_index[i] + robot.nq]
        J = _frame_jacobian(robot.model, qi, robot.grasp_frame_id, a)
        gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), qi)
        torques.append(gravity - J.T @ lam)
        wrenches[i, a] = lam
    return HoldingSolution(tuple(torques), wrenches)
