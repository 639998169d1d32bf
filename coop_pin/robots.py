"""Load a robot from a URDF file or an example-robot-data name: validated, placed, prefixed.

`load_robot` is the one entry point. The model it returns is placed at its base in the world (the
universe frame of the returned model is the world), its joint, frame and geometry names carry the
prefix `"<name>/"` so that several copies coexist in one combined model, and it feels the scene's
gravity.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from . import urdf_checks
from .errors import (
    FrameNotFound,
    GraspFrameError,
    JointNotFound,
    NonPhysicalInertia,
    RobotLoadError,
    UnknownRobot,
)
from .urdf_description import UrdfDescription

GRAVITY_DEFAULT = (0.0, 0.0, -9.81)
# a model's visual and collision geometry, loaded on first use (`RobotModel.visual_model`)
MESHES = coal.CachedMeshLoader()  # a mesh file is read once per process (a sweep's runs share it)
_SINGULAR_MASS = 1e-10  # smallest eigenvalue of M below this times the largest: singular


class GeometryOnFirstUse:
    """`visual_model` and `collision_model`, each built by `load_geometry(kind)` when first read.

    A simulation needs no mesh: loading a Panda's visual meshes takes 0.8 s, its collision
    meshes 15 ms, its model alone 0.5 ms. The viewer and the playback read the visual geometry,
    `check` and `run` the collision geometry (the collision walk); a run with given postures
    reads neither.
    """

    load_geometry: Callable[[pin.GeometryType], pin.GeometryModel]  # called once per kind

    @cached_property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry (for the viewer), loaded on first use."""
        return self.load_geometry(pin.GeometryType.VISUAL)

    @cached_property
    def collision_model(self) -> pin.GeometryModel:
        """Collision geometry (for the collision checks), loaded on first use."""
        return self.load_geometry(pin.GeometryType.COLLISION)


@dataclass(frozen=True, eq=False)
class RobotModel(GeometryOnFirstUse):
    """A robot ready to be simulated or controlled.

    Attributes:
        name: Name of the robot in the scene; also the prefix `"<name>/"` of its names.
        model: Kinematic and dynamic model, base placed in the world, names prefixed.
        grasp_frame_id: Index in `model.frames` of the grasp (wrist force sensor) frame.
        urdf_path: The URDF file it was built from.
        package_dirs: Folders where `package://` meshes are looked up.
        base_placement: Transform of the base in the world.
        reference_posture: A posture q [rad or m] (SRDF default or neutral), locked joints removed.
        load_geometry: () -> (visual, collision) geometry of `model`; `visual_model` and
            `collision_model` call it once, when first read.
    """

    name: str
    model: pin.Model
    grasp_frame_id: int
    urdf_path: Path
    package_dirs: tuple[Path, ...]
    base_placement: pin.SE3
    reference_posture: np.ndarray
    load_geometry: Callable[[pin.GeometryType], pin.GeometryModel] = field(repr=False)

    @property
    def grasp_frame(self) -> str:
        """Prefixed name of the grasp frame."""
        return str(self.model.frames[self.grasp_frame_id].name)

    @property
    def nq(self) -> int:
        """Number of joint positions (equal to the number of velocities)."""
        return int(self.model.nq)

    @property
    def effort_limits(self) -> np.ndarray:
        """Each joint's effort limit from the URDF [N m or N]; inf where it has none.

        A URDF `<limit effort="0">`, an absent effort and an infinite one all mean unlimited
        (urdfdom reads an absent effort as 0; Pinocchio gives an unbounded joint inf).
        """
        limits = np.array(self.model.effortLimit, dtype=float)
        limits[~(limits > 0.0)] = np.inf  # 0, negative or NaN: no limit
        return limits

    @property
    def velocity_limits(self) -> np.ndarray:
        """Each joint's velocity limit from the URDF [rad/s or m/s]; inf where it has none.

        As for `effort_limits`, a velocity of 0, absent or infinite means unlimited.
        """
        limits = np.array(self.model.velocityLimit, dtype=float)
        limits[~(limits > 0.0)] = np.inf  # 0, negative or NaN: no limit
        return limits

    @property
    def joint_names(self) -> list[str]:
        """Prefixed names of the moving joints, in configuration order."""
        return [str(n) for n in list(self.model.names)[1:]]


def example_robot_names() -> list[str]:
    """Names of the example-robot-data robots that are fixed-base URDF models (loadable here)."""
    from example_robot_data import robots_loader

    return sorted(
        name
        for name, loader in robots_loader.ROBOTS.items()
        if loader.urdf_filename and not loader.free_flyer and not loader.sdf_filename
    )


