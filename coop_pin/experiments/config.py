"""The settings of a run, as data: `ExperimentConfig`.

Its fields are flat so that a sweep or the command line names them directly
(`parameter_scale`, `gains.ell`, `sensors.force_noise`, ...); `controller_config` turns the
controller part into the `ControllerConfig` of `coop_pin.control.factory`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from .. import validation
from ..control.belief import NOMINAL_SCALE, Belief
from ..control.factory import ControllerConfig
from ..control.gains import check_gain_overrides
from ..control.policies import GAIN_POLICIES
from ..errors import InvalidValue, SceneError
from ..plant.plant import PlantConfig
from ..scene import Scene, SceneSpec
from ..scene.spec import MAX_OBJECT_SCALE, check_object_belief, check_sampling
from ..validation import reported_as

LOOPS = ("sampled", "continuous")
SIMULATORS = ("pinocchio", "mujoco")
MODES = ("A", "B")
BASELINES = ("none", "no_adaptation", "true_velocity", "finite_difference")
VELOCITY_SOURCE = {"true_velocity": "true", "finite_difference": "finite_difference"}


@dataclass(frozen=True)
class ExperimentConfig:
    """Settings of a run.

    Attributes:
        duration: Simulated time [s].
        mode: "A" (the physical closed chain, default) or "B" (each robot alone on its prescribed
            grasp path, where the paper's proof applies exactly; theory §4.5).
        loop: "sampled" (zero-order hold at `control_period`) or "continuous".
        control_period: Controller sample period [s] (also the log period): a whole number of
            plant steps. None: the scene's `[control] period` (1 ms by default).
        plant: Plant settings (integrator, step, Baumgarte, sensors and their noise seed); its
            step and integrator left None take the scene's `[plant]` values.
        simulator: "pinocchio" (coop-pin's closed chain) or "mujoco" (`MujocoPlant` at the same
            step and sensors, RK4 (Euler for "euler") with stiff grasps; Mode A and the sampled
            loop only).
        mujoco_solref: The MuJoCo plant's grasp constraint reference (time constant [s], damping
            ratio). None (as `mujoco_solimp`): the scene's `[plant]` value, else the stiff default.
        mujoco_solimp: Its impedance (dmin, dmax, width [m], midpoint, power).
        baseline: "none" (the paper's law), "no_adaptation" (Gamma = 0), "true_velocity" (the
            law fed the true joint velocities instead of the observer's) or "finite_difference"
            (fed backward differences of the encoder readings, the velocity sensor it replaces).
        parameter_scale: theta_hat(0) = parameters of the plant scaled by this (1/0.7: nominal).
            None (as the four below): the scene's `[uncertainty]` value (`UncertaintySpec`,
            whose defaults are Section V's); `resolved` fills them in.
        belief_sources: Per robot, a URDF of the same robot as the controller believes it (its
            C/G parameters give theta_hat(0); M stays the plant's, Assumption 3). Overrides
            `parameter_scale`; empty: the scene robots' `belief_urdf`.
        friction_estimate: Initial friction estimates [N m s/rad].
        adaptation_gain_scale: Multiplies the gain policy's adaptation gain Gamma;
            `gains["Gamma"]` replaces it.
        gains: Overrides of the gain policy's `Gains.build` keywords (alpha, beta, ..., Gamma)
            and multipliers (K_scale, Gamma_scale), over the scene's `[gains]`; `ROBOT.NAME`
            for one robot.
        object_offset: Initial error [x, y, theta] added to a planar object's desired pose in
            Mode A (free objects start on their desired pose).
        redundant_offset: Initial error added to each robot's last joint [rad].
        object_mass_scale: The object's mass the desired forces believe: the true one times
            this (the plant keeps the true object). None (as the three below): the scene's
            `[uncertainty]` value (exact by default).
        object_com_offset: Believed minus true centre of mass, in the object's root frame [m].
        object_inertia_scale: Believed / true rotational inertia about the centre of mass.
        object_urdf: A URDF of the object as believed (its inertia), instead of the scales.
        internal_force: Desired internal (tension) force [N]; None: the scene motion's.
        literal_forces: The paper's literal lambda_d1 = lambda_d2 = 40 [cos; sin] th_d
            (inconsistent in Mode A; the Fig. 2 reading in Mode B).
        exact_start: Start exactly on the desired motion (observer matched, no offsets) with
            theta_hat(0) = theta (theory §6, item 7).
        gain_design: Hold the default policy's gains to the sampled loop's margin at twice
            the control period, changing the limiting gain where they do not hold
            (`coop_pin.experiments.design`; only when no gain is given). False: the policy's
            gains as its rule gives them.
    """

    duration: float = 6.0
    mode: str = "A"
    loop: str = "sampled"
    control_period: float | None = None
    plant: PlantConfig = field(default_factory=PlantConfig)
    simulator: str = "pinocchio"
    mujoco_solref: tuple[float, ...] | None = None
    mujoco_solimp: tuple[float, ...] | None = None
    baseline: str = "none"
    parameter_scale: float | None = None
    belief_sources: tuple[str, ...] = ()
    friction_estimate: float | None = None
    adaptation_gain_scale: float = 1.0
    gains: dict = field(default_factory=dict)
    object_offset: tuple[float, ...] | None = None
    redundant_offset: float | None = None
    object_mass_scale: float | None = None
    object_com_offset: tuple[float, ...] | None = None
    object_inertia_scale: float | None = None
    object_urdf: str | None = None
    internal_force: float | None = None
    literal_forces: bool = False
    exact_start: bool = False
    gain_design: bool = True

    def __post_init__(self) -> None:
        with reported_as(SceneError, "ExperimentConfig."):
            self._check_numbers()
        if self.belief_sources and not all(isinstance(b, str) for b in self.belief_sources):
            raise SceneError("belief_sources must be URDF paths, one per robot")
        if self.mode not in MODES:
            raise SceneError(f"mode '{self.mode}' unknown; use one of {MODES}")
        if self.loop not in LOOPS:
            raise SceneError(f"loop '{self.loop}' unknown; use one of {LOOPS}")
        if self.simulator not in SIMULATORS:
            raise SceneError(f"simulator '{self.simulator}' unknown; use one of {SIMULATORS}")
        if self.simulator == "mujoco" and (self.mode != "A" or self.loop != "sampled"):
            raise SceneError(
                "the MuJoCo plant runs Mode A in the sampled loop only (Mode B and the "
                "continuous loop need coop-pin's plant)"
            )
        if self.baseline not in BASELINES:
            raise SceneError(f"baseline '{self.baseline}' unknown; use one of {BASELINES}")
        if self.control_period is not None and self.plant.dt is not None:
            self._check_sampling()

    def _check_sampling(self) -> None:
        """The control period a whole number of plant steps (`check_sampling`), or SceneError."""
        with reported_as(SceneError, "ExperimentConfig."):
            check_sampling(self.control_period, self.plant.step, "control_period", "plant.dt")  # type: ignore[arg-type]

    def _check_numbers(self) -> None:
        """Every number finite, durations and periods positive, gains named as Gains.build."""
        validation.bounded(self.duration, "duration", above=0.0, unit="s")
        if self.control_period is not None:
            validation.bounded(self.control_period, "control_period", above=0.0, unit="s")
        for name, size in (("mujoco_solref", 2), ("mujoco_solimp", 5)):
            if getattr(self, name) is not None:
                validation.vector(getattr(self, name), name, size)
        for name in ("parameter_scale", "friction_estimate", "redundant_offset"):
            if getattr(self, name) is not None:
                validation.number(getattr(self, name), name)
        for name in ("object_mass_scale", "object_inertia_scale"):
            if getattr(self, name) is not None:
                validation.bounded(getattr(self, name), name, above=0.0, at_most=MAX_OBJECT_SCALE)
        if self.object_com_offset is not None:
            validation.vector(self.object_com_offset, "object_com_offset", 3, "m")
        if self.object_urdf is not None and not isinstance(self.object_urdf, str):
            raise InvalidValue("object_urdf", f"must be a URDF path, got {self.object_urdf!r}")
        validation.bounded(
            self.adaptation_gain_scale, "adaptation_gain_scale", at_least=0.0
        )  # 0: no adaptation
        if self.object_offset is not None:
            validation.vector(self.object_offset, "object_offset", unit="m, m, rad")
        if self.internal_force is not None:
            validation.number(self.internal_force, "internal_force", unit="N")
        for flag in ("literal_forces", "exact_start"):
            if not isinstance(getattr(self, flag), bool):
                raise InvalidValue(flag, f"must be true or false, got {getattr(self, flag)!r}")
        check_gain_overrides(self.gains)

    def resolved(self, spec: SceneSpec) -> ExperimentConfig:
        """These settings with the scene's filled in.

        `[uncertainty]`, `[plant]` and `[control]` where a value is None; the scene's `[gains]`
        and each robot's under these `gains`; the robots' `belief_urdf` where `belief_sources` is
        empty. Raises `SceneError` when the control period is not a whole number of plant steps.
        """
        robots = [r.name for r in spec.robots]
        with reported_as(SceneError, "ExperimentConfig."):
            check_gain_overrides(self.gains, robots)
        u = spec.uncertainty
        scene_gains = dict(spec.gains) | {
            f"{r.name}.{k}": v for r in spec.robots for k, v in r.gains.items()
        }
        beliefs = tuple(r.belief_urdf for r in spec.robots)
        resolved = replace(
            self,
            parameter_scale=_either(self.parameter_scale, u.parameter_scale),
            friction_estimate=_either(self.friction_estimate, u.friction_estimate),
            object_offset=tuple(_either(self.object_offset, u.object_offset)),
            redundant_offset=_either(self.redundant_offset, u.redundant_offset),
            object_mass_scale=_either(self.object_mass_scale, u.object_mass_scale),
            object_com_offset=tuple(_either(self.object_com_offset, u.object_com_offset)),
            object_inertia_scale=_either(self.object_inertia_scale, u.object_inertia_scale),
            object_urdf=_either(self.object_urdf, u.object_urdf),
            gains=scene_gains | dict(self.gains),
            belief_sources=self.belief_sources or (beliefs if any(beliefs) else ()),
            control_period=_either(self.control_period, spec.control.period),
            plant=self.plant.for_scene(spec.plant),
            mujoco_solref=_either(self.mujoco_solref, spec.plant.mujoco_solref or None),
            mujoco_solimp=_either(self.mujoco_solimp, spec.plant.mujoco_solimp or None),
        )
        with reported_as(SceneError, "ExperimentConfig."):
            check_object_belief(*resolved.object_belief())
        return resolved

    def object_belief(self) -> tuple[float, tuple[float, ...], float, str]:
        """(mass scale, centre-of-mass offset [m], inertia scale, URDF) of the believed object.

        None where unset: the true object's (1, no offset, 1, no URDF).
        """
        return (
            _either(self.object_mass_scale, 1.0),
            tuple(_either(self.object_com_offset, (0.0, 0.0, 0.0))),
            _either(self.object_inertia_scale, 1.0),
            _either(self.object_urdf, ""),
        )

    @property
    def period(self) -> float:
        """The control period [s]; raises `SceneError` while it is None (not `resolved`)."""
        if self.control_period is None:
            raise SceneError("ExperimentConfig.control_period is None: resolved(spec) fills it")
        return self.control_period

    @property
    def velocity_source(self) -> str:
        """What the controllers' velocity comes from: "observer" unless a baseline says."""
        return VELOCITY_SOURCE.get(self.baseline, "observer")

    def belief(self) -> Belief:
        """The controllers' initial estimates these settings ask for (None: Section V's)."""
        if self.exact_start:
            return Belief.exact()
        return Belief(
            _either(self.parameter_scale, NOMINAL_SCALE),
            tuple(self.belief_sources),
            _either(self.friction_estimate, 0.0),
        )

    def controller_config(self, scene: Scene) -> ControllerConfig:
        """The controller factory's configuration: the scene's gain policy with these overrides."""
        name = scene.spec.gain_policy
        if name not in GAIN_POLICIES:
            raise SceneError(f"gain policy '{name}' unknown; use one of {sorted(GAIN_POLICIES)}")
        policy = GAIN_POLICIES[name](
            adaptation_gain_scale=self.adaptation_gain_scale, overrides=dict(self.gains)
        )
        return ControllerConfig(
            policy=policy,
            belief=self.belief(),
            adaptation=self.baseline != "no_adaptation",
            control_period=self.period,
        )


def _either(value: Any, default: Any) -> Any:
    """`value`, or `default` where it is None."""
    return default if value is None else value
