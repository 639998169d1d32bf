"""MuJoCo as a second plant: the scene's robots and object, simulated by MuJoCo.

The MuJoCo model is built with `mujoco.MjSpec` from the scene's combined Pinocchio model (joint
placements, joint types and axes, inertias), not from meshes: the dynamics need none, and the
model carries no geometry. Each Pinocchio joint becomes one body; a robot joint a hinge or a slide
(with the scene's true viscous friction as joint damping); the object's planar root joint slide x,
slide y, hinge z, its free-flyer root a free joint. A grasp is a `connect` (point) or `weld`
equality between a site on the arm's grasp frame (site1) and one on the object's (site2).

States are given and returned in Pinocchio's combined coordinates (`reset`, `q`, `v`); readings
follow `coop_pin.interfaces`: the wrench ON the arm BY the object at the grasp point, world axes.

MuJoCo needs strictly positive masses and principal inertias on moving bodies, and principal
inertias that satisfy the triangle inequality: a mass below `MIN_MASS` becomes `MIN_MASS`, a
principal moment below `MIN_INERTIA` becomes `MIN_INERTIA`, and when the largest moment exceeds
the sum of the other two, each of those is raised by half the deficit (the paper's link 3 holds
only I_zz = 0.035 kg m^2: I_xx = I_yy = 0.0175 are added, about axes it never turns about). The
changes are listed in `MujocoPlant.inertia_changes`; M(q) and C v + G still agree with
Pinocchio's to 6e-10 and 2e-9 on the built-in scenes (tests/test_mujoco_plant.py).

Solver settings, measured on the paper scenario (6 s, 1 ms samples, the same controllers on both
plants from the same state; `python benchmarks/mujoco_agreement.py`). Difference: the largest
distance of the object positions of the two runs; errors: final, against the desired motion;
cost: median of one `advance(1)`, paper scene:

stiff = solref 0.002 1, solimp 0.9999 0.9999 0.001 0.5 2; MuJoCo's = solref 0.02 1, solimp
0.9 0.95 0.001 0.5 2.

| settings | difference | object error | force errors [N] | grasp residual | cost |
|---|---|---|---|---|---|
| RK4, 1 ms, stiff (default) | 1.2e-5 m | 2.67e-4 m | 0.0293, 0.0297 | 2.6e-8 m | 13.7 us |
| RK4, 1 ms, MuJoCo's | 2.8e-4 m | 2.78e-4 m | 0.0414, 0.0428 | 9.7e-4 m | 13.5 us |
| RK4, 0.5 ms, solref 0.001 | 1.2e-5 m | 2.67e-4 m | 0.0293, 0.0297 | 6.6e-9 m | 2 x 14.6 us |
| implicitfast, 1 ms, stiff | 2.7e-4 m | 2.56e-4 m | 0.0299, 0.0333 | 4.2e-6 m | 4.0 us |
| Euler, 1 ms, stiff | 2.7e-4 m | 2.56e-4 m | 0.0299, 0.0333 | 4.2e-6 m | 4.1 us |
| coop-pin's plant (RK4, 1 ms) | - | 2.71e-4 m | 0.0281, 0.0294 | 3.7e-11 m | 20.6 us |

The default (RK4 at 1 ms with the stiff settings) stays within 1.2e-5 m of coop-pin's run and
its final errors within 1.4 % (object) and 4.3 % (forces); halving the step changes nothing
but the residual. MuJoCo's default softness lets the grasps open by 1 mm; the first-order
integrators drift by 2.7e-4 m (implicitfast equals Euler here: it differs only in treating
velocity-dependent forces implicitly, and the paper's joints have no friction). solimp's dmin
and dmax cannot go above 0.9999 (MuJoCo clamps them).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import CoopPinError, InvalidValue, PlantDiverged, PlantNotReset, SceneError
from ..interfaces import GroundTruth, RobotMeasurement
from ..scene import Scene, friction_vector
from .plant import check_steps, count_of, refuse_torques, torque_bounds
from .sensors import SensorConfig, Sensors

MIN_MASS = 1e-10  # [kg]: the least mass MuJoCo is given for a moving body
MIN_INERTIA = 1e-10  # [kg m^2]: the least principal moment of inertia
INTEGRATORS = ("RK4", "implicitfast", "Euler")
# Stiff constraints: MuJoCo's defaults (0.02 1; 0.9 0.95 0.001 0.5 2) leave the grasps open by
# up to 1 mm and read the static force 4 % low (see the table above)
STIFF_SOLREF = (0.002, 1.0)
MAX_IMPEDANCE = 0.9999  # solimp's dmin and dmax: MuJoCo clamps larger ones to it (mjMAXIMP)
STIFF_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)

_HINGE_AXES = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
_SLIDE_AXES = {"JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}


class MujocoNotInstalled(CoopPinError, ImportError):
    """The MuJoCo plant was asked for but the `mujoco` package is not installed."""

    def __init__(self) -> None:
        super().__init__("the MuJoCo plant needs the mujoco package: pip install coop-pin[mujoco]")


def import_mujoco() -> ModuleType:
    """The `mujoco` module; raises `MujocoNotInstalled` when it is missing.

    MuJoCo's warnings go to `MUJOCO_WARNINGS` (the last few), not to stdout and a MUJOCO_LOG.TXT
    in the current folder: a plant that becomes unstable says so through its run (`advance`).
    """
    try:
        mujoco = importlib.import_module("mujoco")
    except ImportError as error:
        raise MujocoNotInstalled() from error
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(keep_warning)
    return mujoco


MUJOCO_WARNINGS: list[str] = []  # MuJoCo's last warnings, newest last


def keep_warning(text: str) -> None:
    """Keep one of MuJoCo's warnings in `MUJOCO_WARNINGS`."""
    MUJOCO_WARNINGS[:] = [*MUJOCO_WARNINGS[-9:], text.strip()]


