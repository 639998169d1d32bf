"""Scene files in TOML: strict reading (unknown keys, wrong types, missing fields: key and line).

Format (paths are relative to the file):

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
    object_offset = [0.03, -0.03, 0.05]  # planar object's start error [m, m, rad]
    redundant_offset = 0.05     # start error of each robot's last joint [rad]
    object_mass_scale = 1.0     # the object as the desired forces believe it: mass x this,
    object_com_offset = [0.0, 0.0, 0.0]  # centre of mass moved by this (object frame) [m],
    object_inertia_scale = 1.0  # rotational inertia x this; the plant keeps the true object
    object_urdf = ""            # or: a URDF of the believed object (not beside the three above)

    [plant]                     # optional: how the run simulates (--set plant.NAME overrides)
    dt = 0.001                  # plant step [s]
    integrator = "rk4"          # or "euler" (semi-implicit)
    mujoco_solref = [0.002, 1.0]  # --plant mujoco: grasp time constant [s], damping ratio
    mujoco_solimp = [0.9999, 0.9999, 0.001, 0.5, 2.0]  # dmin, dmax, width [m], midpoint, power

    [control]                   # optional (--set control.period overrides)
    period = 0.001              # controller sample period [s]: a whole number of plant steps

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
from .build import resolve_source
from .pose_file import read_pose_file
from .spec import (
    GAIN_NAMES,
    GAIN_SCALES,
    WAYPOINT_KINDS,
    ControlSpec,
    GraspSpec,
    MotionSpec,
    ObjectSpec,
    PlantSpec,
    RobotSpec,
    SceneSpec,
    TrackingSpec,
    UncertaintySpec,
    check_grasp,
    check_motion,
    check_object,
    check_plant,
    check_robot,
    check_sampling,
    check_scene_values,
    check_tracking,
    check_uncertainty,
)

# key -> (checker, required). A checker returns the converted value or raises TypeError(expected).
Checker = Callable[[Any], Any]


def _str(value: Any) -> str:
    if not isinstance(value, str):
        raise TypeError("a string")
    return value


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError("a number")
    return float(value)


def _numbers(value: Any) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise TypeError("a list of numbers")
    return tuple(_number(v) for v in value)


def _vec3(value: Any) -> tuple[float, float, float]:
    numbers = _numbers(value)
    if len(numbers) != 3:
        raise TypeError("a list of 3 numbers")
    return numbers[0], numbers[1], numbers[2]


def _strings(value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise TypeError("a list of strings")
    return tuple(value)


def _number_or_numbers(value: Any) -> float | tuple[float, ...]:
    try:
        return _number(value)
    except TypeError:
        try:
            return _numbers(value)
        except TypeError:
            raise TypeError("a number or a list of numbers") from None


def _gain(value: Any) -> Any:
    """A gain as the file gives it: a number, a list of numbers (a diagonal) or a matrix."""
    if isinstance(value, list) and value and all(isinstance(row, list) for row in value):
        return [list(_numbers(row)) for row in value]
    if isinstance(value, list):
        return list(_numbers(value))
    try:
        return _number(value)
    except TypeError:
        raise TypeError("a number, a list of numbers (a diagonal) or a matrix") from None


_GAINS = {name: (_gain, False) for name in GAIN_NAMES + GAIN_SCALES}


def _gain_table(value: Any) -> dict[str, Any]:
    """A robot's `gains = { ... }`: gain values (their names are checked with the robot's)."""
    if not isinstance(value, dict):
        raise TypeError("a table of gains, e.g. { K_scale = 2.0 }")
    return {k: _gain(v) for k, v in value.items()}


_TOP = {
    "name": (_str, True),
    "gravity": (_vec3, False),
    "description": (_str, False),
    "gain_policy": (_str, False),
}
_OBJECT = {
    "urdf": (_str, True),
    "root_joint": (_str, False),
    "position": (_vec3, False),
    "rpy": (_vec3, False),
    "name": (_str, False),
}
_ROBOT = {
    "name": (_str, True),
    "urdf": (_str, True),
    "grasp_frame": (_str, True),
    "base_position": (_vec3, False),
    "base_rpy": (_vec3, False),
    "locked_joints": (_strings, False),
    "package_dirs": (_strings, False),
    "posture": (_numbers, False),
    "friction": (_number_or_numbers, False),
    "tool_xyz": (_vec3, False),
    "tool_rpy": (_vec3, False),
    "gains": (_gain_table, False),
    "belief_urdf": (_str, False),
}
_UNCERTAINTY = {
    "parameter_scale": (_number, False),
    "friction_estimate": (_number, False),
    "object_offset": (_numbers, False),
    "redundant_offset": (_number, False),
    "object_mass_scale": (_number, False),
    "object_com_offset": (_vec3, False),
    "object_inertia_scale": (_number, False),
    "object_urdf": (_str, False),
}
_TRACKING = {
    "position": (_number, False),
    "orientation": (_number, False),
    "window": (_number, False),
    "settle_time": (_number, False),
}
_PLANT = {
    "dt": (_number, False),
    "integrator": (_str, False),
    "mujoco_solref": (_numbers, False),
    "mujoco_solimp": (_numbers, False),
}
_CONTROL = {"period": (_number, False)}
_GRASP = {
    "robot": (_str, True),
    "object_frame": (_str, False),
    "type": (_str, False),
    "object_point": (_vec3, False),
    "object_rpy": (_vec3, False),
}
_MOTION = {
    "kind": (_str, False),
    "times": (_numbers, False),
    "poses": (lambda v: _rows(v, "poses"), False),
    "velocities": (lambda v: _rows(v, "velocities"), False),
    "file": (_str, False),
    "internal_force": (_number, False),
    "redundancy": (_str, False),
    "align_offsets": (_numbers, False),
}
_TABLES = {
    "object",
    "robots",
    "grasps",
    "motion",
    "gains",
    "uncertainty",
    "tracking",
    "plant",
    "control",
}
_TOML_KEYS = {"source": "urdf"}  # spec field -> its key in the file, where they differ


def _rows(value: Any, key: str) -> tuple[tuple[float, ...], ...]:
    """Poses or velocities: a list of rows of 3 (planar) or 6 (free) numbers."""
    if not isinstance(value, list) or not value:
        raise TypeError(f"a list of {key} (lists of numbers)")
    rows = tuple(_numbers(row) for row in value)
    if len({len(row) for row in rows}) != 1 or len(rows[0]) not in (3, 6):
        if key == "poses":
            raise TypeError("poses of 3 numbers (x, y, theta) or 6 (x, y, z, roll, pitch, yaw)")
        raise TypeError("velocities of 3 numbers (planar) or 6 (vx, vy, vz, wx, wy, wz)")
    return rows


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


def _read_table(
    path: Path,
    data: Any,
    schema: Mapping[str, tuple[Checker, bool]],
    where: str,
    lines: _Lines,
    table: str | None = None,
    index: int = 0,
) -> dict[str, Any]:
    """Check one table against its schema; returns the converted values."""
    if not isinstance(data, dict):
        raise SceneFileError(path, where, "must be a table", lines.of(where, None))
    allowed = set(schema) | (_TABLES if table is None else set())
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{where}.{key}" if where else key
        if key not in allowed:
            known = ", ".join(sorted(allowed))
            raise SceneFileError(
                path, name, f"unknown key; known keys: {known}", lines.of(key, table, index)
            )
        if key in _TABLES and table is None:
            continue
        try:
            out[key] = schema[key][0](value)
        except TypeError as e:
            raise SceneFileError(
                path, name, f"must be {e}, got {value!r}", lines.of(key, table, index)
            ) from None
    for key, (_, required) in schema.items():
        if required and key not in data:
            name = f"{where}.{key}" if where else key
            raise SceneFileError(path, name, "missing (required)", lines.of(key, table, index))
    return out


def _robots(path: Path, data: Any, lines: _Lines) -> tuple[RobotSpec, ...]:
    if not isinstance(data, list) or not data:
        raise SceneFileError(
            path, "robots", "must be one or more [[robots]] tables", lines.of("robots")
        )
    robots = []
    for i, entry in enumerate(data):
        values = _read_table(path, entry, _ROBOT, f"robots[{i}]", lines, "robots", i)
        values["source"] = resolve_source(values.pop("urdf"), path.parent)
        if values.get("package_dirs"):  # relative to the file, as the URDFs are
            values["package_dirs"] = tuple(
                str(path.parent / Path(d).expanduser()) for d in values["package_dirs"]
            )
        if values.get("belief_urdf"):
            values["belief_urdf"] = resolve_source(values["belief_urdf"], path.parent)
        robot = RobotSpec(**values)
        with _at_line(path, f"robots[{i}]", lines, "robots", i):
            check_robot(robot)
        robots.append(robot)
    return tuple(robots)


@contextmanager
def _at_line(
    path: Path, where: str, lines: _Lines, table: str | None = None, index: int = 0
) -> Iterator[None]:
    """Report an `InvalidValue` of the block (a spec check) as a `SceneFileError` with its line."""
    try:
        yield
    except InvalidValue as e:
        key = _TOML_KEYS.get(e.key, e.key)
        name = f"{where}.{key}" if where else key
        raise SceneFileError(path, name, e.problem, lines.of(key, table, index)) from None


def _grasps(path: Path, data: Any, lines: _Lines) -> tuple[GraspSpec, ...]:
    if not isinstance(data, list) or not data:
        raise SceneFileError(
            path, "grasps", "must be one or more [[grasps]] tables", lines.of("grasps")
        )
    grasps = []
    for i, entry in enumerate(data):
        values = _read_table(path, entry, _GRASP, f"grasps[{i}]", lines, "grasps", i)
        if "object_frame" not in values and "object_point" not in values:
            raise SceneFileError(
                path, f"grasps[{i}].object_frame",
                "missing: give the object_frame held, or an object_point (and object_rpy) in the "
                "object's frame", lines.of("robot", "grasps", i),
            )  # fmt: skip
        grasp = GraspSpec(**values)
        with _at_line(path, f"grasps[{i}]", lines, "grasps", i):
            check_grasp(grasp)
        grasps.append(grasp)
    return tuple(grasps)


def parse_scene_toml(text: str, path: Path | str = "<string>") -> SceneSpec:
    """Parse a scene document; `SceneFileError` names the key and line of the first problem."""
    path = Path(path)
    lines = _Lines(text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        found = re.search(r"at line (\d+)", str(e))
        line = int(found.group(1)) if found else None
        raise SceneFileError(path, "(syntax)", str(e), line) from None
    top = _read_table(path, data, _TOP, "", lines)
    for table in ("object", "robots", "grasps"):
        if table not in data:
            raise SceneFileError(path, table, "missing (required)", None)
    fields = _read_table(path, data["object"], _OBJECT, "object", lines, "object")
    fields["source"] = resolve_source(fields.pop("urdf"), path.parent)
    obj = ObjectSpec(**fields)
    with _at_line(path, "object", lines, "object"):
        check_object(obj)
    robots = _robots(path, data["robots"], lines)
    plant = _checked_table(path, data, lines, "plant", _PLANT, PlantSpec, check_plant)
    spec = SceneSpec(
        robots=robots,
        object=obj,
        grasps=_grasps(path, data["grasps"], lines),
        motion=_motion(path, data, lines, obj.root_joint, len(robots)),
        gains=_read_table(path, data.get("gains", {}), _GAINS, "gains", lines, "gains"),
        uncertainty=_uncertainty(path, data, lines),
        tracking=_checked_table(
            path, data, lines, "tracking", _TRACKING, TrackingSpec, check_tracking
        ),
        plant=plant,
        control=_control(path, data, lines, plant),
        **top,
    )
    with _at_line(path, "", lines):
        check_scene_values(spec)
    _check_start_pose(path, data["object"], spec, lines)
    return spec


def _check_start_pose(path: Path, given: dict, spec: SceneSpec, lines: _Lines) -> None:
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
                path, f"object.{key}",
                f"{list(value)} is not the motion's first pose {list(start[key])}: with a [motion] "
                "the object starts on it; remove the key or make them equal",
                lines.of(key, "object"),
            )  # fmt: skip


def _motion(
    path: Path, data: dict, lines: _Lines, root_joint: str, robots: int
) -> MotionSpec | None:
    """The `[motion]` table, checked for the object's root joint and the number of robots."""
    if "motion" not in data:
        return None
    fields = _read_table(path, data["motion"], _MOTION, "motion", lines, "motion")
    kind = fields.get("kind", "waypoints")
    needed = {"file": ("file",), "waypoints": ("times", "poses"), "spline": ("times", "poses")}
    for key in needed.get(kind, ()):
        if key not in fields:
            line = lines.of(key, "motion")
            raise SceneFileError(path, f"motion.{key}", "missing (required)", line)
    if fields.get("file", "").strip():
        fields["file"] = str(path.parent / Path(fields["file"]).expanduser())
    motion = MotionSpec(**fields)
    with _at_line(path, "motion", lines, "motion"):
        check_motion(motion, root_joint, robots)
    if kind == "file":
        _check_pose_file(path, motion.file, root_joint, lines.of("file", "motion"))
    return motion


