"""Desired object motions: the paper's (theory §4.3), waypoints, splines (§4.3.1), any callable.

A trajectory maps t [s] to the object's desired pose, velocity and acceleration in world axes. A
planar trajectory returns (x, y, theta) triples; `root_joint_motion` turns either kind into the
object root joint's configuration, velocity and acceleration in Pinocchio's (body) convention.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import SceneError
from ..geometry import RootJointMotion
from .rotation_spline import RotationSpline
from .spline import Ends, QuinticSpline


class PlanarMotion(NamedTuple):
    """Desired planar object motion in world axes: [x, y, theta] and its two derivatives."""

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


PlanarTrajectory = Callable[[float], PlanarMotion]


def paper_trajectory(t: float) -> PlanarMotion:
    """x_d = 1 + 0.25 cos(pi t/2), y_d = 1 + 0.5 sin(pi t/2), th_d = (pi/6) sin(pi t/2) (4.3)."""
    w = np.pi / 2
    c, s = np.cos(w * t), np.sin(w * t)
    amplitude = np.array([0.25, 0.5, np.pi / 6])
    pose = np.array([1.0, 1.0, 0.0]) + amplitude * np.array([c, s, s])
    velocity = w * amplitude * np.array([-s, c, c])
    acceleration = w**2 * amplitude * np.array([-c, -s, -s])
    return PlanarMotion(pose, velocity, acceleration)


def _minimum_jerk(tau: float) -> tuple[float, float, float]:
    """The quintic 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two derivatives in tau."""
    return (
        tau**3 * (10 - 15 * tau + 6 * tau**2),
        30 * tau**2 * (1 - tau) ** 2,
        60 * tau * (1 - tau) * (1 - 2 * tau),
    )


def _segment(times: list[float], t: float) -> tuple[int, float, float]:
    """Segment k holding t, the normalised time tau in [0, 1] on it, and its duration [s]."""
    k = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
    duration = times[k + 1] - times[k]
    return k, min(max((t - times[k]) / duration, 0.0), 1.0), duration


class MinimumJerkPlanar:
    """Rest-to-rest minimum-jerk segments through planar waypoints.

    Args:
        times: Strictly increasing arrival times [s], times[0] = start.
        poses: One [x, y, theta] per time [m, m, rad].
    """

    def __init__(self, times: Sequence[float], poses: Sequence[Sequence[float]]) -> None:
        self.times = np.asarray(times, dtype=float)
        self._times = self.times.tolist()
        self.poses = np.asarray(poses, dtype=float)
        if self.poses.shape != (self.times.size, 3) or self.times.size < 2:
            raise SceneError("waypoints need >= 2 times and one [x, y, theta] per time")
        if np.any(np.diff(self.times) <= 0):
            raise SceneError(f"waypoint times must increase strictly, got {self.times.tolist()}")

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The waypoint times [s]: where the motion's higher derivatives may jump."""
        return tuple(self.times.tolist())

    def __call__(self, t: float) -> PlanarMotion:
        """The desired motion at t (held at the last waypoint after the end)."""
        k, tau, duration = _segment(self._times, t)
        s, ds, dds = _minimum_jerk(tau)
        delta = self.poses[k + 1] - self.poses[k]
        return PlanarMotion(
            self.poses[k] + s * delta, ds / duration * delta, dds / duration**2 * delta
        )


def planar_root_motion(motion: PlanarMotion) -> RootJointMotion:
    """World-axes planar motion to the planar joint's (x, y, cos, sin) and body velocity."""
    x, y, theta = motion.pose
    c, s = np.cos(theta), np.sin(theta)
    rotation_t = np.array([[c, s], [-s, c]])
    w = motion.velocity[2]
    v_body = rotation_t @ motion.velocity[:2]
    a_body = rotation_t @ motion.acceleration[:2] + w * np.array([v_body[1], -v_body[0]])
    return RootJointMotion(
        np.array([x, y, c, s]),
        np.array([v_body[0], v_body[1], w]),
        np.array([a_body[0], a_body[1], motion.acceleration[2]]),
    )


def free_root_motion(
    placement: pin.SE3, velocity: np.ndarray, acceleration: np.ndarray
) -> RootJointMotion:
    """World-axes pose, twist [v; w] and [dv; dw] of the root origin to a free flyer's (q, v, a)."""
    R_t = placement.rotation.T
    v_local, w_local = R_t.dot(velocity[:3]), R_t.dot(velocity[3:])
    a_local = R_t.dot(acceleration[:3]) - pin.skew(w_local).dot(v_local)  # np.cross is slow
    return RootJointMotion(
        pin.SE3ToXYZQUAT(placement),
        np.concatenate([v_local, w_local]),
        np.concatenate([a_local, R_t.dot(acceleration[3:])]),
    )