@dataclass(frozen=True)
class MujocoConfig:
    """How MuJoCo simulates the scene.

    Attributes:
        integrator: "RK4" (default), "implicitfast" or "Euler" (MuJoCo's integrators).
        dt: Plant time step [s].
        solref: Equality (grasp) constraint reference: time constant [s], damping ratio.
        solimp: Equality constraint impedance: dmin, dmax, width [m], midpoint, power.
        contacts: Keep MuJoCo's contact stage; False (the default) disables it.
        collision_geometry: Give the bodies the scene's collision geometry (the URDFs'
            `<collision>` shapes, massless) and a floor across gravity, as `coop_pin.collisions`
            tests them: each robot's links on its grasp joint never touch the object. With
            `contacts` they collide; without, they only show in MuJoCo's viewer.
        sensors: Sensor realism (encoders, force noise), as for the Pinocchio plant.
        torque_limits: Saturate each joint's torque at the URDF's effort limit before it is
            applied, as the Pinocchio plant does (`coop_pin.plant.plant.torque_bounds`).
    """

    integrator: str = "RK4"
    dt: float = 1e-3
    solref: tuple[float, float] = STIFF_SOLREF
    solimp: tuple[float, float, float, float, float] = STIFF_SOLIMP
    contacts: bool = False
    collision_geometry: bool = False
    sensors: SensorConfig = field(default_factory=SensorConfig)
    torque_limits: bool = True

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise SceneError(f"integrator '{self.integrator}' unknown; use one of {INTEGRATORS}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise SceneError(f"plant time step dt must be positive, got {self.dt}")
        if len(self.solref) != 2 or not all(math.isfinite(x) for x in self.solref):
            raise SceneError(f"solref must be 2 finite numbers, got {self.solref}")
        if (self.solref[0] > 0) != (self.solref[1] > 0):  # (MuJoCo's own test of it)
            raise SceneError(
                f"solref {tuple(self.solref)} mixes forms, which MuJoCo would silently replace by "
                "its default: give a time constant and a damping ratio (both > 0), or a "
                "stiffness and a damping (both <= 0, negated)"
            )
        if 0 < self.solref[0] < 2 * self.dt:
            raise SceneError(
                f"solref time constant {self.solref[0]} s is below 2 dt = {2 * self.dt} s, "
                "which MuJoCo would silently raise to 2 dt; give a larger one (plant.mujoco_solref "
                f"= {2 * self.dt:g},1; {STIFF_SOLREF[0]:g} s when none is given) or a smaller dt"
            )
        dmin, dmax, width, midpoint, power = self.solimp if len(self.solimp) == 5 else (0,) * 5
        if len(self.solimp) != 5 or not (
            0 < dmin <= MAX_IMPEDANCE and 0 < dmax <= MAX_IMPEDANCE and width >= 0
            and 0 < midpoint < 1 and power >= 1
        ):  # fmt: skip
            raise SceneError(
                "solimp must be (dmin, dmax, width, midpoint, power) with 0 < dmin, dmax <= "
                f"{MAX_IMPEDANCE} (MuJoCo clamps above it), width >= 0, 0 < midpoint < 1, "
                f"power >= 1; got {self.solimp}"
            )


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


@dataclass(frozen=True)
class BodyInertia:
    """A body's inertia as MuJoCo takes it.

    Attributes:
        mass: Mass [kg].
        com: Centre of mass in the body frame [m].
        axes: Principal axes in the body frame, quaternion wxyz.
        moments: Principal moments of inertia [kg m^2].
        raised: What was raised to make MuJoCo accept it ("" when nothing was).
    """

    mass: float
    com: np.ndarray
    axes: np.ndarray
    moments: np.ndarray
    raised: str


def principal_inertia(inertia: pin.Inertia) -> BodyInertia:
    """The body inertia MuJoCo accepts: mass and moments raised as the module docstring says."""
    given, axes = np.linalg.eigh(0.5 * (inertia.inertia + inertia.inertia.T))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    moments = np.maximum(given, MIN_INERTIA)  # ascending: the largest is the last
    deficit = moments[2] - moments[0] - moments[1]
    if deficit > 0:
        moments[:2] += 0.5 * deficit * (1.0 + 1e-9)
    mass = max(float(inertia.mass), MIN_MASS)
    raised = []
    if mass != inertia.mass:
        raised.append(f"mass {inertia.mass:g} -> {mass:g} kg")
    if np.any(moments != given):
        raised.append(f"principal moments {np.round(given, 12)} -> {moments} kg m^2")
    com = np.array(inertia.lever)
    return BodyInertia(mass, com, quaternion_wxyz(axes), moments, "; ".join(raised))


def _add_robot_joint(body: Any, joint: pin.JointModel, name: str, damping: float) -> None:
    """A hinge or slide at the body's origin; `SceneError` naming the joint for other types."""
    mujoco = import_mujoco()
    kind = joint.shortname()
    if kind in _HINGE_AXES or kind == "JointModelRevoluteUnaligned":
        joint_type = mujoco.mjtJoint.mjJNT_HINGE
        axis = _HINGE_AXES.get(kind) or joint.extract().axis
    elif kind in _SLIDE_AXES or kind == "JointModelPrismaticUnaligned":
        joint_type = mujoco.mjtJoint.mjJNT_SLIDE
        axis = _SLIDE_AXES.get(kind) or joint.extract().axis
    else:
        raise SceneError(
            f"joint '{name}' is a {kind}; the MuJoCo plant supports revolute and prismatic "
            "joints (RX, RY, RZ, PX, PY, PZ, unaligned) on robots"
        )
    body.add_joint(name=name, type=joint_type, axis=np.asarray(axis, float), damping=damping)


def _add_object_root(body: Any, root_joint: str, name: str) -> None:
    """The object's root: slide x, slide y, hinge z (planar) or a free joint."""
    mujoco = import_mujoco()
    if root_joint == "planar":
        slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
        body.add_joint(name=f"{name}/x", type=slide, axis=[1.0, 0.0, 0.0])
        body.add_joint(name=f"{name}/y", type=slide, axis=[0.0, 1.0, 0.0])
        body.add_joint(name=f"{name}/theta", type=hinge, axis=[0.0, 0.0, 1.0])
    else:
        body.add_freejoint(name=name)


def build_spec(scene: Scene, config: MujocoConfig) -> tuple[Any, dict[str, str]]:
    """The MuJoCo description of `scene` and the inertia changes made (body name -> what).

    Bodies are named after their Pinocchio joints; sites `grasp<i>/arm` and `grasp<i>/object`;
    equalities `grasp<i>`.
    """
    mujoco = import_mujoco()
    model = scene.model
    spec = mujoco.MjSpec()
    spec.modelname = scene.spec.name
    spec.compiler.alignfree = False  # the free body's frame stays the object's root frame
    spec.option.timestep = config.dt
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{config.integrator.upper()}")
    spec.option.gravity = np.array(model.gravity.linear)
    if not config.contacts:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    damping = friction_vector(scene)
    root = model.getJointId(f"{scene.object.name}/root_joint")
    bodies, changes = {0: spec.worldbody}, {}
    for j in range(1, model.njoints):
        name, placement = str(model.names[j]), model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body(
            name=name, pos=placement.translation, quat=quaternion_wxyz(placement.rotation)
        )
        inertia = principal_inertia(model.inertias[j])
        body.explicitinertial = True
        body.mass, body.ipos, body.iquat = inertia.mass, inertia.com, inertia.axes
        body.inertia = inertia.moments
        if inertia.raised:
            changes[name] = inertia.raised
        if j == root:
            _add_object_root(body, scene.object.root_joint, name)
        else:
            _add_robot_joint(body, model.joints[j], name, float(damping[model.idx_vs[j]]))
        bodies[j] = body
    _add_grasps(spec, scene, bodies, config)
    if config.collision_geometry:
        _add_collision_geometry(spec, scene, bodies)
    return spec, changes


def _add_collision_geometry(spec: Any, scene: Scene, bodies: dict[int, Any]) -> None:
    """`scene.collision_model` as massless geoms on their joints' bodies, and a floor.

    The floor is the plane through the origin across gravity (none without gravity); the pairs
    `coop_pin.collisions` leaves out are excluded (a robot's grasp body and the object).
    """
    import coal

    from ..collisions import floor_normal

    mujoco, geom = import_mujoco(), import_mujoco().mjtGeom
    primitives = {  # coal shape -> MuJoCo geom type, its size
        coal.Box: (geom.mjGEOM_BOX, lambda b: b.halfSide),
        coal.Sphere: (geom.mjGEOM_SPHERE, lambda b: [b.radius, 0.0, 0.0]),
        coal.Cylinder: (geom.mjGEOM_CYLINDER, lambda b: [b.radius, b.halfLength, 0.0]),
        coal.Capsule: (geom.mjGEOM_CAPSULE, lambda b: [b.radius, b.halfLength, 0.0]),
    }
    for k, item in enumerate(scene.collision_model.geometryObjects):
        shape, at = item.geometry, item.placement
        placed = {
            "name": str(item.name),
            "pos": at.translation,
            "quat": quaternion_wxyz(at.rotation),
        }
        body = bodies[item.parentJoint]
        if isinstance(shape, coal.BVHModelBase):
            faces = [[shape.tri_indices(i)[c] for c in range(3)] for i in range(shape.num_tris)]
            mesh = spec.add_mesh(name=f"collision{k}", uservert=np.ravel(shape.vertices()),
                                 userface=np.ravel(faces))  # fmt: skip
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            body.add_geom(type=geom.mjGEOM_MESH, meshname=mesh.name, **placed)
        elif type(shape) in primitives:
            kind, size = primitives[type(shape)]
            body.add_geom(type=kind, size=np.asarray(size(shape), float), **placed)
        else:
            raise SceneError(
                f"collision geometry '{item.name}' is a {type(shape).__name__}, which the MuJoCo "
                "plant does not translate (boxes, spheres, cylinders, capsules and meshes); set "
                "collision_geometry=False"
            )
    up = floor_normal(scene)
    if up is not None:
        turn = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), up)
        spec.worldbody.add_geom(name="floor", type=geom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                                quat=[turn.w, turn.x, turn.y, turn.z])  # fmt: skip
    held = f"{scene.object.name}/root_joint"
    for grasp in scene.grasps:
        arm = scene.model.names[scene.model.frames[grasp.robot_frame_id].parentJoint]
        spec.add_exclude(bodyname1=str(arm), bodyname2=held)


