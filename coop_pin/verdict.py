"""How a run ended: diverged when it left the physical range, not converged when it did not track.

A run is judged twice. During the loop (`coop_pin.simulate`), every `CHECK_EVERY` samples, the
logged block is compared with the scene's `PhysicalRange`: a commanded torque far beyond what
the joint can give, an object metres off its desired position, or a grasp opened ends the run
as "diverged", whatever the plant's saturation made of the torques. After a run that completed,
`tracking_verdict` compares its late object errors with the scene's `[tracking]` tolerances
(`coop_pin.scene.TrackingSpec`): above them it is "not_converged" (the summary says "completed,
not converged").

A run whose loop met an exception (a user's controller or plant that raised, a desired path out
of reach) is "failed", with the samples before it (`coop_pin.simulate.RunFault`). A run whose
plant gives no ground truth cannot be judged against `[tracking]`: it stays "completed", and
its message says so.

Statuses and the exit codes of `coop-pin run` (`exit_code`): completed 0, diverged 1, failed 1
(the run ended before its end, its folder written), not_converged 3, interrupted 128 + the
signal's number (130 for a Ctrl-C, as a command a signal ends); a usage or scene error exits 2.
"""

from __future__ import annotations

import signal
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .scene import Scene, TrackingSpec

DIVERGENCE_RESIDUAL = 1e-2
"""[m]: a grasp this far open means the run has failed (the closed chain no longer holds)."""

TORQUE_RANGE = 100.0
"""A commanded torque beyond this many times the joint's effort limit is no arm's torque.

A law that asks for it has diverged, even when the plant's saturation kept the applied torques,
and so the state, finite (a saturated plant drifts instead of blowing up).
"""

OBJECT_RANGE = 1.0
"""An object position error beyond this many times the robots' largest reach is a divergence.

Each arm reaches both its desired grasp and the one it holds, so a held object is at most two
reaches off its desired position; one reach off, the arms are on the wrong side of their bases.
"""

STANDARD_GRAVITY = 9.80665
"""[m/s^2]: the torque scale of a joint without an effort limit uses it, whatever the scene's."""

CHECK_EVERY = 50
"""Samples between two checks of the logged block against the range (and at the last sample).

A divergence is seen at most this many samples late (50 ms at the default 1 ms period), for
under a microsecond per sample.
"""

NOT_CONVERGED = "not_converged"
"""The status of a run that ended but did not track (the summary's "completed, not converged")."""

EXIT_CODES = {"completed": 0, "diverged": 1, "failed": 1, NOT_CONVERGED: 3}
"""`coop-pin run`'s exit code per status (interrupted: `exit_code`; usage and scene errors: 2)."""

NOT_JUDGED = (
    "not judged against the scene's [tracking] tolerances: the plant gives no ground truth "
    "(no object pose in the log)"
)
"""The message of a completed run whose plant has no `ground_truth` (`judge`)."""

CHECK_HINT = (
    "check the gains: coop-pin check {scene} (with the run's --set) computes the sampled loop's "
    "stability margin and names a gain that holds; a slower motion may keep the loop in range"
)


def status_line(status: str) -> str:
    """A status in words: "completed, not converged" for `NOT_CONVERGED`, else the status."""
    return "completed, not converged" if status == NOT_CONVERGED else status


def exit_code(status: str, signum: int | None = None) -> int:
    """`coop-pin run`'s exit code for a run that ended with `status` (1 for an unknown one).

    An interrupted run exits 128 + `signum`, the signal that stopped it (SIGINT when not given).
    """
    if status == "interrupted":
        return 128 + (signal.SIGINT if signum is None else signum)
    return EXIT_CODES.get(status, 1)


