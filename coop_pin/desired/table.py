"""The desired signals on the control grid, computed once before a run (the plan), exactly.

The desired signals depend on time only (theory §4.3-4.5), so a sampled run evaluates them at
every sample instant before it starts: a desired path that leaves a workspace or passes a
singularity is reported before any simulation, and the closed loop reads one row per sample. The
same plan serves every run of a sweep that shares the scene, the motion and the control period.
`tabulate` solves every instant; `knots.knot_plan` (what a run uses) solves knots and
interpolates between them, with a checked error (theory §4.9); both give a `DesiredTable`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from ..scene import Scene
from .signals import DesiredSignals, RobotDesired
from .trajectory import RootJointMotion

FIELDS = ("q", "dq", "ddq", "translation", "rotation", "dp", "ddp", "force", "wrench")


def plan_width(scene: Scene) -> int:
    """Numbers per sample of a plan of `scene` (`PlanArrays`).

    The time, the object's 13, and per robot q, dq, ddq, the target (3 + 9), dp, ddp and force
    (one per task axis) and the wrench.
    """
    return 14 + sum(
        3 * r.nq + 12 + 3 * len(g.task_axes) + 6
        for r, g in zip(scene.robots, scene.grasps, strict=True)
    )


def pose_xyzquat(planar: bool, q_object: np.ndarray) -> np.ndarray:
    """Root-joint configuration to position xyz [m] and quaternion xyzw."""
    if planar:
        yaw = np.arctan2(q_object[3], q_object[2])
        return np.array([q_object[0], q_object[1], 0.0, 0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
    return np.asarray(q_object, dtype=float)


def velocity_in_world(planar: bool, q_object: np.ndarray, v_object: np.ndarray) -> np.ndarray:
    """Root-joint body velocity to world axes [linear; angular]."""
    if planar:
        c, s = q_object[2], q_object[3]
        linear = np.array([c * v_object[0] - s * v_object[1], s * v_object[0] + c * v_object[1], 0])
        return np.concatenate([linear, [0.0, 0.0, v_object[2]]])
    R = pin.XYZQUATToSE3(q_object).rotation
    return np.concatenate([R.dot(v_object[:3]), R.dot(v_object[3:])])


def object_reference(planar: bool, motion: RootJointMotion) -> np.ndarray:
    """The desired object pose (xyz, quaternion xyzw) and world velocity as one 13-vector."""
    return np.concatenate([pose_xyzquat(planar, motion.q), velocity_in_world(planar, *motion[:2])])


@dataclass(frozen=True)
class DesiredTable:
    """Every robot's desired signals, and the object's desired motion, at `times`.

    Attributes:
        times: Sample instants [s].
        robots: Per robot, arrays with one row per instant: q, dq, ddq, translation and rotation
            of the desired grasp placement, dp, ddp, force (task axes), wrench (world 6-vector).
        object_reference: Desired object pose (xyz, quaternion xyzw) and world velocity (N x 13).
        kept: Whether it was read from the cache (`plan_cache`), not solved now.
    """

    times: np.ndarray
    robots: tuple[dict[str, np.ndarray], ...]
    object_reference: np.ndarray
    kept: bool = False

    def __len__(self) -> int:
        return self.times.size

    def row(self, k: int) -> tuple[RobotDesired, ...]:
        """The desired signals of sample k (views into the table)."""
        return tuple([
            RobotDesired(q[k], dq[k], ddq[k], pin.SE3(R[k], p[k]), dp[k], ddp[k], f[k], w[k])
            for q, dq, ddq, R, p, dp, ddp, f, w in self._columns
        ])  # fmt: skip

    @cached_property
    def _columns(self) -> list[tuple[np.ndarray, ...]]:
        """Per robot, the tables in `RobotDesired`'s order (the target as rotation, translation)."""
        order = ("q", "dq", "ddq", "rotation", "translation", "dp", "ddp", "force", "wrench")
        return [tuple(r[name] for name in order) for r in self.robots]


class PlanArrays:
    """A plan's arrays being filled: `evaluate(k)` stores sample k's desired signals as solved.

    `tabulate` evaluates every sample; `knots.knot_plan` the knots, and interpolates the rest.
    `table` views the arrays (sized at the first evaluation).
    """

    def __init__(self, desired: DesiredSignals, times: np.ndarray) -> None:
        self.desired, self.times = desired, times
        self.planar = desired.scene.planar
        self.robots: list[dict[str, np.ndarray]] = []
        self.reference = np.empty((times.size, 13))
        self.table = DesiredTable(times, (), self.reference)

    def evaluate(self, k: int, resume_from: int | None = None) -> None:
        """Sample k exactly (warm-started from sample `resume_from`'s solution if given)."""
        t = float(self.times[k])
        if resume_from is not None:
            self.desired.resume(float(self.times[resume_from]), self.table.row(resume_from))
        row = self.desired(t)
        if not self.robots:
            N = self.times.size
            self.robots = [
                {f: np.empty((N, *np.shape(field_of(d, f)))) for f in FIELDS} for d in row
            ]
            self.table = DesiredTable(self.times, tuple(self.robots), self.reference)
        for columns, d in zip(self.robots, row, strict=True):
            for f in FIELDS:
                columns[f][k] = field_of(d, f)
        self.reference[k] = object_reference(self.planar, self.desired.object_motion(t))

    def finish(self) -> DesiredTable:
        """The table; `desired` is left warm-started at the first instant, as if just there."""
        self.desired.resume(float(self.times[0]), self.table.row(0))
        return self.table


def tabulate(desired: DesiredSignals, times: Sequence[float] | np.ndarray) -> DesiredTable:
    """Evaluate `desired` at every instant of `times`, in order (each warm-starts the next).

    `desired` is left warm-started at the first instant (`PlanArrays.finish`).

    Raises:
        DesiredPathError: The path leaves a robot's workspace or passes a singularity (the robot
            and the time are named), before any simulation.
    """
    arrays = PlanArrays(desired, np.asarray(times, dtype=float))
    for k in range(arrays.times.size):
        arrays.evaluate(k)
    return arrays.finish()


def field_of(d: RobotDesired, name: str) -> np.ndarray:
    """The field `name` (`FIELDS`) of one robot's desired signals; the target as two parts."""
    if name == "translation":
        return d.target.translation
    if name == "rotation":
        return d.target.rotation
    return getattr(d, name)
