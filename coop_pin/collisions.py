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

from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from .errors import CollisionOnPath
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

    def placed(self, q: np.ndarray) -> list[tuple[str, coal.CollisionGeometry, coal.Transform3s]]:
        """(name, shape, world placement) of each collision object at the part's q."""
        pin.updateGeometryPlacements(self.model, self._data, self.geometry, self._geometry_data, q)
        return [
            (o.name, o.geometry, coal.Transform3s(m.rotation, m.translation))
            for o, m in zip(self.geometry.geometryObjects, self._geometry_data.oMg, strict=True)
        ]


def _intersect(
    a: coal.CollisionGeometry,
    a_at: coal.Transform3s,
    b: coal.CollisionGeometry,
    b_at: coal.Transform3s,
) -> bool:
    """Whether two placed shapes intersect (coal's narrow phase, no security margin)."""
    return bool(coal.collide(a, a_at, b, b_at, coal.CollisionRequest(), coal.CollisionResult()))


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
        gravity = np.asarray(scene.model.gravity.linear, dtype=float)
        up = -gravity / np.linalg.norm(gravity) if np.linalg.norm(gravity) > 0 else None
        # the half-space below the floor: points x with up . x <= 0
        self.floor = None if up is None else coal.Halfspace(up, 0.0)

    def robot_contacts(
        self, i: int, q: np.ndarray, q_object: np.ndarray | None, floor: bool = True
    ) -> list[Contact]:
        """Robot i at q against the object at `q_object` (None: not tested) and the floor."""
        part, contacts = self.robots[i], []
        shapes = part.placed(q)
        if q_object is not None:
            held = self.object.placed(q_object)
            for k, (name, shape, at) in enumerate(shapes):
                if k in part.no_object:
                    continue
                contacts += [
                    Contact(name, other, (part.owner, OBJECT))
                    for other, other_shape, other_at in held
                    if _intersect(shape, at, other_shape, other_at)
                ]
        if floor and self.floor is not None:
            identity = coal.Transform3s()
            contacts += [
                Contact(name, FLOOR, (part.owner, FLOOR))
                for k, (name, shape, at) in enumerate(shapes)
                if k not in part.no_floor and _intersect(shape, at, self.floor, identity)
            ]
        return contacts

    def pair_contacts(self, i: int, q_i: np.ndarray, j: int, q_j: np.ndarray) -> list[Contact]:
        """Every link of robot i at q_i that intersects a link of robot j at q_j."""
        first, second = self.robots[i], self.robots[j]
        theirs = second.placed(q_j)
        return [
            Contact(name, other, (first.owner, second.owner))
            for name, shape, at in first.placed(q_i)
            for other, other_shape, other_at in theirs
            if _intersect(shape, at, other_shape, other_at)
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