def reach(robot_model: pin.Model, grasp_frame_id: int, base: pin.SE3) -> float:
    """An upper bound of the distance from a robot's base to its grasp frame [m].

    The sum of the offsets between the joints of the chain that carries the grasp frame, from
    the base (`base`: its placement in the world) to the frame.
    """
    frame = robot_model.frames[grasp_frame_id]
    total = float(np.linalg.norm(frame.placement.translation))
    joint = int(frame.parentJoint)
    while joint > 0:
        parent = int(robot_model.parents[joint])
        placement = robot_model.jointPlacements[joint]
        if parent == 0:
            placement = base.actInv(placement)
        total += float(np.linalg.norm(placement.translation))
        joint = parent
    return total


@dataclass(frozen=True)
class PhysicalRange:
    """The bounds beyond which a run has diverged, from its scene.

    Attributes:
        torque: Per robot, per joint: the largest commanded |torque| an arm could give
            [N m or N]: `TORQUE_RANGE` times the effort limit or, for an unlimited joint, times
            the torque of the robot's and the object's weight at its reach.
        limits: Per robot, the scale each bound is a multiple of, in words (for the message).
        joints: Per robot, its joints' names.
        robots: The robots' names.
        object_position: The largest object position error [m] (`OBJECT_RANGE` reaches).
        residual: The largest grasp residual [m] (`DIVERGENCE_RESIDUAL`).
        scene: The scene's name (the message's advice names it).
    """

    torque: tuple[np.ndarray, ...]
    limits: tuple[tuple[str, ...], ...]
    joints: tuple[tuple[str, ...], ...]
    robots: tuple[str, ...]
    object_position: float
    residual: float = DIVERGENCE_RESIDUAL
    scene: str = ""

    @classmethod
    def of(cls, scene: Scene) -> PhysicalRange:
        """The range of a built scene (its robots' effort limits, masses and reach)."""
        object_mass = sum(float(i.mass) for i in scene.object.model.inertias)
        torques, limits, reaches = [], [], []
        for robot in scene.robots:
            arm = reach(robot.model, robot.grasp_frame_id, robot.base_placement)
            mass = sum(float(i.mass) for i in robot.model.inertias) + object_mass
            weight = mass * STANDARD_GRAVITY * max(arm, 1.0)  # [N m], or [N] over 1 m
            effort = robot.effort_limits
            torques.append(TORQUE_RANGE * np.where(np.isfinite(effort), effort, weight))
            limits.append(
                tuple(
                    f"its effort limit {e:.3g}"
                    if np.isfinite(e)
                    else f"the weight scale {weight:.3g}"
                    for e in effort
                )
            )
            reaches.append(arm)
        return cls(
            torque=tuple(torques),
            limits=tuple(limits),
            joints=tuple(tuple(r.joint_names) for r in scene.robots),
            robots=tuple(r.name for r in scene.robots),
            object_position=OBJECT_RANGE * max(reaches),
            scene=scene.spec.name,
        )

    def torque_beyond(self, t: np.ndarray, robot: int, tau: np.ndarray) -> tuple[float, str] | None:
        """The first sample at which robot `robot`'s commanded torques leave the range.

        Args:
            t: The block's times [s].
            robot: The robot's index.
            tau: Its commanded torques of the block (samples x joints) [N m or N].

        Returns:
            (time [s], message), or None when the block stays in range (NaN is `_check`'s).
        """
        over = np.abs(tau) > self.torque[robot]
        if not over.any():
            return None
        row = int(np.argmax(over.any(axis=1)))
        joint = int(np.argmax(over[row]))
        message = (
            f"robot '{self.robots[robot]}' joint '{self.joints[robot][joint]}': commanded torque "
            f"{tau[row, joint]:.3g} N m is beyond the physical range ({TORQUE_RANGE:g} x "
            f"{self.limits[robot][joint]} N m) at t = {t[row]:.4f} s"
        )
        return float(t[row]), message

    def position_beyond(self, t: np.ndarray, error: np.ndarray) -> tuple[float, str] | None:
        """The first sample of the block whose object position error [m] leaves the range."""
        over = error > self.object_position
        if not over.any():
            return None
        row = int(np.argmax(over))
        message = (
            f"the object is {error[row]:.3g} m off its desired position, beyond the physical "
            f"range ({OBJECT_RANGE:g} x the robots' reach, {self.object_position:.3g} m) at "
            f"t = {t[row]:.4f} s"
        )
        return float(t[row]), message

    def advice(self) -> str:
        """What the divergence message suggests."""
        return "; " + CHECK_HINT.format(scene=self.scene or "SCENE")