def _add_grasps(spec: Any, scene: Scene, bodies: dict[int, Any], config: MujocoConfig) -> None:
    """A site on each grasp frame and a connect (point) or weld equality between them."""
    mujoco = import_mujoco()
    for i, grasp in enumerate(scene.grasps):
        names = (f"grasp{i}/arm", f"grasp{i}/object")
        frames = (grasp.robot_frame_id, grasp.object_frame_id)
        for site, frame_id in zip(names, frames, strict=True):
            frame = scene.model.frames[frame_id]
            bodies[frame.parentJoint].add_site(
                name=site,
                pos=frame.placement.translation,
                quat=quaternion_wxyz(frame.placement.rotation),
            )
        kind = mujoco.mjtEq.mjEQ_WELD if grasp.type == "weld" else mujoco.mjtEq.mjEQ_CONNECT
        spec.add_equality(
            name=f"grasp{i}",
            type=kind,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=names[0],
            name2=names[1],
            solref=list(config.solref),
            solimp=list(config.solimp),
        )


def unstable_between(t_from: float, t_to: float) -> PlantDiverged:
    """The error of a MuJoCo run whose state MuJoCo found unstable (and reset) in [t_from, t_to]."""
    return PlantDiverged(
        f"MuJoCo found a NaN, inf or huge position, velocity or acceleration between t = "
        f"{t_from:.4f} s and {t_to:.4f} s and reset its state (the simulation is unstable: "
        "check the gains with coop-pin check, or shorten the plant step)"
    )