def _uncertainty(path: Path, data: dict, lines: _Lines) -> UncertaintySpec:
    """The `[uncertainty]` table (defaults: Section V's, `UncertaintySpec`)."""
    fields = _read_table(
        path, data.get("uncertainty", {}), _UNCERTAINTY, "uncertainty", lines, "uncertainty"
    )
    if fields.get("object_urdf", "").strip():
        fields["object_urdf"] = resolve_source(fields["object_urdf"], path.parent)
    uncertainty = UncertaintySpec(**fields)
    with _at_line(path, "uncertainty", lines, "uncertainty"):
        check_uncertainty(uncertainty)
    return uncertainty


def _checked_table(
    path: Path, data: dict, lines: _Lines, name: str, keys: dict, spec: type, check: Any
) -> Any:
    """The `[name]` table as `spec` (its defaults where a key is missing), `check`ed at its line."""
    fields = _read_table(path, data.get(name, {}), keys, name, lines, name)
    value = spec(**fields)
    with _at_line(path, name, lines, name):
        check(value)
    return value


def _control(path: Path, data: dict, lines: _Lines, plant: PlantSpec) -> ControlSpec:
    """The `[control]` table; its period a whole number of `[plant]` steps."""
    fields = _read_table(path, data.get("control", {}), _CONTROL, "control", lines, "control")
    control = ControlSpec(**fields)
    with _at_line(path, "control", lines, "control"):
        check_sampling(control.period, plant.dt, "period", "plant.dt")
    return control


