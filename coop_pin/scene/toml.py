"""Scene files in TOML: strict reading (unknown keys, wrong types, missing fields: key and line).

Every key is declared once, on its spec dataclass (`coop_pin.scene.spec`, `coop_pin.schema`):
this reader, `scene_toml` and the reference page read the declarations. Format (paths are
relative to the file; docs/scene-reference.md lists every key with its range, unit and default):

    name = "my_scene"
    gravity = [0.0, 0.0, -9.81]
    gain_policy = "inertia_scaled"   # or "paper" (Section V's gains)

    [object]
    urdf = "box.urdf"           # a path, or a shipped name: "bar", "box"
    root_joint = "free"         # or "planar"
    position = [0.0, 0.0, 0.45]
    rpy = [0.0, 0.0, 0.0]

    [[robots]]
    name = "left"
    urdf = "panda"              # a path, a shipped name, or an example-robot-data name
    grasp_frame = "panda_hand_tcp"
    base_position = [-0.6, 0.0, 0.0]
    base_rpy = [0.0, 0.0, 0.0]
    locked_joints = ["panda_finger_joint1", "panda_finger_joint2"]
    package_dirs = []
    posture = [0.0, 0.3, 0.0, -2.2, 0.0, 2.5, 0.785]
    friction = 0.0              # or one value per joint [N m s/rad]
    tool_xyz = [0.0, 0.0, 0.0]  # optional tool frame in grasp_frame [m]; it holds and senses
    tool_rpy = [0.0, 0.0, 0.0]
    gains = { K_scale = 1.0 }   # optional: this robot's gain overrides (as in [gains])
    belief_urdf = ""            # optional: the robot as its controller believes it (a URDF)

    [[grasps]]
    robot = "left"
    object_frame = "grasp_1"    # a frame of the object's URDF ...
    type = "weld"               # or "point"
    object_point = [0.0, 0.0, 0.0]  # ... or (and) a point / pose in it [m]: without
    object_rpy = [0.0, 0.0, 0.0]    # object_frame, in the object's root link

    [gains]                     # optional: overrides of the gain policy's values, every robot
    ell = 100.0                 # alpha, beta, gamma, Lambda, ell, K, k_f, Gamma: a number (x I),
    K_scale = 1.0               # a list (a diagonal) or a matrix; K_scale and Gamma_scale
    Gamma_scale = 1.0           # multiply the policy's K and Gamma

    [uncertainty]               # optional: what the controllers start without knowing
    parameter_scale = 1.4286    # theta_hat(0) = true parameters x this (1/0.7, Section V)
    friction_estimate = 0.0     # [N m s/rad]
    object_offset = [0.03, -0.03, 0.05]  # start error: x, y, theta (planar; this, if none) or
                                # x, y, z, roll, pitch, yaw (free; none if none) [m, rad]
    redundant_offset = 0.05     # start error of each robot's last joint [rad]
    object_mass_scale = 1.0     # the object as the desired forces believe it: mass x this,
    object_com_offset = [0.0, 0.0, 0.0]  # centre of mass moved by this (object frame) [m],
    object_inertia_scale = 1.0  # rotational inertia x this; the plant keeps the true object
    object_urdf = ""            # or: a URDF of the believed object (not beside the three above)

    [plant]                     # optional: how the run simulates (--set plant.NAME overrides)
    dt = 0.001                  # plant step [s]
    integrator = "rk4"          # or "euler" (semi-implicit)
    torque_limits = true        # saturate at the URDFs' effort limits
    mujoco_solref = [0.002, 1.0]  # --plant mujoco: grasp time constant [s], damping ratio
    mujoco_solimp = [0.9999, 0.9999, 0.001, 0.5, 2.0]  # dmin, dmax, width [m], midpoint, power

    [control]                   # optional (--set control.period overrides)
    period = 0.001              # controller sample period [s]: a whole number of plant steps

    [run]                       # optional: how a run goes (--set run.NAME, run's options override)
    duration = 6.0              # simulated time [s]
    mode = "A"                  # or "B" (each robot on its prescribed grasp path)
    loop = "sampled"            # or "continuous"
    simulator = "pinocchio"     # or "mujoco"
    baseline = "none"           # or "no_adaptation", "true_velocity", "finite_difference"

    [sensors]                   # optional: sensor realism (--set sensors.NAME overrides)
    encoder_counts_per_revolution = 65536  # none: ideal encoders
    encoder_noise = 0.0         # [rad]
    force_noise = 0.0           # [N]
    seed = 0

    [tracking]                  # optional: when a run that ends has converged
    position = 0.002            # largest object position error over the last window [m]
    orientation = 0.005         # largest object orientation error over it [rad]
    window = 1.0                # the end of the run judged [s]
    settle_time = 4.0           # a shorter run is not judged (its transient) [s]

    [motion]                    # optional: what `coop-pin run` makes the object do
    kind = "waypoints"          # minimum-jerk, at rest at each pose; or "spline", "file", "paper"
    times = [0.0, 2.0]          # [s]
    poses = [[0.0, 0.0, 0.4, 0.0, 0.0, 0.0], [0.05, 0.0, 0.45, 0.0, 0.0, 0.2]]
    internal_force = 10.0       # [N], tension between the grasps
    redundancy = "hold"         # or "align" (planar) with align_offsets = [...]

A pose is [x, y, theta] for a planar object, [x, y, z, roll, pitch, yaw] for a free one [m, rad].
The other kinds of motion (theory §4.3.1):

    kind = "spline"             # one C2 curve through the poses, at rest at the first and last
    times = [0.0, 1.0, 2.0]
    poses = [[...], [...], [...]]
    velocities = [[...], [...], [...]]   # optional, one per pose: the spline's velocity there,
                                # [xdot, ydot, thetadot] (planar) or [vx, vy, vz, wx, wy, wz]
                                # (free: origin velocity and angular velocity, world axes)

    kind = "file"               # the spline through a recorded pose time series
    file = "poses.csv"          # .csv: lines t, x, y, theta (planar) or t, x, y, z, roll, pitch,
                                # yaw (free), optional header; .npz: arrays t (n,), poses (n, 3|6)

    kind = "paper"              # Section V's trajectory (theory §4.3): no times, poses
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import InvalidValue, MotionFileError, SceneFileError
from ..schema import default_of, empty, file_key, read_fields, settings_of
from .build import resolve_source
from .pose_file import read_pose_file
from .spec import (
    SETTING_TABLES,
    WAYPOINT_KINDS,
    GraspSpec,
    MotionSpec,
    ObjectSpec,
    RobotSpec,
    SceneSpec,
    check_motion,
    check_robot,
    check_run,
    check_sampling,
    check_scene_values,
    check_uncertainty,
)

# The scene file's tables besides the top level's keys (`gains` is a top-level key's table)
_TABLES = ("object", "robots", "grasps", "motion", *SETTING_TABLES)
# Cross-field checks of a settings table, beyond each field's own (`check_fields`)
_TABLE_CHECKS: dict[str, Callable[[Any], None]] = {
    "uncertainty": check_uncertainty,
    "run": check_run,
}


class _Lines:
    """Finds the line of a key in a TOML text (tomllib reports lines for syntax errors only)."""

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()

    def of(self, key: str, table: str | None = None, index: int = 0) -> int | None:
        """1-based line of `key` in `[table]` (or its `index`-th `[[table]]`), or of the table."""
        current: str | None = None
        seen = -1
        header = None
        for number, line in enumerate(self.lines, start=1):
            stripped = line.strip()
            match = re.match(r"^\[\[?\s*([A-Za-z0-9_.\-]+)\s*\]\]?", stripped)
            if match:
                current = match.group(1)
                if table is None and current == key:
                    return number
                if current == table:
                    seen += 1
                    if seen == index:
                        header = number
                continue
            in_place = current == table and (table is None or seen == index)
            if in_place and re.match(rf"^{re.escape(key)}\s*=", stripped):
                return number
        return header


@dataclasses.dataclass(frozen=True)
class _Reader:
    """Reads the tables of one scene file: each problem a `SceneFileError` at its key and line."""

    path: Path
    lines: _Lines

    def line(self, key: str, table: str | None, index: int) -> int | None:
        """The line of a key (`gains.ell` at top level: `ell` in `[gains]`)."""
        first, _, rest = key.partition(".")
        if table is None and rest:
            return self.lines.of(rest, first) or self.lines.of(first)
        return self.lines.of(first, table, index)

    @contextmanager
    def at(self, where: str, table: str | None = None, index: int = 0) -> Iterator[None]:
        """An `InvalidValue` of the block as a `SceneFileError` at its key's line."""
        try:
            yield
        except InvalidValue as e:
            key = _file_keys(where, table).get(e.key, e.key)
            name = f"{where}.{key}" if where else key
            raise SceneFileError(self.path, name, e.problem, self.line(key, table, index)) from None

    def table(
        self, cls: Any, data: Any, where: str, table: str | None = None, index: int = 0
    ) -> dict[str, Any]:
        """A table's values as `cls`'s keywords, checked, their paths resolved from the file's."""
        if not isinstance(data, dict):
            raise SceneFileError(self.path, where, "must be a table", self.lines.of(where))
        with self.at(where, table, index):
            values = read_fields(cls, data, _TABLES if table is None and not where else ())
        return self._resolved(cls, values)

    def _resolved(self, cls: Any, values: dict[str, Any]) -> dict[str, Any]:
        """Paths given relative to the scene file, made absolute (URDF names resolved)."""
        folder = self.path.parent
        for f, s in settings_of(cls):
            value = values.get(f.name)
            if not value:
                continue
            if s.kind == "urdf":
                values[f.name] = resolve_source(value, folder)
            elif s.kind == "file":
                values[f.name] = str(folder / Path(value).expanduser())
            elif s.kind == "folders":
                values[f.name] = tuple(str(folder / Path(d).expanduser()) for d in value)
        return values

    def entries(self, data: dict, name: str) -> list[dict]:
        """The `[[name]]` tables (one or more)."""
        if name not in data:
            raise SceneFileError(self.path, name, "missing (required)", None)
        entries = data[name]
        if not isinstance(entries, list) or not entries:
            problem = f"must be one or more [[{name}]] tables"
            raise SceneFileError(self.path, name, problem, self.lines.of(name))
        return entries


