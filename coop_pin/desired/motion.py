"""A scene's desired motion as data turned into signals, and where a run starts.

`desired_signals(scene)` reads the scene's `[motion]` (waypoints, or a named closed-form
trajectory such as Section V's) into `DesiredSignals`; `initial_state(scene, desired)` gives a
consistent (q, v) of the whole chain off the desired motion by chosen offsets (theory §4.7).
Neither needs a plant: any simulator can start from them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import SceneError
from ..geometry import consistent_state
from ..scene import MotionSpec, Scene
from .signals import AlignLastLink, DesiredSignals, HoldPosture, Redundancy
from .trajectory import (
    MinimumJerkPlanar,
    MinimumJerkSE3,
    PlanarMotion,
    RootJointMotion,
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
    """T -> the object's desired motion: the named trajectory, or minimum-jerk waypoints."""
    motion = scene_motion(scene)
    if motion.kind != "waypoints":
        if motion.kind not in NAMED_TRAJECTORIES:
            known = ["waypoints", *sorted(NAMED_TRAJECTORIES)]
            raise SceneError(f"motion kind '{motion.kind}' unknown; use one of {known}")
        return NAMED_TRAJECTORIES[motion.kind]
    size = 3 if scene.planar else 6
    if not motion.poses or any(len(p) != size for p in motion.poses):
        raise SceneError(
            f"motion poses of a {scene.object.root_joint} object have {size} numbers "
            + ("(x, y, theta)" if scene.planar else "(x, y, z, roll, pitch, yaw)")
        )
    if scene.planar:
        return MinimumJerkPlanar(motion.times, motion.poses)
    placements = [pin.SE3(pin.rpy.rpyToMatrix(*p[3:]), np.array(p[:3])) for p in motion.poses]
    return MinimumJerkSE3(motion.times, placements)


def motion_duration(scene: Scene) -> float:
    """How long the motion takes [s]: to the last waypoint, or one period of a named one."""
    motion = scene_motion(scene)
    if motion.kind == "waypoints":
        return float(motion.times[-1]) if motion.times else 0.0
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
    scene: Scene, internal_force: float | None = None, literal_forces: bool = False
) -> DesiredSignals:
    """Every robot's desired signals along the scene's `[motion]` (theory §4.3-4.5).

    Args:
        scene: The built scene (with a `[motion]`).
        internal_force: Desired tension between the grasps [N] (default: the motion's).
        literal_forces: The paper's literal lambda_d (inconsistent in Mode A; Mode B only).
    """
    force = scene_motion(scene).internal_force if internal_force is None else internal_force
    return DesiredSignals(
        scene, motion_trajectory(scene), force, motion_redundancy(scene), literal_forces
    )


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
        object_offset: [x, y, theta] added to a planar object's desired pose (empty: none;
            Section V starts 0.03 m, -0.03 m, 0.05 rad off).
        redundant_offset: Added to each robot's last joint's desired position [rad].
        matched: Start exactly on the desired motion, at its velocity (offsets ignored);
            otherwise the robots start at rest.
        t0: The instant [s].

    Returns:
        (q, v) in the combined model's coordinates (robots first, then the object).
    """
    d0 = desired(t0)
    motion = desired.trajectory(t0)
    if isinstance(motion, PlanarMotion) and not matched and len(object_offset):
        offset = np.asarray(object_offset, dtype=float)
        root = planar_root_motion(motion._replace(pose=motion.pose + offset))
    else:
        root = desired.object_motion(t0)
    postures, velocities = [], []
    for d in d0:
        posture = d.q.copy()
        if not matched:
            posture[-1] += redundant_offset
        postures.append(posture)
        velocities.append(d.dq if matched else np.zeros_like(d.dq))
    return consistent_state(scene, root.q, root.v, postures, velocities)
