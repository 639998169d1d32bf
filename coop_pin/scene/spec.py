"""A scene as plain data: robots, one object, the grasps between them, gravity.

Nothing here loads a file; `coop_pin.scene.build.build_scene` turns a `SceneSpec` into models.
Positions are in metres, angles in radians, rotations as roll-pitch-yaw (XYZ fixed axes).
Every field is declared once with its kind, default, range, unit and doc (`coop_pin.schema`):
the scene file's reader and writer, the checks, `--set` and the reference page read these.
`check_robot`, `check_object`, `check_grasp`, `check_motion` and `check_scene_values` check every
value that needs no model (`check_fields`, and what ties fields together); they raise
`InvalidValue` with the field's name, which `build_scene` reports with the robot and the TOML
reader with the line.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any, Literal

from .. import validation
from ..errors import InvalidValue, SceneError
from ..schema import Setting, check_fields, declared, from_dict, setting, settings_of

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
PLANAR_START_OFFSET = (0.03, -0.03, 0.05)  # Section V: the bar starts this far off [m, m, rad]
# The shortest time between a spline's poses (or a pose file's samples) [s]
MIN_INTERVAL = 1e-6
# `[plant] integrator`: coop-pin's plant integrators (`coop_pin.plant.integrators.INTEGRATORS`),
# and MuJoCo's implicitfast, which its plant alone takes
COOP_PIN_INTEGRATORS: tuple[str, ...] = ("rk4", "euler")
PLANT_INTEGRATORS: tuple[str, ...] = (*COOP_PIN_INTEGRATORS, "implicitfast")


def analysed_integrator(name: str | None) -> str | None:
    """The coop-pin integrator that stands for `name` where coop-pin's plant is analysed.

    (The margin, the gain design.) MuJoCo's implicitfast is a semi-implicit Euler step but for
    the velocity-dependent forces, which it treats implicitly.
    """
    return "euler" if name == "implicitfast" else name


MAX_PLANT_STEP = 0.1  # [s]: a longer step is a typo (ms are meant)
MIN_PLANT_STEP = 1e-6  # [s]: a shorter one is a typo too (a 6 s run would take hours)
MAX_CONTROL_PERIOD = 0.1  # [s]: the law is a sampled form of a continuous one; 10 Hz at the least
MAX_STEPS_PER_PERIOD = 1000  # plant steps in one control period
MAX_COM_OFFSET = 10.0  # [m]: a believed centre of mass farther off is a typo
MAX_TRACKING_WINDOW = 60.0  # [s]
MAX_ANGLE = 100.0  # [rad]: an angle setting larger than this is a typo (16 turns)
# fewer counts quantize a joint by more than 0.06 rad: the posture read is not the arm's (the
# law's Jacobians there turn singular at 1 count)
MIN_ENCODER_COUNTS = 100
MAX_DURATION = 3600.0  # [s]: the longest run (3.6 million samples at 1 kHz: gigabytes of log)
# The farthest position or offset in a scene [m]: a kilometre is a typo (metres are meant); 1e308
# overflowed the kinematics into a LinAlgError
MAX_LENGTH = 1000.0
MAX_GRAVITY = 1000.0  # [m/s^2], each component: 100 g (1e308 overflowed the plant)
MAX_FRICTION = 1e6  # [N m s/rad]: stiffer than any plant step resolves (1e308 overflowed)
# Sensor noise (a standard deviation) beyond these is a typo; 1e300 overflowed the readings
MAX_ENCODER_NOISE = 10.0  # [rad]
MAX_FORCE_NOISE = 1e6  # [N]
MAX_GAIN = 1e12  # each number of a gain or scale, in size: 1e308 overflowed the loop's map
# The most robots around one object (the built-in scenes have 2 and 3); 300 ended in Pinocchio's
# MemoryError: the combined model's memory grows as the cube of its joints (`urdf_checks.MAX_DOF`)
MAX_ROBOTS = 16
# The largest object mass or inertia scale of a belief (a factor of 10 either way is a typo)
MAX_OBJECT_SCALE = 10.0


# `[run]`: how a run goes (`coop_pin.experiments.ExperimentConfig` overrides each)
MODES: tuple[str, ...] = ("A", "B")
LOOPS: tuple[str, ...] = ("sampled", "continuous")
SIMULATORS: tuple[str, ...] = ("pinocchio", "mujoco")
BASELINES: tuple[str, ...] = ("none", "no_adaptation", "true_velocity", "finite_difference")


def _no_slash(value: str, key: str) -> None:
    if "/" in value:
        raise InvalidValue(key, f"must contain no '/', got {value!r}")


def _gain_table(gains: Mapping[str, Any], key: str) -> None:
    check_gains(gains, key)


_VEC3: dict[str, Any] = {"kind": "numbers", "size": 3}
_POSITION: dict[str, Any] = _VEC3 | {"at_least": -MAX_LENGTH, "at_most": MAX_LENGTH, "unit": "m"}
# roll, pitch, yaw in radians, within a turn either way: 180 is 180 rad, a degree's slip
_ANGLES: dict[str, Any] = _VEC3 | {"at_least": -2 * math.pi, "at_most": 2 * math.pi, "unit": "rad"}


@dataclass(frozen=True)
class RobotSpec:
    """One manipulator of the scene (a `[[robots]]` table); each field's doc is its `setting`."""

    name: str = field(
        metadata=declared(
            kind="text", doc="Unique name; prefixes the robot's joint and frame names."
        )
    )
    source: str = field(
        metadata=declared(
            kind="urdf",
            key="urdf",
            doc='URDF path, a shipped URDF name (e.g. "planar_3r") or an example-robot-data name.',
        )  # fmt: skip
    )
    grasp_frame: str = field(
        metadata=declared(
            kind="text",
            doc="Frame of the robot that holds the object (and carries the wrist sensor).",
        )
    )
    base_position: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_POSITION, doc="Position of the robot's root link in the world."
    )
    base_rpy: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_ANGLES, doc="Orientation of the root link (roll, pitch, yaw)."
    )
    locked_joints: tuple[str, ...] = setting(
        (), kind="texts", doc="Joints frozen at the reference posture (e.g. gripper fingers)."
    )
    package_dirs: tuple[str, ...] = setting(
        (), kind="folders", doc="Extra folders to resolve `package://` meshes."
    )
    posture: tuple[float, ...] | None = setting(
        None, kind="numbers", optional=True, unit="rad or m",
        doc="Initial guess of the joint positions; fixes the redundant (null-space) posture "
        "(none: found on the desired path).",
    )  # fmt: skip
    friction: tuple[float, ...] | float = setting(
        0.0, kind="number_or_numbers", at_least=0.0, at_most=MAX_FRICTION, unit="N m s/rad",
        doc="Viscous joint friction of the true plant, D_i = diag(friction): one value, or one "
        "per joint.",
    )  # fmt: skip
    tool_xyz: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_POSITION,
        doc="Position of the tool frame in `grasp_frame`: the robot holds the object (and senses "
        "the wrench) there; zero with a zero `tool_rpy`: `grasp_frame` itself.",
    )  # fmt: skip
    tool_rpy: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_ANGLES, doc="Orientation of the tool frame in `grasp_frame`."
    )
    gains: Mapping[str, Any] = setting(
        {}, kind="table", check=_gain_table,
        doc="This robot's gain overrides (as in `[gains]`), over the scene's.",
    )  # fmt: skip
    belief_urdf: str = setting(
        "", kind="urdf", optional=True,
        doc="A URDF of this robot as its controller believes it (theta_hat(0) from its "
        "parameters); none: the true model scaled by `parameter_scale`.",
    )  # fmt: skip