def _file_keys(where: str, table: str | None) -> dict[str, str]:
    """Spec field -> its key in the file, where they differ (`source`: "urdf")."""
    cls = {"object": ObjectSpec, "robots": RobotSpec}.get(table or "")
    return {} if cls is None else {f.name: file_key(f) for f, _ in settings_of(cls)}


def parse_scene_toml(text: str, path: Path | str = "<string>") -> SceneSpec:
    """Parse a scene document; `SceneFileError` names the key and line of the first problem."""
    path = Path(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        found = re.search(r"at line (\d+)", str(e))
        line = int(found.group(1)) if found else None
        raise SceneFileError(path, "(syntax)", str(e), line) from None
    except RecursionError:  # tomllib reads a nested array by recursion (hundreds deep)
        raise SceneFileError(
            path, "(file)", "has arrays (or inline tables) nested deeper than Python's TOML "
            "reader goes; a scene's values are numbers, lists of numbers and lists of those",
        ) from None  # fmt: skip
    reader = _Reader(path, _Lines(text))
    top = reader.table(SceneSpec, data, "")
    if "object" not in data:
        raise SceneFileError(path, "object", "missing (required)", None)
    obj = ObjectSpec(**reader.table(ObjectSpec, data["object"], "object", "object"))
    robots = _robots(reader, reader.entries(data, "robots"))
    grasps = _grasps(reader, reader.entries(data, "grasps"))
    tables = {name: _settings(reader, data, name) for name in SETTING_TABLES}
    with reader.at("control", "control"):
        check_sampling(tables["control"].period, tables["plant"].dt, "period", "plant.dt")
    spec = SceneSpec(
        robots=robots, object=obj, grasps=grasps,
        motion=_motion(reader, data, obj.root_joint, len(robots)), **tables, **top,
    )  # fmt: skip
    with reader.at(""):
        check_scene_values(spec)
    _check_start_pose(reader, data["object"], spec)
    return spec


def _settings(reader: _Reader, data: dict, name: str) -> Any:
    """A `[name]` table of settings (its defaults where a key is missing), checked at its line."""
    cls = SETTING_TABLES[name]
    value = cls(**reader.table(cls, data.get(name, {}), name, name))
    if name in _TABLE_CHECKS:
        with reader.at(name, name):
            _TABLE_CHECKS[name](value)
    return value


def _robots(reader: _Reader, entries: list) -> tuple[RobotSpec, ...]:
    robots = []
    for i, entry in enumerate(entries):
        robot = RobotSpec(**reader.table(RobotSpec, entry, f"robots[{i}]", "robots", i))
        with reader.at(f"robots[{i}]", "robots", i):
            check_robot(robot)
        robots.append(robot)
    return tuple(robots)


def _grasps(reader: _Reader, entries: list) -> tuple[GraspSpec, ...]:
    grasps = []
    for i, entry in enumerate(entries):
        values = reader.table(GraspSpec, entry, f"grasps[{i}]", "grasps", i)
        if "object_frame" not in values and "object_point" not in values:
            raise SceneFileError(
                reader.path, f"grasps[{i}].object_frame",
                "missing: give the object_frame held, or an object_point (and object_rpy) in the "
                "object's frame", reader.lines.of("robot", "grasps", i),
            )  # fmt: skip
        grasps.append(GraspSpec(**values))
    return tuple(grasps)


def _check_start_pose(reader: _Reader, given: dict, spec: SceneSpec) -> None:
    """An `[object]` position or rpy given beside waypoints must be their first pose.

    With a motion the object starts on it (plus `[uncertainty].object_offset`); a different
    position in the file would be silently unused.
    """
    motion = spec.motion
    if motion is None or motion.kind not in WAYPOINT_KINDS or not motion.poses:
        return
    first = motion.poses[0]
    planar = spec.object.root_joint == "planar"
    start = {
        "position": first[:2] if planar else first[:3],
        "rpy": first[2:] if planar else first[3:],
    }
    for key in ("position", "rpy"):
        value = getattr(spec.object, key)
        value = value[2:] if planar and key == "rpy" else value[:2] if planar else value
        if key in given and max(abs(a - b) for a, b in zip(value, start[key], strict=True)) > 1e-9:
            raise SceneFileError(
                reader.path, f"object.{key}",
                f"{list(value)} is not the motion's first pose {list(start[key])}: with a [motion] "
                "the object starts on it; remove the key or make them equal",
                reader.lines.of(key, "object"),
            )  # fmt: skip


def _motion(reader: _Reader, data: dict, root_joint: str, robots: int) -> MotionSpec | None:
    """The `[motion]` table, checked for the object's root joint and the number of robots."""
    if "motion" not in data:
        return None
    fields = reader.table(MotionSpec, data["motion"], "motion", "motion")
    kind = fields.get("kind", "waypoints")
    needed = {"file": ("file",), "waypoints": ("times", "poses"), "spline": ("times", "poses")}
    for key in needed.get(kind, ()):
        if key not in fields:
            line = reader.lines.of(key, "motion")
            raise SceneFileError(reader.path, f"motion.{key}", "missing (required)", line)
    motion = MotionSpec(**fields)
    with reader.at("motion", "motion"):
        check_motion(motion, root_joint, robots)
    if kind == "file":
        try:  # read once at load: its problems named with the scene's line
            read_pose_file(motion.file, root_joint)
        except MotionFileError as e:
            line = reader.lines.of("file", "motion")
            raise SceneFileError(reader.path, "motion.file", str(e), line) from e
    return motion


def load_scene_toml(path: Path | str) -> SceneSpec:
    """Read a scene file (see the module docstring for the format)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except IsADirectoryError as e:
        problem = "is a folder; give the path of a scene .toml file"
        raise SceneFileError(path, "(file)", problem) from e
    except FileNotFoundError as e:
        problem = "no such file (a relative path is from the current folder); check the path"
        raise SceneFileError(path, "(file)", problem) from e
    except OSError as e:
        problem = f"cannot be read ({e.strerror or type(e).__name__}); check its permissions"
        raise SceneFileError(path, "(file)", problem) from e
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        column = e.start - data.rfind(b"\n", 0, e.start)
        raise SceneFileError(
            path,
            "(file)",
            f"is not UTF-8 text (byte 0x{data[e.start]:02x} at column {column}); save it as "
            "UTF-8, the encoding TOML files use",
            line,
        ) from None
    return parse_scene_toml(text, path)


def _toml_value(value: Any) -> str:
    """A value as TOML: a string, a number, a list (of lists) or an inline table."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    return "[" + ", ".join(_toml_value(v) for v in value) + "]"


def _toml_table(header: str, spec: Any, leave_out: tuple[str, ...] = ()) -> list[str]:
    """`[header]` and a `key = value` line per declared field.

    None is left out, and so is an empty value whose default is empty too.
    """
    lines = [header] if header else []
    for f, _ in settings_of(spec):
        value = getattr(spec, f.name)
        if f.name in leave_out or (empty(value) and empty(default_of(f))):
            continue
        lines.append(f"{file_key(f)} = {_toml_value(value)}")
    return lines + [""]


def scene_toml(spec: SceneSpec) -> str:
    """The scene as a file `load_scene_toml` reads back to the same spec (paths absolute)."""
    lines = _toml_table("", spec, ("gains",))
    if spec.gains:
        lines += ["[gains]", *(f"{k} = {_toml_value(v)}" for k, v in spec.gains.items()), ""]
    for name in SETTING_TABLES:
        lines += _toml_table(f"[{name}]", getattr(spec, name))
    lines += _toml_table("[object]", spec.object)
    for robot in spec.robots:
        lines += _toml_table("[[robots]]", robot)
    for grasp in spec.grasps:
        lines += _toml_table("[[grasps]]", grasp)
    if spec.motion is not None:
        unused = () if spec.motion.kind in WAYPOINT_KINDS else ("times", "poses")
        lines += _toml_table("[motion]", spec.motion, unused)
    return "\n".join(lines)
