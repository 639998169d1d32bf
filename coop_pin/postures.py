"""Start postures found, not hand-given: multi-seed inverse kinematics on a robot's grasp.

A robot's posture at t = 0 must put its grasp frame on the held object frame (on the grasp's task
axes). Newton steps (minimum norm, projected into the joint limits less 1 % of each range, so
that no posture found sits on a limit) run from several seeds: the posture the scene gives (when
it gives one), the robot's reference posture (SRDF default or neutral), zero, the middle of every
joint range and random postures within the limits (fixed seed: the same scene always finds the
same postures). A solution counts when it closes the grasp, lies inside the limits and is not
singular; they are ranked by manipulability, discounted near a joint limit (theory §4.8).

`find_postures` chooses for every robot of a scene at once: the best-ranked combination whose
collision geometry leaves the other robots, the object (but at the grasp) and the floor clear
(`coop_pin.collisions`). A given posture that works is kept as it is, so that a frozen posture
reproduces; when every robot's is, no search runs and no mesh loads (`coop-pin check` and
`run` then test it in their walk of the motion). When a search runs, a given posture that
collides is replaced, and the choice says so.

When no seed gives a usable posture the error says why, telling apart "out of reach" (farther
than the arm's links reach), "joint limit", "singular", "did not converge" and "collides".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from .collisions import SceneCollisions
from .errors import (
    GraspOutOfReach,
    InverseKinematicsFailed,
    PostureCollides,
    PostureOutsideLimits,
    SingularGrasp,
)
from .geometry import task_error
from .robots import RobotModel, arm_reach
from .scene import Scene

_TOLERANCE = 1e-12  # norm of the grasp error of a converged solution
_ITERATIONS = 100
_RANDOM_SEEDS = 12
_SEED = 0  # of the random postures: the same scene always finds the same posture
_SINGULAR = 1e-3  # smallest singular value of the task Jacobian below this: singular
_UNBOUNDED = 1e3  # a limit beyond this (rad or m) is no limit (e.g. a continuous joint)
_MARGIN = 0.1  # fraction of a joint's range near a limit where the score is discounted
_STEP = 0.5  # largest Newton step norm [rad or m]
_INSIDE = 0.01  # fraction of a joint's range that the search keeps inside each of its limits
_SAME = 1e-6  # [rad or m]: two solutions closer than this are one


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
        note: Why it was chosen over a better-ranked one ("" when it is the best), e.g. the
            given posture collides.
    """

    q: np.ndarray
    seed: str
    manipulability: float
    smallest_singular_value: float
    limit_margin: float
    note: str = ""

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


