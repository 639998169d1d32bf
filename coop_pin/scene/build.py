"""Turn a `SceneSpec` into Pinocchio models: each robot's own model and one combined plant model.

The combined model holds every robot (already placed and prefixed) and the object on its root joint;
the plant simulates it with one constraint per grasp. Each robot's own model is what its controller
gets; the plant's model and data never reach a controller.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .. import urdf_checks
from ..errors import FrameNotFound, SceneError
from ..resources import urdf_dir
from ..robots import (
    GeometryOnFirstUse,
    RobotModel,
    load_robot,
    parse_geometry,
    prefix_geometry_names,
)
from ..schema import check_fields
from ..validation import is_list, reported_as
from .spec import (
    GRASP_TYPES,
    ROOT_JOINTS,
    GraspSpec,
    ObjectSpec,
    SceneSpec,
    check_motion,
    check_robot,
    check_scene_values,
)

_SAME_POINT = 1e-6  # [m]: two held frames closer than this are one point

# Rows of a 6D frame velocity (linear xyz, angular xyz; world axes) that a grasp constrains.
_TASK_AXES = {
    ("planar", "point"): (0, 1),
    ("planar", "weld"): (0, 1, 5),
    ("free", "point"): (0, 1, 2),
    ("free", "weld"): (0, 1, 2, 3, 4, 5),
}


@dataclass(frozen=True, eq=False)
class ObjectModel(GeometryOnFirstUse):
    """The held object on its root joint (planar or free-flyer), names prefixed `"object/"`.

    Its geometry (`visual_model`, `collision_model`) is loaded when first read, by
    `load_geometry`, as a robot's is.
    """

    model: pin.Model
    urdf_path: Path
    root_joint: str
    name: str
    load_geometry: Callable[[pin.GeometryType], pin.GeometryModel] = field(repr=False)

    def frame_id(self, frame: str) -> int:
        """Index of an (unprefixed) object frame; raises `FrameNotFound`."""
        full = f"{self.name}/{frame}"
        if not self.model.existFrame(full):
            names = [str(f.name)[len(self.name) + 1 :] for f in self.model.frames][1:]
            raise FrameNotFound(frame, names, str(self.urdf_path))
        return int(self.model.getFrameId(full))


@dataclass(frozen=True)
class Grasp:
    """A grasp of the built scene, with indices into the combined model.

    Attributes:
        robot_index: Index of the robot in `Scene.robots`.
        type: "point" or "weld".
        robot_frame_id: Grasp frame of the robot in the combined model.
        object_frame_id: Held frame of the object in the combined model.
        object_frame_id_in_object: The same frame in the object's own model.
        task_axes: Rows of the world-aligned 6D frame velocity constrained by the grasp (O_i).
    """

    robot_index: int
    type: str
    robot_frame_id: int
    object_frame_id: int
    object_frame_id_in_object: int
    task_axes: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class Scene(GeometryOnFirstUse):
    """A built scene: the models every other part of the package works from.

    Attributes:
        spec: The description it was built from.
        robots: Each robot's own model (what its controller gets).
        object: The object's own model.
        model: Combined model (all robots, then the object) for the plant.
        grasps: One entry per robot, in robot order.
        robot_q_index: Start of each robot's joint positions in the combined q (nq_i of them).
        robot_v_index: Start of each robot's joint velocities in the combined v.
        object_q_index: Start of the object's root-joint configuration in the combined q.
        object_v_index: Start of the object's velocity in the combined v.
    """

    spec: SceneSpec
    robots: tuple[RobotModel, ...]
    object: ObjectModel
    model: pin.Model
    grasps: tuple[Grasp, ...]
    robot_q_index: tuple[int, ...]
    robot_v_index: tuple[int, ...]
    object_q_index: int
    object_v_index: int

    @property
    def planar(self) -> bool:
        """Whether the object moves in the world x-y plane (planar root joint)."""
        return self.object.root_joint == "planar"

    def load_geometry(self, kind: pin.GeometryType) -> pin.GeometryModel:
        """Every part's geometry of `kind`, appended as `model` is (`GeometryOnFirstUse`)."""
        return _combined_geometry(self.robots, self.object, kind)


def resolve_source(source: str, base_dir: Path | None = None) -> str:
    """Resolve a robot or object source.

    An existing file (relative to `base_dir` when given) wins; a bare name of a shipped URDF (e.g.
    "bar") comes next; a `.urdf` path is kept (it fails later, naming the file); anything else is
    left as given (an example-robot-data name).
    """
    path = Path(source).expanduser()
    candidate = base_dir / path if base_dir is not None and not path.is_absolute() else path
    if candidate.is_file():
        return str(candidate)
    shipped = urdf_dir() / f"{path.stem}.urdf"
    if len(path.parts) == 1 and shipped.is_file():
        return str(shipped)
    return str(candidate) if path.suffix == ".urdf" else source


