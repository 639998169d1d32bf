"""A human-readable summary of a built scene (the `coop-pin check` / `demo` report)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .build import Scene


def _mass(model: object) -> float:
    """Total mass of a model [kg]."""
    return float(sum(inertia.mass for inertia in model.inertias))  # type: ignore[attr-defined]


def _object_frames(scene: Scene) -> list[str]:
    """The object's link and operational frames (unprefixed): what a grasp can name."""
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    return [
        str(f.name).split("/", 1)[1]
        for f in scene.object.model.frames
        if f.type in kinds and "/" in str(f.name)
    ]


def _motion_lines(scene: Scene) -> list[str]:
    """The desired motion in a line or two."""
    motion = scene.spec.motion
    if motion is None:
        return ["  motion: none (add a [motion] table to run the scene)"]
    force = f"internal force {motion.internal_force:g} N, redundancy {motion.redundancy}"
    if motion.kind == "file":
        return [f"  motion: the poses of {motion.file}, {force}"]
    if motion.kind not in ("waypoints", "spline"):
        return [f"  motion: the '{motion.kind}' trajectory, {force}"]
    how = "minimum-jerk, at rest at each" if motion.kind == "waypoints" else "a spline through them"
    lines = [f"  motion: {len(motion.times)} waypoints ({how}), 0-{motion.times[-1]:g} s, {force}"]
    lines += [
        f"    t = {t:g} s: {list(p)}" for t, p in zip(motion.times, motion.poses, strict=True)
    ]
    return lines


def describe_scene(scene: Scene) -> str:
    """Return a multi-line summary: robots, object, grasps, the combined model's sizes."""
    spec = scene.spec
    lines = [f"scene '{spec.name}': {spec.description}".rstrip(": ")]
    lines.append(f"  gravity {tuple(spec.gravity)} m/s^2")
    for robot_spec, robot, grasp in zip(spec.robots, scene.robots, scene.grasps, strict=True):
        base = robot.base_placement.translation
        lines.append(
            f"  robot {robot.name}: {robot.urdf_path.name}, nq = {robot.nq}, "
            f"mass {_mass(robot.model):.3f} kg, base at {np.round(base, 3).tolist()}, "
            f"grasp frame {robot.grasp_frame}, {grasp.type} grasp (O = {len(grasp.task_axes)})"
        )
        if any(robot_spec.tool_xyz) or any(robot_spec.tool_rpy):
            xyz, rpy = list(robot_spec.tool_xyz), list(robot_spec.tool_rpy)
            lines.append(f"    tool frame at {xyz} m, rpy {rpy} rad in {robot_spec.grasp_frame}")
    obj = scene.object
    lines.append(
        f"  object: {obj.urdf_path.name} on a {obj.root_joint} joint, "
        f"mass {_mass(obj.model):.3f} kg"
    )
    lines.append(f"    frames: {', '.join(_object_frames(scene))}")
    for robot, grasp in zip(scene.robots, scene.grasps, strict=True):
        held = str(obj.model.frames[grasp.object_frame_id_in_object].name).split("/", 1)[1]
        lines.append(f"    held by {robot.name} at {held} ({grasp.type})")
    lines.extend(_motion_lines(scene))
    lines.append(
        f"  combined plant model: nq = {scene.model.nq}, nv = {scene.model.nv}, "
        f"{scene.model.njoints - 1} joints, {len(scene.grasps)} grasp constraints"
    )
    return "\n".join(lines)
