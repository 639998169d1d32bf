"""The settings of a run, as data: `ExperimentConfig`.

Its fields are flat so that a sweep or the command line names them directly
(`parameter_scale`, `gains.ell`, `sensors.force_noise`, ...); `controller_config` turns the
controller part into the `ControllerConfig` of `coop_pin.control.factory`.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from .. import validation
from ..control.belief import NOMINAL_SCALE, Belief
from ..control.factory import ControllerConfig
from ..control.gains import check_gain_overrides
from ..control.policies import GAIN_POLICIES
from ..errors import SceneError
from ..plant.plant import PlantConfig
from ..scene import Scene, SceneSpec
from ..scene.spec import (
    SETTING_NAMES,
    RunSpec,
    UncertaintySpec,
    check_object_belief,
    check_object_offset,
    check_run,
    check_sampling,
    setting_named,
    start_offset,
)
from ..schema import settings_of
from ..validation import reported_as

# Each setting of a scene file a config overrides: "table.key" -> its field ("plant.": of
# `PlantConfig`); the field's None takes the scene's value (`resolved`). `[sensors]` is
# overridden as a whole table (`PlantConfig.sensors`), or key by key by `with_settings`.
OVERRIDES: dict[str, str] = (
    {f"run.{f.name}": f.name for f, _ in settings_of(RunSpec)}
    | {f"uncertainty.{f.name}": f.name for f, _ in settings_of(UncertaintySpec)}
    | {"control.period": "control_period", "plant.mujoco_solref": "mujoco_solref"}
    | {"plant.mujoco_solimp": "mujoco_solimp"}
    | {f"plant.{name}": f"plant.{name}" for name in ("dt", "integrator", "torque_limits")}
)
_SETTING_OF = {field: setting_named(name) for name, field in OVERRIDES.items()}
VELOCITY_SOURCE = {"true_velocity": "true", "finite_difference": "finite_difference"}


@dataclass(frozen=True)
class ExperimentConfig:
    """Settings of a run, over the scene file's: a field left None takes the scene's value.

    The scene's `[run]`, `[uncertainty]`, `[plant]`, `[control]` and `[sensors]` tables declare
    the settings with their defaults, ranges and units (`coop_pin.scene.spec`); `OVERRIDES` maps
    each to its field here, and `resolved(spec)` fills the Nones in.

    Attributes:
        duration, mode, loop, simulator, baseline, adaptation_gain_scale, literal_forces,
            exact_start, gain_design: `[run]`'s settings (`RunSpec`).
        parameter_scale, friction_estimate, object_offset, redundant_offset, object_mass_scale,
            object_com_offset, object_inertia_scale, object_urdf: `[uncertainty]`'s
            (`UncertaintySpec`).
        control_period: `[control] period` [s].
        mujoco_solref, mujoco_solimp: `[plant]`'s MuJoCo grasp settings.
        plant: The plant's settings (`PlantConfig`: its step, integrator and torque limits None
            take `[plant]`'s, its sensors None `[sensors]`).
        belief_sources: Per robot, a URDF of the robot as its controller believes it; empty: the
            scene robots' `belief_urdf`.
        gains: Overrides of the gain policy's values (alpha, ..., Gamma, K_scale, Gamma_scale)
            over the scene's `[gains]`; `ROBOT.NAME` for one robot.
        internal_force: Desired internal (tension) force [N]; None: the scene motion's.
    """

    duration: float | None = None
    mode: str | None = None
    loop: str | None = None
    control_period: float | None = None
    plant: PlantConfig = field(default_factory=PlantConfig)
    simulator: str | None = None
    mujoco_solref: tuple[float, ...] | None = None
    mujoco_solimp: tuple[float, ...] | None = None
    baseline: str | None = None
    parameter_scale: float | None = None
    belief_sources: tuple[str, ...] = ()
    friction_estimate: float | None = None
    adaptation_gain_scale: float | None = None
    gains: dict = field(default_factory=dict)
    object_offset: tuple[float, ...] | None = None
    redundant_offset: float | None = None
    object_mass_scale: float | None = None
    object_com_offset: tuple[float, ...] | None = None
    object_inertia_scale: float | None = None
    object_urdf: str | None = None
    internal_force: float | None = None
    literal_forces: bool | None = None
    exact_start: bool | None = None
    gain_design: bool | None = None

    def __post_init__(self) -> None:
        with reported_as(SceneError, "ExperimentConfig."):
            for name, setting in _SETTING_OF.items():
                if "." not in name and getattr(self, name) is not None:
                    setting.convert(getattr(self, name), name)
            if self.internal_force is not None:
                validation.number(self.internal_force, "internal_force", unit="N")
            check_gain_overrides(self.gains)
            given = {f.name: getattr(self, f.name) for f in fields(RunSpec)}
            check_run(RunSpec(**{k: v for k, v in given.items() if v is not None}))
            if self.control_period is not None and self.plant.dt is not None:
                check_sampling(self.control_period, self.plant.dt, "control_period", "plant.dt")
        if self.belief_sources and not all(isinstance(b, str) for b in self.belief_sources):
            raise SceneError("belief_sources must be URDF paths, one per robot")

    def resolved(self, spec: SceneSpec) -> ExperimentConfig:
        """These settings with the scene's filled in where they are None.

        Also the scene's `[gains]` and each robot's under these `gains`, and the robots'
        `belief_urdf` where `belief_sources` is empty. Raises `SceneError` for settings that
        do not go together (a control period that is not a whole number of plant steps, MuJoCo
        in Mode B).
        """
        robots = [r.name for r in spec.robots]
        with reported_as(SceneError, "ExperimentConfig."):
            check_gain_overrides(self.gains, robots)
        resolved = replace(self, plant=self.plant.for_scene(spec))  # [plant] and [sensors]
        for name, path in OVERRIDES.items():
            if value_at(resolved, path) is None:
                table, key = name.split(".")
                resolved = _with_value(resolved, path, getattr(getattr(spec, table), key))
        scene_gains = dict(spec.gains) | {
            f"{r.name}.{k}": v for r in spec.robots for k, v in r.gains.items()
        }
        beliefs = tuple(r.belief_urdf for r in spec.robots)
        resolved = replace(
            resolved,
            gains=scene_gains | dict(self.gains),
            belief_sources=self.belief_sources or (beliefs if any(beliefs) else ()),
        )
        with reported_as(SceneError, "ExperimentConfig."):
            offset = tuple(resolved.object_offset)  # type: ignore[arg-type]
            check_object_offset(offset, spec.object.root_joint, "object_offset")
            resolved = replace(
                resolved,
                object_offset=start_offset(offset, spec.object.root_joint, resolved.run.mode),
            )
            check_object_belief(*resolved.object_belief())
            check_run(RunSpec(**{f.name: getattr(resolved, f.name) for f in fields(RunSpec)}))
            check_sampling(resolved.period, resolved.plant.step, "control_period", "plant.dt")
        return resolved

    def with_settings(self, spec: SceneSpec, settings: Mapping[str, Any]) -> ExperimentConfig:
        """These settings resolved against `spec`, then the named settings set.

        The names are the scene file's (`SETTING_NAMES`: `run.duration`, `sensors.seed`, ...);
        each value is checked by its declaration.
        """
        config = self.resolved(spec)
        top: dict[str, Any] = {}  # each set once, all together: a pair that must fit (the
        plant: dict[str, Any] = {}  # period and the plant step) is checked as it ends up
        sensors: dict[str, Any] = {}
        for name, value in settings.items():
            if name not in SETTING_NAMES:
                near = difflib.get_close_matches(name, SETTING_NAMES, n=1)
                hint = f"did you mean {near[0]}?" if near else "e.g. run.duration, sensors.seed"
                raise SceneError(f"setting '{name}' unknown; {hint}")
            table, _, key = name.partition(".")
            with reported_as(SceneError, ""):
                setting_named(name).convert(value, name)
            if table == "sensors":
                sensors[key] = value
                continue
            if name not in OVERRIDES:  # ([tracking]: how the run is judged, the scene's)
                raise SceneError(f"setting '{name}' is the scene file's, not a run's; set it there")
            head, _, field_name = OVERRIDES[name].partition(".")
            if field_name:  # a field of the plant's settings ("plant.dt")
                plant[field_name] = value
            else:
                top[head] = value
        plant_config = config.plant
        if sensors:
            plant_config = replace(
                plant_config, sensors=replace(plant_config.sensor_settings, **sensors)
            )
        return replace(config, plant=replace(plant_config, **plant), **top).resolved(spec)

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
    def run(self) -> RunSpec:
        """The `[run]` settings as resolved (`SceneError` while one is None: not `resolved`)."""
        values = {f.name: getattr(self, f.name) for f in fields(RunSpec)}
        if None in values.values():
            unset = ", ".join(k for k, v in values.items() if v is None)
            raise SceneError(f"ExperimentConfig.{unset} None: resolved(spec) fills it")
        return RunSpec(**values)

    @property
    def period(self) -> float:
        """The control period [s]; raises `SceneError` while it is None (not `resolved`)."""
        if self.control_period is None:
            raise SceneError("ExperimentConfig.control_period is None: resolved(spec) fills it")
        return self.control_period

    @property
    def velocity_source(self) -> str:
        """What the controllers' velocity comes from: "observer" unless a baseline says."""
        return VELOCITY_SOURCE.get(self.run.baseline, "observer")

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
            adaptation_gain_scale=self.run.adaptation_gain_scale, overrides=dict(self.gains)
        )
        return ControllerConfig(
            policy=policy,
            belief=self.belief(),
            adaptation=self.run.baseline != "no_adaptation",
            control_period=self.period,
        )


def _either(value: Any, default: Any) -> Any:
    """`value`, or `default` where it is None."""
    return default if value is None else value


def value_at(config: Any, path: str) -> Any:
    """The value at a dotted field path ("plant.dt")."""
    for name in path.split("."):
        config = getattr(config, name)
    return config


def _with_value(config: Any, path: str, value: Any) -> Any:
    """`config` with the field at a dotted path replaced (frozen dataclasses, nested)."""
    name, _, rest = path.partition(".")
    if not rest:
        return replace(config, **{name: value})
    return replace(config, **{name: _with_value(getattr(config, name), rest, value)})
