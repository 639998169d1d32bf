"""A scene as plain data: robots, one object, the grasps between them, gravity.

Nothing here loads a file; `coop_pin.scene.build.build_scene` turns a `SceneSpec` into models.
Positions are in metres, angles in radians, rotations as roll-pitch-yaw (XYZ fixed axes).
`check_robot`, `check_object`, `check_grasp`, `check_motion` and `check_scene_values` check every
value that needs no model (finite numbers, sizes, signs, names); they raise `InvalidValue` with
the field's name, which `build_scene` reports with the robot and the TOML reader with the line.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any, Literal

from .. import validation
from ..errors import InvalidValue

RootJoint = Literal["planar", "free"]
GraspType = Literal["point", "weld"]
ROOT_JOINTS: tuple[str, ...] = ("planar", "free")
GRASP_TYPES: tuple[str, ...] = ("point", "weld")
# `MotionSpec.kind`: through times and poses (stopping at each, or a spline), a pose file, or a
# closed-form trajectory of `coop_pin.desired.motion`
WAYPOINT_KINDS: tuple[str, ...] = ("waypoints", "spline")
MOTION_KINDS: tuple[str, ...] = (*WAYPOINT_KINDS, "file", "paper")
REDUNDANCIES: tuple[str, ...] = ("hold", "align")
# the law's gains (`coop_pin.control.gains.Gains.build`), and two multipliers of a policy's own
GAIN_NAMES: tuple[str, ...] = ("alpha", "beta", "gamma", "Lambda", "ell", "K", "k_f", "Gamma")
GAIN_SCALES: tuple[str, ...] = ("K_scale", "Gamma_scale")
NOMINAL_SCALE = 1.0 / 0.7  # Section V: the nominal parameters are the true ones / 0.7
# The shortest time between a spline's poses (or a pose file's samples) [s]
MIN_INTERVAL = 1e-6
# coop-pin's plant integrators (`coop_pin.plant.integrators.INTEGRATORS`)
PLANT_INTEGRATORS: tuple[str, ...] = ("rk4", "euler")
MAX_PLANT_STEP = 0.1  # [s]: a longer step is a typo (ms are meant)
MIN_PLANT_STEP = 1e-6  # [s]: a shorter one is a typo too (a 6 s run would take hours)
MAX_CONTROL_PERIOD = 0.1  # [s]: the law is a sampled form of a continuous one; 10 Hz at the least
MAX_STEPS_PER_PERIOD = 1000  # plant steps in one control period
MAX_COM_OFFSET = 10.0  # [m]: a believed centre of mass farther off is a typo
MAX_TRACKING_WINDOW = 60.0  # [s]
# The largest object mass or inertia scale of a belief (a factor of 10 either way is a typo)
MAX_OBJECT_SCALE = 10.0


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
        tool_xyz: Position of the tool frame in `grasp_frame` [m]: the robot holds the object (and
            senses the wrench) there. Zero with zero `tool_rpy`: `grasp_frame` itself.
        tool_rpy: Orientation of the tool frame in `grasp_frame` (roll, pitch, yaw) [rad].
        gains: This robot's gain overrides (names of `GAIN_NAMES` and `GAIN_SCALES`), over the
            scene's `gains`.
        belief_urdf: A URDF of this robot as its controller believes it (theta_hat(0) from its
            parameters); "": the true model scaled by the scene's `parameter_scale`.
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
    tool_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gains: Mapping[str, Any] = field(default_factory=dict)
    belief_urdf: str = ""


@dataclass(frozen=True)
class UncertaintySpec:
    """What the controllers do not know at the start (theory §4.7).

    Attributes:
        parameter_scale: theta_hat(0) from the true inertias times this (Section V: 1/0.7, a
            43 % error; 1: exact).
        friction_estimate: Initial viscous friction estimate of every joint [N m s/rad].
        object_offset: Start error (x, y, theta) of a planar object off its desired pose [m, rad]
            (a free object starts on it).
        redundant_offset: Start error of each robot's last joint [rad].
        object_mass_scale: The object's mass as the controllers' desired forces believe it: the
            true mass times this (1: exact; the plant always uses the true object).
        object_com_offset: The believed centre of mass minus the true one, in the object's root
            frame [m].
        object_inertia_scale: The believed rotational inertia about the centre of mass: the
            true one times this.
        object_urdf: A URDF of the object as the controllers believe it (its inertia replaces
            the three above, which must then stay 1, 0, 1); "": the scaled true object.
    """

    parameter_scale: float = NOMINAL_SCALE
    friction_estimate: float = 0.0
    object_offset: tuple[float, ...] = (0.03, -0.03, 0.05)
    redundant_offset: float = 0.05
    object_mass_scale: float = 1.0
    object_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_inertia_scale: float = 1.0
    object_urdf: str = ""


@dataclass(frozen=True)
class PlantSpec:
    """How the scene's plant is simulated, by default (`--set plant.NAME` overrides).

    Attributes:
        dt: Plant time step [s].
        integrator: "rk4" or "euler" (semi-implicit) for coop-pin's plant; the MuJoCo plant uses
            its RK4 or Euler for them.
        mujoco_solref: The MuJoCo plant's grasp constraints: (time constant [s], damping ratio);
            empty: its stiff default (`coop_pin.plant.mujoco.STIFF_SOLREF`).
        mujoco_solimp: Their impedance (dmin, dmax, width [m], midpoint, power); empty: the stiff
            default (`STIFF_SOLIMP`).
    """

    dt: float = 1e-3
    integrator: str = "rk4"
    mujoco_solref: tuple[float, ...] = ()
    mujoco_solimp: tuple[float, ...] = ()


@dataclass(frozen=True)
class ControlSpec:
    """How the scene's controllers are sampled, by default (`--set control.period` overrides).

    Attributes:
        period: The controllers' sample period (also the log's) [s]: a whole number of plant
            steps.
    """

    period: float = 1e-3


@dataclass(frozen=True)
class TrackingSpec:
    """When a run that ended tracks its motion (`coop_pin.verdict.tracking_verdict`).

    A run that ends with its object's largest position or orientation error over its last
    `window` above these tolerances is "completed, not converged" (status "not_converged");
    a run shorter than `settle_time` is still in its transient and is not judged.

    Attributes:
        position: The largest object position error allowed over the last `window` [m].
        orientation: The largest object orientation error allowed over it [rad].
        window: The end of the run that is judged [s].
        settle_time: The transient left out: the metrics' "after settle" errors start here, and
            a shorter run is not judged [s].
    """

    position: float = 2e-3
    orientation: float = 5e-3
    window: float = 1.0
    settle_time: float = 4.0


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
    """A rigid grasp: the robot's grasp (tool) frame coincides with a frame on the object.

    The held frame is `object_frame` moved by `object_point` and `object_rpy` (in that frame's
    axes): an existing frame of the object's URDF, or a point or pose given in the object's own
    frame (`object_frame` empty: the object's root link).

    Attributes:
        robot: Name of the robot.
        object_frame: Frame of the object the grasp is given from ("": its root link).
        type: "point" (3D point constraint: a force, no moment) or "weld" (6D: force and moment).
        object_point: Position of the held frame in `object_frame` [m].
        object_rpy: Orientation of the held frame in `object_frame` (roll, pitch, yaw) [rad].
    """

    robot: str
    object_frame: str = ""
    type: GraspType = "point"
    object_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def offset(self) -> bool:
        """Whether the held frame is moved from `object_frame` (a frame the scene adds)."""
        return any(self.object_point) or any(self.object_rpy)


@dataclass(frozen=True)
class MotionSpec:
    """The object's desired motion: by default rest-to-rest minimum-jerk segments through waypoints.

    Attributes:
        times: Strictly increasing arrival times [s].
        poses: One pose per time: (x, y, theta) for a planar object, (x, y, z, roll, pitch, yaw)
            for a free one [m, rad].
        velocities: Kind "spline" only, optional: one velocity per pose, the spline's derivative
            there (theory §4.3.1): (xdot, ydot, thetadot) for a planar object; (vx, vy, vz, wx,
            wy, wz) for a free one, the root origin's velocity and the angular velocity, both in
            world axes [m/s, rad/s]. Empty: at rest at the first and last pose.
        file: Kind "file": a .csv or .npz pose time series (`coop_pin.scene.pose_file`); a
            scene file's path is relative to it.
        internal_force: Desired internal (tension) force between the grasps [N].
        redundancy: "hold" (redundant joints held at their initial posture) or "align" (planar:
            each robot's joint angles sum to theta_d + its offset).
        align_offsets: The offsets of "align", one per robot [rad].
        kind: "waypoints" (minimum-jerk segments, at rest at each pose), "spline" (one C2 curve
            through the poses, theory §4.3.1), "file" (the spline through a file's samples), or
            the name of a closed-form trajectory: "paper" (Section V's, theory §4.3; times and
            poses unused).
    """

    times: tuple[float, ...] = ()
    poses: tuple[tuple[float, ...], ...] = ()
    internal_force: float = 0.0
    redundancy: str = "hold"
    align_offsets: tuple[float, ...] = ()
    kind: str = "waypoints"
    velocities: tuple[tuple[float, ...], ...] = ()
    file: str = ""


@dataclass(frozen=True)
class SceneSpec:
    """Robots around one object, the grasps that close the chain, gravity [m/s^2], a motion.

    `gain_policy` names how the controllers' gains are chosen (`coop_pin.control.policies`):
    "inertia_scaled" (any robot) or "paper" (Section V's gains); `gains` overrides the policy's
    values for every robot (`RobotSpec.gains` for one); `uncertainty` is what the controllers
    start without knowing; `tracking` the tolerances a run that ends must meet to have converged;
    `plant` and `control` the run's default plant step, integrator, MuJoCo grasp stiffness and
    control period.
    """

    name: str
    robots: tuple[RobotSpec, ...]
    object: ObjectSpec
    grasps: tuple[GraspSpec, ...]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    description: str = field(default="", compare=False)
    motion: MotionSpec | None = None
    gain_policy: str = "inertia_scaled"
    gains: Mapping[str, Any] = field(default_factory=dict)
    uncertainty: UncertaintySpec = field(default_factory=UncertaintySpec)
    tracking: TrackingSpec = field(default_factory=TrackingSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    control: ControlSpec = field(default_factory=ControlSpec)


def check_robot(robot: RobotSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a value of `robot` that cannot be right.

    The sizes that depend on the model (posture, per-joint friction) are checked when it loads.
    """
    validation.text(robot.name, "name")
    validation.text(robot.source, "source")
    validation.text(robot.grasp_frame, "grasp_frame")
    validation.vector(robot.base_position, "base_position", 3, "m")
    validation.vector(robot.base_rpy, "base_rpy", 3, "rad")
    validation.vector(robot.tool_xyz, "tool_xyz", 3, "m")
    validation.vector(robot.tool_rpy, "tool_rpy", 3, "rad")
    check_gains(robot.gains)
    if not isinstance(robot.belief_urdf, str):
        raise InvalidValue("belief_urdf", f"must be a URDF path, got {robot.belief_urdf!r}")
    validation.texts(robot.locked_joints, "locked_joints")
    validation.texts(robot.package_dirs, "package_dirs", unique=False)
    if robot.posture is not None:
        validation.vector(robot.posture, "posture", unit="rad or m")
    if validation.is_list(robot.friction):
        friction = validation.vector(robot.friction, "friction", unit="N m s/rad")
    else:
        friction = (validation.number(robot.friction, "friction", "N m s/rad", within=">= 0"),)
    if any(f < 0 for f in friction):
        raise InvalidValue(
            "friction",
            f"must be >= 0 [N m s/rad] (one value, or one per joint), got {robot.friction}",
        )


def gain_problem(name: str, value: Any) -> str | None:
    """What is wrong with a gain's name or value, worded to follow "gain NAME"; None: nothing.

    A gain is a number (times I), a list (a diagonal) or a matrix; sizes and definiteness depend on
    the robot and are checked when its gains are built (`coop_pin.control.gains.Gains.build`).
    """
    known = GAIN_NAMES + GAIN_SCALES
    if name not in known:
        return f"is unknown; gains are {', '.join(known)}"
    rows = value if validation.is_list(value) else [value]
    items = [x for row in rows for x in (row if validation.is_list(row) else [row])]
    if not all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in items):
        return f"must be a number, a list of numbers (a diagonal) or a matrix, got {value!r}"
    if not all(math.isfinite(x) for x in items):
        return f"must be finite (no NaN or inf), got {value!r}"
    if name in GAIN_SCALES and (validation.is_list(value) or value < 0):
        return f"must be one number >= 0, got {value!r}"
    return None


def check_gains(gains: Mapping[str, Any], key: str = "gains") -> None:
    """Raise `InvalidValue` (key: `key.NAME`) for a gain `gain_problem` finds wrong."""
    if not isinstance(gains, Mapping):
        raise InvalidValue(key, f"must be a table of gains, got {gains!r}")
    for name, value in gains.items():
        problem = gain_problem(name, value)
        if problem:
            raise InvalidValue(f"{key}.{name}", problem)


def check_uncertainty(uncertainty: UncertaintySpec) -> None:
    """Raise `InvalidValue` (key: the field) for an uncertainty that cannot be right."""
    validation.bounded(uncertainty.parameter_scale, "parameter_scale", above=0.0)
    validation.bounded(
        uncertainty.friction_estimate, "friction_estimate", at_least=0.0, unit="N m s/rad"
    )
    validation.vector(uncertainty.object_offset, "object_offset", unit="m, m, rad")
    validation.number(uncertainty.redundant_offset, "redundant_offset", "rad")
    check_object_belief(
        uncertainty.object_mass_scale,
        uncertainty.object_com_offset,
        uncertainty.object_inertia_scale,
        uncertainty.object_urdf,
    )


def check_object_belief(
    mass_scale: Any, com_offset: Any, inertia_scale: Any, urdf: Any, prefix: str = ""
) -> None:
    """Raise `InvalidValue` (key: `prefix` + the field) for a belief of the object that is wrong.

    Args:
        mass_scale: Believed mass / true mass, in (0, `MAX_OBJECT_SCALE`].
        com_offset: Believed minus true centre of mass, 3 finite numbers [m].
        inertia_scale: Believed / true rotational inertia about the centre of mass, in
            (0, `MAX_OBJECT_SCALE`].
        urdf: A belief URDF of the object (a path, "" for none): then the scales stay 1, 0, 1.
        prefix: Put before each key in the message (e.g. "uncertainty.").
    """
    for key, scale in (("object_mass_scale", mass_scale), ("object_inertia_scale", inertia_scale)):
        validation.bounded(scale, prefix + key, above=0.0, at_most=MAX_OBJECT_SCALE)
    offset = validation.vector(com_offset, prefix + "object_com_offset", 3, "m")
    if max(abs(float(x)) for x in offset) > MAX_COM_OFFSET:
        raise InvalidValue(
            prefix + "object_com_offset",
            f"must stay within {MAX_COM_OFFSET:g} m of the true centre of mass, got "
            f"{list(offset)} [m]",
        )
    if not isinstance(urdf, str):
        raise InvalidValue(prefix + "object_urdf", f"must be a URDF path, got {urdf!r}")
    if urdf.strip() and (mass_scale != 1.0 or inertia_scale != 1.0 or any(offset)):
        raise InvalidValue(
            prefix + "object_urdf",
            "gives the believed object's inertia, so object_mass_scale, object_com_offset and "
            "object_inertia_scale must stay 1, [0, 0, 0], 1 beside it; give one or the other",
        )


def check_plant(plant: PlantSpec, prefix: str = "") -> None:
    """Raise `InvalidValue` (key: `prefix` + the field) for a plant setting that cannot be right.

    The MuJoCo values are checked in full (against the step too) when a MuJoCo plant is made.
    """
    validation.bounded(
        plant.dt, prefix + "dt", at_least=MIN_PLANT_STEP, at_most=MAX_PLANT_STEP, unit="s"
    )
    validation.choice(plant.integrator, prefix + "integrator", PLANT_INTEGRATORS)
    for key, size in (("mujoco_solref", 2), ("mujoco_solimp", 5)):
        value = getattr(plant, key)
        if not validation.is_list(value) or len(value):
            validation.vector(value, prefix + key, size)


def check_sampling(period: float, dt: float, key: str = "period", step_key: str = "dt") -> None:
    """Raise `InvalidValue` (key: `key`) unless `period` is a whole number of plant steps.

    Args:
        period: The control period [s].
        dt: The plant step [s].
        key: The period's name, for the message (e.g. "control.period").
        step_key: The step's name, for the message (e.g. "plant.dt").
    """
    validation.bounded(period, key, above=0.0, at_most=MAX_CONTROL_PERIOD, unit="s")
    steps = period / dt
    if round(steps) > MAX_STEPS_PER_PERIOD:
        raise InvalidValue(
            key,
            f"{period:g} s is {steps:.6g} plant steps of {dt:g} s ({step_key}); at most "
            f"{MAX_STEPS_PER_PERIOD} fit a control period: lengthen {step_key}",
        )
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        below, above = max(1, math.floor(steps)) * dt, max(1, math.ceil(steps)) * dt
        nearest = f"{below:g} s" if below == above else f"{below:g} s or {above:g} s"
        raise InvalidValue(
            key,
            f"{period:g} s must be a whole number (>= 1) of plant steps ({step_key} = {dt:g} s), "
            f"got {steps:.6g} steps; use {nearest}, or change {step_key}",
        )


def check_tracking(tracking: TrackingSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a tracking tolerance that cannot be right."""
    validation.bounded(tracking.position, "position", above=0.0, at_most=1.0, unit="m")
    validation.bounded(tracking.orientation, "orientation", above=0.0, at_most=math.pi, unit="rad")
    validation.bounded(tracking.window, "window", above=0.0, at_most=MAX_TRACKING_WINDOW, unit="s")
    validation.bounded(tracking.settle_time, "settle_time", at_least=0.0, unit="s")


def check_object(obj: ObjectSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a value of the object that cannot be right."""
    validation.text(obj.source, "source")
    validation.choice(obj.root_joint, "root_joint", ROOT_JOINTS)
    validation.vector(obj.position, "position", 3, "m")
    validation.vector(obj.rpy, "rpy", 3, "rad")
    if "/" in validation.text(obj.name, "name"):
        raise InvalidValue("name", f"must contain no '/', got {obj.name!r}")


def check_grasp(grasp: GraspSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a value of the grasp that cannot be right."""
    validation.text(grasp.robot, "robot")
    if grasp.object_frame != "":
        validation.text(grasp.object_frame, "object_frame")
    validation.choice(grasp.type, "type", GRASP_TYPES)
    validation.vector(grasp.object_point, "object_point", 3, "m")
    validation.vector(grasp.object_rpy, "object_rpy", 3, "rad")


def check_motion(motion: MotionSpec, root_joint: str, robots: int) -> None:
    """Raise `InvalidValue` (key: the field) for a value of the motion that cannot be right.

    Args:
        motion: The motion.
        root_joint: The object's root joint ("planar": poses of 3 numbers; "free": 6).
        robots: How many robots the scene has (one align offset each).
    """
    kind = validation.choice(motion.kind, "kind", MOTION_KINDS)
    validation.number(motion.internal_force, "internal_force", "N")
    redundancy = validation.choice(motion.redundancy, "redundancy", REDUNDANCIES)
    offsets = validation.vector(motion.align_offsets, "align_offsets", unit="rad")
    if redundancy == "align" and len(offsets) != robots:
        raise InvalidValue(
            "align_offsets",
            f"redundancy 'align' needs one offset per robot ({robots}) [rad], got {len(offsets)}",
        )
    if kind == "file":
        _check_file_motion(motion)
    elif kind in WAYPOINT_KINDS:
        _check_poses(motion, root_joint)
        _check_velocities(motion, root_joint)


def _pose_size(root_joint: str) -> tuple[int, str]:
    """Numbers in a pose of an object on `root_joint`, and their names."""
    return (3, "x, y, theta") if root_joint == "planar" else (6, "x, y, z, roll, pitch, yaw")


def _check_poses(motion: MotionSpec, root_joint: str) -> None:
    """Times strictly increasing, one pose per time (at least 2), each of the object's size."""
    times = validation.increasing(motion.times, "times", "s")
    size, what = _pose_size(root_joint)
    if not validation.is_list(motion.poses) or len(motion.poses) != len(times) or len(times) < 2:
        count = len(motion.poses) if validation.is_list(motion.poses) else motion.poses
        raise InvalidValue(
            "poses", f"must be one pose per time ({len(times)} times, at least 2), got {count}"
        )
    _check_rows(motion.poses, "poses", "pose", root_joint, f"{size} finite numbers ({what})")
    if motion.kind == "spline" and any(b - a < MIN_INTERVAL for a, b in pairwise(times)):
        raise InvalidValue(
            "times", f"of a spline must be >= {MIN_INTERVAL:g} s apart, got {motion.times!r}"
        )
    if motion.file:
        raise InvalidValue("file", f"is for kind 'file', not '{motion.kind}'; remove it")


def _check_rows(rows: tuple, key: str, name: str, root_joint: str, expected: str) -> None:
    """Each row a list of the object's pose size of finite numbers."""
    size, _ = _pose_size(root_joint)
    for i, row in enumerate(rows):
        try:
            validation.vector(row, key, size)
        except InvalidValue:
            raise InvalidValue(
                key, f"{name} {i} of a {root_joint} object must be {expected}, got {row!r}"
            ) from None


def _check_velocities(motion: MotionSpec, root_joint: str) -> None:
    """Velocities (kind "spline" only): none, or one per pose of the pose's size (theory §4.3.1)."""
    if not validation.is_list(motion.velocities):
        raise InvalidValue("velocities", f"must be a list of velocities, got {motion.velocities!r}")
    if not len(motion.velocities):
        return
    if motion.kind != "spline":
        raise InvalidValue(
            "velocities", f"are for kind 'spline' (kind '{motion.kind}' stops at each pose)"
        )
    if len(motion.velocities) != len(motion.poses):
        raise InvalidValue(
            "velocities",
            f"must be one per pose ({len(motion.poses)}), got {len(motion.velocities)}; or none",
        )
    expected = (
        "3 finite numbers (xdot, ydot, thetadot) [m/s, rad/s]"
        if root_joint == "planar"
        else "6 finite numbers (vx, vy, vz, wx, wy, wz; world axes) [m/s, rad/s]"
    )
    _check_rows(motion.velocities, "velocities", "velocity", root_joint, expected)


def _check_file_motion(motion: MotionSpec) -> None:
    """A file's path, and no times, poses or velocities beside it (the file holds the poses)."""
    validation.text(motion.file, "file")
    for key in ("times", "poses", "velocities"):
        value = getattr(motion, key)
        if not validation.is_list(value) or len(value):
            raise InvalidValue(key, "must be left out with kind 'file' (the file holds the poses)")


def check_scene_values(spec: SceneSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a scene-level value that cannot be right."""
    validation.text(spec.name, "name")
    validation.vector(spec.gravity, "gravity", 3, "m/s^2")
    validation.text(spec.gain_policy, "gain_policy")
    check_gains(spec.gains)
    check_uncertainty(spec.uncertainty)
    try:
        check_tracking(spec.tracking)
    except InvalidValue as e:  # "position" alone would read as the object's
        raise InvalidValue(f"tracking.{e.key}", e.problem) from None
    check_plant(spec.plant, "plant.")
    check_sampling(spec.control.period, spec.plant.dt, "control.period", "plant.dt")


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
        "tool_xyz",
        "tool_rpy",
    )
    robots = tuple(RobotSpec(**_tuples(r, robot_keys)) for r in data["robots"])
    obj = ObjectSpec(**_tuples(data["object"], ("position", "rpy")))
    grasp_keys = ("object_point", "object_rpy")
    grasps = tuple(GraspSpec(**_tuples(g, grasp_keys)) for g in data["grasps"])
    return SceneSpec(
        name=data["name"],
        robots=robots,
        object=obj,
        grasps=grasps,
        gravity=tuple(data["gravity"]),
        description=data.get("description", ""),
        motion=_motion_from_dict(data.get("motion")),
        gain_policy=data.get("gain_policy", "inertia_scaled"),
        gains=dict(data.get("gains", {})),
        tracking=TrackingSpec(**data.get("tracking", {})),
        uncertainty=UncertaintySpec(
            **_tuples(data.get("uncertainty", {}), ("object_offset", "object_com_offset"))
        ),
        plant=PlantSpec(**_tuples(data.get("plant", {}), ("mujoco_solref", "mujoco_solimp"))),
        control=ControlSpec(**data.get("control", {})),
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
        velocities=tuple(tuple(v) for v in data.get("velocities", ())),
        file=data.get("file", ""),
    )
