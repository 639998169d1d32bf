"""Meshcat playback of a run log: robots, object, desired-pose ghost, grasp-force arrows, time.

The viewer only reads a run folder (metadata.json for the scene, trajectory.npz for the motion),
checked by `coop_pin.log.RunFolder`; the scene of its metadata must build and match the log.
`export_html` writes one self-contained file that plays with no server and no network;
`play_live` opens a loopback-only viewer and plays the run there.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import meshcat
import meshcat.geometry as g
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationFrameVisualizer
from pinocchio.visualize import MeshcatVisualizer

from ..exceptions import CoopPinError, RunFolderError
from ..log import RunFolder, atomic_write, check_file_target
from ..scene import Scene, build_scene
from ..scene.spec import spec_from_dict
from .server import LOOPBACK, ServerProcess, start_server

MAX_FPS = 60.0
ARROW_SCALE = 0.01  # [m/N]: a 40 N grasp force draws a 0.4 m arrow
GHOST_COLOR = [0.2, 0.85, 0.3, 0.35]
ROOT = "coop_pin"

_TIME_LABEL = """
<div id="coop-pin-time" style="position:fixed;left:12px;top:10px;font:16px monospace;
 color:#222;background:rgba(255,255,255,0.7);padding:2px 6px;z-index:10">t = 0.00 s</div>
<script>
setInterval(function () {
  var v = (typeof viewer !== "undefined") ? viewer : null;
  if (v && v.animator) {
    document.getElementById("coop-pin-time").textContent =
      "t = " + (v.animator.time || 0).toFixed(2) + " s";
  }
}, 50);
</script>
"""


@dataclass(frozen=True)
class Frames:
    """The decimated samples to draw: indices into the log and their times [s]."""

    indices: np.ndarray
    times: np.ndarray

    @property
    def fps(self) -> float:
        """Frames per second of simulated time."""
        return 1.0 / float(np.median(np.diff(self.times))) if self.times.size > 1 else MAX_FPS


def decimate(t: np.ndarray, max_fps: float = MAX_FPS) -> Frames:
    """Samples at most `max_fps` per second of simulated time (the last sample kept)."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    stride = max(1, int(np.ceil(1.0 / (max_fps * dt) - 1e-9)))
    indices = np.arange(0, t.size, stride)
    if indices[-1] != t.size - 1:
        indices = np.append(indices, t.size - 1)
    return Frames(indices, t[indices])


def scene_of_run(folder: Path | str) -> tuple[Scene, dict[str, np.ndarray], dict]:
    """The built scene, the log arrays and the metadata of a run folder, checked.

    Raises:
        RunFolderError: The folder is not one complete run, or its scene does not build or does
            not match its log (one line).
    """
    with RunFolder(folder) as run_folder:
        run = run_folder.read()
    where = f"{run.folder / 'metadata.json'} (scene_spec)"
    try:
        scene = build_scene(spec_from_dict(run.metadata["scene_spec"]))
    except CoopPinError as e:
        raise RunFolderError(f"the scene of {where} does not build: {e}") from None
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, RuntimeError) as e:
        raise RunFolderError(
            f"{where} is not a scene ({type(e).__name__}: {e}); run the scene again: "
            f"coop-pin run SCENE --out {run.folder}"
        ) from None
    names = [robot.name for robot in scene.robots]
    widths = [run.arrays[f"{name}.q"].shape[1] for name in run.robots]
    if names != run.robots or widths != [robot.nq for robot in scene.robots]:
        raise RunFolderError(
            f"the scene of {where} (robots {names}) does not match its log (robots "
            f"{run.robots} with {widths} joints); run the scene again"
        )
    return scene, run.arrays, run.metadata