def _products(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The product a b' of 3 x 3 matrices, each entry summed in index order.

    The compiled loop sums them so, where BLAS would not: the two loops' logs stay equal.
    """
    return (a[:, None, :] * b[None, :, :]).sum(axis=2)


def _skew(v: np.ndarray) -> np.ndarray:
    """The matrix of the cross product v x ."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class MujocoPlant:
    """The scene simulated by MuJoCo, with the members of `coop_pin.interfaces.Plant`.

    Args:
        scene: The built scene.
        config: Simulation settings (default: RK4 at 1 ms, stiff grasps, ideal sensors).

    Attributes:
        t: Current time [s].
        mj_model: The compiled MuJoCo model.
        mj_data: Its data (the readings, `ground_truth` and `energy` run `mj_forward` first
            when the state or the torques changed since the last one).
        inertia_changes: Body name -> the mass and principal moments changed for MuJoCo.
        last_true_wrenches: True wrenches of the last `measure` (m x 6, world axes).

    Raises:
        MujocoNotInstalled: The mujoco package is missing.
        SceneError: A joint type the MuJoCo plant does not support (the error names it).
    """

    def __init__(self, scene: Scene, config: MujocoConfig | None = None) -> None:
        self._mujoco = mujoco = import_mujoco()
        self._unstable = tuple(
            int(getattr(mujoco.mjtWarning, f"mjWARN_BAD{q}")) for q in ("QPOS", "QVEL", "QACC")
        )
        self.scene = scene
        self.config = config or MujocoConfig()
        self.spec, self.inertia_changes = build_spec(scene, self.config)
        self.mj_model = self.spec.compile()
        self.mj_data = mujoco.MjData(self.mj_model)
        self.sensors = Sensors(self.config.sensors)
        self.t = 0.0
        self._index_state()
        self._index_grasps()
        self.last_true_wrenches = np.zeros((len(scene.grasps), 6))
        self._fresh = False  # whether mj_data holds mj_forward of the current state and torques
        self._wrenches = np.zeros((len(scene.grasps), 6))
        self.reset(pin.neutral(scene.model), np.zeros(scene.model.nv))  # (MuJoCo's data filled)
        self._is_reset = False  # measure, ground_truth and advance need the user's reset first

    # -- indexing --------------------------------------------------------------------------------

    def _index_state(self) -> None:
        """Addresses in qpos/qvel of every Pinocchio coordinate (the object root apart)."""
        scene, model, mj = self.scene, self.scene.model, self.mj_model
        root = model.getJointId(f"{scene.object.name}/root_joint")
        pin_q, pin_v, mj_q, mj_v = [], [], [], []
        for j in range(1, model.njoints):
            if j == root:
                continue
            joint = mj.joint(str(model.names[j]))
            pin_q.append(model.idx_qs[j])
            pin_v.append(model.idx_vs[j])
            mj_q.append(int(joint.qposadr[0]))
            mj_v.append(int(joint.dofadr[0]))
        self._pin_q, self._pin_v = np.array(pin_q, int), np.array(pin_v, int)
        self._mj_q, self._mj_v = np.array(mj_q, int), np.array(mj_v, int)
        # the root's entries: Pinocchio (4, 3) planar, (7, 6) free; MuJoCo (3, 3), (7, 6)
        nq, nv, qpos_size = (4, 3, 3) if scene.planar else (7, 6, 7)
        self._root_q = slice(model.idx_qs[root], model.idx_qs[root] + nq)
        self._root_v = slice(model.idx_vs[root], model.idx_vs[root] + nv)
        first = mj.joint(f"{scene.object.name}/root_joint" + ("/x" if scene.planar else ""))
        self._root_qpos = slice(int(first.qposadr[0]), int(first.qposadr[0]) + qpos_size)
        self._root_dofs = slice(int(first.dofadr[0]), int(first.dofadr[0]) + nv)
        self._root_body = int(first.bodyid[0])
        self._root_placement = model.jointPlacements[root]  # the root joint's frame in the world
        # each robot's qpos / dof addresses, in its joint order (names are already prefixed)
        self._robot_qpos, self._robot_dofs = [], []
        for robot in scene.robots:
            joints = [mj.joint(name) for name in robot.joint_names]
            self._robot_qpos.append(np.array([int(j.qposadr[0]) for j in joints]))
            self._robot_dofs.append(np.array([int(j.dofadr[0]) for j in joints]))
        self._all_robot_dofs = np.concatenate(self._robot_dofs)
        self._all_robot_qpos = np.concatenate(self._robot_qpos)
        self.torque_bounds = torque_bounds(scene, self.config.torque_limits)
        self._lower_bounds = -self.torque_bounds
        self._held = np.zeros(self._all_robot_dofs.size)  # the applied torques, robot order
        stops = np.cumsum([dofs.size for dofs in self._robot_dofs])
        self._applied = np.split(self._held, stops[:-1])  # views of _held

    def _index_grasps(self) -> None:
        """Site ids, and each equality's first row in the efc arrays (equalities come first)."""
        mj = self.mj_model
        self._arm_sites, self._object_sites, self._efc_rows = [], [], []
        row = 0
        for i, grasp in enumerate(self.scene.grasps):
            self._arm_sites.append(mj.site(f"grasp{i}/arm").id)
            self._object_sites.append(mj.site(f"grasp{i}/object").id)
            self._efc_rows.append(row)
            row += 6 if grasp.type == "weld" else 3
        self._equality_rows = row
        self._welds = [g.type == "weld" for g in self.scene.grasps]
        self._torquescale = [float(mj.eq_data[i][10]) for i in range(len(self.scene.grasps))]

    # -- state -----------------------------------------------------------------------------------

    @property
    def dt(self) -> float:
        """The plant step [s]."""
        return self.config.dt

    def reset(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> None:
        """Set the state from Pinocchio's combined q and v (the held torques are kept).

        Use `coop_pin.geometry.consistent_state` for a closed chain.
        """
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        model = self.scene.model
        if q.shape != (model.nq,) or v.shape != (model.nv,):
            raise InvalidValue(
                "plant state",
                f"q and v must have {model.nq} and {model.nv} entries (the combined model's nq, "
                f"nv), got shapes {q.shape} and {v.shape}",
            )
        d = self.mj_data
        d.qpos[self._mj_q] = q[self._pin_q]
        d.qvel[self._mj_v] = v[self._pin_v]
        d.qpos[self._root_qpos], d.qvel[self._root_dofs] = self._root_to_mujoco(
            q[self._root_q], v[self._root_v]
        )
        d.qacc_warmstart[:] = 0.0
        self.t = float(t)
        d.time = self.t
        self._fresh = False
        self._is_reset = True

    def _root_to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Object root: Pinocchio (q, local v) -> MuJoCo (qpos, qvel).

        Planar (x, y, cos, sin), v local -> (x, y, angle), velocity in the root placement's axes;
        free (xyz, quat xyzw), v local -> world pose (xyz, quat wxyz), (world linear velocity of
        the origin, local angular velocity), MuJoCo's free-joint convention.
        """
        if self.scene.planar:
            c, s = q[2], q[3]
            qpos = np.array([q[0], q[1], math.atan2(s, c)])
            scale = 1.0 / math.hypot(c, s)
            c, s = c * scale, s * scale
            return qpos, np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
        placement = self._root_placement * pin.XYZQUATToSE3(q)
        local = pin.Quaternion(q[6], q[3], q[4], q[5])
        rotation = pin.Quaternion(self._root_placement.rotation) * local
        wxyz = [rotation.w, rotation.x, rotation.y, rotation.z]
        return (
            np.concatenate([placement.translation, wxyz]),
            np.concatenate([placement.rotation @ v[:3], v[3:]]),
        )

    def _root_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, ...]:
        """Object root: MuJoCo (qpos, qvel) -> Pinocchio (q, local v); see `_root_to_mujoco`."""
        if self.scene.planar:
            c, s = math.cos(qpos[2]), math.sin(qpos[2])
            v = np.array([c * qvel[0] + s * qvel[1], -s * qvel[0] + c * qvel[1], qvel[2]])
            return np.array([qpos[0], qpos[1], c, s]), v
        world = pin.Quaternion(qpos[3], qpos[4], qpos[5], qpos[6])
        local = pin.Quaternion(self._root_placement.rotation).conjugate() * world
        position = self._root_placement.actInv(qpos[:3].copy())
        rotation = world.matrix()
        q = np.concatenate([position, local.coeffs()])
        return q, np.concatenate([rotation.T @ qvel[:3], qvel[3:6]])

    @property
    def q(self) -> np.ndarray:
        """The state's combined configuration, Pinocchio's coordinates (a new array)."""
        d, q = self.mj_data, np.empty(self.scene.model.nq)
        q[self._pin_q] = d.qpos[self._mj_q]
        q[self._root_q], _ = self._root_from_mujoco(
            d.qpos[self._root_qpos], d.qvel[self._root_dofs]
        )
        return q

    @property
    def v(self) -> np.ndarray:
        """The state's combined velocity, Pinocchio's coordinates (a new array)."""
        d, v = self.mj_data, np.empty(self.scene.model.nv)
        v[self._pin_v] = d.qvel[self._mj_v]
        _, v[self._root_v] = self._root_from_mujoco(
            d.qpos[self._root_qpos], d.qvel[self._root_dofs]
        )
        return v

    def robot_position(self, i: int) -> np.ndarray:
        """True joint positions of robot i [rad or m]."""
        return self.mj_data.qpos[self._robot_qpos[i]]

    def robot_velocity(self, i: int) -> np.ndarray:
        """True joint velocities of robot i (ground truth, for logs only) [rad/s or m/s]."""
        return self.mj_data.qvel[self._robot_dofs[i]]

    # -- torques and steps -----------------------------------------------------------------------

    def set_torques(self, torques: Sequence[np.ndarray]) -> None:
        """Hold each robot's joint torques [N m] (MuJoCo's qfrc_applied) until the next call.

        Each is first clipped to [-limit, limit] (`torque_bounds`, inf where unlimited).
        """
        if count_of(torques) != len(self._robot_dofs):
            refuse_torques(torques, [dofs.size for dofs in self._robot_dofs])
        held = self._held
        try:
            np.concatenate(torques, out=held)
        except (ValueError, TypeError):
            refuse_torques(torques, [dofs.size for dofs in self._robot_dofs])
        np.minimum(held, self.torque_bounds, out=held)  # (the compiled loop's order)
        np.maximum(held, self._lower_bounds, out=held)
        self.mj_data.qfrc_applied[self._all_robot_dofs] = held
        self._fresh = False

    def applied_torques(self) -> list[np.ndarray]:
        """The torques held now, per robot (after saturation) [N m]: views, valid until changed."""
        return self._applied

    def advance(self, steps: int = 1) -> None:
        """Take `steps` MuJoCo steps (`mj_step`) of `config.dt` with the held torques."""
        if not self._is_reset:
            raise PlantNotReset("MujocoPlant.advance")
        step, model, data, dt = self._mujoco.mj_step, self.mj_model, self.mj_data, self.config.dt
        check_steps(steps, dt)
        warnings, unstable = data.warning, self._unstable
        before = [warnings[w].number for w in unstable]
        t = self.t
        for _ in range(steps):
            step(model, data)
            t += dt
        self.t = t
        self._fresh = False
        if [warnings[w].number for w in unstable] != before:  # MuJoCo reset its data:
            self._held[:] = data.qfrc_applied[self._all_robot_dofs]  # what it holds now (none)
            raise unstable_between(t - steps * dt, t)

    # -- the compiled loop (`coop_pin.compiled_loop`) runs on this plant's mj_model and mj_data --

    def loop_layout(self, substeps: int) -> dict[str, Any]:
        """What the compiled loop reads of this plant (`coop_pin.compiled_loop`).

        Its MuJoCo structures' addresses, the indices of its robots, sites and equality rows,
        its torque bounds and its sensors' settings.
        """
        if not self._is_reset:
            raise PlantNotReset("MujocoPlant.measure")
        sensors = self.sensors
        return {
            "model": self.mj_model, "data": self.mj_data, "t": self.t,
            "fresh": self._fresh, "dt": self.config.dt, "substeps": substeps,
            "robot_sizes": [dofs.size for dofs in self._robot_dofs],
            "robot_qpos": [int(j) for j in self._all_robot_qpos],
            "robot_dofs": [int(j) for j in self._all_robot_dofs],
            "torque_bounds": np.ascontiguousarray(self.torque_bounds, dtype=float),
            "resolution": sensors.resolution,
            "encoder_noise": float(sensors.config.encoder_noise),
            "force_noise": float(sensors.config.force_noise),
            "root_body": self._root_body, "arm_sites": [int(s) for s in self._arm_sites],
            "object_sites": [int(s) for s in self._object_sites],
            "efc_rows": self._efc_rows, "welds": [int(w) for w in self._welds],
            "torquescales": np.array(self._torquescale, dtype=float),
            "equality_rows": self._equality_rows,
        }  # fmt: skip

    def take_over(self, t: float, wrenches: np.ndarray) -> None:
        """The state the compiled loop left in mj_data, at time t [s].

        `wrenches`: its last sample's true wrenches (m x 6). The torques held are those it left
        in qfrc_applied.
        """
        self.t = float(t)
        self._held[:] = self.mj_data.qfrc_applied[self._all_robot_dofs]
        self.last_true_wrenches = wrenches
        self._fresh = False

    def _forward(self) -> None:
        """`mj_forward` at the current state and torques, once (efc_force of a step is stale)."""
        if self._fresh:
            return
        if not self._is_reset:  # (measure, ground_truth and the wrenches all come here)
            raise PlantNotReset("MujocoPlant.measure")
        self._mujoco.mj_forward(self.mj_model, self.mj_data)
        if self.mj_data.ne != self._equality_rows:
            raise RuntimeError(
                f"MuJoCo has {self.mj_data.ne} equality rows, the grasps need {self._equality_rows}"
            )
        self._wrenches = self._read_wrenches()
        self._fresh = True

    # -- readings --------------------------------------------------------------------------------

    def _read_wrenches(self) -> np.ndarray:
        """Each grasp's equality force as the wrench on the arm at its grasp point, world axes.

        The translational rows of `efc_force` are that force already (site1 is on the arm). A
        weld's rotational rows act through J_rot = A (Jr_arm - Jr_object), with
        A = 0.5 s (w I - [u]x) R_object' where (w, u) = conj(q_object) q_arm (MuJoCo's weld
        Jacobian) and s the torque scale: the moment on the arm is A' lambda_rot.
        """
        d, wrenches = self.mj_data, np.zeros((len(self.scene.grasps), 6))
        force = d.efc_force
        for k, row in enumerate(self._efc_rows):
            wrenches[k, :3] = force[row : row + 3]
            if self._welds[k]:  # A' lambda_rot, summed in index order as the compiled loop does
                wrenches[k, 3:] = (self._weld_map(k) * force[row + 3 : row + 6, None]).sum(axis=0)
        return wrenches

    def _weld_map(self, k: int) -> np.ndarray:
        """A of grasp k (see `_read_wrenches`): world angular velocity -> rotational rows."""
        mujoco, d, m = self._mujoco, self.mj_data, self.mj_model
        arm, obj = self._arm_sites[k], self._object_sites[k]
        q_arm, q_object, q_relative = np.empty(4), np.empty(4), np.empty(4)
        mujoco.mju_mulQuat(q_arm, d.xquat[m.site_bodyid[arm]], m.site_quat[arm])
        mujoco.mju_mulQuat(q_object, d.xquat[m.site_bodyid[obj]], m.site_quat[obj])
        mujoco.mju_negQuat(q_object, q_object)
        mujoco.mju_mulQuat(q_relative, q_object, q_arm)
        w, u = q_relative[0], q_relative[1:]
        rotation_object = d.site_xmat[obj].reshape(3, 3)
        scaled = 0.5 * self._torquescale[k] * (w * np.eye(3) - _skew(u))
        return _products(scaled, rotation_object)

    def wrenches_in_world(self) -> np.ndarray:
        """True wrench on each robot by the object at its grasp point, world axes (m x 6)."""
        self._forward()
        return self._wrenches.copy()

    def measure(self) -> tuple[RobotMeasurement, ...]:
        """Each robot's readings now, with the held torques: encoders and the wrist wrench.

        Runs `mj_forward` at the current state first: `efc_force` left by `mj_step` belongs to
        the state before the step. The true wrenches are kept in `last_true_wrenches`.
        """
        self._forward()
        self.last_true_wrenches = wrenches = self._wrenches.copy()
        encoders, force, qpos, t = (
            self.sensors.encoders,
            self.sensors.force,
            self.mj_data.qpos,
            self.t,
        )
        return tuple([
            RobotMeasurement(t, encoders(qpos[joints]), force(wrench))
            for joints, wrench in zip(self._robot_qpos, wrenches, strict=True)
        ])  # fmt: skip

    def object_pose(self) -> np.ndarray:
        """Object root pose in the world: position xyz [m] and quaternion xyzw."""
        self._forward()
        d, body = self.mj_data, self._root_body
        w, x, y, z = d.xquat[body]
        return np.concatenate([d.xpos[body], [x, y, z, w]])

    def object_velocity(self) -> np.ndarray:
        """Object root velocity, world axes: linear (of the root origin) [m/s], angular [rad/s]."""
        self._forward()
        rotational_linear = np.empty(6)
        self._mujoco.mj_objectVelocity(
            self.mj_model, self.mj_data, self._mujoco.mjtObj.mjOBJ_BODY, self._root_body,
            rotational_linear, 0,
        )  # fmt: skip
        return np.concatenate([rotational_linear[3:], rotational_linear[:3]])

    def _site_placement(self, site: int) -> pin.SE3:
        """Placement of a MuJoCo site in the world (a copy; after `mj_forward`)."""
        d = self.mj_data
        return pin.SE3(d.site_xmat[site].reshape(3, 3).copy(), d.site_xpos[site].copy())

    def _site_twist_local(self, site: int) -> pin.Motion:
        """A site's twist in its own axes (linear of the site point, angular)."""
        rotational_linear = np.empty(6)
        self._mujoco.mj_objectVelocity(
            self.mj_model, self.mj_data, self._mujoco.mjtObj.mjOBJ_SITE, site, rotational_linear, 1
        )
        return pin.Motion(rotational_linear[3:], rotational_linear[:3])

    def constraint_residuals(self) -> tuple[np.ndarray, np.ndarray]:
        """Per grasp: position residual [m, rad] and velocity residual [m/s, rad/s] (norms).

        Point grasp: distance of the two sites and of their velocities. Weld: norm of log6 of
        the arm-to-object site placement, and of the relative twist at the arm's site (the
        object site's twist transported there), as the Pinocchio plant defines them.
        """
        self._forward()
        grasps = range(len(self.scene.grasps))
        positions, velocities = np.empty(len(grasps)), np.empty(len(grasps))
        d = self.mj_data
        for k in grasps:
            arm, obj = self._arm_sites[k], self._object_sites[k]
            arm_twist, object_twist = self._site_twist_local(arm), self._site_twist_local(obj)
            if self._welds[k]:
                relative = self._site_placement(arm).actInv(self._site_placement(obj))
                position = pin.log6(relative).vector
                velocity = (arm_twist - relative.act(object_twist)).vector
            else:
                position = d.site_xpos[arm] - d.site_xpos[obj]
                arm_rotation = d.site_xmat[arm].reshape(3, 3)
                object_rotation = d.site_xmat[obj].reshape(3, 3)
                velocity = (arm_rotation * arm_twist.linear).sum(axis=1) - (
                    object_rotation * object_twist.linear
                ).sum(axis=1)  # R v, summed in index order as the compiled loop does
            positions[k] = math.sqrt((position * position).sum())
            velocities[k] = math.sqrt((velocity * velocity).sum())
        return positions, velocities

    def ground_truth(self) -> GroundTruth:
        """The true state now (after `mj_forward` at it), for logs and analysis."""
        self._forward()
        d = self.mj_data
        residual_position, residual_velocity = self.constraint_residuals()
        return GroundTruth(
            joint_positions=d.qpos[self._all_robot_qpos],
            joint_velocities=d.qvel[self._all_robot_dofs],
            wrenches=self._wrenches.copy(),
            object_pose=self.object_pose(),
            object_velocity=self.object_velocity(),
            residual_position=residual_position,
            residual_velocity=residual_velocity,
        )

    def energy(self) -> float:
        """Total mechanical energy: kinetic + gravitational potential [J]."""
        self._forward()
        self._mujoco.mj_energyPos(self.mj_model, self.mj_data)
        self._mujoco.mj_energyVel(self.mj_model, self.mj_data)
        return float(self.mj_data.energy.sum())