@dataclass(frozen=True)
class UncertaintySpec:
    """What the controllers do not know at the start (`[uncertainty]`, theory §4.7)."""

    parameter_scale: float = setting(
        NOMINAL_SCALE, kind="number", above=0.0,
        doc="theta_hat(0) from the true inertias times this (Section V: 1/0.7, a 43 % error; 1: "
        "exact).",
    )  # fmt: skip
    friction_estimate: float = setting(
        0.0, kind="number", at_least=0.0, unit="N m s/rad",
        doc="Initial viscous friction estimate of every joint.",
    )  # fmt: skip
    object_offset: tuple[float, ...] = setting(
        (), kind="numbers", at_least=-MAX_LENGTH, at_most=MAX_LENGTH, unit="m, rad",
        doc="Start error of the object off its desired pose in Mode A: x, y, theta (planar) or "
        "x, y, z, roll, pitch, yaw (free; the rotation in world axes); none: Section V's 0.03, "
        "-0.03, 0.05 for a planar object, none for a free one.",
    )  # fmt: skip
    redundant_offset: float = setting(
        0.05, kind="number", unit="rad", doc="Start error of each robot's last joint."
    )
    object_mass_scale: float = setting(
        1.0, kind="number", above=0.0, at_most=MAX_OBJECT_SCALE,
        doc="The object's mass as the desired forces believe it: the true mass times this (the "
        "plant keeps the true object).",
    )  # fmt: skip
    object_com_offset: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_VEC3, at_least=-MAX_COM_OFFSET, at_most=MAX_COM_OFFSET, unit="m",
        doc="The believed centre of mass minus the true one, in the object's root frame.",
    )  # fmt: skip
    object_inertia_scale: float = setting(
        1.0, kind="number", above=0.0, at_most=MAX_OBJECT_SCALE,
        doc="The believed rotational inertia about the centre of mass: the true one times this.",
    )  # fmt: skip
    object_urdf: str = setting(
        "", kind="urdf", optional=True,
        doc="A URDF of the object as believed (its inertia replaces the three above, which then "
        "stay 1, 0, 1); none: the scaled true object.",
    )  # fmt: skip