def drawable(scene: Scene, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Per sample, whether everything drawn is finite (a diverged run's last sample may not be)."""
    keys = ["object.pose", "object.pose_d"]
    keys += [f"{r.name}.{k}" for r in scene.robots for k in ("q", "wrench")]
    rows = [np.isfinite(arrays[k].reshape(len(arrays[k]), -1)).all(axis=1) for k in keys]
    return np.all(rows, axis=0)


def frames_of(scene: Scene, arrays: dict[str, np.ndarray], max_fps: float = MAX_FPS) -> Frames:
    """The decimated samples of a run that can be drawn."""
    frames = decimate(arrays["t"], max_fps)
    keep = frames.indices[drawable(scene, arrays)[frames.indices]]
    if keep.size == 0:
        raise RunFolderError(
            "no sample of the run can be drawn: its poses or joints are not finite"
        )
    return Frames(keep, arrays["t"][keep])


def _object_configuration(scene: Scene, pose: np.ndarray) -> np.ndarray:
    """Root-joint configuration from a logged pose (xyz + quaternion xyzw)."""
    if scene.planar:
        yaw = 2.0 * np.arctan2(pose[5], pose[6])
        return np.array([pose[0], pose[1], np.cos(yaw), np.sin(yaw)])
    return pose.copy()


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


class Playback:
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
        self.ghost.loadViewerModel(rootNodeName="desired", visual_color=GHOST_COLOR)
        red = g.MeshLambertMaterial(color=0xD62728)
        for robot in scene.robots:
            arrow = self.root["forces"][robot.name]
            arrow["shaft"].set_object(g.Cylinder(1.0, 0.012), red)
            arrow["head"].set_object(g.Cylinder(0.06, 0.0, 0.03), red)
        if scene.planar:
            _face_the_plane(viewer, self.root, scene)
        else:
            _look_from_the_front(viewer, self.root, scene)
        self._data = scene.model.createData()

    def draw(self, k: int, viewer: meshcat.Visualizer | None = None) -> None:
        """Draw sample k (into `viewer`, e.g. an animation frame, when given)."""
        target = viewer[ROOT] if viewer is not None else self.root
        q = self._configuration(k)
        for vis in (self.robots, self.ghost):
            vis.viewer = target
        self.robots.display(q)
        self.ghost.display(_object_configuration(self.scene, self.arrays["object.pose_d"][k]))
        pin.framesForwardKinematics(self.scene.model, self._data, q)
        for robot, grasp in zip(self.scene.robots, self.scene.grasps, strict=True):
            point = self._data.oMf[grasp.robot_frame_id].translation
            force_on_object = -self.arrays[f"{robot.name}.wrench"][k, :3]
            shaft, head, length = _arrow_transforms(point, force_on_object)
            arrow = target["forces"][robot.name]
            arrow["shaft"].set_transform(shaft)
            _set_scale(arrow["shaft"], [1.0, length, 1.0])
            arrow["head"].set_transform(head)
        for vis in (self.robots, self.ghost):
            vis.viewer = self.root

    def _configuration(self, k: int) -> np.ndarray:
        q = np.zeros(self.scene.model.nq)
        for robot, start in zip(self.scene.robots, self.scene.robot_q_index, strict=True):
            q[start : start + robot.nq] = self.arrays[f"{robot.name}.q"][k]
        q[self.scene.object_q_index :] = _object_configuration(
            self.scene, self.arrays["object.pose"][k]
        )
        return q

    def animation(self, frames: Frames) -> Animation:
        """A meshcat animation with one frame per decimated sample."""
        animation = Animation(default_framerate=frames.fps)
        for i, k in enumerate(frames.indices):
            with animation.at_frame(self.viewer, i) as frame:
                self.draw(int(k), frame)
        return animation


def _face_the_plane(viewer: meshcat.Visualizer, root: meshcat.Visualizer, scene: Scene) -> None:
    """Show a planar scene square on, world y up on the screen, centred on the robots.

    meshcat's up axis is z and its orbit camera looks at the origin: the scene root is turned by
    +90 degrees about x (world y -> z) and shifted so that the robots' centre sits at the origin;
    the camera is put in front of the plane (its node is y-up: [0, 0, d] there is -d along y here).
    """
    points = [r.base_placement.translation for r in scene.robots]
    points.append(np.asarray(scene.spec.object.position, dtype=float))
    low, high = np.min(points, axis=0), np.max(points, axis=0)
    centre = np.array([0.5 * (low[0] + high[0]), 0.5 * (low[1] + high[1]) + 0.3, 0.0])
    transform = np.eye(4)
    transform[:3, :3] = pin.utils.rotate("x", np.pi / 2)
    transform[:3, 3] = -transform[:3, :3] @ centre
    root.set_transform(transform)
    viewer["/Axes"].set_property("visible", False)
    span = max(1.0, float(np.max(high - low)))
    viewer["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.0, 1.4 * span])


def _look_from_the_front(
    viewer: meshcat.Visualizer, root: meshcat.Visualizer, scene: Scene
) -> None:
    """Centre a spatial scene on the origin and look at it from the front (-y), a little above."""
    points = [r.base_placement.translation for r in scene.robots]
    points.append(np.asarray(scene.spec.object.position, dtype=float))
    low, high = np.min(points, axis=0), np.max(points, axis=0)
    transform = np.eye(4)
    transform[:3, 3] = -0.5 * (low + high)
    root.set_transform(transform)
    viewer["/Axes"].set_property("visible", False)
    span = max(0.8, float(np.max(high - low)))
    # The camera node is y-up: [x, up, toward the viewer] there is (x, -y, z) here.
    viewer["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.15 * span, 0.5 * span, 1.3 * span]
    )


@dataclass(frozen=True)
class HtmlExport:
    """An exported playback: where, how big, how many frames at what rate."""

    path: Path
    size_bytes: int
    frames: int
    fps: float


def export_html(folder: Path | str, html: Path | str, max_fps: float = MAX_FPS) -> HtmlExport:
    """Write a self-contained HTML playback of the run in `folder` (no server needed to view it).

    Raises:
        OutputPathError: `html` is not a regular file (a FIFO, device, directory, link): checked
            before anything is drawn, and again before the file is replaced.
        OutputWriteError: `html` cannot be written (permission, read-only, full disk).
        RunFolderError: `folder` is not one complete run.
    """
    path = check_file_target(html)
    scene, arrays, _ = scene_of_run(folder)
    server = start_server(LOOPBACK)
    try:
        viewer = _connect(server)
        playback = Playback(scene, arrays, viewer)
        frames = frames_of(scene, arrays, max_fps)
        playback.draw(int(frames.indices[0]))
        viewer.set_animation(playback.animation(frames), play=True, repetitions=1000)
        page = viewer.static_html().replace("</body>", _TIME_LABEL + "</body>")
    finally:
        server.stop()
    atomic_write(path, lambda h: h.write(page.encode()))
    return HtmlExport(path, path.stat().st_size, int(frames.indices.size), frames.fps)


def _connect(server: ServerProcess) -> meshcat.Visualizer:
    """A visualizer on `server` (meshcat's own "You can open..." line is not printed)."""
    with contextlib.redirect_stdout(io.StringIO()):
        return meshcat.Visualizer(zmq_url=server.zmq_url)


def play_live(
    folder: Path | str, host: str = LOOPBACK, open_browser: bool = False
) -> ServerProcess:
    """Start a viewer on `host` (loopback by default), load the run's animation, print its URL."""
    scene, arrays, _ = scene_of_run(folder)
    server = start_server(host)
    try:
        viewer = _connect(server)
        playback = Playback(scene, arrays, viewer)
        frames = frames_of(scene, arrays)
        playback.draw(int(frames.indices[0]))
        viewer.set_animation(playback.animation(frames), play=True, repetitions=1000)
    except BaseException:  # the server does not outlive a failed start
        server.stop()
        raise
    if open_browser:
        import webbrowser

        webbrowser.open(server.web_url)
    return server
