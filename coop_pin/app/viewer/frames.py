"""The samples of a run a playback draws: decimated to a frame rate, finite ones only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import RunFolderError
from ...scene import Scene
from ...validation import bounded

MAX_FPS = 60.0
DEFAULT_FPS = 30.0


@dataclass(frozen=True)
class Frames:
    """The decimated samples to draw: indices into the log and their times [s]."""

    indices: np.ndarray
    times: np.ndarray

    @property
    def fps(self) -> float:
        """Frames per second of simulated time, over the frames' span."""
        span = float(self.times[-1] - self.times[0]) if self.times.size > 1 else 0.0
        return (self.times.size - 1) / span if span > 0 else MAX_FPS


def check_fps(fps: float) -> float:
    """A frame rate in (0, MAX_FPS] frames per second of simulated time; else `InvalidValue`."""
    return bounded(fps, "fps", above=0.0, at_most=MAX_FPS, unit="1/s")


def decimate(t: np.ndarray, max_fps: float = MAX_FPS) -> Frames:
    """At most `max_fps` samples per second of simulated time, the last sample kept.

    The sample nearest each frame time t_0 + j / max_fps: 30 fps from a 1 ms log takes every
    33rd or 34th. A log sparser than the frame rate gives every sample once.
    """
    if t.size < 2:
        return Frames(np.arange(t.size), t.copy())
    wanted = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * max_fps + 1e-9)) + 1) / max_fps
    after = np.clip(np.searchsorted(t, wanted), 1, t.size - 1)
    nearest = np.where(wanted - t[after - 1] <= t[after] - wanted, after - 1, after)
    indices = np.unique(nearest)
    if indices[-1] != t.size - 1:
        indices = np.append(indices, t.size - 1)
    return Frames(indices, t[indices])


def drawable(scene: Scene, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Per sample, whether everything drawn is finite (a diverged run's last sample may not be)."""
    keys = ["object.pose", "object.pose_d"]
    keys += [f"{r.name}.{k}" for r in scene.robots for k in ("q", "wrench", "wrench_d")]
    keys += [f"{r.name}.q_d" for r in scene.robots if f"{r.name}.q_d" in arrays]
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
