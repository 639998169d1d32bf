"""The physical world the controllers act on: the closed chain, integrated, with sensors.

Torques are held between `set_torques` calls (zero-order hold); `advance` takes plant steps;
`measure` reads each robot's sensors at the current instant (with the torque currently applied).
Ground truth (v, object state, residuals, energy) is exposed for logging and analysis only; a
controller receives `RobotMeasurement`s and nothing else. `Plant` implements the protocol of
`coop_pin.interfaces.Plant`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, NoReturn

import numpy as np
import pinocchio as pin

from .. import validation
from ..errors import InvalidValue, PlantNotReset, SceneError
from ..interfaces import GroundTruth, RobotMeasurement
from ..kernels import loop_module
from ..scene import Scene, SceneSpec, friction_vector
from ..scene.spec import COOP_PIN_INTEGRATORS, MAX_DURATION, setting_named
from ..validation import reported_as
from .constraints import Baumgarte, grasp_residuals
from .dynamics import ClosedChainDynamics
from .integrators import make_integrator
from .prescribed import PrescribedPathDynamics
from .sensors import SensorConfig, Sensors


@dataclass(frozen=True)
class PlantConfig:
    """How the plant is simulated; a field left None takes the scene's (`for_scene`).

    Attributes:
        integrator: "rk4" (accurate) or "euler" (semi-implicit, fast); None: `[plant]`'s.
        dt: Plant time step [s]; None: `[plant]`'s (1 ms by default).
        baumgarte: Constraint stabilisation.
        sensors: Sensor realism; None: the scene's `[sensors]` (ideal by default).
        proximal_mu: Regularisation of the constraint solve.
        proximal_iterations: Iterations of the constraint solve.
        torque_limits: Saturate each joint's torque at the URDF's effort limit, as an actuator
            does (a joint without one, or with effort 0, is unlimited); False applies the
            commanded torques whatever they are (the ideal law). None: `[plant]`'s (True).
    """

    integrator: str | None = None
    dt: float | None = None
    baumgarte: Baumgarte = field(default_factory=Baumgarte)
    sensors: SensorConfig | None = None
    proximal_mu: float = 1e-8
    proximal_iterations: int = 10
    torque_limits: bool | None = None

    def __post_init__(self) -> None:
        with reported_as(SceneError, "PlantConfig."):
            for name in ("integrator", "dt", "torque_limits"):
                if getattr(self, name) is not None:
                    setting_named(f"plant.{name}").convert(getattr(self, name), name)
            validation.bounded(self.proximal_mu, "proximal_mu", at_least=0.0)
            validation.integer(self.proximal_iterations, "proximal_iterations", at_least=1)
            validation.bounded(self.baumgarte.omega, "baumgarte.omega", at_least=0.0, unit="rad/s")
            validation.bounded(self.baumgarte.zeta, "baumgarte.zeta", at_least=0.0)

    def for_scene(self, spec: SceneSpec) -> PlantConfig:
        """These settings with the scene's `[plant]` and `[sensors]` where they are None."""
        plant = spec.plant
        return replace(
            self,
            dt=plant.dt if self.dt is None else self.dt,
            integrator=plant.integrator if self.integrator is None else self.integrator,
            torque_limits=plant.torque_limits if self.torque_limits is None else self.torque_limits,
            sensors=spec.sensors if self.sensors is None else self.sensors,
        )

    @property
    def limited(self) -> bool:
        """`torque_limits` as resolved; raises `SceneError` while it is None (`for_scene`)."""
        if self.torque_limits is None:
            raise SceneError("PlantConfig.torque_limits is None: for_scene fills it")
        return self.torque_limits

    @property
    def sensor_settings(self) -> SensorConfig:
        """`sensors` as resolved; raises `SceneError` while it is None (`for_scene`)."""
        if self.sensors is None:
            raise SceneError("PlantConfig.sensors is None: for_scene fills it")
        return self.sensors

    @property
    def step(self) -> float:
        """The plant step [s]; raises `SceneError` while it is None (not resolved)."""
        if self.dt is None:
            raise SceneError("PlantConfig.dt is None: the scene's step fills it (for_scene)")
        return self.dt


def torque_bounds(scene: Scene, limited: bool = True) -> np.ndarray:
    """Every robot's joint torque bounds, concatenated in robot order [N m or N].

    The URDF's effort limits (`RobotModel.effort_limits`: inf where a joint has none), or inf
    everywhere when `limited` is False.
    """
    bounds = np.concatenate([robot.effort_limits for robot in scene.robots])
    return bounds if limited else np.full_like(bounds, np.inf)


