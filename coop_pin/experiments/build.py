"""Assemble an experiment: a scene's desired signals, initial state, plant and controllers.

The pieces are the public ones a user of another simulator calls too: `desired_signals`,
`initial_state` (coop_pin.desired.motion) and `make_controllers` (coop_pin.control.factory);
here they meet coop-pin's Pinocchio plant. Section V is the built-in `paper` scene: its motion
(`kind = "paper"`, theory §4.3-4.4) and gain policy (`"paper"`, §4.7) are in the scene itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..control.belief import true_parameters
from ..control.decentralized import DecentralizedController
from ..control.factory import make_controllers
from ..desired.motion import desired_signals, initial_state
from ..desired.signals import DesiredSignals
from ..errors import InvalidValue, SceneError
from ..interfaces import Controller
from ..interfaces import Plant as PlantProtocol
from ..plant.plant import Plant
from ..plant.prescribed import PrescribedPathDynamics
from ..scene import Scene, SceneSpec, build_scene, friction_vector, load_scene_spec, paper_scene
from ..scene.object_belief import believed_object_model, is_exact

if TYPE_CHECKING:
    from ..plant.mujoco import MujocoPlant
from .built import Experiment
from .config import ExperimentConfig
from .design import designed_gains, designs_gains


def build_experiment(
    scene: Scene,
    config: ExperimentConfig,
    desired: DesiredSignals | None = None,
    plant: PlantProtocol | None = None,
    controllers: Sequence[Controller] | None = None,
) -> Experiment:
    """Plant, desired signals and controllers for `scene` (its `[motion]`, or `desired`).

    Args:
        scene: The built scene.
        config: The run's settings (its controller part goes to `make_controllers`); the
            experiment keeps them resolved against the scene (`ExperimentConfig.resolved`).
        desired: Desired signals along another trajectory than the scene's `[motion]`.
        plant: A plant of your own (`coop_pin.interfaces.Plant`) in place of coop-pin's; its
            `reset(q0, v0)`, if it has one, is called with the initial state.
        controllers: Controllers of your own, one per robot in scene order, in place of the
            paper's law; each is reset with its robot's initial encoder reading.
    """
    given_desired = desired
    config = config.resolved(scene.spec)  # the scene's [gains] and [uncertainty] filled in
    design: dict[str, float] = {}
    if desired is None and controllers is None and designs_gains(scene, config):
        design = designed_gains(scene, config, build_experiment)
    if desired is None:
        desired = desired_signals(
            scene, config.internal_force, config.run.literal_forces, believed_object(scene, config)
        )
    q0, v0 = initial_state(
        scene, desired, config.object_offset or (), config.redundant_offset or 0.0,
        matched=config.run.exact_start,
    )  # fmt: skip
    if plant is None:
        plant = _plant(scene, config, _prescribed(scene, config, desired))
    if callable(getattr(plant, "reset", None)):
        plant.reset(q0, v0)  # type: ignore[attr-defined]
    if controllers is None:
        controller_config = replace(config, gains=config.gains | design).controller_config(scene)
        chosen: list[Controller] = list(
            make_controllers(scene, controller_config, q0, v0 if config.exact_start else None)
        )
    else:
        chosen = _reset(scene, controllers, q0, plant.t)
    theta_true = [
        true_parameters(scene, i, c.regressor)
        if isinstance(c, DecentralizedController)
        else np.zeros(0)
        for i, c in enumerate(chosen)
    ]  # for V and the parameter error of the paper's law
    return Experiment(
        scene, config, plant, desired, chosen, theta_true, (q0, v0), design,
        _build=lambda other: build_experiment(scene, other, given_desired, None, None),
    )  # fmt: skip


def _prescribed(
    scene: Scene, config: ExperimentConfig, desired: DesiredSignals
) -> PrescribedPathDynamics | None:
    """Mode B's plant dynamics (the object moved along its desired path), None for Mode A."""
    if config.mode != "B":
        return None
    return PrescribedPathDynamics(
        scene, friction_vector(scene), desired.grasp_path, desired.object_motion,
        config.plant.baumgarte,
    )  # fmt: skip


