"""A human-readable summary of a built scene (the `coop-pin check` / `demo` report)."""

from __future__ import annotations

import numpy as np

from .build import Scene


def _mass(model: object) -> float:
    """Total mass of a model [kg]."""
    return float(sum(inertia.mass for inertia in model.inertias))  # type: ignore[attr-defined]


def describe_scene(scene: Scene) -> str:
    """Return a multi-line summary: robots, object, grasps, the combined model's sizes."""
    spec = scene.spec
    lines = [f"scene '{spec.name}': {spec.description}".rstrip(": ")]
    lines.append(f"  gravity {tuple(spec.gravity)} m/s^2")
    for robot, grasp in zip(scene.robots, scene.grasps, strict=True):
        base = robot.base_placement.translation
        lines.append(
            f"  robot {robot.name}: {robot.urdf_path.name}, nq = {robot.nq}, "
            f"mass {_mass(robot.model):.3f} kg, base at {np.round(base, 3).tolist()}, "
            f"grasp frame {robot.grasp_frame}, {grasp.type} grasp (O = {len(grasp.task_axes)})"
        )
    obj = scene.object
    lines.append(
        f"  object: {obj.urdf_path.name} on a {obj.root_joint} joint, "
        f"mass {_mass(obj.model):.3f} kg"
    )
    lines.append(
        f"  combined plant model: nq = {scene.model.nq}, nv = {scene.model.nv}, "
        f"{scene.model.njoints - 1} joints, {len(scene.grasps)} grasp constraints"
    )
    return "\n".join(lines)
