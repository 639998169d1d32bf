"""Start postures found, not hand-given: multi-seed inverse kinematics on a robot's grasp.

A robot's posture at t = 0 must put its grasp frame on the held object frame (on the grasp's task
axes). Newton steps (minimum norm, projected into the joint limits) run from several seeds: the
posture the scene gives (when it gives one), the robot's reference posture (SRDF default or
neutral), zero, the middle of every joint range and random postures within the limits (fixed
seed). A solution counts when it closes the grasp, lies within the limits and is not singular;
among those the one with the largest manipulability, discounted near a joint limit, wins
(theory §4.8). A given posture that works is kept as it is, so that a frozen posture reproduces.

When no seed gives a usable posture the error says why, telling apart "out of reach" (farther
than the arm's links reach), "joint limit", "singular" and "did not converge".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from .errors import (
    GraspOutOfReach,
    InverseKinematicsFailed,
    PostureOutsideLimits,
    SingularGrasp,
)
from .geometry import task_error
from .robots import RobotModel

_TOLERANCE = 1e-12  # norm of the grasp error of a converged solution
_ITERATIONS = 100
_RANDOM_SEEDS = 12
_SEED = 0  # of the random postures: the same scene always finds the same posture
_SINGULAR = 1e-3  # smallest singular value of the task Jacobian below this: singular
_UNBOUNDED = 1e3  # a limit beyond this (rad or m) is no limit (e.g. a continuous joint)
_MARGIN = 0.1  # fraction of a joint's range near a limit where the score is discounted
_STEP = 0.5  # largest Newton step norm [rad or m]


@dataclass(frozen=True)
class PostureChoice:
    """The posture a robot starts from, and how good it is.

    Attributes:
        q: Joint positions [rad or m] with the grasp closed.
        seed: Where the search started: "given", "reference", "zero", "mid-range", "random N".
        manipulability: sqrt(det(J J')) of the task Jacobian there.
        smallest_singular_value: Of the task Jacobian there.
        limit_margin: Smallest distance to a joint limit as a fraction of that joint's range
            (1 with no bounded joint).
    """

    q: np.ndarray
    seed: str
    manipulability: float
    smallest_singular_value: float
    limit_margin: float

    @property
    def score(self) -> float:
        """Manipulability, scaled down linearly inside the last 10 % of a joint's range."""
        return self.manipulability * min(1.0, self.limit_margin / _MARGIN)


def position_limits(robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper joint limits, and which joints are bounded (finite, ordered limits)."""
    lower = np.asarray(robot.model.lowerPositionLimit, dtype=float)
    upper = np.asarray(robot.model.upperPositionLimit, dtype=float)
    bounded = (
        np.isfinite(lower)
        & np.isfinite(upper)
        & (upper > lower)
        & (np.abs(lower) < _UNBOUNDED)
        & (np.abs(upper) < _UNBOUNDED)
    )
    return lower, upper, bounded


def _seeds(robot: RobotModel, given: np.ndarray | None) -> list[tuple[str, np.ndarray]]:
    """The starting postures, in order: given, reference, zero, mid-range, random."""
    lower, upper, bounded = position_limits(robot)
    low = np.where(bounded, lower, -np.pi)
    high = np.where(bounded, upper, np.pi)
    seeds = [] if given is None else [("given", np.asarray(given, dtype=float))]
    seeds += [
        ("reference", np.asarray(robot.reference_posture, dtype=float)),
        ("zero", np.zeros(robot.nq)),
        ("mid-range", 0.5 * (low + high)),
    ]
    rng = np.random.default_rng(_SEED)
    seeds += [(f"random {k}", rng.uniform(low, high)) for k in range(_RANDOM_SEEDS)]
    return seeds


def _newton(
    robot: RobotModel, axes: Sequence[int], target: pin.SE3, q: np.ndarray
) -> tuple[np.ndarray, float]:
    """Minimum-norm Newton on the grasp error, each step projected into the joint limits."""
    model, data, f = robot.model, robot.model.createData(), robot.grasp_frame_id
    lower, upper, bounded = position_limits(robot)
    q = np.where(bounded, np.clip(q, lower, upper), q)
    error = np.full(len(axes), np.inf)
    for _ in range(_ITERATIONS):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        error = task_error(data.oMf[f], target, axes)
        if np.linalg.norm(error) < _TOLERANCE:
            break
        J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[list(axes)]
        step = np.linalg.lstsq(J, error, rcond=None)[0]
        q = pin.integrate(model, q, step / max(1.0, np.linalg.norm(step) / _STEP))
        q = np.where(bounded, np.clip(q, lower, upper), q)
    return q, float(np.linalg.norm(error))


def _evaluate(robot: RobotModel, axes: Sequence[int], q: np.ndarray, seed: str) -> PostureChoice:
    """Manipulability, smallest singular value and limit margin of a converged posture."""
    model, data, f = robot.model, robot.model.createData(), robot.grasp_frame_id
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[list(axes)]
    singular_values = np.linalg.svd(J, compute_uv=False)
    lower, upper, bounded = position_limits(robot)
    margins = np.minimum(q - lower, upper - q)[bounded] / (upper - lower)[bounded]
    return PostureChoice(
        q=q,
        seed=seed,
        manipulability=float(np.prod(singular_values)),
        smallest_singular_value=float(singular_values[-1]),
        limit_margin=float(margins.min()) if margins.size else 1.0,
    )


def arm_reach(robot: RobotModel) -> tuple[np.ndarray, float]:
    """The first moving joint's origin in the world and how far the grasp frame can be from it.

    The sum of the distances between consecutive joint origins (and to the grasp frame) along the
    chain: fixed for revolute joints, which turn about their origin. inf with a prismatic joint.
    """
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(robot.reference_posture, dtype=float))
    chain = [j for j in model.supports[model.frames[robot.grasp_frame_id].parentJoint] if j > 0]
    if any("Prismatic" in model.joints[j].shortname() for j in chain):
        return data.oMi[chain[0]].translation.copy(), np.inf
    points = [data.oMi[j].translation for j in chain] + [data.oMf[robot.grasp_frame_id].translation]
    reach = sum(float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:], strict=False))
    return points[0].copy(), reach


def find_posture(
    robot: RobotModel,
    axes: Sequence[int],
    target: pin.SE3,
    given: Sequence[float] | None = None,
    where: str = "at t = 0",
) -> PostureChoice:
    """The posture of `robot` with its grasp frame on `target` (on the task `axes`).

    Args:
        robot: The robot's own model.
        axes: Rows of the world-aligned 6D frame velocity its grasp constrains.
        target: Placement of the held object frame in the world.
        given: The scene's posture: kept when it works, otherwise the search starts there.
        where: When or where the target is, for the messages.

    Raises:
        GraspOutOfReach, PostureOutsideLimits, SingularGrasp, InverseKinematicsFailed: No seed
            gave a usable posture (each names the robot and what to change).
    """
    solutions, best_error = [], np.inf
    for seed, start in _seeds(robot, None if given is None else np.asarray(given, dtype=float)):
        q, error = _newton(robot, axes, target, start)
        best_error = min(best_error, error)
        if error < _TOLERANCE:
            choice = _evaluate(robot, axes, q, seed)
            if seed == "given" and choice.smallest_singular_value >= _SINGULAR:
                return choice
            solutions.append(choice)
    usable = [s for s in solutions if s.smallest_singular_value >= _SINGULAR]
    if usable:
        return max(usable, key=lambda s: s.score)
    raise _no_posture(robot, axes, target, solutions, best_error, where)


def _no_posture(
    robot: RobotModel,
    axes: Sequence[int],
    target: pin.SE3,
    singular: list[PostureChoice],
    best_error: float,
    where: str,
) -> Exception:
    """Why no seed gave a posture: out of reach, joint limit, singular, or no convergence."""
    shoulder, reach = arm_reach(robot)
    distance = float(np.linalg.norm(target.translation - shoulder))
    fix = "move its base, the object or the grasp"
    if distance > reach:
        return GraspOutOfReach(
            robot.name,
            f"its grasp {where} is out of reach: {distance:.3f} m from its first joint, which "
            f"its links reach only to {reach:.3f} m; {fix}",
        )
    if singular:
        worst = max(singular, key=lambda s: s.smallest_singular_value)
        return SingularGrasp(
            robot.name,
            f"every posture that closes its grasp {where} is singular (smallest singular value "
            f"{worst.smallest_singular_value:.2g} of the task Jacobian); {fix}",
        )
    outside = _closest_outside_limits(robot, axes, target)
    if outside is not None:
        return PostureOutsideLimits(robot.name, f"its grasp {where} {outside}; {fix}")
    return InverseKinematicsFailed(
        robot.name,
        f"inverse kinematics of its grasp {where} did not converge from "
        f"{3 + _RANDOM_SEEDS} seeds (best error {best_error:.3g}); {fix}, or give a "
        "posture near a solution",
    )


def _closest_outside_limits(robot: RobotModel, axes: Sequence[int], target: pin.SE3) -> str | None:
    """'needs joint J at v (limits [lo, hi])' when the grasp closes only outside the limits."""
    lower, upper, bounded = position_limits(robot)
    unlimited = replace(robot, model=_without_limits(robot.model))
    for _, start in _seeds(robot, None):
        q, error = _newton(unlimited, axes, target, start)
        # an unbounded (continuous) joint is never beyond: its limits are no part of the test
        beyond = np.where(bounded, np.maximum(lower - q, q - upper), -np.inf)
        if error < _TOLERANCE and beyond.max() > 0:
            j = int(np.argmax(beyond))
            name = robot.joint_names[j].split("/", 1)[-1]
            return (
                f"closes only with joint '{name}' at {q[j]:.3f} (limits [{lower[j]:.3f}, "
                f"{upper[j]:.3f}])"
            )
    return None


def _without_limits(model: pin.Model) -> pin.Model:
    """A copy of `model` whose joints have no position limits."""
    copy = model.copy()
    copy.lowerPositionLimit = np.full(model.nq, -np.inf)
    copy.upperPositionLimit = np.full(model.nq, np.inf)
    return copy
