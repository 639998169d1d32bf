"""One Pinocchio rigid constraint per grasp of a built scene.

A point grasp is a 3D point constraint (the robot's grasp point coincides with the object's frame
origin; a force, no moment), a weld a 6D constraint (force and moment). The robot is joint 1 of the
constraint, the object joint 2, and the reference frame is LOCAL_WORLD_ALIGNED, so that
`contact_force` is the wrench exerted ON the robot BY the object, at the grasp point, in world axes
(Pinocchio 4.1: M a + h = tau + J' lambda with J = J_c1 - J_c2; the test
`test_constraint_dynamics_equals_a_kkt_built_from_the_closed_forms` checks it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..scene import Grasp, Scene


@dataclass(frozen=True)
class Baumgarte:
    """Constraint stabilisation: a critically damped correction of drift (theory §4.6).

    Attributes:
        omega: Natural frequency [rad/s]; 0 disables the correction.
        zeta: Damping ratio.
    """

    omega: float = 30.0
    zeta: float = 1.0

    @property
    def kp(self) -> float:
        """Position gain omega^2 [1/s^2]."""
        return self.omega**2

    @property
    def kd(self) -> float:
        """Velocity gain 2 zeta omega [1/s]."""
        return 2.0 * self.zeta * self.omega


def grasp_constraints(
    scene: Scene, baumgarte: Baumgarte
) -> tuple[pin.StdVec_RigidConstraintModel, pin.StdVec_RigidConstraintData]:
    """Build the constraint models (robot = joint 1, object = joint 2) and their data."""
    models = pin.StdVec_RigidConstraintModel()
    datas = pin.StdVec_RigidConstraintData()
    for grasp in scene.grasps:
        robot_frame = scene.model.frames[grasp.robot_frame_id]
        object_frame = scene.model.frames[grasp.object_frame_id]
        kind = pin.ContactType.CONTACT_6D if grasp.type == "weld" else pin.ContactType.CONTACT_3D
        constraint = pin.RigidConstraintModel(
            kind,
            scene.model,
            robot_frame.parentJoint,
            robot_frame.placement,
            object_frame.parentJoint,
            object_frame.placement,
            pin.LOCAL_WORLD_ALIGNED,
        )
        constraint.name = scene.robots[grasp.robot_index].name
        constraint.setBaumgarteCorrectorParameters(
            pin.BaumgarteCorrectorParameters(baumgarte.kp, baumgarte.kd)
        )
        models.append(constraint)
        datas.append(constraint.createData())
    return models, datas


def grasp_residuals(
    model: pin.Model, data: pin.Data, grasps: Sequence[Grasp]
) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp: position and velocity residuals (norms) from kinematics at (q, v).

    `data` holds `forwardKinematics(q, v)` and `updateFramePlacements`. Point grasp: distance of
    the two grasp points and of their velocities [m, m/s]. Weld: norm of log6 of the robot-to-
    object grasp placement, and of the relative twist at the robot's grasp frame (the object
    frame's twist transported there), as Pinocchio's constraint errors define them.
    """
    lwa = pin.LOCAL_WORLD_ALIGNED
    positions, velocities = np.empty(len(grasps)), np.empty(len(grasps))
    for k, grasp in enumerate(grasps):
        robot_frame, object_frame = grasp.robot_frame_id, grasp.object_frame_id
        robot_pose, object_pose = data.oMf[robot_frame], data.oMf[object_frame]
        if grasp.type == "weld":
            relative = robot_pose.actInv(object_pose)
            position = pin.log6(relative).vector
            velocity = (
                pin.getFrameVelocity(model, data, robot_frame, pin.LOCAL)
                - relative.act(pin.getFrameVelocity(model, data, object_frame, pin.LOCAL))
            ).vector
        else:
            position = robot_pose.translation - object_pose.translation
            velocity = (
                pin.getFrameVelocity(model, data, robot_frame, lwa).linear
                - pin.getFrameVelocity(model, data, object_frame, lwa).linear
            )
        positions[k] = math.sqrt(position.dot(position))
        velocities[k] = math.sqrt(velocity.dot(velocity))
    return positions, velocities