def count_of(torques: object) -> int:
    """len(torques), or -1 for what has none (None, a number)."""
    try:
        return len(torques)  # type: ignore[arg-type]
    except TypeError:
        return -1


def refuse_torques(torques: object, sizes: Sequence[int]) -> NoReturn:
    """Raise the `InvalidValue` that says which torques a plant's `set_torques` needs."""
    try:
        got: object = [f"{np.shape(t)} {np.asarray(t).dtype}" for t in torques]  # type: ignore[attr-defined]
    except TypeError:
        got = type(torques).__name__
    raise InvalidValue(
        "torques",
        f"set_torques needs one float vector per robot, in robot order, of {list(sizes)} "
        f"entries (each robot's joints) [N m]; got {got}",
    )


def check_steps(steps: object, dt: float) -> None:
    """A plant's `advance` takes a whole number of steps of `dt` [s], from 1 to `max_steps(dt)`.

    Checked once per call (not per step): 10**30 steps would loop for ever.
    """
    if not isinstance(steps, int | np.integer) or isinstance(steps, bool) or steps < 1:
        raise InvalidValue("steps", f"advance takes a whole number >= 1 of steps, got {steps!r}")
    if steps > max_steps(dt):
        raise InvalidValue(
            "steps",
            f"advance takes at most {max_steps(dt)} steps of {dt:g} s at once (the longest run, "
            f"{MAX_DURATION:g} s), got {steps}; advance in shorter calls",
        )


def _own(x: np.ndarray) -> np.ndarray:
    """`x` as a writable C-contiguous float64 array (a copy only when it is not one)."""
    if x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, dtype=np.float64)


def max_steps(dt: float) -> int:
    """The most steps of `dt` one `advance` takes: those of the longest run (`MAX_DURATION`)."""
    return max(1, int(round(MAX_DURATION / dt)))