def first_beyond(
    physical: PhysicalRange,
    t: np.ndarray,
    taus: Sequence[np.ndarray],
    position_error: np.ndarray | None,
) -> str | None:
    """The divergence message of a logged block (the earliest quantity out of range), or None.

    Args:
        physical: The scene's range.
        t: The block's times [s].
        taus: Per robot, its commanded torques of the block (samples x joints).
        position_error: The object's position error of the block [m], if the log has the pose.
    """
    found = [physical.torque_beyond(t, i, tau) for i, tau in enumerate(taus)]
    if position_error is not None:
        found.append(physical.position_beyond(t, position_error))
    events = [event for event in found if event is not None]
    if not events:
        return None
    return min(events, key=lambda event: event[0])[1] + physical.advice()


def judge(
    status: str,
    message: str,
    metrics: Mapping[str, Any],
    tracking: TrackingSpec,
    short_note: bool = True,
) -> tuple[str, str]:
    """The status and message of a run: a completed one that did not track is `NOT_CONVERGED`.

    A completed run shorter than `tracking.settle_time` is not judged; with `short_note` its
    message says so (`short_message`; a sweep, which judges its rows' convergence over a
    settle time of its own, leaves it out).

    Args:
        status: How the loop ended ("completed", "diverged", ...).
        message: The loop's message.
        metrics: The run's `compute_metrics`, with the late errors over `tracking.window`
            (`ground_truth` False: a log without the object's pose, not judged: `NOT_JUDGED`).
        tracking: The scene's tolerances.
        short_note: Whether a run too short to judge says so in its message.
    """
    if status != "completed":
        return status, message
    if metrics.get("ground_truth") is False:
        return status, NOT_JUDGED
    if short_note and metrics.get("duration", 0.0) < tracking.settle_time:
        return status, short_message(metrics.get("duration", 0.0), tracking.settle_time)
    why = tracking_verdict(metrics, tracking)
    return (NOT_CONVERGED, f"the run ended but did not track: {why}") if why else (status, message)


def short_message(duration: float, settle_time: float) -> str:
    """The message of a completed run too short to judge (its transient)."""
    return (
        f"not judged against the scene's [tracking] tolerances: the run ({duration:g} s) ended "
        f"before its settle_time ({settle_time:g} s), in its transient; run it longer to judge it"
    )


def tracking_verdict(metrics: Mapping[str, Any], tracking: TrackingSpec) -> str | None:
    """Why a completed run did not track, or None when it did (or is too short to judge).

    A run that ended before `tracking.settle_time` is still in its transient: not judged. The
    late errors are `coop_pin.metrics.compute_metrics`'s, over the last `tracking.window`
    (`object_position_error_late` [m], `object_orientation_error_late` [rad]).
    """
    if metrics.get("duration", 0.0) < tracking.settle_time:
        return None
    late = (
        ("position", metrics.get("object_position_error_late"), tracking.position, "m"),
        ("orientation", metrics.get("object_orientation_error_late"), tracking.orientation, "rad"),
    )
    over = [
        f"the object's {name} error over the last {tracking.window:g} s reaches "
        f"{_amount(value, unit)}, above the scene's tolerance {limit:g} {unit} "
        f"([tracking] {name})"
        for name, value, limit, unit in late
        if value is None or not value <= limit
    ]
    return "; ".join(over) if over else None


def _amount(value: float | None, unit: str) -> str:
    """A late error in words (None or NaN: a sample that was not finite)."""
    return "an undefined value" if value is None or value != value else f"{value:.3g} {unit}"