def _resolve_example_robot(name: str) -> tuple[Path, list[Path], Path | None]:
    """Return (URDF path, package dirs, SRDF path or None) of an example-robot-data robot."""
    from os.path import join

    from example_robot_data import getModelPath, robots_loader

    loader = robots_loader.ROBOTS[name]
    relative = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    robots_dir = Path(getModelPath(relative))
    srdf = (
        robots_dir / loader.path / loader.srdf_subpath / loader.srdf_filename
        if loader.srdf_filename
        else None
    )
    return robots_dir / relative, [robots_dir.parent.parent, robots_dir], srdf


def resolve_source(
    source: str | Path, package_dirs: Sequence[str | Path] | None
) -> tuple[Path, list[Path], Path | None]:
    """Turn a robot source into (URDF path, package dirs, SRDF path or None).

    A source is a path to a `.urdf` file or an example-robot-data name (see `example_robot_names`).
    """
    path = Path(source).expanduser()
    if path.suffix == ".urdf" or path.is_file() or path.is_dir():
        dirs = [Path(d) for d in package_dirs] if package_dirs else []
        return path.resolve(), dirs + urdf_checks.default_package_dirs(path), None
    names = example_robot_names()
    if str(source) not in names:
        raise UnknownRobot(str(source), names)
    urdf, dirs, srdf = _resolve_example_robot(str(source))
    return urdf, [Path(d) for d in (package_dirs or [])] + dirs, srdf


def _reference_posture(model: pin.Model, srdf: Path | None) -> np.ndarray:
    """The SRDF's default posture when there is one, else the neutral configuration."""
    if srdf is not None and srdf.is_file():
        pin.loadReferenceConfigurations(model, str(srdf), False)
        for posture in ("default", "half_sitting", "neutral"):
            if posture in model.referenceConfigurations:
                return np.array(model.referenceConfigurations[posture])
    return np.asarray(pin.neutral(model))


def _lock_joints(
    model: pin.Model,
    geometries: list[pin.GeometryModel],
    locked: Sequence[str],
    q_reference: np.ndarray,
    where: str,
) -> tuple[pin.Model, list[pin.GeometryModel], np.ndarray]:
    """Remove `locked` joints, frozen at `q_reference`; returns the reduced model and posture."""
    if not locked:
        return model, geometries, q_reference
    names = [str(n) for n in list(model.names)[1:]]
    for joint in locked:
        if joint not in names:
            raise JointNotFound(joint, names, where)
        if list(locked).count(joint) > 1:
            raise RobotLoadError(
                f"joint '{joint}' is listed twice in locked_joints of {where}; list each joint once"
            )
    ids = [model.getJointId(j) for j in locked]
    if not geometries:
        reduced, reduced_geoms = pin.buildReducedModel(model, ids, q_reference), []
    else:
        reduced, reduced_geoms = pin.buildReducedModel(model, geometries, ids, q_reference)
    kept = [model.idx_qs[model.getJointId(n)] for n in list(reduced.names)[1:]]
    return reduced, list(reduced_geoms), np.asarray(q_reference)[kept]


_GRASP_FRAME_TYPES = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)


def _check_grasp_frame(model: pin.Model, frame: str, urdf: Path) -> None:
    """The grasp frame exists, is a link's (or an operational) frame, and a joint moves it.

    Raises:
        FrameNotFound: No such frame (lists the frames).
        GraspFrameError: The world frame, a joint's frame, or a link fixed to the base.
    """
    if not model.existFrame(frame):
        frames = [str(f.name) for f in model.frames][1:]
        raise FrameNotFound(frame, frames, str(urdf))
    found = model.frames[frame_id(model, frame)]
    candidates = [
        str(f.name) for f in model.frames if f.type in _GRASP_FRAME_TYPES and f.parentJoint > 0
    ]
    if frame == "universe":
        problem = "is the world frame, not a frame of the robot"
    elif found.type not in _GRASP_FRAME_TYPES:
        problem = f"is a joint's frame (type {str(found.type).rsplit('.', 1)[-1]}), not a link's"
    elif found.parentJoint == 0:
        problem = "is fixed to the robot's base: no joint moves it"
    else:
        return
    raise GraspFrameError(urdf, frame, problem, candidates)


def frame_id(model: pin.Model, name: str) -> int:
    """The frame named `name`: the link's where a joint has its name too (z1's `gripperStator`).

    Pinocchio's `getFrameId` refuses a name that two frames have; `_prefix_names` leaves the
    name to the link's frame (else to the first), so this is the frame it names after prefixing.
    """
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or ids)[0]