@dataclass(frozen=True)
class PlantSpec:
    """How the scene's plant is simulated (`[plant]`)."""

    dt: float = setting(
        1e-3, kind="number", at_least=MIN_PLANT_STEP, at_most=MAX_PLANT_STEP, unit="s",
        doc="Plant time step.",
    )  # fmt: skip
    integrator: str = setting(
        "rk4", kind="choice", choices=PLANT_INTEGRATORS,
        doc="The plant's integrator: \"rk4\", or \"euler\" (coop-pin's plant: semi-implicit); "
        "the MuJoCo plant uses its RK4 or Euler for them, and takes its \"implicitfast\" too.",
    )  # fmt: skip
    torque_limits: bool = setting(
        True, kind="boolean",
        doc="Saturate each joint's torque at the URDF's effort limit, as an actuator does; false "
        "applies the commanded torques (the ideal law).",
    )  # fmt: skip
    mujoco_solref: tuple[float, ...] = setting(
        (), kind="numbers", size=2, optional=True,
        doc="The MuJoCo plant's grasp constraints: time constant [s], damping ratio; none: its "
        "stiff default.",
    )  # fmt: skip
    mujoco_solimp: tuple[float, ...] = setting(
        (), kind="numbers", size=5, optional=True,
        doc="Their impedance: dmin, dmax, width [m], midpoint, power; none: the stiff default.",
    )  # fmt: skip


@dataclass(frozen=True)
class SensorConfig:
    """Sensor realism (`[sensors]`); checked when made (`SceneError`)."""

    encoder_counts_per_revolution: int | None = setting(
        None, kind="integer", at_least=MIN_ENCODER_COUNTS, optional=True,
        doc="Quantization of the joint encoders (none: ideal).",
    )  # fmt: skip
    encoder_noise: float = setting(
        0.0, kind="number", at_least=0.0, at_most=MAX_ENCODER_NOISE, unit="rad",
        doc="Standard deviation of encoder noise.",
    )  # fmt: skip
    force_noise: float = setting(
        0.0, kind="number", at_least=0.0, at_most=MAX_FORCE_NOISE, unit="N",
        doc="Standard deviation of force-sensor noise (and [N m] on moments).",
    )  # fmt: skip
    seed: int = setting(0, kind="integer", at_least=0, doc="Seed of the noise generator.")

    def __post_init__(self) -> None:
        with validation.reported_as(SceneError, "SensorConfig."):
            check_fields(self)


@dataclass(frozen=True)
class ControlSpec:
    """How the scene's controllers are sampled (`[control]`)."""

    period: float = setting(
        1e-3, kind="number", above=0.0, at_most=MAX_CONTROL_PERIOD, unit="s",
        doc="The controllers' sample period (also the log's): a whole number of plant steps.",
    )  # fmt: skip


