"""What the figures need to know of a run besides its arrays, read from its metadata.

The log's arrays do not say whether the object moves in a plane or in space, which wrench
components a grasp constrains, or the joints' effort limits: `metadata.json` does
(`coop_pin.app.run.metadata`: `object_root_joint`, and per robot `task_axes` and `effort_limit`).
A run folder written before `effort_limit` was recorded gets no limit lines.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

_DEFAULT_AXES = {"planar": (0, 1), "free": (0, 1, 2)}  # a point grasp, when the axes are unknown


@dataclass(frozen=True)
class RobotFigures:
    """One robot, as its figures show it.

    Attributes:
        name: The robot's name (the log's prefix).
        task_axes: The columns of the logged wrench (world axes: f_x, f_y, f_z, m_x, m_y, m_z)
            that its grasp constrains (O_i).
        effort_limit: Per joint, the torque limit [N m] of the robot's URDF (`model.effortLimit`),
            None where there is none to draw (0, infinite or unknown).
    """

    name: str
    task_axes: tuple[int, ...]
    effort_limit: tuple[float | None, ...]


@dataclass(frozen=True)
class FigureSetup:
    """The run's robots in the scene's order, and whether the object moves in space."""

    spatial: bool
    robots: tuple[RobotFigures, ...]


def drawable_limit(value: Any) -> float | None:
    """An effort limit [N m] worth a line: a positive finite number, else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) and value > 0 else None


def figure_setup(metadata: Mapping[str, Any]) -> FigureSetup:
    """The setup of a run's figures from its metadata (`metadata.json`)."""
    root = "free" if metadata.get("object_root_joint") == "free" else "planar"
    robots = []
    for robot in metadata["robots"]:
        axes = robot.get("task_axes") or _DEFAULT_AXES[root]
        limits: Sequence[Any] = robot.get("effort_limit") or ()
        robots.append(
            RobotFigures(
                name=robot["name"],
                task_axes=tuple(int(a) for a in axes),
                effort_limit=tuple(drawable_limit(v) for v in limits),
            )
        )
    return FigureSetup(spatial=root == "free", robots=tuple(robots))