def add_tool_frame(model: pin.Model, frame: str, tool: pin.SE3) -> str:
    """Add a frame at `tool` in `frame` (on the same joint); returns its name, `<frame>+tool`.

    The same as a massless link fixed to `frame` by a joint at `tool` in the URDF.
    """
    parent_id = frame_id(model, frame)
    parent = model.frames[parent_id]
    name = f"{frame}+tool"
    model.addFrame(
        pin.Frame(name, parent.parentJoint, parent_id, parent.placement * tool, pin.OP_FRAME)
    )
    return name


def _check_mass_matrix(
    model: pin.Model, q: np.ndarray, urdf: Path, description: UrdfDescription
) -> None:
    """Raise `NonPhysicalInertia` when M(q) is singular: a joint that moves no mass or inertia.

    A link without `<inertial>` weighs nothing; when every link a joint moves does, M is
    singular and neither the plant nor the controllers can invert it.
    """
    if model.nv == 0:
        return
    M = pin.crba(model, model.createData(), q)
    eigenvalues, vectors = np.linalg.eigh(0.5 * (M + M.T))
    if eigenvalues[0] > _SINGULAR_MASS * max(1.0, float(eigenvalues[-1])):
        return
    joint = str(model.names[1 + int(np.argmax(np.abs(vectors[:, 0])))])
    child = next((j.child for j in description.joints if j.name == joint), joint)
    raise NonPhysicalInertia(
        urdf,
        child,
        f"joint '{joint}' moves no mass or inertia (the mass matrix is singular at the reference "
        f"posture: smallest eigenvalue {eigenvalues[0]:.3g}); give link '{child}' or a link "
        "after it an <inertial> with a mass and an inertia about the joint axis",
    )


def _prefix_names(model: pin.Model, prefix: str) -> None:
    """Prefix every joint and frame name (but the universe's) in place; names made unique.

    A URDF may name a joint like a link (example-robot-data's z1: `gripperStator`), and
    Pinocchio then has two frames of one name, which `appendModel` refuses. The link's frame
    keeps the name; another frame of that name gets its type's, e.g. `gripperStator_joint`.
    """
    for i in range(1, model.njoints):
        model.names[i] = prefix + model.names[i]
    bodies = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    seen: set[str] = set()
    for i in range(1, model.nframes):
        frame = model.frames[i]
        name = frame.name
        if frame.type != pin.FrameType.BODY and name in bodies or name in seen:
            name = f"{name}_{_FRAME_SUFFIX.get(frame.type, 'frame')}"
        while name in seen:
            name += "_"
        seen.add(name)
        frame.name = prefix + name


_FRAME_SUFFIX = {
    pin.FrameType.JOINT: "joint",
    pin.FrameType.FIXED_JOINT: "joint",
    pin.FrameType.OP_FRAME: "frame",
    pin.FrameType.SENSOR: "sensor",
}


def prefix_geometry_names(geometries: Sequence[pin.GeometryModel], prefix: str) -> None:
    """Prefix every geometry object's name in place."""
    for geometry in geometries:
        for i in range(len(geometry.geometryObjects)):
            geometry.geometryObjects[i].name = prefix + geometry.geometryObjects[i].name


def _build_model(urdf_path: Path) -> tuple[pin.Model, str | None]:
    """Pinocchio's model of the URDF, one angle per joint, and the XML it was built from.

    A `continuous` joint is built as an unbounded revolute one (nq = nv = 1,
    `urdf_checks.continuous_as_revolute`), its position range made infinite in the model; the
    XML is then the rewritten text (None: the file as it is).
    """
    rewritten = urdf_checks.continuous_as_revolute(urdf_checks.read_urdf_bytes(urdf_path))
    if rewritten is None:
        model = urdf_checks.call_urdf_parser(
            urdf_path, lambda: pin.buildModelFromUrdf(str(urdf_path))
        )
        return model, None
    xml, unbounded = rewritten
    model = urdf_checks.call_urdf_parser(urdf_path, lambda: pin.buildModelFromXML(xml))
    for name in unbounded:
        index = model.idx_qs[model.getJointId(name)]
        model.lowerPositionLimit[index] = -np.inf
        model.upperPositionLimit[index] = np.inf
    return model, xml