def input_files(spec: SceneSpec, scene_file: Path | str | None = None) -> list[Path]:
    """The files a run of `spec` reads: its scene file (when given by path), URDFs, pose file.

    No output may be one of them (`runs.check_run_target`, `runs.check_file_target`); names of
    shipped or example-robot-data models are not files and are left out.
    """
    given = [r.source for r in spec.robots] + [r.belief_urdf for r in spec.robots]
    given += [spec.object.source, spec.uncertainty.object_urdf]
    given += [spec.motion.file] if spec.motion is not None else []
    given += [] if scene_file is None else [str(scene_file)]
    return [Path(name).expanduser() for name in given if name and Path(name).expanduser().is_file()]


def validate_spec(spec: SceneSpec) -> None:
    """Check the spec before anything loads: names, grasps, and every value (finite, sized, signed).

    Raises:
        SceneError: The first problem, naming the robot (or the object, the motion) and the field.
    """
    names = [r.name for r in spec.robots]
    if len(names) < 1:
        raise SceneError(f"scene '{spec.name}' has no robot; add at least one [[robots]] entry")
    for name in names:
        if names.count(name) > 1:
            raise SceneError(f"robot name '{name}' is used twice; robot names must be unique")
        if not isinstance(name, str) or not name or "/" in name:
            raise SceneError(f"robot name '{name}' must be non-empty and contain no '/'")
    if spec.object.root_joint not in ROOT_JOINTS:
        raise SceneError(
            f"object root_joint '{spec.object.root_joint}' unknown; use one of {ROOT_JOINTS}"
        )
    for grasp in spec.grasps:
        if grasp.robot not in names:
            raise SceneError(f"grasp names robot '{grasp.robot}', which is not in {names}")
        if grasp.type not in GRASP_TYPES:
            raise SceneError(f"grasp type '{grasp.type}' unknown; use one of {GRASP_TYPES}")
    held = [g.robot for g in spec.grasps]
    for name in names:
        if held.count(name) != 1:
            raise SceneError(
                f"robot '{name}' has {held.count(name)} grasps; each robot holds the object once"
            )
    _validate_values(spec)


def _validate_values(spec: SceneSpec) -> None:
    """Every value of the spec that needs no model (`spec.check_*`), reported with its owner."""
    with reported_as(SceneError, f"scene '{spec.name}': "):
        check_scene_values(spec)
    for robot in spec.robots:
        with reported_as(SceneError, f"robot '{robot.name}': "):
            check_robot(robot)
    with reported_as(SceneError, "object: "):
        check_fields(spec.object)
    for grasp in spec.grasps:
        with reported_as(SceneError, f"grasp of robot '{grasp.robot}': "):
            check_fields(grasp)
    if spec.motion is not None:
        with reported_as(SceneError, "motion: "):
            check_motion(spec.motion, spec.object.root_joint, len(spec.robots))


def check_robot_sizes(spec: SceneSpec, robots: Sequence[RobotModel]) -> None:
    """Each robot's posture and per-joint friction against its joint count (names both)."""
    for robot_spec, robot in zip(spec.robots, robots, strict=True):
        joints = ", ".join(name.split("/", 1)[1] for name in robot.joint_names)
        friction = robot_spec.friction if is_list(robot_spec.friction) else None
        sizes = (("posture", robot_spec.posture, "rad or m"), ("friction", friction, "N m s/rad"))
        for field_name, values, unit in sizes:
            if isinstance(values, Sequence) and len(values) != robot.nq:
                raise SceneError(
                    f"robot '{robot.name}': {field_name} has {len(values)} values but the robot "
                    f"has {robot.nq} joints ({joints}); give one value per joint [{unit}], in "
                    "that order"
                )


def placement(position: tuple[float, ...], rpy: tuple[float, ...]) -> pin.SE3:
    """SE3 from a position [m] and roll-pitch-yaw angles [rad]."""
    return pin.SE3(pin.rpy.rpyToMatrix(*map(float, rpy)), np.asarray(position, dtype=float))


