"""Grasp geometry that the plant, the desired signals and the controllers all need.

Task axes and the grasp error on them; the object root joint's motion (`RootJointMotion`);
consistent initial states: robot joints that close every grasp at position and velocity level.

Given the object's configuration and velocity and each robot's posture guess, Newton steps on the
grasp error (minimum-norm, so the redundant posture stays near the guess) put each grasp frame on
its object frame; the joint velocities then solve J_i dq_i = (object grasp-frame velocity).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .errors import InitialStateError
from .scene import Scene

_MAX_ITERATIONS = 200
_TOLERANCE = 1e-13
_SINGULAR = 1e-6


class RootJointMotion(NamedTuple):
    """Object root joint: configuration q, body velocity v, and a = dv/dt (Pinocchio)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def object_configuration(
    scene: Scene, position: Sequence[float], rpy: Sequence[float]
) -> np.ndarray:
    """Root-joint configuration of the object from a world position [m] and roll-pitch-yaw [rad]."""
    if scene.planar:
        yaw = float(rpy[2])
        return np.array([position[0], position[1], np.cos(yaw), np.sin(yaw)])
    rotation = pin.rpy.rpyToMatrix(*map(float, rpy))
    return pin.SE3ToXYZQUAT(pin.SE3(rotation, np.asarray(position, dtype=float)))


def grasp_targets(
    scene: Scene, q_object: np.ndarray, v_object: np.ndarray
) -> list[tuple[pin.SE3, np.ndarray]]:
    """Placement and world-aligned 6D velocity of each held object frame."""
    model, data = scene.object.model, scene.object.model.createData()
    pin.forwardKinematics(model, data, q_object, v_object)
    pin.updateFramePlacements(model, data)
    targets = []
    for grasp in scene.grasps:
        f = grasp.object_frame_id_in_object
        velocity = pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED).vector
        targets.append((data.oMf[f].copy(), velocity.copy()))
    return targets


def axes_index(axes: Sequence[int]) -> slice | list[int]:
    """A slice when the task axes are contiguous (indexing gives a view), else the list."""
    axes = list(axes)
    if axes == list(range(axes[0], axes[0] + len(axes))):
        return slice(axes[0], axes[0] + len(axes))
    return axes


def task_error(current: pin.SE3, target: pin.SE3, axes: Sequence[int]) -> np.ndarray:
    """Grasp error on the task axes: position difference and rotation log, world axes."""
    return placement_error(
        current.translation, current.rotation, target.translation, target.rotation,
        list(axes), max(axes) >= 3,
    )  # fmt: skip


def placement_error(
    translation: np.ndarray,
    rotation: np.ndarray,
    translation_d: np.ndarray,
    rotation_d: np.ndarray,
    rows: slice | list[int],
    orientation: bool,
) -> np.ndarray:
    """`task_error` from the placements' parts: [p_d - p; log3(R_d R')][rows], world axes.

    `orientation` False (position-only task axes, `rows` within 0-2) skips the rotation log.
    """
    position = translation_d - translation
    if not orientation:
        return position[rows]
    return np.concatenate([position, pin.log3(rotation_d.dot(rotation.T))])[rows]


def solve_grasp(scene: Scene, i: int, target: pin.SE3, q0: np.ndarray) -> np.ndarray:
    """Joint positions of robot i that put its grasp frame on `target` (Newton, minimum norm)."""
    robot, axes = scene.robots[i], list(scene.grasps[i].task_axes)
    model, data, f = robot.model, robot.model.createData(), robot.grasp_frame_id
    q = q0.copy()
    for _ in range(_MAX_ITERATIONS):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        error = task_error(data.oMf[f], target, axes)
        if np.linalg.norm(error) < _TOLERANCE:
            return q
        J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[axes]
        step = np.linalg.lstsq(J, error, rcond=None)[0]
        q = pin.integrate(model, q, step / max(1.0, np.linalg.norm(step) / 0.5))
    raise InitialStateError(
        robot.name,
        f"cannot reach its grasp on the object (error {np.linalg.norm(error):.3g} after "
        f"{_MAX_ITERATIONS} iterations); move the base, the object or the posture guess",
    )


def _robot_velocity(
    scene: Scene, i: int, q: np.ndarray, velocity: np.ndarray, guess: np.ndarray | None
) -> np.ndarray:
    """Joint velocities of robot i whose grasp frame moves with the object.

    dq = J^+ v + Q dq_guess: the guess sets the null-space (redundant) part; minimum norm without.
    """
    robot, axes = scene.robots[i], list(scene.grasps[i].task_axes)
    model, data, f = robot.model, robot.model.createData(), robot.grasp_frame_id
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[axes]
    singular_values = np.linalg.svd(J, compute_uv=False)
    if singular_values.size < len(axes) or singular_values[-1] < _SINGULAR:
        raise InitialStateError(
            robot.name,
            f"is singular at its grasp (smallest singular value {singular_values[-1]:.2g})",
        )
    particular = np.linalg.lstsq(J, velocity[axes], rcond=None)[0]
    if guess is None:
        return particular
    null = np.eye(robot.nq) - np.linalg.pinv(J) @ J
    return particular + null @ guess


def consistent_state(
    scene: Scene,
    q_object: np.ndarray,
    v_object: np.ndarray,
    postures: Sequence[np.ndarray | None] | None = None,
    null_velocities: Sequence[np.ndarray | None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Combined (q, v) with every grasp closed, at position and velocity level.

    Args:
        scene: The built scene.
        q_object: Object root-joint configuration (see `object_configuration`).
        v_object: Object root-joint velocity (Pinocchio's convention: local axes).
        postures: Per robot, a posture guess (default: the scene's `posture`, else the reference).
        null_velocities: Per robot, joint velocities whose null-space part is kept (default: 0).

    Raises:
        InitialStateError: A robot cannot reach its grasp, or is singular there (names the robot).
    """
    q = np.zeros(scene.model.nq)
    v = np.zeros(scene.model.nv)
    targets = grasp_targets(scene, q_object, v_object)
    for i, robot in enumerate(scene.robots):
        guess = postures[i] if postures is not None else None
        if guess is None:
            spec_posture = scene.spec.robots[i].posture
            guess = np.array(spec_posture) if spec_posture is not None else robot.reference_posture
        qi = solve_grasp(scene, i, targets[i][0], np.asarray(guess, dtype=float))
        start, vstart = scene.robot_q_index[i], scene.robot_v_index[i]
        q[start : start + robot.nq] = qi
        velocity_guess = null_velocities[i] if null_velocities is not None else None
        v[vstart : vstart + robot.nq] = _robot_velocity(scene, i, qi, targets[i][1], velocity_guess)
    q[scene.object_q_index :] = q_object
    v[scene.object_v_index :] = v_object
    return q, v