@dataclass(frozen=True)
class RunSpec:
    """How a run goes (`[run]`)."""

    duration: float = setting(
        6.0, kind="number", above=0.0, at_most=MAX_DURATION, unit="s", doc="Simulated time."
    )
    mode: str = setting(
        "A", kind="choice", choices=MODES,
        doc="\"A\": the physical closed chain; \"B\": each robot alone on its prescribed grasp "
        "path, where the paper's proof applies exactly (theory §4.5).",
    )  # fmt: skip
    loop: str = setting(
        "sampled", kind="choice", choices=LOOPS,
        doc="\"sampled\": zero-order hold at `[control] period`; \"continuous\": the law at "
        "every plant stage.",
    )  # fmt: skip
    simulator: str = setting(
        "pinocchio", kind="choice", choices=SIMULATORS,
        doc="\"pinocchio\": coop-pin's closed chain; \"mujoco\": MuJoCo at the same step and "
        "sensors (Mode A, sampled loop).",
    )  # fmt: skip
    baseline: str = setting(
        "none", kind="choice", choices=BASELINES,
        doc="\"none\": the paper's law; \"no_adaptation\" (Gamma = 0), \"true_velocity\" (fed "
        "the true joint velocities) or \"finite_difference\" (fed differences of the encoders).",
    )  # fmt: skip
    adaptation_gain_scale: float = setting(
        1.0,
        kind="number",
        at_least=0.0,
        at_most=MAX_GAIN,
        doc="Multiplies the gain policy's adaptation gain Gamma.",
    )
    literal_forces: bool = setting(
        False, kind="boolean",
        doc="The paper's literal lambda_d1 = lambda_d2 = 40 [cos; sin] th_d (the Fig. 2 reading, "
        "Mode B).",
    )  # fmt: skip
    exact_start: bool = setting(
        False, kind="boolean",
        doc="Start exactly on the desired motion, observer matched, theta_hat(0) = theta.",
    )  # fmt: skip
    gain_design: bool = setting(
        True, kind="boolean",
        doc="Hold the default policy's gains to the sampled loop's margin at twice the period "
        "(only when no gain is given).",
    )  # fmt: skip


@dataclass(frozen=True)
class TrackingSpec:
    """When a run that ended tracks its motion (`[tracking]`, `coop_pin.verdict`).

    A run whose object's largest error over its last `window` is above these tolerances is
    "completed, not converged"; a run shorter than `settle_time` is in its transient, not judged.
    """

    position: float = setting(
        2e-3, kind="number", above=0.0, at_most=1.0, unit="m",
        doc="The largest object position error allowed over the last `window`.",
    )  # fmt: skip
    orientation: float = setting(
        5e-3, kind="number", above=0.0, at_most=math.pi, unit="rad",
        doc="The largest object orientation error allowed over it.",
    )  # fmt: skip
    window: float = setting(
        1.0, kind="number", above=0.0, at_most=MAX_TRACKING_WINDOW, unit="s",
        doc="The end of the run that is judged.",
    )  # fmt: skip
    settle_time: float = setting(
        4.0, kind="number", at_least=0.0, unit="s",
        doc="The transient left out: the \"after settle\" errors start here; a shorter run is "
        "not judged.",
    )  # fmt: skip


@dataclass(frozen=True)
class ObjectSpec:
    """The object held by the robots (`[object]`)."""

    source: str = field(
        metadata=declared(
            kind="urdf", key="urdf", doc='URDF path or shipped URDF name (e.g. "bar", "box").'
        )
    )
    root_joint: RootJoint = setting(
        "free", kind="choice", choices=ROOT_JOINTS,
        doc="\"planar\" (moves in the world x-y plane) or \"free\" (a free flyer).",
    )  # fmt: skip
    position: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_POSITION, doc="Initial position of the object's root link."
    )
    rpy: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_ANGLES,
        doc="Initial orientation (roll, pitch, yaw); a planar object uses the yaw.",
    )  # fmt: skip
    name: str = setting(
        "object", kind="text", check=_no_slash, doc="Prefix of the object's names in the model."
    )