def load_object(spec: ObjectSpec, gravity: tuple[float, float, float]) -> ObjectModel:
    """Load the object URDF on its root joint, checked like a robot, names prefixed."""
    path = Path(resolve_source(spec.source))
    description = urdf_checks.parse_urdf(path)
    urdf_checks.check_one_parent_per_link(path, description)
    urdf_checks.check_object_joints(path, description)
    urdf_checks.check_inertials(path, description)
    dirs = urdf_checks.default_package_dirs(path)
    urdf_checks.check_meshes(path, description, dirs)
    model = _object_model(path, spec.root_joint)
    prefix = f"{spec.name}/"
    for i in range(1, model.njoints):
        model.names[i] = prefix + model.names[i]
    for i in range(1, model.nframes):
        model.frames[i].name = prefix + model.frames[i].name
    model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    geometry = _ObjectGeometry(path, tuple(dirs), spec.root_joint, prefix)
    return ObjectModel(model, path, spec.root_joint, spec.name, geometry)


def _object_model(path: Path, root_joint: str) -> pin.Model:
    """The object's URDF on its root joint ("planar" or "free"), names as in the file."""
    root = pin.JointModelPlanar() if root_joint == "planar" else pin.JointModelFreeFlyer()
    return urdf_checks.call_urdf_parser(
        path, lambda: pin.buildModelFromUrdf(str(path), root, "root_joint")
    )


@dataclass(frozen=True)
class _ObjectGeometry:
    """Builds the object's geometry when first needed (a value: a scene pickles with it)."""

    path: Path
    dirs: tuple[Path, ...]
    root_joint: str
    prefix: str

    def __call__(self, kind: pin.GeometryType) -> pin.GeometryModel:
        """The geometry of `kind` for a fresh model (the parser's frame names), names prefixed."""
        model = _object_model(self.path, self.root_joint)
        geometry = parse_geometry(model, self.path, None, self.dirs, kind)
        prefix_geometry_names((geometry,), self.prefix)
        return geometry


def check_degrees_of_freedom(
    spec: SceneSpec, robots: Sequence[RobotModel], obj: ObjectModel
) -> None:
    """Refuse, before the combined model is made, more joints than `urdf_checks.MAX_DOF`."""
    count = sum(r.model.nv for r in robots) + obj.model.nv
    if count > urdf_checks.MAX_DOF:
        raise SceneError(
            f"scene '{spec.name}' has {count} degrees of freedom (its robots' joints and the "
            f"object's {obj.model.nv}); coop-pin builds at most {urdf_checks.MAX_DOF} (Pinocchio's "
            "memory grows as the cube of their count): remove robots, or lock joints the motion "
            "does not need (locked_joints)"
        )


def _load_robots(spec: SceneSpec) -> tuple[RobotModel, ...]:
    """Load every robot of the spec at its base placement."""
    return tuple(
        load_robot(
            resolve_source(r.source),
            name=r.name,
            grasp_frame=r.grasp_frame,
            base_placement=placement(r.base_position, r.base_rpy),
            locked_joints=r.locked_joints,
            package_dirs=r.package_dirs or None,
            gravity=spec.gravity,
            tool=placement(r.tool_xyz, r.tool_rpy),
        )
        for r in spec.robots
    )


def _combine(
    robots: tuple[RobotModel, ...], obj: ObjectModel, gravity: tuple[float, ...]
) -> pin.Model:
    """Append every robot, then the object, into one model."""
    model = pin.Model()
    parts: tuple[RobotModel | ObjectModel, ...] = (*robots, obj)
    for part in parts:
        model = pin.appendModel(model, part.model, 0, pin.SE3.Identity())
    model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    return model


def _combined_geometry(
    robots: tuple[RobotModel, ...], obj: ObjectModel, kind: pin.GeometryType
) -> pin.GeometryModel:
    """The geometry of `kind` of `_combine`'s model (each part's, appended in order)."""
    model, geometry = pin.Model(), pin.GeometryModel()
    parts: tuple[RobotModel | ObjectModel, ...] = (*robots, obj)
    for part in parts:
        own = part.visual_model if kind == pin.GeometryType.VISUAL else part.collision_model
        model, geometry = pin.appendModel(model, part.model, geometry, own, 0, pin.SE3.Identity())
    return geometry


def add_grasp_frames(spec: SceneSpec, obj: ObjectModel) -> dict[str, int]:
    """Per robot, the object frame it holds: its `object_frame`, or a frame added at the offset.

    A grasp with `object_point` or `object_rpy` gets an operational frame `grasp_<robot>` at that
    placement in `object_frame` (the root link's when empty), the same as a massless link fixed
    there in the URDF; "_" is appended while the object has a frame of that name (a link
    `grasp_1` of the object and a robot named "1").
    """
    model, held = obj.model, {}
    root_link = next(i for i, f in enumerate(model.frames) if f.type == pin.BODY)
    for g in spec.grasps:
        base = obj.frame_id(g.object_frame) if g.object_frame else root_link
        if not g.offset:
            held[g.robot] = base
            continue
        parent = model.frames[base]
        offset = placement(g.object_point, g.object_rpy)
        name = f"{obj.name}/grasp_{g.robot}"
        while model.existFrame(name):
            name += "_"
        held[g.robot] = model.addFrame(
            pin.Frame(
                name,
                parent.parentJoint,
                base,
                parent.placement * offset,
                pin.OP_FRAME,
            )  # fmt: skip
        )
    return held


