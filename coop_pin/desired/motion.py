"""A scene's desired motion as data turned into signals, and where a run starts.

`desired_signals(scene)` reads the scene's `[motion]` (waypoints, a spline through them or
through a pose file's samples, or a named closed-form trajectory such as Section V's) into
`DesiredSignals`; `initial_state(scene, desired)` gives a
consistent (q, v) of the whole chain off the desired motion by chosen offsets (theory §4.7).
Neither needs a plant: any simulator can start from them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from ..errors import SceneError
from ..geometry import consistent_state
from ..scene import MotionSpec, Scene
from ..scene.pose_file import read_pose_file
from ..scene.spec import WAYPOINT_KINDS, check_object_offset
from .signals import AlignLastLink, DesiredSignals, HoldPosture, Redundancy
from .spline import Ends
from .trajectory import (
    MinimumJerkPlanar,
    MinimumJerkSE3,
    PlanarMotion,
    RootJointMotion,
    SplinePlanar,
    SplineSE3,
    paper_trajectory,
    planar_root_motion,
)

Trajectory = Callable[[float], PlanarMotion | RootJointMotion]

# closed-form trajectories a scene's [motion] can name with `kind`, and their periods [s]
NAMED_TRAJECTORIES: dict[str, Trajectory] = {"paper": paper_trajectory}
NAMED_PERIODS: dict[str, float] = {"paper": 4.0}


def scene_motion(scene: Scene) -> MotionSpec:
    """The scene's `[motion]`; raises `SceneError` (with the fix) when it has none."""
    if scene.spec.motion is None:
        raise SceneError(
            f"scene '{scene.spec.name}' has no desired motion; add a [motion] table "
            "(times, poses) to its file"
        )
    return scene.spec.motion


def motion_trajectory(scene: Scene) -> Trajectory:
    """T -> the object's desired motion: a named one, waypoints, a spline, a file's spline.

    Raises:
        SceneError: An unknown kind, or poses that do not fit the object.
        MotionFileError: The pose file of kind "file" is missing or wrong (names the place).
    """
    motion = scene_motion(scene)
    if motion.kind in NAMED_TRAJECTORIES:
        return NAMED_TRAJECTORIES[motion.kind]
    if motion.kind == "file":
        series = read_pose_file(motion.file, scene.object.root_joint)
        times, poses = series.times.tolist(), series.poses.tolist()
        return _through_poses(scene, "spline", times, poses, (), "free")
    if motion.kind not in WAYPOINT_KINDS:
        known = [*WAYPOINT_KINDS, "file", *sorted(NAMED_TRAJECTORIES)]
        raise SceneError(f"motion kind '{motion.kind}' unknown; use one of {known}")
    return _through_poses(scene, motion.kind, motion.times, motion.poses, motion.velocities)


def _through_poses(
    scene: Scene,
    kind: str,
    times: Sequence[float],
    poses: Sequence[Sequence[float]],
    velocities: Sequence[Sequence[float]],
    ends: Ends = "rest",
) -> Trajectory:
    """Minimum-jerk segments ("waypoints") or the spline (theory §4.3.1) through the poses."""
    size = 3 if scene.planar else 6
    if not len(poses) or any(len(p) != size for p in poses):
        raise SceneError(
            f"motion poses of a {scene.object.root_joint} object have {size} numbers "
            + ("(x, y, theta)" if scene.planar else "(x, y, z, roll, pitch, yaw)")
        )
    given = velocities if len(velocities) else None
    if scene.planar:
        if kind == "waypoints":
            return MinimumJerkPlanar(times, poses)
        return SplinePlanar(times, poses, given, ends)
    placements = [pin.SE3(pin.rpy.rpyToMatrix(*p[3:]), np.array(p[:3])) for p in poses]
    if kind == "waypoints":
        return MinimumJerkSE3(times, placements)
    return SplineSE3(times, placements, given, ends)


