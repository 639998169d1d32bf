"""A scene as plain data: robots, one object, the grasps between them, gravity.

Nothing here loads a file; `coop_pin.scene.build.build_scene` turns a `SceneSpec` into models.
Positions are in metres, angles in radians, rotations as roll-pitch-yaw (XYZ fixed axes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

RootJoint = Literal["planar", "free"]
GraspType = Literal["point", "weld"]
ROOT_JOINTS: tuple[str, ...] = ("planar", "free")
GRASP_TYPES: tuple[str, ...] = ("point", "weld")


@dataclass(frozen=True)
class RobotSpec:
    """One manipulator of the scene.

    Attributes:
        name: Unique name; prefixes the robot's joint and frame names.
        source: URDF path, a shipped URDF name (e.g. "planar_3r") or an example-robot-data name.
        grasp_frame: Frame of the robot that holds the object (and carries the wrist sensor).
        base_position: Position of the robot's root link in the world [m].
        base_rpy: Orientation of the root link in the world (roll, pitch, yaw) [rad].
        locked_joints: Joints frozen at the reference posture (e.g. gripper fingers).
        package_dirs: Extra folders to resolve `package://` meshes.
        posture: Initial guess of the joint positions; fixes the redundant (null-space) posture.
        friction: Viscous joint friction of the true plant, D_i = diag(friction) [N m s/rad].
    """

    name: str
    source: str
    grasp_frame: str
    base_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    locked_joints: tuple[str, ...] = ()
    package_dirs: tuple[str, ...] = ()
    posture: tuple[float, ...] | None = None
    friction: tuple[float, ...] | float = 0.0


@dataclass(frozen=True)
class ObjectSpec:
    """The object held by the robots.

    Attributes:
        source: URDF path or shipped URDF name (e.g. "bar").
        root_joint: "planar" (moves in the world x-y plane) or "free" (free-flyer).
        position: Initial position of the object's root link in the world [m].
        rpy: Initial orientation (roll, pitch, yaw) [rad]; a planar object uses only the yaw.
        name: Prefix of the object's names in the combined model.
    """

    source: str
    root_joint: RootJoint = "free"
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "object"


@dataclass(frozen=True)
class GraspSpec:
    """A rigid grasp: the robot's grasp frame coincides with a frame of the object.

    Attributes:
        robot: Name of the robot.
        object_frame: Frame of the object held by that robot.
        type: "point" (3D point constraint: a force, no moment) or "weld" (6D: force and moment).
    """

    robot: str
    object_frame: str
    type: GraspType = "point"


@dataclass(frozen=True)
class MotionSpec:
    """The object's desired motion: by default rest-to-rest minimum-jerk segments through waypoints.

    Attributes:
        times: Strictly increasing arrival times [s].
        poses: One pose per time: (x, y, theta) for a planar object, (x, y, z, roll, pitch, yaw)
            for a free one [m, rad].
        internal_force: Desired internal (tension) force between the grasps [N].
        redundancy: "hold" (redundant joints held at their initial posture) or "align" (planar:
            each robot's joint angles sum to theta_d + its offset).
        align_offsets: The offsets of "align", one per robot [rad].
        kind: "waypoints" (times and poses), or the name of a closed-form trajectory: "paper"
            (Section V's, theory §4.3; times and poses unused).
    """

    times: tuple[float, ...] = ()
    poses: tuple[tuple[float, ...], ...] = ()
    internal_force: float = 0.0
    redundancy: str = "hold"
    align_offsets: tuple[float, ...] = ()
    kind: str = "waypoints"


@dataclass(frozen=True)
class SceneSpec:
    """Robots around one object, the grasps that close the chain, gravity [m/s^2], a motion.

    `gain_policy` names how the controllers' gains are chosen (`coop_pin.control.policies`):
    "inertia_scaled" (any robot) or "paper" (Section V's gains).
    """

    name: str
    robots: tuple[RobotSpec, ...]
    object: ObjectSpec
    grasps: tuple[GraspSpec, ...]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    description: str = field(default="", compare=False)
    motion: MotionSpec | None = None
    gain_policy: str = "inertia_scaled"


def _tuples(values: dict, keys: tuple[str, ...]) -> dict:
    """Lists (as JSON gives them) back to tuples for the given keys."""
    return {k: (tuple(v) if k in keys and isinstance(v, list) else v) for k, v in values.items()}


def spec_from_dict(data: dict) -> SceneSpec:
    """Rebuild a `SceneSpec` from `dataclasses.asdict` output (e.g. a run's metadata.json)."""
    robot_keys = (
        "base_position",
        "base_rpy",
        "locked_joints",
        "package_dirs",
        "posture",
        "friction",
    )
    robots = tuple(RobotSpec(**_tuples(r, robot_keys)) for r in data["robots"])
    obj = ObjectSpec(**_tuples(data["object"], ("position", "rpy")))
    grasps = tuple(GraspSpec(**g) for g in data["grasps"])
    return SceneSpec(
        name=data["name"],
        robots=robots,
        object=obj,
        grasps=grasps,
        gravity=tuple(data["gravity"]),
        description=data.get("description", ""),
        motion=_motion_from_dict(data.get("motion")),
        gain_policy=data.get("gain_policy", "inertia_scaled"),
    )


def _motion_from_dict(data: dict | None) -> MotionSpec | None:
    if data is None:
        return None
    return MotionSpec(
        times=tuple(data.get("times", ())),
        poses=tuple(tuple(p) for p in data.get("poses", ())),
        internal_force=data.get("internal_force", 0.0),
        redundancy=data.get("redundancy", "hold"),
        align_offsets=tuple(data.get("align_offsets", ())),
        kind=data.get("kind", "waypoints"),
    )
