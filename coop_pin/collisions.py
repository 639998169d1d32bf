"""Which pairs of a scene's collision geometry intersect: robots, the object and the floor.

The geometry is the URDFs' `<collision>` elements (Pinocchio's `GeometryModel`, tested by coal);
a link without one collides with nothing (the shipped planar robot, bar and triangle have none).
Three kinds of pair are tested, with no clearance (touching counts only when coal finds the
shapes intersect):

- a link of one robot and a link of another;
- a robot's link and the object, except the links that move with the robot's grasp frame (the
  geometry on the joint that carries it: the hand, its locked fingers, the flange). Their place
  on the object is fixed by the grasp itself (a weld fixes it whole, a point grasp its point),
  so a posture cannot move them off it: touching there is the grasp's design;
- a robot's link and the floor, the plane through the world origin across gravity (z = 0 under
  the default gravity; none when gravity is zero), except the links fixed to the world (a base
  stands on the floor by design).

Not tested: a robot's links against each other (adjacent links overlap in most URDFs; a robot's
self-collision is its own description's business) and the object against the floor (the
scene's motion puts it where it wants). The geometry loads on first use (`GeometryOnFirstUse`):
building a `SceneCollisions` loads every mesh of the scene.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from .errors import CollisionOnPath
from .interfaces import RobotDesired
from .robots import arm_reach
from .scene import Scene

FLOOR = "floor"
OBJECT = "object"


@dataclass(frozen=True)
class Contact:
    """Two intersecting collision objects, by their (prefixed) geometry names and owners.

    Attributes:
        first, second: Geometry names, e.g. "left/panda_link5_0", "object/box_0", "floor".
        owners: The robot names, "object" or "floor", of first and second.
    """

    first: str
    second: str
    owners: tuple[str, str]

    def __str__(self) -> str:
        return f"'{self.first}' and '{self.second}'"


@dataclass
class _Part:
    """One part's collision geometry (a robot's or the object's), placed by its own model."""

    owner: str
    model: pin.Model
    geometry: pin.GeometryModel
    no_object: frozenset[int]  # its objects exempt from the object (move with the grasp)
    no_floor: frozenset[int]  # its objects exempt from the floor (fixed to the world)

    def __post_init__(self) -> None:
        self._data = self.model.createData()
        self._geometry_data = self.geometry.createData()
        objects = self.geometry.geometryObjects
        for item in objects:
            item.geometry.computeLocalAABB()
        self._names = [str(o.name) for o in objects]
        self._shapes = [o.geometry for o in objects]
        self._centers = np.array([o.geometry.aabb_center for o in objects]).reshape(-1, 3)
        self._radii = np.array([o.geometry.aabb_radius for o in objects], dtype=float)

    @property
    def extent(self) -> float:
        """The largest distance from a collision object's joint origin to a point of it [m]."""
        objects = zip(self.geometry.geometryObjects, self._centers, self._radii, strict=True)
        return max(
            (float(np.linalg.norm(o.placement.act(c))) + r for o, c, r in objects), default=0.0
        )

    def placed(self, q: np.ndarray) -> _Placed:
        """The part's collision objects at its q, in the world."""
        pin.updateGeometryPlacements(self.model, self._data, self.geometry, self._geometry_data, q)
        at = list(self._geometry_data.oMg)
        centers = np.array([m.act(c) for m, c in zip(at, self._centers, strict=True)])
        return _Placed(self._names, self._shapes, at, centers.reshape(-1, 3), self._radii)


class _Placed(NamedTuple):
    """A part's collision objects placed in the world, and the spheres that hold them."""

    names: list[str]
    shapes: list[coal.CollisionGeometry]
    at: list[pin.SE3]
    centers: np.ndarray  # n x 3 [m], world
    radii: np.ndarray  # n [m]

    def collide(self, k: int, shape: coal.CollisionGeometry, at: pin.SE3) -> bool:
        """Whether object k intersects `shape` placed at `at` (coal, no margin)."""
        mine, theirs = self.at[k], coal.Transform3s(at.rotation, at.translation)
        here = coal.Transform3s(mine.rotation, mine.translation)
        request, result = coal.CollisionRequest(), coal.CollisionResult()
        return bool(coal.collide(self.shapes[k], here, shape, theirs, request, result))


def _touching(a: _Placed, b: _Placed) -> list[tuple[int, int]]:
    """The pairs (k of a, m of b) that intersect: their spheres overlap (all at once), then coal."""
    apart = np.linalg.norm(a.centers[:, None, :] - b.centers[None, :, :], axis=2)
    close = np.argwhere(apart <= a.radii[:, None] + b.radii[None, :]).tolist()
    return [(k, m) for k, m in close if a.collide(k, b.shapes[m], b.at[m])]


