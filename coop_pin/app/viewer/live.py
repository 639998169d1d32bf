"""The run drawn into a live meshcat viewer: robots, object, desired ghosts, force arrows.

As in the HTML playback (`coop_pin.app.viewer.style`): each robot's desired posture q_d is a
translucent ghost of its colour, the desired object a green one; each robot's force on the
object is a solid arrow of its colour, the desired force a wider translucent one.
"""

from __future__ import annotations

import meshcat
import meshcat.geometry as g
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationFrameVisualizer
from pinocchio.visualize import MeshcatVisualizer

from ...scene import Scene
from .frames import Frames
from .style import (
    ARROW_SCALE,
    DESIRED_ARROW_OPACITY,
    GHOST_OPACITY,
    OBJECT_GHOST_COLOR,
    rgb,
    robot_color,
    view_of,
)
from .timeline import configuration, has_desired_joints

ROOT = "coop_pin"


def _arrow_transforms(point: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Transforms of the shaft (a unit cylinder along y, scaled by the length) and of the head.

    Animations keep a transform's rotation and translation only, so the length goes to the
    shaft's `scale` property.
    """
    length = max(ARROW_SCALE * float(np.linalg.norm(force)), 1e-6)
    direction = force / max(float(np.linalg.norm(force)), 1e-12)
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), direction).matrix()
    shaft, head = np.eye(4), np.eye(4)
    shaft[:3, :3] = head[:3, :3] = rotation
    shaft[:3, 3] = point + 0.5 * length * direction
    head[:3, 3] = point + (length + 0.03) * direction
    return shaft, head, length


def _set_scale(node: object, scale: list[float]) -> None:
    """Set an object's scale, live or inside an animation frame (their signatures differ)."""
    if isinstance(node, AnimationFrameVisualizer):
        node.set_property("scale", "vector3", scale)
    else:
        node.set_property("scale", scale)  # type: ignore[attr-defined]


def _robot_geometry(scene: Scene, owner: str) -> pin.GeometryModel:
    """The visual geometry objects of one robot (names prefixed `owner/`)."""
    model = pin.GeometryModel()
    for obj in scene.visual_model.geometryObjects:
        if obj.name.startswith(f"{owner}/"):
            model.addGeometryObject(obj)
    return model


def _arrow(node: meshcat.Visualizer, color: str, radius: float, opacity: float) -> None:
    """A shaft (unit cylinder along y) and a head, in `color`."""
    value = int(color.lstrip("#"), 16)
    material = g.MeshLambertMaterial(color=value, opacity=opacity, transparent=opacity < 1.0)
    node["shaft"].set_object(g.Cylinder(1.0, radius), material)
    node["head"].set_object(g.Cylinder(0.06, 0.0, 2.5 * radius), material)


class LivePlayback:
    """Draws a run into a meshcat visualizer (live or inside an animation frame)."""

    def __init__(self, scene: Scene, arrays: dict[str, np.ndarray], viewer: meshcat.Visualizer):
        self.scene, self.arrays, self.viewer = scene, arrays, viewer
        self.root = viewer[ROOT]
        self.robots = MeshcatVisualizer(scene.model, scene.collision_model, scene.visual_model)
        self.robots.initViewer(viewer=self.root)
        self.robots.loadViewerModel(rootNodeName="world")
        obj = scene.object
        self.ghost = MeshcatVisualizer(obj.model, obj.collision_model, obj.visual_model)
        self.ghost.initViewer(viewer=self.root)
        self.ghost.loadViewerModel(rootNodeName="desired", visual_color=list(OBJECT_GHOST_COLOR))
        self.robot_ghosts = []
        for i, robot in enumerate(scene.robots if has_desired_joints(scene, arrays) else []):
            ghost = MeshcatVisualizer(scene.model, None, _robot_geometry(scene, robot.name))
            ghost.initViewer(viewer=self.root)
            color = [*rgb(robot_color(i)), GHOST_OPACITY]
            ghost.loadViewerModel(rootNodeName=f"desired_{robot.name}", visual_color=color)
            self.robot_ghosts.append(ghost)
        for i, robot in enumerate(scene.robots):
            _arrow(self.root["forces"][robot.name], robot_color(i), 0.012, 1.0)
            _arrow(self.root["forces_d"][robot.name], robot_color(i), 0.024, DESIRED_ARROW_OPACITY)
        transform, camera = view_of(scene)
        self.root.set_transform(transform)
        viewer["/Axes"].set_property("visible", False)
        viewer["/Cameras/default/rotated/<object>"].set_property("position", camera.tolist())
        self._data = scene.model.createData()

    def draw(self, k: int, viewer: meshcat.Visualizer | None = None) -> None:
        """Draw sample k (into `viewer`, e.g. an animation frame, when given)."""
        target = viewer[ROOT] if viewer is not None else self.root
        q = configuration(self.scene, self.arrays, k, desired=False)
        q_d = configuration(self.scene, self.arrays, k, desired=True)
        visualizers = [self.robots, self.ghost, *self.robot_ghosts]
        for vis in visualizers:
            vis.viewer = target
        self.robots.display(q)
        self.ghost.display(q_d[self.scene.object_q_index :])
        for ghost in self.robot_ghosts:
            ghost.display(q_d)
        pin.framesForwardKinematics(self.scene.model, self._data, q)
        for robot, grasp in zip(self.scene.robots, self.scene.grasps, strict=True):
            point = self._data.oMf[grasp.robot_frame_id].translation
            for key, name in (("wrench", "forces"), ("wrench_d", "forces_d")):
                shaft, head, length = _arrow_transforms(
                    point, -self.arrays[f"{robot.name}.{key}"][k, :3]
                )
                arrow = target[name][robot.name]
                arrow["shaft"].set_transform(shaft)
                _set_scale(arrow["shaft"], [1.0, length, 1.0])
                arrow["head"].set_transform(head)
        for vis in visualizers:
            vis.viewer = self.root

    def animation(self, frames: Frames) -> Animation:
        """A meshcat animation with one frame per decimated sample."""
        animation = Animation(default_framerate=frames.fps)
        for i, k in enumerate(frames.indices):
            with animation.at_frame(self.viewer, i) as frame:
                self.draw(int(k), frame)
        return animation
