"""Playback of a run log: a self-contained HTML page, or a loopback-only live meshcat viewer.

The viewer only reads a run folder (metadata.json for the scene, trajectory.npz for the motion),
checked by `coop_pin.app.runs.RunFolder`; the scene of its metadata must build and match the log.
`export_html` writes one file that plays with no server and no network: the robots, the object,
the desired ghosts and the force arrows in 3D beside plots of the errors and forces, in time
(`viewer.page`); each distinct mesh is stored once (`viewer.meshes`) and the
frames are decimated to `fps`. `play_live` opens a loopback-only viewer and plays the run there
(`viewer.live`).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import meshcat
import numpy as np

from ...errors import CoopPinError, RunFolderError
from ...scene import Scene, build_scene
from ...scene.spec import spec_from_dict
from ..runs import RunFolder, atomic_write, check_file_target
from .frames import DEFAULT_FPS, MAX_FPS, Frames, check_fps, decimate, drawable, frames_of
from .live import LivePlayback
from .meshes import encode, pack_visuals
from .page import PLAYBACK, render_page
from .server import LOOPBACK, ServerProcess, start_server
from .style import (
    ARROW_SCALE,
    DESIRED_ARROW_OPACITY,
    GHOST_OPACITY,
    OBJECT_GHOST_COLOR,
    robot_color,
    view_of,
)
from .timeline import panels, readouts, timeline

__all__ = [
    "DEFAULT_FPS", "MAX_FPS", "Frames", "HtmlExport", "check_fps", "decimate", "drawable",
    "export_html", "frames_of", "play_live", "playback_data", "scene_of_run",
]  # fmt: skip


def scene_of_run(folder: Path | str) -> tuple[Scene, dict[str, np.ndarray], dict]:
    """The built scene, the log arrays and the metadata of a run folder, checked.

    Raises:
        RunFolderError: The folder is not one complete run, its log has no object pose (a plant
            without ground truth), or its scene does not build or does not match its log (one
            line).
    """
    with RunFolder(folder) as run_folder:
        run = run_folder.read()
    if "object.pose" not in run.arrays:
        raise RunFolderError(
            f"{run.folder} has no object pose to play: its plant gave no ground truth "
            f"(metadata.json: ground_truth false); coop-pin plot {run.folder} draws its figures"
        )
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


@dataclass(frozen=True)
class HtmlExport:
    """An exported playback: where, how big, how many frames at what rate, distinct meshes."""

    path: Path
    size_bytes: int
    frames: int
    fps: float
    meshes: int


def playback_data(scene: Scene, arrays: dict[str, np.ndarray], frames: Frames) -> dict[str, Any]:
    """The JSON document the page plays (see `playback.js`): meshes once, then per frame data."""
    owners = [robot.name for robot in scene.robots]
    meshes, instances = pack_visuals(scene.visual_model, owners)
    frame_data = timeline(scene, arrays, frames)
    root, camera = view_of(scene)
    return {
        "times": encode(frame_data.times.astype(np.float32)),
        "meshes": [{"key": m.key, "parts": list(m.parts)} for m in meshes],
        "instances": [
            {
                "name": i.name,
                "mesh": i.mesh,
                "color": i.color,
                "robot": owners.index(i.owner) if i.owner in owners else -1,
            }
            for i in instances
        ],  # fmt: skip
        "placements": encode(frame_data.placements.astype(np.float32)),
        "placements_d": encode(frame_data.placements_d.astype(np.float32)),
        "robot_ghosts": frame_data.robot_ghosts,
        "robots": [{"name": n, "color": robot_color(i)} for i, n in enumerate(owners)],
        "grasp_points": encode(frame_data.grasp_points.astype(np.float32)),
        "forces": encode(frame_data.forces.astype(np.float32)),
        "forces_d": encode(frame_data.forces_d.astype(np.float32)),
        "arrow_scale": ARROW_SCALE,
        "ghost_opacity": GHOST_OPACITY,
        "desired_arrow_opacity": DESIRED_ARROW_OPACITY,
        "object_ghost_color": list(OBJECT_GHOST_COLOR),
        "root": root.T.reshape(-1).tolist(),  # column-major, as three.js reads it
        "camera": camera.tolist(),
        "panels": [
            {
                "title": p.title,
                "series": [
                    {
                        "label": s.label,
                        "color": s.color,
                        "dashed": s.dashed,
                        "values": encode(s.values.astype(np.float32)),
                    }
                    for s in p.series
                ],
            }
            for p in panels(scene, arrays, frames)
        ],  # fmt: skip
        "readout": [
            {"label": r.label, "unit": r.unit, "values": encode(r.values.astype(np.float32))}
            for r in readouts(scene, arrays, frames)
        ],
    }


def export_html(folder: Path | str, html: Path | str, fps: float = DEFAULT_FPS) -> HtmlExport:
    """Write a self-contained HTML playback of the run in `folder`, `fps` frames per second.

    Raises:
        InvalidValue: `fps` is not in (0, 60] (before anything is read).
        OutputPathError: `html` is not a regular file (a FIFO, device, directory, link): checked
            before anything is drawn, and again before the file is replaced.
        OutputWriteError: `html` cannot be written (permission, read-only, full disk).
        RunFolderError: `folder` is not one complete run.
        ViewerError: A visual geometry cannot be drawn (a mesh file that does not load).
    """
    fps = check_fps(fps)
    path = check_file_target(html, written=PLAYBACK)
    scene, arrays, metadata = scene_of_run(folder)
    frames = frames_of(scene, arrays, fps)
    data = playback_data(scene, arrays, frames)
    title = f"coop-pin: {scene.spec.name} ({metadata.get('run_id', Path(folder).name)})"
    page = render_page(title, data).encode()
    atomic_write(path, lambda h: h.write(page))
    return HtmlExport(
        path, path.stat().st_size, int(frames.indices.size), frames.fps, len(data["meshes"])
    )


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
        playback = LivePlayback(scene, arrays, viewer)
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
