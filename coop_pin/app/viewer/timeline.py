"""What a playback shows at each frame, computed from the log: placements, arrows, plotted series.

Per frame: the world placement of every visual geometry object at the measured configuration
(robots' q, the object's pose) and at the desired one (robots' q_d, the object's desired pose),
which the page draws as the ghosts; per robot the grasp point and the force it applies on the
object, measured and desired (the log's wrenches are on the robot by the object: negated here).
The plotted series are the object's position error p - p_d, its orientation error (the rotation
vector of R R_d^T; in a planar scene its z component, the yaw error), and each robot's force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...scene import Scene
from .frames import Frames

_AXES = ("x", "y", "z")
_AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")


@dataclass(frozen=True)
class Timeline:
    """Per frame (first axis): placements (xyz + quaternion xyzw) and arrows, world axes."""

    times: np.ndarray
    placements: np.ndarray
    placements_d: np.ndarray
    grasp_points: np.ndarray
    forces: np.ndarray
    forces_d: np.ndarray
    robot_ghosts: bool


@dataclass(frozen=True)
class Series:
    """One plotted line: its label, colour, whether dashed (desired), its values per frame."""

    label: str
    color: str
    dashed: bool
    values: np.ndarray


@dataclass(frozen=True)
class Panel:
    """One plot: a title with its unit, and its lines."""

    title: str
    series: tuple[Series, ...]


def object_configuration(scene: Scene, pose: np.ndarray) -> np.ndarray:
    """Root-joint configuration from a logged pose (xyz + quaternion xyzw)."""
    if scene.planar:
        yaw = 2.0 * np.arctan2(pose[5], pose[6])
        return np.array([pose[0], pose[1], np.cos(yaw), np.sin(yaw)])
    return pose.copy()


def configuration(scene: Scene, arrays: dict[str, np.ndarray], k: int, desired: bool) -> np.ndarray:
    """The combined q of sample k: measured, or desired (q_d and the desired pose)."""
    q = np.zeros(scene.model.nq)
    joints = "q_d" if desired and has_desired_joints(scene, arrays) else "q"
    for robot, start in zip(scene.robots, scene.robot_q_index, strict=True):
        q[start : start + robot.nq] = arrays[f"{robot.name}.{joints}"][k]
    pose = arrays["object.pose_d" if desired else "object.pose"][k]
    q[scene.object_q_index :] = object_configuration(scene, pose)
    return q


def has_desired_joints(scene: Scene, arrays: dict[str, np.ndarray]) -> bool:
    """Whether the log holds every robot's desired joints q_d (runs of coop-pin do)."""
    return all(f"{r.name}.q_d" in arrays for r in scene.robots)


def _placements(scene: Scene, data: pin.Data, geometry: pin.GeometryData, q: np.ndarray):
    """Each visual geometry object's placement (xyz + quaternion xyzw) at q."""
    pin.forwardKinematics(scene.model, data, q)
    pin.updateGeometryPlacements(scene.model, data, scene.visual_model, geometry)
    return np.array([pin.SE3ToXYZQUAT(placement) for placement in geometry.oMg])


def timeline(scene: Scene, arrays: dict[str, np.ndarray], frames: Frames) -> Timeline:
    """The placements and arrows of each frame."""
    data, geometry = scene.model.createData(), scene.visual_model.createData()
    placements, placements_d, points = [], [], []
    for k in frames.indices:
        q, q_d = (configuration(scene, arrays, k, desired) for desired in (False, True))
        placements.append(_placements(scene, data, geometry, q))
        pin.updateFramePlacements(scene.model, data)
        points.append([data.oMf[grasp.robot_frame_id].translation for grasp in scene.grasps])
        placements_d.append(_placements(scene, data, geometry, q_d))
    forces, forces_d = (
        np.stack([-arrays[f"{r.name}.{key}"][frames.indices, :3] for r in scene.robots], axis=1)
        for key in ("wrench", "wrench_d")
    )
    return Timeline(
        frames.times, np.array(placements), np.array(placements_d), np.array(points), forces,
        forces_d, has_desired_joints(scene, arrays),
    )  # fmt: skip


def orientation_error(pose: np.ndarray, pose_d: np.ndarray) -> np.ndarray:
    """Per sample, the rotation vector of R R_d^T [rad] (world axes)."""
    rows = []
    for a, b in zip(pose, pose_d, strict=True):
        rotation = pin.Quaternion(a[6], *a[3:6]).matrix()
        rotation_d = pin.Quaternion(b[6], *b[3:6]).matrix()
        rows.append(pin.log3(rotation @ rotation_d.T))
    return np.array(rows)


def panels(scene: Scene, arrays: dict[str, np.ndarray], frames: Frames) -> list[Panel]:
    """The plots beside the 3D view: object errors, then one per robot (desired dashed)."""
    axes = (0, 1) if scene.planar else (0, 1, 2)
    pose, pose_d = arrays["object.pose"][frames.indices], arrays["object.pose_d"][frames.indices]
    position = 1e3 * (pose[:, :3] - pose_d[:, :3])
    angle = np.degrees(orientation_error(pose, pose_d))
    turns = (2,) if scene.planar else (0, 1, 2)
    result = [
        Panel("object position error p - p_d [mm]", _lines(position, axes, "e", False)),
        Panel("object orientation error [deg]", _lines(angle, turns, "θ", False)),
    ]
    for robot in scene.robots:
        measured = -arrays[f"{robot.name}.wrench"][frames.indices, :3]
        desired = -arrays[f"{robot.name}.wrench_d"][frames.indices, :3]
        lines = _lines(desired, axes, "f_d", True) + _lines(measured, axes, "f", False)
        result.append(Panel(f"force of {robot.name} on the object [N]", lines))
    return result


def _lines(values: np.ndarray, axes: tuple[int, ...], name: str, dashed: bool):
    """One series per axis, coloured by axis."""
    return tuple(Series(f"{name}_{_AXES[a]}", _AXIS_COLORS[a], dashed, values[:, a]) for a in axes)


@dataclass(frozen=True)
class Readout:
    """A number shown at the current time: its label, unit and value per frame."""

    label: str
    unit: str
    values: np.ndarray


def readouts(scene: Scene, arrays: dict[str, np.ndarray], frames: Frames) -> list[Readout]:
    """The errors read out at the current time: the object's, then each robot's force error."""
    pose, pose_d = arrays["object.pose"][frames.indices], arrays["object.pose_d"][frames.indices]
    result = [
        Readout("|p - p_d|", "mm", 1e3 * np.linalg.norm(pose[:, :3] - pose_d[:, :3], axis=1)),
        Readout(
            "|θ err|", "deg", np.degrees(np.linalg.norm(orientation_error(pose, pose_d), axis=1))
        ),
    ]
    for robot in scene.robots:
        force = arrays[f"{robot.name}.wrench"][frames.indices, :3]
        force_d = arrays[f"{robot.name}.wrench_d"][frames.indices, :3]
        error = np.linalg.norm(force - force_d, axis=1)
        result.append(Readout(f"{robot.name} |f - f_d|", "N", error))
    return result