@dataclass(frozen=True)
class GraspSpec:
    """A rigid grasp (`[[grasps]]`): the robot's grasp (tool) frame on a frame of the object.

    The held frame is `object_frame` moved by `object_point` and `object_rpy` (in its axes): a
    frame of the object's URDF, or a point or pose in the object's own frame.
    """

    robot: str = field(metadata=declared(kind="text", doc="Name of the robot."))
    object_frame: str = setting(
        "", kind="text", optional=True,
        doc="Frame of the object the grasp is given from (none: its root link).",
    )  # fmt: skip
    type: GraspType = setting(
        "point", kind="choice", choices=GRASP_TYPES,
        doc="\"point\" (3D point constraint: a force, no moment) or \"weld\" (6D).",
    )  # fmt: skip
    object_point: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_POSITION, doc="Position of the held frame in `object_frame`."
    )
    object_rpy: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), **_ANGLES, doc="Orientation of the held frame in it."
    )

    @property
    def offset(self) -> bool:
        """Whether the held frame is moved from `object_frame` (a frame the scene adds)."""
        return any(self.object_point) or any(self.object_rpy)


@dataclass(frozen=True)
class MotionSpec:
    """The object's desired motion (`[motion]`).

    A pose is (x, y, theta) for a planar object, (x, y, z, roll, pitch, yaw) for a free one.
    """

    times: tuple[float, ...] = setting(
        (), kind="numbers", at_most=MAX_DURATION, unit="s",
        doc="Strictly increasing arrival times, from 0 (kinds \"waypoints\", \"spline\").",
    )  # fmt: skip
    poses: tuple[tuple[float, ...], ...] = setting(
        (), kind="rows", doc="One pose per time: 3 numbers (planar) or 6 (free)."
    )
    internal_force: float = setting(
        0.0, kind="number", unit="N", doc="Desired internal (tension) force between the grasps."
    )
    redundancy: str = setting(
        "hold", kind="choice", choices=REDUNDANCIES,
        doc="\"hold\": redundant joints held at their initial posture; \"align\" (planar): each "
        "robot's joint angles sum to theta_d plus its offset.",
    )  # fmt: skip
    align_offsets: tuple[float, ...] = setting(
        (), kind="numbers", unit="rad", at_least=-MAX_ANGLE, at_most=MAX_ANGLE,
        doc='The offsets of "align", one per robot.',
    )  # fmt: skip
    kind: str = setting(
        "waypoints", kind="choice", choices=MOTION_KINDS,
        doc="\"waypoints\" (minimum-jerk, at rest at each pose), \"spline\" (one C2 curve "
        "through them, theory §4.3.1), \"file\" (the spline through a file's poses) or "
        "\"paper\" (Section V's, theory §4.3).",
    )  # fmt: skip
    velocities: tuple[tuple[float, ...], ...] = setting(
        (), kind="rows",
        doc="Kind \"spline\", optional: the velocity at each pose, (xdot, ydot, thetadot) or "
        "(vx, vy, vz, wx, wy, wz), world axes [m/s, rad/s]; none: at rest at the ends.",
    )  # fmt: skip
    file: str = setting(
        "", kind="file", optional=True,
        doc="Kind \"file\": a .csv (t, pose per line) or .npz (t, poses) pose time series.",
    )  # fmt: skip