def floor_normal(scene: Scene) -> np.ndarray | None:
    """The floor's upward normal, against gravity; None without gravity (no floor).

    The floor is the plane through the origin across gravity.
    """
    gravity = np.asarray(scene.model.gravity.linear, dtype=float)
    norm = float(np.linalg.norm(gravity))
    return -gravity / norm if norm > 0 else None


class SceneCollisions:
    """The scene's collision pairs (module docstring), tested at given configurations.

    Configurations are per part: each robot's own q (`RobotModel.model`) and the object's
    root-joint configuration, so that a posture search can place the robots one by one.
    """

    def __init__(self, scene: Scene) -> None:
        self.robots = [
            _Part(
                robot.name,
                robot.model,
                robot.collision_model,
                _moving_with(robot.collision_model, robot.model.frames[robot.grasp_frame_id]),
                frozenset(
                    k
                    for k, o in enumerate(robot.collision_model.geometryObjects)
                    if o.parentJoint == 0
                ),
            )  # fmt: skip
            for robot in scene.robots
        ]
        self.object = _Part(
            OBJECT, scene.object.model, scene.object.collision_model, frozenset(), frozenset()
        )
        up = floor_normal(scene)  # the half-space below the floor: points x with up . x <= 0
        self.floor = None if up is None else coal.Halfspace(up, 0.0)

    def any(self) -> bool:
        """Whether some pair can be tested: a robot has collision geometry."""
        return any(part.geometry.ngeoms for part in self.robots)

    def robot_contacts(
        self, i: int, q: np.ndarray, q_object: np.ndarray | None, floor: bool = True
    ) -> list[Contact]:
        """Robot i at q against the object at `q_object` (None: not tested) and the floor."""
        part, contacts = self.robots[i], []
        shapes = part.placed(q)
        if q_object is not None:
            held = self.object.placed(q_object)
            contacts += [
                Contact(shapes.names[k], held.names[m], (part.owner, OBJECT))
                for k, m in _touching(shapes, held)
                if k not in part.no_object
            ]
        if floor and self.floor is not None:
            above = shapes.centers @ self.floor.n > shapes.radii  # (the floor through the origin)
            contacts += [
                Contact(shapes.names[k], FLOOR, (part.owner, FLOOR))
                for k in np.flatnonzero(~above).tolist()
                if k not in part.no_floor and shapes.collide(k, self.floor, pin.SE3.Identity())
            ]
        return contacts

    def pair_contacts(self, i: int, q_i: np.ndarray, j: int, q_j: np.ndarray) -> list[Contact]:
        """Every link of robot i at q_i that intersects a link of robot j at q_j."""
        first, second = self.robots[i], self.robots[j]
        mine, theirs = first.placed(q_i), second.placed(q_j)
        return [
            Contact(mine.names[k], theirs.names[m], (first.owner, second.owner))
            for k, m in _touching(mine, theirs)
        ]

    def contacts(self, q_robots: Sequence[np.ndarray], q_object: np.ndarray) -> list[Contact]:
        """Every tested pair that intersects: robots at `q_robots`, the object at `q_object`."""
        found = []
        for i, q in enumerate(q_robots):
            found += self.robot_contacts(i, q, q_object)
            for j in range(i + 1, len(q_robots)):
                found += self.pair_contacts(i, q, j, q_robots[j])
        return found


def _moving_with(geometry: pin.GeometryModel, grasp: pin.Frame) -> frozenset[int]:
    """Indices of the collision objects on the joint that carries the grasp frame."""
    return frozenset(
        k for k, o in enumerate(geometry.geometryObjects) if o.parentJoint == grasp.parentJoint
    )


def _fix(contact: Contact) -> str:
    """What to change when `contact` happens on the desired path, by the kind of its pair."""
    if contact.owners[1] == FLOOR:
        robot = contact.owners[0]
        return f"robot '{robot}' reaches into the floor: raise the object's poses or move its base"
    if contact.owners[1] == OBJECT:
        return (
            f"robot '{contact.owners[0]}' passes through the object away from its grasp: change "
            "the grasp (object_frame, tool_xyz, tool_rpy), the object's poses or the base"
        )
    return (
        f"robots '{contact.owners[0]}' and '{contact.owners[1]}' pass through each other: move "
        "their bases apart, or change the grasps or the object's poses"
    )


WALK_STEP = 0.01  # [m]: the most any point of a body moves between two instants of the walk
SPEED_MARGIN = 1.5  # on the speeds at the ends of an interval, for a peak between them