def parse_geometry(
    model: pin.Model, urdf_path: Path, xml: str | None, dirs: Sequence[Path], kind: pin.GeometryType
) -> pin.GeometryModel:
    """The visual or collision geometry of the URDF for `model` as the parser built it."""
    package_dirs = [str(d) for d in dirs]

    def build() -> pin.GeometryModel:
        if xml is None:
            return pin.buildGeomFromUrdf(
                model, str(urdf_path), kind, package_dirs=package_dirs, mesh_loader=MESHES
            )
        return pin.buildGeomFromUrdfString(
            model, xml, kind, package_dirs=package_dirs, mesh_loader=MESHES
        )

    return urdf_checks.call_urdf_parser(urdf_path, build)


@dataclass(frozen=True)
class _RobotGeometry:
    """Builds a robot's geometry when it is first needed, as `load_robot` placed the model.

    The URDF is parsed again (a fresh model for the parser's frame names), the same joints are
    locked, the names prefixed, and the geometry attached to `model` at `base`.
    """

    urdf_path: Path
    dirs: tuple[Path, ...]
    locked_joints: tuple[str, ...]
    q_reference: np.ndarray  # before locking
    prefix: str
    model: pin.Model  # locked, prefixed, not yet placed
    base: pin.SE3

    def __call__(self, kind: pin.GeometryType) -> pin.GeometryModel:
        raw, xml = _build_model(self.urdf_path)
        geometry = parse_geometry(raw, self.urdf_path, xml, self.dirs, kind)
        _, (geometry,), _ = _lock_joints(
            raw, [geometry], self.locked_joints, self.q_reference, str(self.urdf_path)
        )
        prefix_geometry_names((geometry,), self.prefix)
        return pin.appendModel(
            pin.Model(), self.model, pin.GeometryModel(), geometry, 0, self.base
        )[1]


def load_robot(
    source: str | Path,
    *,
    name: str,
    grasp_frame: str,
    base_placement: pin.SE3 | None = None,
    locked_joints: Sequence[str] = (),
    package_dirs: Sequence[str | Path] | None = None,
    gravity: Sequence[float] = GRAVITY_DEFAULT,
    tool: pin.SE3 | None = None,
) -> RobotModel:
    """Load, check, place and prefix a robot.

    Args:
        source: Path of a URDF file, or an example-robot-data name (e.g. "panda").
        name: Name of the robot in the scene; its names get the prefix `"<name>/"`.
        grasp_frame: Name (unprefixed, as in the URDF) of the grasp / wrist-sensor frame.
        base_placement: Placement of the robot's root link in the world (identity by default).
        locked_joints: Joint names (unprefixed) frozen at the reference posture, e.g. fingers.
        package_dirs: Extra folders for `package://` meshes (the URDF's ancestors are searched too).
        gravity: Gravity vector in the world [m/s^2].
        tool: Placement of a tool frame in `grasp_frame`; the robot then grasps and senses there
            (`add_tool_frame`). None or identity: `grasp_frame` itself.

    Raises:
        UrdfParseError, MeshNotFound, UnsupportedJoint, NonPhysicalInertia, FrameNotFound,
        JointNotFound, UnknownRobot: with a message that names the problem and the fix.
    """
    urdf_path, dirs, srdf = resolve_source(source, package_dirs)
    description = urdf_checks.parse_urdf(urdf_path)
    urdf_checks.check_one_parent_per_link(urdf_path, description)
    urdf_checks.check_joint_types(urdf_path, description, locked_joints)
    urdf_checks.check_mimic_joints(urdf_path, description, locked_joints)
    urdf_checks.check_inertials(urdf_path, description)
    urdf_checks.check_meshes(urdf_path, description, dirs)
    model, _ = _build_model(urdf_path)
    q_full = _reference_posture(model, srdf)
    model, _, q_ref = _lock_joints(model, [], locked_joints, q_full, str(urdf_path))
    _check_grasp_frame(model, grasp_frame, urdf_path)
    if tool is not None and not tool.isIdentity():
        grasp_frame = add_tool_frame(model, grasp_frame, tool)
    _check_mass_matrix(model, q_ref, urdf_path, description)
    _prefix_names(model, f"{name}/")
    base = base_placement or pin.SE3.Identity()
    placed = pin.appendModel(pin.Model(), model, 0, base)  # the universe is the world
    placed.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    geometry = _RobotGeometry(
        urdf_path, tuple(dirs), tuple(locked_joints), q_full, f"{name}/", model, base
    )
    return RobotModel(
        name=name,
        model=placed,
        grasp_frame_id=int(placed.getFrameId(f"{name}/{grasp_frame}")),
        urdf_path=urdf_path,
        package_dirs=tuple(dirs),
        base_placement=base,
        reference_posture=q_ref,
        load_geometry=geometry,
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