@dataclass(frozen=True)
class SceneSpec:
    """Robots around one object, the grasps that close the chain, gravity, a motion, settings.

    `gain_policy` names how the controllers' gains are chosen (`coop_pin.control.policies`);
    `gains` overrides its values for every robot (`RobotSpec.gains` for one); the tables of
    `SETTING_TABLES` hold the run's settings, each overridden by `ExperimentConfig`.
    """

    name: str = field(
        metadata=declared(kind="text", doc="The scene's name (run folders and titles).")
    )
    robots: tuple[RobotSpec, ...]
    object: ObjectSpec
    grasps: tuple[GraspSpec, ...]
    gravity: tuple[float, float, float] = setting(
        (0.0, 0.0, -9.81),
        **_VEC3,
        at_least=-MAX_GRAVITY,
        at_most=MAX_GRAVITY,
        unit="m/s^2",
        doc="Gravity in the world.",
    )
    description: str = setting(
        "", kind="text", optional=True, compare=False, doc="What the scene shows (for people)."
    )
    motion: MotionSpec | None = None
    gain_policy: str = setting(
        "inertia_scaled", kind="text",
        doc="\"inertia_scaled\" (any robot) or \"paper\" (Section V's gains).",
    )  # fmt: skip
    gains: Mapping[str, Any] = setting(
        {}, kind="table", check=_gain_table,
        doc="Overrides of the gain policy's values, every robot: alpha, beta, gamma, Lambda, "
        "ell, K, k_f, Gamma (a number x I, a diagonal list or a matrix); K_scale and "
        "Gamma_scale multiply the policy's K and Gamma.",
    )  # fmt: skip
    uncertainty: UncertaintySpec = field(default_factory=UncertaintySpec)
    tracking: TrackingSpec = field(default_factory=TrackingSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    control: ControlSpec = field(default_factory=ControlSpec)
    run: RunSpec = field(default_factory=RunSpec)
    sensors: SensorConfig = field(default_factory=SensorConfig)


# The scene file's tables of a run's settings: the `SceneSpec` field of that name and its class
SETTING_TABLES: dict[str, Any] = {
    "run": RunSpec, "uncertainty": UncertaintySpec, "plant": PlantSpec, "control": ControlSpec,
    "sensors": SensorConfig, "tracking": TrackingSpec,
}  # fmt: skip
# Every name `--set` and a sweep give a scene-file setting: "run.duration", "sensors.seed", ...
SETTING_NAMES: tuple[str, ...] = tuple(
    f"{table}.{f.name}" for table, cls in SETTING_TABLES.items() for f, _ in settings_of(cls)
)


def setting_named(name: str) -> Setting:
    """The declaration of a setting by its name in `SETTING_NAMES` (KeyError: none such)."""
    table, _, key = name.partition(".")
    cls = SETTING_TABLES[table]
    return cls.__dataclass_fields__[key].metadata["setting"]


def check_robot(robot: RobotSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a value of `robot` that cannot be right.

    The sizes that depend on the model (posture, per-joint friction) are checked when it loads.
    """
    check_fields(robot)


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
    if any(abs(x) > MAX_GAIN for x in items):
        return f"must be at most {MAX_GAIN:g} in size (each number), got {value!r}"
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


def check_uncertainty(uncertainty: UncertaintySpec, prefix: str = "") -> None:
    """Raise `InvalidValue` (key: `prefix` + the field) for an uncertainty that cannot be right."""
    check_fields(uncertainty, prefix)
    if uncertainty.object_urdf.strip() and not _scaled_exactly(uncertainty):
        raise InvalidValue(
            prefix + "object_urdf",
            "gives the believed object's inertia, so object_mass_scale, object_com_offset and "
            "object_inertia_scale must stay 1, [0, 0, 0], 1 beside it; give one or the other",
        )


def _scaled_exactly(u: UncertaintySpec) -> bool:
    return (
        u.object_mass_scale == 1.0
        and u.object_inertia_scale == 1.0
        and not any(u.object_com_offset)
    )


def check_object_belief(
    mass_scale: Any, com_offset: Any, inertia_scale: Any, urdf: Any, prefix: str = ""
) -> None:
    """Raise `InvalidValue` (key: `prefix` + the field) for a belief of the object that is wrong.

    The four `[uncertainty]` settings of the believed object (their ranges are theirs), and a
    URDF beside scales other than 1, 0, 1 refused.
    """
    belief = UncertaintySpec(
        object_mass_scale=mass_scale, object_com_offset=com_offset,
        object_inertia_scale=inertia_scale, object_urdf=urdf,
    )  # fmt: skip
    check_uncertainty(belief, prefix)


def check_object_offset(offset: tuple[float, ...], root_joint: str, key: str = "") -> None:
    """Raise `InvalidValue` unless the start offset fits the object: 3 or 6 numbers, or none."""
    size, what = _pose_size(root_joint)
    if len(offset) not in (0, size):
        raise InvalidValue(
            key or "uncertainty.object_offset",
            f"a {root_joint} object's start error is {size} numbers ({what}) [m, rad], or none; "
            f"got {len(offset)}: {list(offset)}",
        )


def start_offset(offset: tuple[float, ...], root_joint: str, mode: str) -> tuple[float, ...]:
    """The start error a run applies, as it is recorded.

    None in Mode B (the object's path is prescribed); Section V's for a planar object given
    none; else the one given.
    """
    if mode == "B":
        return ()
    return PLANAR_START_OFFSET if not offset and root_joint == "planar" else tuple(offset)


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


def check_run(run: RunSpec, prefix: str = "") -> None:
    """Raise `InvalidValue` for a `[run]` that cannot be right: MuJoCo runs Mode A, sampled."""
    check_fields(run, prefix)
    if run.simulator == "mujoco" and (run.mode != "A" or run.loop != "sampled"):
        raise InvalidValue(
            prefix + "simulator",
            "the MuJoCo plant runs Mode A in the sampled loop only (Mode B and the continuous "
            "loop need coop-pin's plant)",
        )


def check_motion(motion: MotionSpec, root_joint: str, robots: int) -> None:
    """Raise `InvalidValue` (key: the field) for a value of the motion that cannot be right.

    Args:
        motion: The motion.
        root_joint: The object's root joint ("planar": poses of 3 numbers; "free": 6).
        robots: How many robots the scene has (one align offset each).
    """
    check_fields(motion)
    if motion.redundancy == "align" and len(motion.align_offsets) != robots:
        raise InvalidValue(
            "align_offsets",
            f"redundancy 'align' needs one offset per robot ({robots}) [rad], got "
            f"{len(motion.align_offsets)}",
        )
    if motion.kind == "file":
        _check_file_motion(motion)
    elif motion.kind == "paper":
        _check_paper_motion(motion, root_joint)
    elif motion.kind in WAYPOINT_KINDS:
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


def _check_paper_motion(motion: MotionSpec, root_joint: str) -> None:
    """Section V's trajectory: a planar object's, its own times and poses (none given)."""
    if root_joint != "planar":
        raise InvalidValue(
            "kind", "'paper' is Section V's planar trajectory: the object's root_joint must be "
            f"'planar' (got '{root_joint}'); use kind 'waypoints' or 'spline' for a free object",
        )  # fmt: skip
    for key in ("times", "poses", "velocities", "file"):
        if len(getattr(motion, key)):
            raise InvalidValue(
                key, "must be left out with kind 'paper' (Section V's trajectory has its own)"
            )


def _check_file_motion(motion: MotionSpec) -> None:
    """A file's path, and no times, poses or velocities beside it (the file holds the poses)."""
    validation.text(motion.file, "file")
    for key in ("times", "poses", "velocities"):
        value = getattr(motion, key)
        if not validation.is_list(value) or len(value):
            raise InvalidValue(key, "must be left out with kind 'file' (the file holds the poses)")


def check_scene_values(spec: SceneSpec) -> None:
    """Raise `InvalidValue` (key: the field) for a scene-level value that cannot be right."""
    if len(spec.robots) > MAX_ROBOTS:
        raise InvalidValue(
            "robots",
            f"a scene holds at most {MAX_ROBOTS} robots, got {len(spec.robots)}; remove robots "
            "(or run the arms in groups, each holding its own object)",
        )
    check_fields(spec)
    check_uncertainty(spec.uncertainty, "uncertainty.")
    check_object_offset(spec.uncertainty.object_offset, spec.object.root_joint)
    for name in ("tracking", "plant", "control", "sensors"):
        check_fields(getattr(spec, name), f"{name}.")
    check_run(spec.run, "run.")
    check_sampling(spec.control.period, spec.plant.dt, "control.period", "plant.dt")


def spec_from_dict(data: dict) -> SceneSpec:
    """Rebuild a `SceneSpec` from `dataclasses.asdict` output (e.g. a run's metadata.json)."""
    tables = {name: from_dict(cls, data.get(name, {})) for name, cls in SETTING_TABLES.items()}
    motion = data.get("motion")
    top = {k: v for k, v in data.items() if k not in (*tables, "robots", "object", "grasps")}
    return from_dict(
        SceneSpec,
        top
        | tables
        | {
            "robots": tuple(from_dict(RobotSpec, r) for r in data["robots"]),
            "object": from_dict(ObjectSpec, data["object"]),
            "grasps": tuple(from_dict(GraspSpec, g) for g in data["grasps"]),
            "motion": None if motion is None else from_dict(MotionSpec, motion),
        },
    )
