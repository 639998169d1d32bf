"""Assemble an experiment: a scene's desired signals, initial state, plant and controllers.

The pieces are the public ones a user of another simulator calls too: `desired_signals`,
`initial_state` (coop_pin.desired.motion) and `make_controllers` (coop_pin.control.factory);
here they meet coop-pin's Pinocchio plant. Section V is the built-in `paper` scene: its motion
(`kind = "paper"`, theory §4.3-4.4) and gain policy (`"paper"`, §4.7) are in the scene itself.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import pinocchio as pin

from ..control.belief import true_parameters
from ..control.factory import make_controllers
from ..desired.motion import desired_signals, initial_state
from ..desired.signals import DesiredSignals
from ..interfaces import Controller
from ..plant.plant import Plant
from ..plant.prescribed import PrescribedPathDynamics
from ..scene import Scene, build_scene, friction_vector, paper_scene
from ..scene.object_belief import believed_object_model, is_exact

if TYPE_CHECKING:
    from ..plant.mujoco import MujocoPlant
from .config import ExperimentConfig
from .design import designed_gains, designs_gains
from .experiment import Experiment


def build_experiment(
    scene: Scene, config: ExperimentConfig, desired: DesiredSignals | None = None
) -> Experiment:
    """Plant, desired signals and controllers for `scene` (its `[motion]`, or `desired`).

    Args:
        scene: The built scene.
        config: The run's settings (its controller part goes to `make_controllers`); the
            experiment keeps them resolved against the scene (`ExperimentConfig.resolved`).
        desired: Desired signals along another trajectory than the scene's `[motion]`.
    """
    given_desired = desired
    config = config.resolved(scene.spec)  # the scene's [gains] and [uncertainty] filled in
    design: dict[str, float] = {}
    if desired is None and designs_gains(scene, config):
        design = designed_gains(scene, config, build_experiment)
    if desired is None:
        desired = desired_signals(
            scene, config.internal_force, config.literal_forces, believed_object(scene, config)
        )
    dynamics = None
    if config.mode == "B":
        dynamics = PrescribedPathDynamics(
            scene, friction_vector(scene), desired.grasp_path, desired.object_motion,
            config.plant.baumgarte,
        )  # fmt: skip
    plant = _plant(scene, config, dynamics)
    offset = (config.object_offset or ()) if config.mode == "A" else ()
    q0, v0 = initial_state(
        scene, desired, offset, config.redundant_offset or 0.0, matched=config.exact_start
    )
    plant.reset(q0, v0)
    controller_config = replace(config, gains=config.gains | design).controller_config(scene)
    laws = make_controllers(scene, controller_config, q0, v0 if config.exact_start else None)
    theta_true = [true_parameters(scene, i, c.regressor) for i, c in enumerate(laws)]
    controllers: list[Controller] = list(laws)
    return Experiment(
        scene, config, plant, desired, controllers, theta_true, (q0, v0), design,
        _build=lambda other: build_experiment(scene, other, given_desired),
    )  # fmt: skip


# coop-pin's integrator name -> MuJoCo's of the same order (both semi-implicit for "euler")
MUJOCO_INTEGRATORS = {"rk4": "RK4", "euler": "Euler"}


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
        settings = MujocoConfig(
            integrator=MUJOCO_INTEGRATORS[str(plant.integrator)],
            dt=plant.step,
            sensors=plant.sensors,
            torque_limits=plant.torque_limits,
        )
        if config.mujoco_solref is not None:  # None: the stiff default
            settings = replace(settings, solref=tuple(config.mujoco_solref))  # type: ignore[arg-type]
        if config.mujoco_solimp is not None:
            settings = replace(settings, solimp=tuple(config.mujoco_solimp))  # type: ignore[arg-type]
        return MujocoPlant(scene, settings)
    return Plant(scene, config.plant, dynamics)


def scene_experiment(scene: Scene, config: ExperimentConfig | None = None) -> Experiment:
    """The experiment of a scene along its `[motion]`, with its gain policy."""
    return build_experiment(scene, config or ExperimentConfig())


def paper_experiment(config: ExperimentConfig | None = None) -> Experiment:
    """Section V of the paper on the closed-chain plant (Mode A), as theory §4.7 sets it up."""
    return scene_experiment(build_scene(paper_scene()), config)