class MinimumJerkSE3:
    """Rest-to-rest minimum-jerk segments through SE(3) waypoints (free-flyer objects).

    Position follows the quintic profile along the straight segment; orientation follows the
    same profile along the geodesic R_k exp(s log(R_k' R_{k+1})) of SO(3).

    Args:
        times: Strictly increasing arrival times [s].
        placements: One pin.SE3 per time (the object root in the world).
    """

    def __init__(self, times: Sequence[float], placements: Sequence[pin.SE3]) -> None:
        self.times = np.asarray(times, dtype=float)
        self._times = self.times.tolist()
        self.placements = [p.copy() for p in placements]
        if len(self.placements) != self.times.size or self.times.size < 2:
            raise SceneError("SE(3) waypoints need >= 2 times and one placement per time")
        if np.any(np.diff(self.times) <= 0):
            raise SceneError(f"waypoint times must increase strictly, got {self.times.tolist()}")
        self._segments = [self._segment_constants(k) for k in range(len(self.placements) - 1)]

    def _segment_constants(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment k's translation, rotation axis-angle (start frame) and that axis in world."""
        start, end = self.placements[k], self.placements[k + 1]
        axis_angle = pin.log3(start.rotation.T.dot(end.rotation))
        # the axis is fixed along the geodesic R_k exp(s log(R_k' R_k+1))
        return end.translation - start.translation, axis_angle, start.rotation.dot(axis_angle)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The waypoint times [s]: where the motion's higher derivatives may jump."""
        return tuple(self.times.tolist())

    def __call__(self, t: float) -> RootJointMotion:
        """The desired root-joint motion at t (held at the last waypoint after the end)."""
        k, tau, duration = _segment(self._times, t)
        s, ds, dds = _minimum_jerk(tau)
        ds, dds = ds / duration, dds / duration**2
        start = self.placements[k]
        delta_p, axis_angle, omega_world = self._segments[k]
        placement = pin.SE3(
            start.rotation.dot(pin.exp3(s * axis_angle)), start.translation + s * delta_p
        )
        velocity = np.concatenate([ds * delta_p, ds * omega_world])
        acceleration = np.concatenate([dds * delta_p, dds * omega_world])
        return free_root_motion(placement, velocity, acceleration)


class SplinePlanar:
    """The minimum-jerk spline through planar waypoints [x, y, theta] (theory §4.3.1).

    Args:
        times: Strictly increasing times [s].
        poses: One [x, y, theta] per time [m, m, rad] (theta as given: not wrapped).
        velocities: One [xdot, ydot, thetadot] per time [m/s, m/s, rad/s], or None.
        ends: "rest" (waypoints) or "free" (samples of a recorded motion).
    """

    def __init__(
        self,
        times: Sequence[float],
        poses: Sequence[Sequence[float]],
        velocities: Sequence[Sequence[float]] | None = None,
        ends: Ends = "rest",
    ) -> None:
        given = None if velocities is None else np.asarray(velocities, dtype=float)
        self.spline = QuinticSpline(times, np.asarray(poses, dtype=float), given, ends)
        self.times = self.spline.times

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The waypoint times [s]: where the motion's higher derivatives may jump."""
        return tuple(self.times.tolist())

    def __call__(self, t: float) -> PlanarMotion:
        """The desired motion at t (held at rest at the last waypoint after the end)."""
        return PlanarMotion(*self.spline(t))


class SplineSE3:
    """Minimum-jerk position spline and C2 rotation spline through SE(3) waypoints (§4.3.1).

    Args:
        times: Strictly increasing times [s].
        placements: One pin.SE3 per time (the object root in the world).
        velocities: One [v; w] per time, or None: v the root origin's velocity, w the angular
            velocity, both in world axes [m/s, rad/s].
        ends: "rest" (waypoints) or "free" (samples of a recorded motion).
    """

    def __init__(
        self,
        times: Sequence[float],
        placements: Sequence[pin.SE3],
        velocities: Sequence[Sequence[float]] | None = None,
        ends: Ends = "rest",
    ) -> None:
        given = None if velocities is None else np.asarray(velocities, dtype=float)
        if given is not None and given.shape != (len(placements), 6):
            raise SceneError("SE(3) spline velocities need one [v; w] of 6 numbers per placement")
        translations = np.array([p.translation for p in placements])
        linear = None if given is None else given[:, :3]
        angular = None if given is None else given[:, 3:]
        self.position = QuinticSpline(times, translations, linear, ends)
        self.rotation = RotationSpline(times, [p.rotation for p in placements], angular, ends)
        self.times = self.position.times

    def world(self, t: float) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
        """The placement, twist [v; w] and its derivative [dv; dw] at t, world axes."""
        position = self.position(t)
        rotation, omega, alpha = self.rotation(t)
        return (
            pin.SE3(rotation, position.value),
            np.concatenate([position.velocity, omega]),
            np.concatenate([position.acceleration, alpha]),
        )

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The waypoint times [s]: where the motion's higher derivatives may jump."""
        return tuple(self.times.tolist())

    def __call__(self, t: float) -> RootJointMotion:
        """The desired root-joint motion at t (held at rest at the last waypoint after the end)."""
        return free_root_motion(*self.world(t))