def search_limits(robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The range the search projects into: each bounded joint's limits less 1 % of its range."""
    lower, upper, bounded = position_limits(robot)
    inside = np.where(bounded, _INSIDE * (upper - lower), 0.0)
    return lower + inside, upper - inside, bounded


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
    lower, upper, bounded = search_limits(robot)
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


def find_posture(
    robot: RobotModel,
    axes: Sequence[int],
    target: pin.SE3,
    given: Sequence[float] | None = None,
    where: str = "at t = 0",
) -> PostureChoice:
    """The posture of `robot` with its grasp frame on `target` (on the task `axes`).

    The best-ranked of `posture_candidates`; no collision is tested (`find_postures` does).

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
    return posture_candidates(robot, axes, target, given, where)[0]


def posture_candidates(
    robot: RobotModel,
    axes: Sequence[int],
    target: pin.SE3,
    given: Sequence[float] | None = None,
    where: str = "at t = 0",
    search: bool = False,
) -> list[PostureChoice]:
    """Every usable posture the seeds give, best first (`PostureChoice.score`), one per solution.

    A given posture that works comes first and alone, unless `search`: then the others follow.

    Raises:
        GraspOutOfReach, PostureOutsideLimits, SingularGrasp, InverseKinematicsFailed: None.
    """
    solutions, best_error = [], np.inf
    for seed, start in _seeds(robot, None if given is None else np.asarray(given, dtype=float)):
        q, error = _given_as_it_is(robot, axes, target, start) if seed == "given" else (None, 0)
        if q is None:
            q, error = _newton(robot, axes, target, start)
        best_error = min(best_error, error)
        if error < _TOLERANCE:
            choice = _evaluate(robot, axes, q, seed)
            if seed == "given" and choice.smallest_singular_value >= _SINGULAR and not search:
                return [choice]
            solutions.append(choice)
    usable = [s for s in solutions if s.smallest_singular_value >= _SINGULAR]
    given_first = sorted(usable, key=lambda s: (s.seed != "given", -s.score))  # stable: seeds
    distinct: list[PostureChoice] = []
    for choice in given_first:
        if all(np.linalg.norm(choice.q - other.q) > _SAME for other in distinct):
            distinct.append(choice)
    if distinct:
        return distinct
    raise _no_posture(robot, axes, target, solutions, best_error, where)


def _given_as_it_is(
    robot: RobotModel, axes: Sequence[int], target: pin.SE3, q: np.ndarray
) -> tuple[np.ndarray | None, float]:
    """The given q itself when it closes the grasp strictly inside the limits; else (None, 0)."""
    lower, upper, bounded = position_limits(robot)
    if np.any(bounded & ((q <= lower) | (q >= upper))):
        return None, 0.0
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    error = float(np.linalg.norm(task_error(data.oMf[robot.grasp_frame_id], target, axes)))
    return (q, error) if error < _TOLERANCE else (None, 0.0)


def find_postures(
    scene: Scene,
    targets: Sequence[pin.SE3],
    q_object: np.ndarray,
    where: str = "at t = 0",
) -> list[PostureChoice]:
    """Every robot's posture, their collision geometry clear of each other, object and floor.

    Each robot's `posture_candidates` on its target (its grasp's axes, its given posture);
    when every robot keeps its given posture, that is the choice (no mesh loads). Otherwise the
    first combination in rank order (robot by robot, each against those already placed) whose
    pairs do not intersect (`coop_pin.collisions`, the object at `q_object`).

    Raises:
        GraspOutOfReach, PostureOutsideLimits, SingularGrasp, InverseKinematicsFailed: A robot
            has no usable posture at all.
        PostureCollides: Every combination collides (names the pair and the fix).
    """
    given = [spec.posture for spec in scene.spec.robots]
    args = [
        (robot, grasp.task_axes, target, posture, where)
        for robot, grasp, target, posture in zip(
            scene.robots, scene.grasps, targets, given, strict=True
        )
    ]
    ranked = [posture_candidates(*a) for a in args]
    if all(options[0].seed == "given" for options in ranked):
        return [options[0] for options in ranked]
    ranked = [  # a given posture that works came alone: the others too now
        posture_candidates(*a, search=True) if options[0].seed == "given" else options
        for a, options in zip(args, ranked, strict=True)
    ]
    collisions = SceneCollisions(scene)
    clear = [
        _clear_of_object_and_floor(collisions, i, options, q_object, where)
        for i, options in enumerate(ranked)
    ]
    chosen = _first_apart(collisions, clear, [], [MAX_COMBINATIONS])
    if chosen is None:
        raise _robots_collide(scene, collisions, clear, where)
    return [_noted(collisions, i, chosen, ranked[i], q_object) for i in range(len(chosen))]


_COLLISION_FIX = (
    "move a base, the object's start pose or the grasp (object_frame, tool_xyz, tool_rpy)"
)


def _clear_of_object_and_floor(
    collisions: SceneCollisions,
    i: int,
    options: list[PostureChoice],
    q_object: np.ndarray,
    where: str,
) -> list[PostureChoice]:
    """Robot i's candidates whose links leave the object (but at its grasp) and the floor clear."""
    clear = [c for c in options if not collisions.robot_contacts(i, c.q, q_object)]
    if clear:
        return clear
    contact = collisions.robot_contacts(i, options[0].q, q_object)[0]
    raise PostureCollides(
        collisions.robots[i].owner,
        f"every posture that closes its grasp {where} ({len(options)} found) intersects the "
        f"{contact.owners[1]}: the best-ranked one puts {contact} into each other; "
        f"{_COLLISION_FIX}",
    )