def check_distinct_grasps(spec: SceneSpec, obj: ObjectModel, held: dict[str, int]) -> None:
    """Refuse two robots holding one point of the object (their constraints would conflict)."""
    data = obj.model.createData()
    pin.framesForwardKinematics(obj.model, data, pin.neutral(obj.model))
    points = [(g.robot, data.oMf[held[g.robot]].translation) for g in spec.grasps]
    for k, (first, p) in enumerate(points):
        for second, other in points[k + 1 :]:
            if np.linalg.norm(p - other) < _SAME_POINT:
                raise SceneError(
                    f"robots '{first}' and '{second}' hold the object at the same point "
                    f"({np.round(p, 4).tolist()} m in the object's frame); give each its own "
                    "object_frame or object_point"
                )


def _grasps(
    spec: SceneSpec, robots: tuple[RobotModel, ...], obj: ObjectModel, model: pin.Model,
    held: dict[str, int],
) -> tuple[Grasp, ...]:  # fmt: skip
    """Index each robot's grasp in the combined model, in robot order."""
    by_robot = {g.robot: g for g in spec.grasps}
    grasps = []
    for i, robot in enumerate(robots):
        g: GraspSpec = by_robot[robot.name]
        in_object = held[robot.name]
        grasps.append(
            Grasp(
                robot_index=i,
                type=g.type,
                robot_frame_id=int(model.getFrameId(robot.grasp_frame)),
                object_frame_id=int(model.getFrameId(str(obj.model.frames[in_object].name))),
                object_frame_id_in_object=in_object,
                task_axes=_TASK_AXES[(obj.root_joint, g.type)],
            )
        )
    return tuple(grasps)


def build_scene(spec: SceneSpec) -> Scene:
    """Load every model of the scene and index the combined model.

    Raises:
        SceneError: The spec is inconsistent.
        RobotLoadError: A URDF is wrong (subclasses name the problem).
    """
    validate_spec(spec)
    robots = _load_robots(spec)
    obj = load_object(spec.object, spec.gravity)
    check_degrees_of_freedom(spec, robots, obj)
    held = add_grasp_frames(spec, obj)
    check_distinct_grasps(spec, obj, held)
    model = _combine(robots, obj, spec.gravity)
    grasps = _grasps(spec, robots, obj, model, held)
    for robot, grasp in zip(robots, grasps, strict=True):
        if robot.nq < len(grasp.task_axes):
            raise SceneError(
                f"robot '{robot.name}' has {robot.nq} joints but its {grasp.type} grasp constrains "
                f"{len(grasp.task_axes)} directions (the law needs n_i >= O_i); use a point grasp "
                f"or an arm with at least {len(grasp.task_axes)} joints"
            )
    check_robot_sizes(spec, robots)
    q_index = tuple(int(model.idx_qs[model.getJointId(r.joint_names[0])]) for r in robots)
    v_index = tuple(int(model.idx_vs[model.getJointId(r.joint_names[0])]) for r in robots)
    root = model.getJointId(f"{obj.name}/root_joint")
    return Scene(
        spec=spec,
        robots=robots,
        object=obj,
        model=model,
        grasps=grasps,
        robot_q_index=q_index,
        robot_v_index=v_index,
        object_q_index=int(model.idx_qs[root]),
        object_v_index=int(model.idx_vs[root]),
    )


def friction_vector(scene: Scene) -> np.ndarray:
    """Viscous friction of the true plant per combined velocity (zero on the object) [N m s/rad]."""
    friction = np.zeros(scene.model.nv)
    for i, (robot, spec) in enumerate(zip(scene.robots, scene.spec.robots, strict=True)):
        values = np.asarray(spec.friction, dtype=float)
        if values.ndim == 0:
            values = np.full(robot.nq, float(values))
        if values.shape != (robot.nq,) or np.any(values < 0):
            raise SceneError(
                f"robot '{robot.name}': friction must be one value >= 0 or {robot.nq} values >= 0, "
                f"got {spec.friction}"
            )
        start = scene.robot_v_index[i]
        friction[start : start + robot.nq] = values
    return friction
