"""coop-pin: decentralized output-feedback adaptive control of cooperative robots, on Pinocchio.

The front door: about 25 names. Data flows one way: a scene (a built-in, a TOML file or a
`SceneSpec`) is built into models (`build_scene`); an experiment puts the plant, the desired
signals and one controller per robot together; its run gives a log, whose metrics, figures and
playback come after.

    import coop_pin as cp
    e = cp.experiment("paper", duration=6.0)        # or plant=..., controllers=... of your own
    result = e.run()                                 # the sampled closed loop
    print(e.metrics(result)["object_position_error_final"])
    cp.draw_figures(e, result, "figures/")           # or cp.run_experiment(e, "runs/paper")

The protocols a plant or a controller of your own implements are `cp.Plant` and
`cp.Controller` (`examples/own_plant.py`, `examples/own_controller.py`); the errors coop-pin
raises are in `cp.errors`. Everything else is in the subpackages (`coop_pin.scene`,
`coop_pin.control`, `coop_pin.plant`, `coop_pin.desired`, ...); the command line and run folders
are `coop_pin.app`, which the core never imports.

The names below are imported on first use (PEP 562): `coop-pin --help` and importing one
part (e.g. `coop_pin.control`) do not load the rest.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from . import errors
from ._version import __version__

# public name -> (module, its name there), imported when first asked for
_LAZY: dict[str, tuple[str, str]] = {
    "build_scene": (".scene", "build_scene"),
    "Controller": (".interfaces", "Controller"),
    "DecentralizedController": (".control.decentralized", "DecentralizedController"),
    "draw_figures": (".app.run", "draw_figures"),
    "experiment": (".experiments", "experiment"),
    "Experiment": (".experiments", "Experiment"),
    "ExperimentConfig": (".experiments", "ExperimentConfig"),
    "Gains": (".control.gains", "Gains"),
    "GroundTruth": (".interfaces", "GroundTruth"),
    "JointPDController": (".control.baselines", "JointPDController"),
    "load_robot": (".robots", "load_robot"),
    "load_scene_spec": (".scene", "load_scene_spec"),
    "make_controllers": (".control.factory", "make_controllers"),
    "MujocoPlant": (".plant.mujoco", "MujocoPlant"),
    "PinocchioPlant": (".plant.plant", "Plant"),
    "Plant": (".interfaces", "Plant"),
    "read_run": (".app.runs", "read_run"),
    "RobotDesired": (".interfaces", "RobotDesired"),
    "RobotMeasurement": (".interfaces", "RobotMeasurement"),
    "run_experiment": (".app.run", "run_experiment"),
    "RunResult": (".simulate", "RunResult"),
    "Scene": (".scene", "Scene"),
    "SceneSpec": (".scene", "SceneSpec"),
    "simulate_sampled": (".simulate", "simulate_sampled"),
}

if TYPE_CHECKING:  # the same names, for type checkers
    from .app.run import draw_figures, run_experiment
    from .app.runs import read_run
    from .control.baselines import JointPDController
    from .control.decentralized import DecentralizedController
    from .control.factory import make_controllers
    from .control.gains import Gains
    from .experiments import Experiment, ExperimentConfig, experiment
    from .interfaces import Controller, GroundTruth, Plant, RobotDesired, RobotMeasurement
    from .plant.mujoco import MujocoPlant
    from .plant.plant import Plant as PinocchioPlant
    from .robots import load_robot
    from .scene import Scene, SceneSpec, build_scene, load_scene_spec
    from .simulate import RunResult, simulate_sampled


def __getattr__(name: str) -> Any:
    """Import a public name on first use, then keep it in the module."""
    if name not in _LAZY:
        raise AttributeError(f"module 'coop_pin' has no attribute '{name}'")
    module, attribute = _LAZY[name]
    value = getattr(importlib.import_module(module, __name__), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "__version__",
    "build_scene",
    "Controller",
    "DecentralizedController",
    "draw_figures",
    "errors",
    "experiment",
    "Experiment",
    "ExperimentConfig",
    "Gains",
    "GroundTruth",
    "JointPDController",
    "load_robot",
    "load_scene_spec",
    "make_controllers",
    "MujocoPlant",
    "PinocchioPlant",
    "Plant",
    "read_run",
    "RobotDesired",
    "RobotMeasurement",
    "run_experiment",
    "RunResult",
    "Scene",
    "SceneSpec",
    "simulate_sampled",
]