def motion_duration(scene: Scene) -> float:
    """How long the motion takes [s]: to the last pose (or sample), or one named period."""
    motion = scene_motion(scene)
    if motion.kind in WAYPOINT_KINDS:
        return float(motion.times[-1]) if motion.times else 0.0
    if motion.kind == "file":
        return float(read_pose_file(motion.file, scene.object.root_joint).times[-1])
    motion_trajectory(scene)  # names the kinds there are when this one is unknown
    return NAMED_PERIODS[motion.kind]


def motion_redundancy(scene: Scene) -> Redundancy:
    """How the redundant joints move: held at the start posture, or aligned (planar)."""
    motion = scene_motion(scene)
    if motion.redundancy == "hold":
        return HoldPosture()
    if motion.redundancy != "align":
        raise SceneError(f"motion redundancy '{motion.redundancy}' unknown; use 'hold' or 'align'")
    if len(motion.align_offsets) != len(scene.robots):
        raise SceneError("redundancy 'align' needs align_offsets, one per robot [rad]")
    return AlignLastLink(tuple(motion.align_offsets))


def desired_signals(
    scene: Scene,
    internal_force: float | None = None,
    literal_forces: bool = False,
    believed_object: pin.Model | None = None,
) -> DesiredSignals:
    """Every robot's desired signals along the scene's `[motion]` (theory §4.3-4.5).

    Args:
        scene: The built scene (with a `[motion]`).
        internal_force: Desired tension between the grasps [N] (default: the motion's).
        literal_forces: The paper's literal lambda_d (inconsistent in Mode A; Mode B only).
        believed_object: The object model the desired forces use
            (`coop_pin.scene.object_belief.believed_object_model`); None: the true one.
    """
    force = scene_motion(scene).internal_force if internal_force is None else internal_force
    return DesiredSignals(
        scene, motion_trajectory(scene), force, motion_redundancy(scene), literal_forces,
        believed_object,
    )  # fmt: skip


def initial_state(
    scene: Scene,
    desired: DesiredSignals,
    object_offset: Sequence[float] = (),
    redundant_offset: float = 0.0,
    matched: bool = False,
    t0: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A consistent (q, v) of the whole chain near the desired motion at t0 (theory §4.7).

    Args:
        scene: The built scene.
        desired: Its desired signals.
        object_offset: Added to the object's desired pose (empty: none): [x, y, theta] for a
            planar object (Section V starts 0.03 m, -0.03 m, 0.05 rad off); [x, y, z, roll,
            pitch, yaw] for a free one (the position added, the rotation applied before the
            desired one, in world axes) [m, rad].
        redundant_offset: Added to each robot's last joint's desired position [rad].
        matched: Start exactly on the desired motion, at its velocity (offsets ignored);
            otherwise the robots start at rest.
        t0: The instant [s].

    Returns:
        (q, v) in the combined model's coordinates (robots first, then the object).

    Raises:
        InvalidValue: An offset of another size than the object's pose.
    """
    d0 = desired(t0)
    motion = desired.trajectory(t0)
    check_object_offset(tuple(object_offset), scene.spec.object.root_joint, "object_offset")
    offset = np.asarray(object_offset, dtype=float)
    if isinstance(motion, PlanarMotion) and not matched and offset.size:
        root = planar_root_motion(motion._replace(pose=motion.pose + offset))
    else:
        root = desired.object_motion(t0)
        if not matched and offset.size:
            root = root._replace(q=_offset_free_pose(root.q, offset))
    postures, velocities = [], []
    for d in d0:
        posture = d.q.copy()
        if not matched:
            posture[-1] += redundant_offset
        postures.append(posture)
        velocities.append(d.dq if matched else np.zeros_like(d.dq))
    return consistent_state(scene, root.q, root.v, postures, velocities)


def _offset_free_pose(q: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """A free flyer's (x, y, z, quaternion) moved by [x, y, z, roll, pitch, yaw] (world axes)."""
    placement = pin.XYZQUATToSE3(q)
    rotation = pin.rpy.rpyToMatrix(*offset[3:]) @ placement.rotation
    return pin.SE3ToXYZQUAT(pin.SE3(rotation, placement.translation + offset[:3]))