def _reset(
    scene: Scene, controllers: Sequence[Controller], q0: np.ndarray, t: float
) -> list[Controller]:
    """A user's controllers, each reset at its robot's part of the initial state `q0`."""
    if len(controllers) != len(scene.robots):
        raise SceneError(
            f"{len(controllers)} controllers for {len(scene.robots)} robots: give one per robot, "
            "in the scene's order"
        )
    for i, (controller, robot) in enumerate(zip(controllers, scene.robots, strict=True)):
        start = scene.robot_q_index[i]
        controller.reset(q0[start : start + robot.nq].copy(), t=t)
    return list(controllers)


# coop-pin's integrator name -> MuJoCo's of the same order (both semi-implicit for "euler")
MUJOCO_INTEGRATORS = {"rk4": "RK4", "euler": "Euler", "implicitfast": "implicitfast"}


def believed_object(scene: Scene, config: ExperimentConfig) -> pin.Model | None:
    """The object model the desired forces use: the believed one, None for the true object."""
    belief = config.object_belief()
    if is_exact(*belief):
        return None
    return believed_object_model(scene.object, scene.spec.gravity, *belief)


def _plant(
    scene: Scene, config: ExperimentConfig, dynamics: PrescribedPathDynamics | None
) -> Plant | MujocoPlant:
    """coop-pin's closed chain, or MuJoCo's at the same step and sensors."""
    if config.simulator == "mujoco":
        from ..plant.mujoco import MujocoConfig, MujocoPlant

        plant = config.plant
        grasps = {}  # none given: the stiff default (checked together with the step)
        if config.mujoco_solref:
            grasps["solref"] = tuple(config.mujoco_solref)
        if config.mujoco_solimp:
            grasps["solimp"] = tuple(config.mujoco_solimp)
        settings = MujocoConfig(
            integrator=MUJOCO_INTEGRATORS[str(plant.integrator)],
            dt=plant.step,
            sensors=plant.sensor_settings,
            torque_limits=plant.limited,
            **grasps,  # type: ignore[arg-type]
        )
        return MujocoPlant(scene, settings)
    return Plant(scene, config.plant, dynamics)


def scene_experiment(scene: Scene, config: ExperimentConfig | None = None) -> Experiment:
    """The experiment of a scene along its `[motion]`, with its gain policy."""
    return build_experiment(scene, config or ExperimentConfig())


def paper_experiment(config: ExperimentConfig | None = None) -> Experiment:
    """Section V of the paper on the closed-chain plant (Mode A), as theory §4.7 sets it up."""
    return scene_experiment(build_scene(paper_scene()), config)


def experiment(
    scene: Scene | SceneSpec | str | Path,
    config: ExperimentConfig | None = None,
    *,
    plant: PlantProtocol | None = None,
    controllers: Sequence[Controller] | None = None,
    **settings: Any,
) -> Experiment:
    """An experiment ready to run: the front door of the library.

    Args:
        scene: A built `Scene`, a `SceneSpec`, a built-in scene's name (`"paper"`,
            `"panda_pair"`, ...) or a scene file's path.
        config: The run's settings; None: the defaults (and the scene file's tables).
        plant: A plant of your own (`coop_pin.interfaces.Plant`); None: coop-pin's (or MuJoCo's,
            `simulator="mujoco"`).
        controllers: Controllers of your own (`coop_pin.interfaces.Controller`), one per robot;
            None: the paper's law on every robot.
        settings: `ExperimentConfig` fields over `config`, e.g. `duration=3.0`.

    Example:
        >>> import coop_pin as cp
        >>> e = cp.experiment("paper", duration=0.01)
        >>> result = e.run()
        >>> e.metrics(result)["status"]
        'completed'
    """
    if not isinstance(scene, Scene):
        scene = build_scene(scene if isinstance(scene, SceneSpec) else load_scene_spec(str(scene)))
    config = config or ExperimentConfig()
    known = {f.name for f in fields(ExperimentConfig)}
    for name in settings:
        if name not in known:
            raise InvalidValue(
                name, f"is not a setting; the settings are {', '.join(sorted(known))}"
            )
    if settings:
        config = replace(config, **settings)
    return build_experiment(scene, config, plant=plant, controllers=controllers)