class Plant:
    """Robots and object in a closed chain, integrated with held torques.

    Args:
        scene: The built scene.
        config: Simulation settings.
        dynamics: The world's dynamics (default: the closed chain, Mode A); Mode B passes
            `PrescribedPathDynamics`.
    """

    def __init__(
        self,
        scene: Scene,
        config: PlantConfig | None = None,
        dynamics: ClosedChainDynamics | PrescribedPathDynamics | None = None,
    ) -> None:
        self.scene = scene
        self.config = (config or PlantConfig()).for_scene(scene.spec)
        self.model = scene.model
        self.dynamics = dynamics or ClosedChainDynamics(
            scene,
            friction_vector(scene),
            self.config.baumgarte,
            self.config.proximal_mu,
            self.config.proximal_iterations,
        )
        self.sensors = Sensors(self.config.sensors)
        if self.config.integrator not in COOP_PIN_INTEGRATORS:
            raise SceneError(
                f"plant.integrator {self.config.integrator!r} is MuJoCo's: run on its plant "
                "(--plant mujoco, simulator = 'mujoco'), or give coop-pin's plant "
                f"{' or '.join(COOP_PIN_INTEGRATORS)}"
            )
        self._step = make_integrator(str(self.config.integrator))
        self._kinematics = self.model.createData()
        self.tau = np.zeros(self.model.nv)
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.model.nv)
        self.t = 0.0
        # robot i's entries of q and of v (the object's come after every robot's)
        self.robot_slices = [
            slice(start, start + robot.nq)
            for start, robot in zip(scene.robot_v_index, scene.robots, strict=True)
        ]
        stops = [0] + [part.stop for part in self.robot_slices[:-1]]
        if [part.start for part in self.robot_slices] != stops:
            raise SceneError("the robots' joints must come first in the combined model, in order")
        self._robot_torques = self.tau[: self.robot_slices[-1].stop]  # a view of tau
        self._torque_sizes = [robot.nq for robot in scene.robots]
        self.torque_bounds = torque_bounds(scene, self.config.limited)
        self._lower_bounds = -self.torque_bounds
        self._saturates = bool(np.isfinite(self.torque_bounds).any())
        self._applied = [self._robot_torques[joints] for joints in self.robot_slices]  # views
        self._accelerate = (
            self.dynamics.accelerator(self.tau)
            if isinstance(self.dynamics, ClosedChainDynamics)
            else lambda t, q, v: self.dynamics.acceleration(q, v, self.tau, t)
        )
        self._state_version = 0  # bumped whenever q, v or t change: caches below key on it
        self._is_reset = False
        self._kinematics_version = -1
        # the state of the dynamics' last solve outside `advance` (the plant alone drives its
        # dynamics: a solve at another state through `self.dynamics` would go unnoticed)
        self._dynamics_version = -1
        self.last_true_wrenches = np.zeros((len(scene.grasps), 6))
        self._stepper: Any = None  # the compiled loop's plant, for `advance` (made on first use)
        self.object_joint = self.model.getJointId(f"{scene.object.name}/root_joint")
        # the object's placement as a view of the kinematics' data, which each forward
        # kinematics overwrites in place (read by `object_pose`)
        self._object_placement = self._kinematics.oMi[self.object_joint]

    def reset(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> None:
        """Set the state (use `coop_pin.geometry.consistent_state` for a closed chain).

        Raises:
            InvalidValue: q or v has the wrong size (nq, nv of the combined model).
        """
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        if q.shape != (self.model.nq,) or v.shape != (self.model.nv,):
            raise InvalidValue(
                "plant state",
                f"q and v must have {self.model.nq} and {self.model.nv} entries (the combined "
                f"model's nq, nv), got shapes {q.shape} and {v.shape}",
            )
        self.set_state(q, v, float(t))

    def set_state(self, q: np.ndarray, v: np.ndarray, t: float) -> None:
        """Take (q, v, t) as they are, unchecked and uncopied (a loop's own float64 arrays)."""
        self.q, self.v, self.t = q, v, t
        self._state_version += 1
        self._is_reset = True

    def set_torques(self, torques: Sequence[np.ndarray]) -> None:
        """Hold each robot's joint torques [N m] until the next call, saturated at the limits.

        Each entry is clipped to [-limit, limit] (`torque_bounds`; with
        `PlantConfig.torque_limits` off, or for a joint without a limit, it passes unchanged).
        `applied_torques` gives what is held.

        Raises:
            InvalidValue: Not one vector per robot, or vectors that do not fill the robots'
                joints (sizes that add up to them are taken in robot order, unchecked).
        """
        if count_of(torques) != len(self.robot_slices):
            refuse_torques(torques, self._torque_sizes)
        # the robots' velocities come first, in order: one copy fills them all
        try:
            np.concatenate(torques, out=self._robot_torques)
        except (ValueError, TypeError):
            refuse_torques(torques, self._torque_sizes)
        if self._saturates:  # clip, as two ufuncs in place (np.clip's wrapper costs twice)
            held = self._robot_torques
            np.minimum(held, self.torque_bounds, out=held)
            np.maximum(held, self._lower_bounds, out=held)

    def applied_torques(self) -> list[np.ndarray]:
        """The torques held now, per robot (after saturation) [N m]: views, valid until changed."""
        return self._applied

    def advance(self, steps: int = 1) -> None:
        """Take `steps` plant steps of `config.dt` with the held torques (steps: an int >= 1).

        The closed chain's steps run in the compiled loop's module when it is built (the same
        operations as the integrator's Python form, equal bit for bit: `tests/test_plant.py`).
        """
        if not self._is_reset:
            raise PlantNotReset("Plant.advance")
        step, model, accelerate, dt = self._step, self.model, self._accelerate, self.config.step
        check_steps(steps, dt)
        stepper = self._compiled_stepper()
        if stepper is not None:
            q, v = np.empty(model.nq), np.empty(model.nv)
            stepper.set_state(_own(self.q), _own(self.v), self.t, self.tau)
            stepper.advance_steps(steps)
            stepper.get_state(q, v, self._stepper_tau, self._stepper_wrenches)
            self.q, self.v, self.t = q, v, stepper.time()
            self._state_version += 1
            return
        q, v, t = self.q, self.v, self.t
        for _ in range(steps):
            q, v = step(model, t, q, v, dt, accelerate)
            t += dt
        self.q, self.v, self.t = q, v, t
        self._state_version += 1

    def _compiled_stepper(self) -> Any:
        """The compiled loop's plant for `advance` (made once), or None: not built, or not ours.

        Only for the closed chain (`ClosedChainDynamics`) with coop-pin's integrators.
        """
        loaded = loop_module()
        if loaded is None or not isinstance(self.dynamics, ClosedChainDynamics):
            return None
        if self._stepper is None:
            d = self.dynamics
            self._stepper = loaded.Loop(
                self.model, d.constraint_models, d.settings, d.friction, self.torque_bounds,
                str(self.config.integrator), self.config.step, 1, self.object_joint,
                self._torque_sizes, 0.0, 0.0, 0.0,
            )  # fmt: skip
            self._stepper_tau = np.empty(self.model.nv)
            self._stepper_wrenches = np.empty(6 * len(self.scene.grasps))
        return self._stepper

    def acceleration(self) -> np.ndarray:
        """Accelerations at the current state with the held torques (fills the true wrenches)."""
        if not self._is_reset:
            raise PlantNotReset("Plant.acceleration")
        a = self.dynamics.acceleration(self.q, self.v, self.tau, self.t)
        self._dynamics_version = self._state_version
        return a

    def wrenches_in_world(self) -> np.ndarray:
        """True wrench on each robot by the object at its grasp point, world axes (m x 6)."""
        self.acceleration()
        return self.dynamics.read_wrenches().copy()

    def measure(self) -> tuple[RobotMeasurement, ...]:
        """Each robot's sensor readings now: encoders, wrist wrench (world axes).

        The true wrenches of the same instant are kept in `last_true_wrenches` (for logs).
        """
        if not self._is_reset:
            raise PlantNotReset("Plant.measure")
        wrenches = self.wrenches_in_world()
        self.last_true_wrenches = wrenches
        sensors, q, t = self.sensors, self.q, self.t
        encoders, force = sensors.encoders, sensors.force
        return tuple([
            RobotMeasurement(t, encoders(q[joints]), force(wrench))
            for joints, wrench in zip(self.robot_slices, wrenches, strict=True)
        ])  # fmt: skip

    @property
    def dt(self) -> float:
        """The plant step [s]."""
        return self.config.step

    def ground_truth(self) -> GroundTruth:
        """The true state now, for logs (`coop_pin.interfaces.GroundTruth`); after `measure`.

        The joint arrays are views of the state (the state is replaced, never changed in place,
        so they stay those of this instant).
        """
        if not self._is_reset:
            raise PlantNotReset("Plant.ground_truth")
        robots = self._robot_torques.size
        residual_position, residual_velocity = self.constraint_residuals()
        return GroundTruth(
            self.q[:robots], self.v[:robots], self.last_true_wrenches, self.object_pose(),
            self.object_velocity(), residual_position, residual_velocity,
        )  # fmt: skip

    def robot_position(self, i: int) -> np.ndarray:
        """True joint positions of robot i."""
        return self.q[self.robot_slices[i]].copy()

    def robot_velocity(self, i: int) -> np.ndarray:
        """True joint velocities of robot i (ground truth, for logs only)."""
        return self.v[self.robot_slices[i]].copy()

    def _update_kinematics(self) -> None:
        """Forward kinematics (joint placements and velocities) of the current state, once."""
        if self._kinematics_version == self._state_version:
            return
        pin.forwardKinematics(self.model, self._kinematics, self.q, self.v)
        self._kinematics_version = self._state_version

    def object_pose(self) -> np.ndarray:
        """Object root pose in the world: position xyz [m] and quaternion xyzw."""
        self._update_kinematics()
        return pin.SE3ToXYZQUAT(self._object_placement)

    def object_velocity(self) -> np.ndarray:
        """Object root velocity, world axes: linear (of the root origin) [m/s], angular [rad/s]."""
        self._update_kinematics()
        # the root frame's twist in world axes: R v_linear, R omega
        frame = pin.LOCAL_WORLD_ALIGNED
        return pin.getVelocity(self.model, self._kinematics, self.object_joint, frame).vector

    def constraint_residuals(self) -> tuple[np.ndarray, np.ndarray]:
        """Per grasp: position residual [m, rad] and velocity residual [m/s, rad/s] (norms).

        Point grasp: distance of the two grasp points and of their velocities. Weld: norm of
        log6 of the robot-to-object grasp placement, and of the relative twist at the robot's
        grasp frame (see `grasp_residuals`). The closed chain reads them from its constraint
        solve at this state (made by `measure`, or here when there was none).
        """
        if isinstance(self.dynamics, ClosedChainDynamics):
            if self._dynamics_version != self._state_version:
                self.acceleration()
            return self.dynamics.constraint_errors()
        self._update_kinematics()
        pin.updateFramePlacements(self.model, self._kinematics)
        return grasp_residuals(self.model, self._kinematics, self.scene.grasps)

    def energy(self) -> float:
        """Total mechanical energy: kinetic + gravitational potential [J]."""
        kinetic = pin.computeKineticEnergy(self.model, self._kinematics, self.q, self.v)
        return float(kinetic + pin.computePotentialEnergy(self.model, self._kinematics, self.q))