def _check_pose_file(path: Path, file: str, root_joint: str, line: int | None) -> None:
    """Read the motion's pose file once at load: its problems named with the scene's line."""
    try:
        read_pose_file(file, root_joint)
    except MotionFileError as e:
        raise SceneFileError(path, "motion.file", str(e), line) from e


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


def _toml_table(header: str, values: Mapping[str, Any]) -> list[str]:
    """`[header]` and its `key = value` lines (None values left out)."""
    lines = [header] if header else []
    for key, value in values.items():
        if value is not None:
            lines.append(f"{_TOML_KEYS.get(key, key)} = {_toml_value(value)}")
    return lines + [""]


def scene_toml(spec: SceneSpec) -> str:
    """The scene as a file `load_scene_toml` reads back to the same spec (paths absolute)."""
    top: dict[str, Any] = {"name": spec.name, "description": spec.description or None}
    top |= {"gravity": spec.gravity, "gain_policy": spec.gain_policy}
    lines = _toml_table("", top)
    lines += _toml_table("[gains]", spec.gains)
    uncertainty = dataclasses.asdict(spec.uncertainty)
    uncertainty["object_urdf"] = uncertainty["object_urdf"] or None
    lines += _toml_table("[uncertainty]", uncertainty)
    lines += _toml_table("[tracking]", dataclasses.asdict(spec.tracking))
    plant = {k: v for k, v in dataclasses.asdict(spec.plant).items() if v != ()}
    lines += _toml_table("[plant]", plant)
    lines += _toml_table("[control]", dataclasses.asdict(spec.control))
    lines += _toml_table("[object]", dataclasses.asdict(spec.object))
    for robot in spec.robots:
        values = dataclasses.asdict(robot)
        values["gains"] = values["gains"] or None
        values["belief_urdf"] = values["belief_urdf"] or None
        lines += _toml_table("[[robots]]", values)
    for grasp in spec.grasps:
        lines += _toml_table("[[grasps]]", dataclasses.asdict(grasp))
    if spec.motion is not None:
        motion = dataclasses.asdict(spec.motion)
        unused = () if spec.motion.kind in WAYPOINT_KINDS else ("times", "poses")
        motion = {k: v for k, v in motion.items() if k not in unused and v not in ("", ())}
        lines += _toml_table("[motion]", motion)
    return "\n".join(lines)