def speed_levers(scene: Scene, collisions: SceneCollisions) -> tuple[list[float], float]:
    """Per robot R [m], and the object's extent r [m]: the levers of the bodies' speeds.

    No point of a robot's links moves faster than R * sum |dq|: each revolute joint's lever is
    at most the chain's length plus the geometry's extent (`arm_reach`); R is inf with a
    prismatic joint. The object's points move at most at |v| + |omega| r.
    """
    parts = zip(scene.robots, collisions.robots, strict=True)
    return [arm_reach(r)[1] + part.extent for r, part in parts], collisions.object.extent


def walk_times(times: np.ndarray, speeds: np.ndarray, step: float = WALK_STEP) -> np.ndarray:
    """`times` with instants added so that nothing moves more than `step` between two.

    `speeds` [m/s] bound the bodies' points at each time (times `SPEED_MARGIN` for the peaks
    between): a collision deeper than twice `step` is then at one of the instants.
    """
    out = [times[:1]]
    for k in range(len(times) - 1):
        fastest = SPEED_MARGIN * max(speeds[k], speeds[k + 1])
        count = max(1, int(math.ceil((times[k + 1] - times[k]) * fastest / step)))
        out.append(np.linspace(times[k], times[k + 1], count + 1)[1:])
    return np.concatenate(out)


def walk_instants(
    scene: Scene,
    collisions: SceneCollisions,
    times: np.ndarray,
    path: Sequence[Sequence[RobotDesired]],
    object_velocity: Callable[[float], np.ndarray],
) -> np.ndarray:
    """The instants of the collision walk: `times`, and more where the bodies move fast.

    The speed bound at each time: each robot's lever times the sum of its desired |dq|, and the
    object's |v| + |omega| r (`speed_levers`); `times` alone with a prismatic joint (no bound).

    Args:
        scene: The scene.
        collisions: Its collision geometry.
        times: Instants of the desired path [s].
        path: Each robot's desired signals at each of them.
        object_velocity: t -> the object root's body velocity (3 planar, 6 free).
    """
    levers, extent = speed_levers(scene, collisions)
    speeds = np.empty(len(times))
    for k, (t, row) in enumerate(zip(times, path, strict=True)):
        v = np.asarray(object_velocity(float(t)))
        linear, angular = (v[:2], v[2:]) if v.size == 3 else (v[:3], v[3:])
        obj = np.linalg.norm(linear) + np.linalg.norm(angular) * extent
        arms = [lever * float(np.abs(s.dq).sum()) for lever, s in zip(levers, row, strict=True)]
        speeds[k] = max(obj, *arms)
    return walk_times(times, speeds) if np.all(np.isfinite(speeds)) else np.asarray(times)


def hermite(times: np.ndarray, q: np.ndarray, dq: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The values at the instants `at` of the cubic Hermite curves through (q, dq) at `times`.

    Exact for a cubic; on a path as smooth as a desired motion its error is h^4 / 384 times the
    largest fourth derivative (h the spacing of `times`).

    Args:
        times: Increasing instants [s], n of them.
        q: n x d values there.
        dq: n x d rates there.
        at: Instants within [times[0], times[-1]].
    """
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    h = (times[k + 1] - times[k])[:, None]
    s = (at - times[k])[:, None] / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * q[k] + h10 * h * dq[k] + h01 * q[k + 1] + h11 * h * dq[k + 1]


def joints_between(
    times: np.ndarray, path: Sequence[Sequence[RobotDesired]], at: np.ndarray
) -> list[list[np.ndarray]]:
    """Each robot's joints at the instants `at` (per instant, per robot), between the samples.

    On the cubic Hermite curve through the desired q and dq of the path's samples at `times`.
    """
    each = [
        hermite(
            times, np.array([row[i].q for row in path]), np.array([row[i].dq for row in path]), at
        )
        for i in range(len(path[0]))
    ]
    return [[q[k] for q in each] for k in range(len(at))]


def check_path(
    collisions: SceneCollisions,
    times: Sequence[float] | np.ndarray,
    q_robots: Sequence[Sequence[np.ndarray]],
    q_object: Sequence[np.ndarray],
    given: bool = False,
) -> None:
    """Walk the desired path: at each time, every tested pair (module docstring) apart.

    Args:
        collisions: The scene's pairs.
        times: The instants [s].
        q_robots: Per instant, each robot's desired joint positions.
        q_object: Per instant, the object's root-joint configuration.
        given: The scene gives the start postures (a collision at t = 0 then says to drop them).

    Raises:
        CollisionOnPath: The first instant (and its first pair) where two bodies intersect.
    """
    for t, robots, obj in zip(times, q_robots, q_object, strict=True):
        found = collisions.contacts(robots, obj)
        if found:
            fix = _fix(found[0])
            if given and float(t) == 0.0:
                fix += ", or remove the given postures (coop-pin then searches collision-free ones)"
            raise CollisionOnPath(found[0].first, found[0].second, float(t), fix)