MAX_COMBINATIONS = 10_000  # postures tried against those placed before the search gives up


def _first_apart(
    collisions: SceneCollisions,
    clear: list[list[PostureChoice]],
    placed: list[PostureChoice],
    budget: list[int],
) -> list[PostureChoice] | None:
    """Depth first, in rank order: the first choice per robot apart from every robot placed.

    None when there is none, or after `budget[0]` tries (many robots whose postures collide).
    """
    i = len(placed)
    if i == len(clear):
        return placed
    for choice in clear[i]:
        budget[0] -= 1
        if budget[0] < 0:
            return None
        if all(
            not collisions.pair_contacts(j, other.q, i, choice.q) for j, other in enumerate(placed)
        ):
            found = _first_apart(collisions, clear, [*placed, choice], budget)
            if found is not None:
                return found
    return None


def _robots_collide(
    scene: Scene, collisions: SceneCollisions, clear: list[list[PostureChoice]], where: str
) -> PostureCollides:
    """The refusal when every combination collides: the pair of the best-ranked ones."""
    best = [options[0] for options in clear]
    pairs = [(i, j) for i in range(len(best)) for j in range(i + 1, len(best))]
    # (the best-ranked ones, were they apart, would have been the choice)
    contact = next(
        found[0]
        for i, j in pairs
        if (found := collisions.pair_contacts(i, best[i].q, j, best[j].q))
    )
    first, second = contact.owners
    return PostureCollides(
        first,
        f"every combination of the postures that close the grasps {where} puts robot '{first}' "
        f"into robot '{second}' ({' x '.join(str(len(o)) for o in clear)} tried): the best-ranked "
        f"ones put {contact} into each other; {_COLLISION_FIX}",
    )


def _noted(
    collisions: SceneCollisions,
    i: int,
    chosen: list[PostureChoice],
    options: list[PostureChoice],
    q_object: np.ndarray,
) -> PostureChoice:
    """Robot i's choice, saying why when its given posture (which works) was not kept."""
    choice = chosen[i]
    given = options[0] if options[0].seed == "given" else None
    if given is None or choice.seed == "given":
        return choice
    contacts = collisions.robot_contacts(i, given.q, q_object) + [
        contact
        for j, other in enumerate(chosen)
        if j != i
        for contact in collisions.pair_contacts(i, given.q, j, other.q)
    ]
    if contacts:
        return replace(choice, note=f"its given posture collides ({contacts[0]})")
    return replace(choice, note="its given posture leaves the other robots no posture clear of it")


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
    """'closes only with joint J at v (...)' when the grasp closes only on or past a limit.

    "On" is within the 1 % of the range the search keeps inside each limit; a joint without
    limits (a continuous one) is never on or past one.
    """
    lower, upper, bounded = position_limits(robot)
    inner_lower, inner_upper, _ = search_limits(robot)
    unlimited = replace(robot, model=_without_limits(robot.model))
    for _, start in _seeds(robot, None):
        q, error = _newton(unlimited, axes, target, start)
        beyond = np.full(robot.nq, -np.inf)
        beyond[bounded] = np.maximum(inner_lower - q, q - inner_upper)[bounded]
        if error < _TOLERANCE and beyond.max() > 0:
            j = int(np.argmax(beyond))
            name = robot.joint_names[j].split("/", 1)[-1]
            inside = "" if q[j] < lower[j] or q[j] > upper[j] else ", within the 1 % kept inside"
            return (
                f"closes only with joint '{name}' at {q[j]:.3f} (limits [{lower[j]:.3f}, "
                f"{upper[j]:.3f}]{inside})"
            )
    return None


def _without_limits(model: pin.Model) -> pin.Model:
    """A copy of `model` whose joints have no position limits."""
    copy = model.copy()
    copy.lowerPositionLimit = np.full(model.nq, -np.inf)
    copy.upperPositionLimit = np.full(model.nq, np.inf)
    return copy
