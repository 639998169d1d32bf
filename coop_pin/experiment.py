"""An experiment: a scene, its desired motion, the plant, one controller per robot, and a run.

`paper_experiment` sets up Section V as equations.md 4.7 reconstructs it: the plant is the URDF
(true, 0.7 x nominal), each controller knows M and starts its C/G parameter estimates from the
nominal values (a 43 % error) with zero friction estimates; the bar starts off the desired pose
by [0.03 m, -0.03 m, 0.05 rad] with the desired velocity; joint 3 is 0.05 rad off; qh(0) = q(0),
ph(0) = 0, DF(0) = 0.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from .control.decentralized import DecentralizedController
from .control.gains import Gains
from .control.regressor import PinocchioRegressor
from .desired.signals import AlignLastLink, DesiredSignals, HoldPosture, Redundancy
from .desired.table import DesiredTable, tabulate
from .desired.trajectory import (
    MinimumJerkPlanar,
    MinimumJerkSE3,
    PlanarMotion,
    RootJointMotion,
    paper_trajectory,
    planar_root_motion,
)
from .exceptions import SceneError
from .plant.initial import consistent_state
from .plant.plant import Plant, PlantConfig, friction_vector
from .plant.prescribed import PrescribedPathDynamics
from .robots import load_robot
from .scene import Scene, build_scene, paper_scene
from .simulate import RunResult, simulate_continuous, simulate_sampled

LOOPS = ("sampled", "continuous")
MODES = ("A", "B")
GENERIC_DAMPING_PER_INERTIA = 10.0  # K = 10 diag(M(q_0)) [1/s] for scenes other than the paper
# Force-integral compliance per task axis for scenes other than the paper: on moment axes the
# smaller rotational inertia needs a larger gamma (two Panda welds: gamma = 0.02 on the moments
# leaves an unstable internal mode, ~6 1/s; 1.0 there is stable in both loops).
GENERIC_GAMMA = 2.0  # adaptation gain of the heaviest joint's parameters (inertia-weighted)
# Observer gain l for scenes other than the paper: (37) asks for a large l. With the paper's
# l = 30 the Panda pair's adaptation drifts (V grows even in the continuous loop from an exact
# start; 1.5e-3 m left after 8 s from the nominal one); l = 100 converges from both
# (`coop-pin sweep panda_pair --grid gains.ell=30,60,120 --grid parameter_scale=1,1.4285714`).
GENERIC_ELL = 100.0
GENERIC_GAMMA_FORCE = 0.02
GENERIC_GAMMA_MOMENT = 1.0
BASELINES = ("none", "no_adaptation", "true_velocity", "finite_difference")
_VELOCITY_SOURCE = {"true_velocity": "true", "finite_difference": "finite_difference"}


def scaled_model(model: pin.Model, factor: float) -> pin.Model:
    """A copy of `model` with every mass and rotational inertia multiplied by `factor`."""
    scaled = model.copy()
    for j in range(1, scaled.njoints):
        inertia = scaled.inertias[j]
        scaled.inertias[j] = pin.Inertia(
            inertia.mass * factor, inertia.lever, inertia.inertia * factor
        )
    return scaled


@dataclass(frozen=True)
class ExperimentConfig:
    """Settings of a run.

    Attributes:
        duration: Simulated time [s].
        mode: "A" (the physical closed chain, default) or "B" (each robot alone on its prescribed
            grasp path, where the paper's proof applies exactly; equations.md 4.5).
        loop: "sampled" (zero-order hold at `control_period`) or "continuous".
        control_period: Controller sample period [s] (also the log period).
        plant: Plant settings (integrator, step, Baumgarte, sensors).
        baseline: "none" (the paper's law), "no_adaptation" (Gamma = 0), "true_velocity" (the
            law fed the true joint velocities instead of the observer's) or "finite_difference"
            (fed backward differences of the encoder readings, the velocity sensor it replaces).
        parameter_scale: theta_hat(0) = parameters of the plant scaled by this (1/0.7: nominal).
        belief_sources: Per robot, a URDF of the same robot as the controller believes it (its
            C/G parameters give theta_hat(0); M stays the plant's, Assumption 3). Overrides
            `parameter_scale`; empty: use the scale.
        friction_estimate: Initial friction estimates [N m s/rad].
        adaptation_gain_scale: Multiplies the default adaptation gain Gamma (the paper's per
            parameter, or the inertia-weighted one of other scenes); `gains["Gamma"]` replaces it.
        gains: Overrides of `Gains.build` keyword arguments (alpha, beta, ..., Gamma).
        object_offset: Initial error [x, y, theta] added to a planar object's desired pose in
            Mode A (free objects start on their desired pose).
        redundant_offset: Initial error added to each robot's redundant joint posture [rad].
        internal_force: Desired internal (tension) force [N].
        literal_forces: The paper's literal lambda_d1 = lambda_d2 = 40 [cos; sin] th_d
            (inconsistent in Mode A; the Fig. 2 reading in Mode B).
        exact_start: Start exactly on the desired motion (observer matched, no offsets); the
            paper experiment then also sets theta_hat(0) = theta (equations.md Section 6, item 7).
        seed: Seed of the sensor noise.
    """

    duration: float = 6.0
    mode: str = "A"
    loop: str = "sampled"
    control_period: float = 1e-3
    plant: PlantConfig = field(default_factory=PlantConfig)
    baseline: str = "none"
    parameter_scale: float = 1.0 / 0.7
    belief_sources: tuple[str, ...] = ()
    friction_estimate: float = 0.0
    adaptation_gain_scale: float = 1.0
    gains: dict = field(default_factory=dict)
    object_offset: tuple[float, ...] = (0.03, -0.03, 0.05)
    redundant_offset: float = 0.05
    internal_force: float = 40.0
    literal_forces: bool = False
    exact_start: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        if self.belief_sources and not all(isinstance(b, str) for b in self.belief_sources):
            raise SceneError("belief_sources must be URDF paths, one per robot")
        if self.mode not in MODES:
            raise SceneError(f"mode '{self.mode}' unknown; use one of {MODES}")
        if self.loop not in LOOPS:
            raise SceneError(f"loop '{self.loop}' unknown; use one of {LOOPS}")
        if self.baseline not in BASELINES:
            raise SceneError(f"baseline '{self.baseline}' unknown; use one of {BASELINES}")
        if not (np.isfinite(self.adaptation_gain_scale) and self.adaptation_gain_scale >= 0):
            raise SceneError(
                f"adaptation_gain_scale must be >= 0 (0: no adaptation), got "
                f"{self.adaptation_gain_scale}"
            )
        if not self.duration > 0 or not self.control_period > 0:
            raise SceneError("duration and control_period must be positive")
        ratio = self.control_period / self.plant.dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise SceneError(
                f"control_period {self.control_period} s must be a multiple of the plant step "
                f"{self.plant.dt} s"
            )


def paper_adaptation_gain(names: Sequence[str]) -> np.ndarray:
    """Gamma of the paper scene, per parameter name (see `PinocchioRegressor.names`).

    8 on the C/G base parameters and 5 on d_1, d_2; 0.5 on what joint 3's torque depends on (the
    first moments mcx_3, mcy_3 of link 3, and d_3): joint 3 carries only I3 = 0.035 kg m^2, so
    those estimates excite a fast mode and drift under sampled-data adaptation with larger gains
    (seen with Gamma = 5 on them).
    """
    gains = []
    for name in names:
        if name in ("mcx_3", "mcy_3", "d_3"):
            gains.append(0.5)
        else:
            gains.append(5.0 if name.startswith("d_") else 8.0)
    return np.array(gains)


@dataclass
class Experiment:
    """Everything a run needs, built and ready; `run()` simulates it."""

    scene: Scene
    config: ExperimentConfig
    plant: Plant
    desired: DesiredSignals
    controllers: list[DecentralizedController]
    theta_true: list[np.ndarray]

    def plan(self) -> DesiredTable:
        """The desired signals at every sample instant of a sampled run (`tabulate`).

        Raises `DesiredPathError` (robot and time) before any simulation when the path leaves a
        workspace; the plan can be passed to `run` of this or any experiment with the same scene,
        motion, start time and control period (a sweep over gains or uncertainty).
        """
        c = self.config
        samples = int(round(c.duration / c.control_period)) + 1
        return tabulate(self.desired, self.plant.t + c.control_period * np.arange(samples))

    def check_path(self, step: float = 0.01) -> None:
        """Walk the desired path every `step` [s] on a fresh copy of the desired signals.

        Raises `DesiredPathError` (robot and time) when it leaves a workspace or passes a
        singularity: the cheap check before a long run (the run itself evaluates every sample).
        """
        probe = self.desired.fresh()
        for t in np.arange(0.0, self.config.duration + 0.5 * step, step):
            probe(self.plant.t + float(t))

    def run(
        self, progress: Callable[[float], None] | None = None, plan: DesiredTable | None = None
    ) -> RunResult:
        """Simulate for `config.duration` in the configured mode (`plan`: sampled loop only)."""
        c = self.config
        if c.loop == "continuous":
            return simulate_continuous(
                self.plant, self.controllers, self.desired, self.theta_true, c.duration,
                c.control_period, progress,
            )  # fmt: skip
        return simulate_sampled(
            self.plant, self.controllers, self.desired, self.theta_true, c.duration,
            c.control_period, _VELOCITY_SOURCE.get(c.baseline, "observer"), progress, plan,
        )  # fmt: skip


def _initial_state(
    scene: Scene, desired: DesiredSignals, config: ExperimentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Consistent (q, v) off the desired motion by the configured offsets (equations.md 4.7)."""
    d0 = desired(0.0)
    motion = desired.trajectory(0.0)
    if isinstance(motion, PlanarMotion) and not config.exact_start and config.mode == "A":
        offset = np.asarray(config.object_offset, dtype=float)
        root = planar_root_motion(motion._replace(pose=motion.pose + offset))
    else:
        root = desired.object_motion(0.0)
    postures, velocities = [], []
    for d in d0:
        posture = d.q.copy()
        if not config.exact_start:
            posture[-1] += config.redundant_offset
        postures.append(posture)
        velocities.append(d.dq if config.exact_start else np.zeros_like(d.dq))
    return consistent_state(scene, root.q, root.v, postures, velocities)


def acceleration_weighted_gamma(
    regressor: PinocchioRegressor, q0: np.ndarray, mass_matrix: np.ndarray, gamma: float
) -> np.ndarray:
    """Gamma per parameter: `gamma`, reduced where a parameter moves the robot much more than most.

    a_j = |M^-1 Y_j(q0, u)| (u a unit velocity) is how hard parameter j's estimate error pushes the
    joint accelerations; Gamma_j = gamma min(1, median(a) / a_j). The estimates that act on light
    joints (the paper robot's link 3, M_33 = 0.035 kg m^2; a Panda's wrist, M_77 = 0.007) excite
    fast modes and drift with the gain the heavy links take.
    """
    n = mass_matrix.shape[0]
    Y = regressor(q0, np.ones(n) / np.sqrt(n)).copy()
    effect = np.linalg.norm(np.linalg.solve(mass_matrix, Y), axis=0)
    reference = float(np.median(effect[effect > 0])) if np.any(effect > 0) else 1.0
    return np.diag(gamma * np.minimum(1.0, reference / np.maximum(effect, 1e-12)))


def _belief_model(scene: Scene, i: int, source: str) -> pin.Model:
    """Robot i loaded from `source` at its scene placement (the controller's belief)."""
    spec, robot = scene.spec.robots[i], scene.robots[i]
    belief = load_robot(
        source,
        name=robot.name,
        grasp_frame=spec.grasp_frame,
        base_placement=robot.base_placement,
        locked_joints=spec.locked_joints,
        package_dirs=spec.package_dirs or None,
        gravity=scene.spec.gravity,
    )
    if belief.model.nq != robot.nq or belief.joint_names != robot.joint_names:
        raise SceneError(
            f"robot '{robot.name}': the belief URDF {source} has joints {belief.joint_names}, "
            f"the plant's are {robot.joint_names}; it must describe the same robot"
        )
    return belief.model


def build_experiment(
    scene: Scene,
    trajectory: Callable[[float], PlanarMotion | RootJointMotion],
    config: ExperimentConfig,
    redundancy: Redundancy | None = None,
    gamma_default: Callable[[Sequence[str]], np.ndarray] | float = 1.0,
    damping_per_inertia: float | None = None,
) -> Experiment:
    """Plant, desired signals and controllers for `scene` following `trajectory`.

    `damping_per_inertia` = kappa sets the default K = kappa diag(M(q_0)) per robot. The r
    dynamics (27) carry -l M r + K r, so K must stay below l M on every joint: a fixed K = 20 I
    destabilises a light wrist (M_jj ~ 0.01 kg m^2: K / M = 2000 1/s against l = 30 1/s).
    """
    desired = DesiredSignals(
        scene,
        trajectory,
        config.internal_force,
        redundancy,
        config.literal_forces,
    )
    dynamics = None
    if config.mode == "B":
        dynamics = PrescribedPathDynamics(
            scene, friction_vector(scene), desired.grasp_path, desired.object_motion,
            config.plant.baumgarte,
        )  # fmt: skip
    plant = Plant(scene, config.plant, dynamics)
    q0, v0 = _initial_state(scene, desired, config)
    plant.reset(q0, v0)
    friction = friction_vector(scene)
    controllers, theta_true = [], []
    for i, robot in enumerate(scene.robots):
        regressor = PinocchioRegressor(robot.model)
        true_friction = friction[scene.robot_v_index[i] : scene.robot_v_index[i] + robot.nq]
        theta_true.append(regressor.parameters(robot.model, true_friction))
        belief = (
            _belief_model(scene, i, config.belief_sources[i])
            if config.belief_sources
            else scaled_model(robot.model, config.parameter_scale)
        )
        theta_hat_0 = regressor.parameters(belief, config.friction_estimate)
        default = gamma_default(regressor.names) if callable(gamma_default) else gamma_default
        default = config.adaptation_gain_scale * np.asarray(default)
        options: dict[str, Any] = {"Gamma": default}
        if damping_per_inertia is not None:
            start = scene.robot_q_index[i]
            M0 = pin.crba(robot.model, robot.model.createData(), q0[start : start + robot.nq])
            options["K"] = damping_per_inertia * np.diag(np.diag(M0))
            options["ell"] = GENERIC_ELL
            options["Gamma"] = acceleration_weighted_gamma(
                regressor, q0[start : start + robot.nq], M0, float(default)
            )
            options["gamma"] = np.array(
                [
                    GENERIC_GAMMA_FORCE if a < 3 else GENERIC_GAMMA_MOMENT
                    for a in scene.grasps[i].task_axes
                ]
            )
        options |= dict(config.gains)
        gains = Gains.build(robot.nq, len(scene.grasps[i].task_axes), regressor.size, **options)
        if config.baseline == "no_adaptation":
            gains = gains.without_adaptation()
        controller = DecentralizedController(
            robot, scene.grasps[i].task_axes, gains, regressor, theta_hat_0, config.control_period
        )
        start = scene.robot_q_index[i]
        q_i, v_i = q0[start : start + robot.nq], v0[start : start + robot.nq]
        controller.reset(q_i, ph=v_i if config.exact_start else None)
        controllers.append(controller)
    return Experiment(scene, config, plant, desired, controllers, theta_true)


def paper_experiment(config: ExperimentConfig | None = None) -> Experiment:
    """Section V of the paper on the closed-chain plant (Mode A), as equations.md 4.7 sets it up."""
    config = config or ExperimentConfig()
    if config.exact_start:
        config = replace(config, parameter_scale=1.0)
    return build_experiment(
        build_scene(paper_scene()),
        paper_trajectory,
        config,
        AlignLastLink((0.0, np.pi)),
        paper_adaptation_gain,
    )


def motion_trajectory(scene: Scene) -> Callable[[float], PlanarMotion | RootJointMotion]:
    """The minimum-jerk trajectory of the scene's [motion] waypoints."""
    motion = scene.spec.motion
    if motion is None:
        raise SceneError(
            f"scene '{scene.spec.name}' has no desired motion; add a [motion] table "
            "(times, poses) to its file"
        )
    size = 3 if scene.planar else 6
    if any(len(p) != size for p in motion.poses):
        raise SceneError(
            f"motion poses of a {scene.object.root_joint} object have {size} numbers "
            + ("(x, y, theta)" if scene.planar else "(x, y, z, roll, pitch, yaw)")
        )
    if scene.planar:
        return MinimumJerkPlanar(motion.times, motion.poses)
    placements = [pin.SE3(pin.rpy.rpyToMatrix(*p[3:]), np.array(p[:3])) for p in motion.poses]
    return MinimumJerkSE3(motion.times, placements)


def scene_experiment(scene: Scene, config: ExperimentConfig | None = None) -> Experiment:
    """The experiment of a scene: the paper's for the built-in paper scene, else its [motion]."""
    config = config or ExperimentConfig()
    motion = scene.spec.motion
    if scene.spec.name == "paper" and motion is None:
        return paper_experiment(config)
    trajectory = motion_trajectory(scene)
    assert motion is not None
    if motion.redundancy not in ("hold", "align"):
        raise SceneError(f"motion redundancy '{motion.redundancy}' unknown; use 'hold' or 'align'")
    redundancy: Redundancy = HoldPosture()
    if motion.redundancy == "align":
        if len(motion.align_offsets) != len(scene.robots):
            raise SceneError("redundancy 'align' needs align_offsets, one per robot [rad]")
        redundancy = AlignLastLink(tuple(motion.align_offsets))
    config = replace(config, internal_force=motion.internal_force)
    return build_experiment(
        scene, trajectory, config, redundancy, GENERIC_GAMMA, GENERIC_DAMPING_PER_INERTIA
    )
