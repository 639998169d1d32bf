"""coop-pin: decentralized output-feedback adaptive control of cooperative robots, on Pinocchio.

Data flows one way: a scene description (`SceneSpec`, a TOML file or a built-in) is built into
models (`build_scene`), which the plant and the per-robot controllers use; runs are logged, and
plots and playback read the logs.

    import coop_pin as cp
    scene = cp.build_scene(cp.load_scene_spec("paper"))
    desired = cp.desired_signals(scene)
    q0, v0 = cp.initial_state(scene, desired, object_offset=(0.03, -0.03, 0.05))
    controllers = cp.make_controllers(scene, cp.ControllerConfig.for_scene(scene), q0)
    plant = cp.Plant(scene); plant.reset(q0, v0)          # or cp.MujocoPlant(scene)
    result = cp.simulate_sampled(plant, controllers, desired, duration=6.0)

`examples/` has the loop written out (measure, update, apply, step).

The names below are imported on first use (PEP 562): `coop-pin --help` and importing one
part (e.g. `coop_pin.control`) do not load the rest.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .exceptions import (
    ControllerError,
    ControllerNotReset,
    CoopPinError,
    FiguresNotDrawn,
    FrameNotFound,
    GraspFrameError,
    GraspOutOfReach,
    InitialStateError,
    InvalidValue,
    InverseKinematicsFailed,
    JointNotFound,
    KernelNotBuilt,
    LimitExceeded,
    MeasurementError,
    MeshNotFound,
    MimicJoint,
    MotionFileError,
    NonPhysicalInertia,
    ObjectNotRigid,
    OutputPathError,
    OutputWriteError,
    PlantNotReset,
    PostureOutsideLimits,
    RobotLoadError,
    RunFolderError,
    SampleTimingError,
    SceneError,
    SceneFileError,
    SchedulerUnreachable,
    SignalInterrupt,
    SingularGrasp,
    SweepError,
    UnknownRobot,
    UnsupportedJoint,
    UrdfParseError,
    ViewerError,
)

# public name -> (module, its name there), imported when first asked for
_LAZY: dict[str, tuple[str, str]] = {
    "Belief": (".control.belief", "Belief"),
    "Controller": (".interfaces", "Controller"),
    "ControllerConfig": (".control.factory", "ControllerConfig"),
    "DecentralizedController": (".control.decentralized", "DecentralizedController"),
    "DesiredSignals": (".desired.signals", "DesiredSignals"),
    "Experiment": (".experiment", "Experiment"),
    "ExperimentConfig": (".experiment", "ExperimentConfig"),
    "ExperimentFinished": (".experiment", "ExperimentFinished"),
    "Gains": (".control.gains", "Gains"),
    "GraspSpec": (".scene", "GraspSpec"),
    "GroundTruth": (".interfaces", "GroundTruth"),
    "InertiaScaledGains": (".control.policies", "InertiaScaledGains"),
    "JointPDController": (".control.baselines", "JointPDController"),
    "MotionSpec": (".scene", "MotionSpec"),
    "MujocoConfig": (".plant.mujoco", "MujocoConfig"),
    "MujocoPlant": (".plant.mujoco", "MujocoPlant"),
    "ObjectSpec": (".scene", "ObjectSpec"),
    "PaperGains": (".control.policies", "PaperGains"),
    "Plant": (".plant.plant", "Plant"),
    "PlantConfig": (".plant.plant", "PlantConfig"),
    "PlantProtocol": (".interfaces", "Plant"),
    "PostureChoice": (".postures", "PostureChoice"),
    "RobotDesired": (".interfaces", "RobotDesired"),
    "RobotMeasurement": (".interfaces", "RobotMeasurement"),
    "RobotModel": (".robots", "RobotModel"),
    "RobotSpec": (".scene", "RobotSpec"),
    "RunResult": (".simulate", "RunResult"),
    "RunSummary": (".app.run", "RunSummary"),
    "Scene": (".scene", "Scene"),
    "SceneSpec": (".scene", "SceneSpec"),
    "SensorConfig": (".plant.sensors", "SensorConfig"),
    "build_experiment": (".experiment", "build_experiment"),
    "build_scene": (".scene", "build_scene"),
    "builtin_scene": (".scene", "builtin_scene"),
    "desired_signals": (".desired.motion", "desired_signals"),
    "example_robot_names": (".robots", "example_robot_names"),
    "find_posture": (".postures", "find_posture"),
    "initial_state": (".desired.motion", "initial_state"),
    "knot_plan": (".desired.knots", "knot_plan"),
    "load_robot": (".robots", "load_robot"),
    "load_scene_spec": (".scene", "load_scene_spec"),
    "load_scene_toml": (".scene", "load_scene_toml"),
    "make_controllers": (".control.factory", "make_controllers"),
    "make_pd_controllers": (".control.factory", "make_pd_controllers"),
    "read_run": (".app.runs", "read_run"),
    "run_experiment": (".app.run", "run_experiment"),
    "scene_experiment": (".experiment", "scene_experiment"),
    "simulate_continuous": (".simulate", "simulate_continuous"),
    "simulate_sampled": (".simulate", "simulate_sampled"),
}

if TYPE_CHECKING:  # the same names, for type checkers
    from .app.run import RunSummary, run_experiment
    from .app.runs import read_run
    from .control.baselines import JointPDController
    from .control.belief import Belief
    from .control.decentralized import DecentralizedController
    from .control.factory import ControllerConfig, make_controllers, make_pd_controllers
    from .control.gains import Gains
    from .control.policies import InertiaScaledGains, PaperGains
    from .desired.knots import knot_plan
    from .desired.motion import desired_signals, initial_state
    from .desired.signals import DesiredSignals
    from .experiment import (
        Experiment,
        ExperimentConfig,
        ExperimentFinished,
        build_experiment,
        scene_experiment,
    )
    from .interfaces import Controller, GroundTruth, RobotDesired, RobotMeasurement
    from .interfaces import Plant as PlantProtocol
    from .plant.mujoco import MujocoConfig, MujocoPlant
    from .plant.plant import Plant, PlantConfig
    from .plant.sensors import SensorConfig
    from .postures import PostureChoice, find_posture
    from .robots import RobotModel, example_robot_names, load_robot
    from .scene import (
        GraspSpec,
        MotionSpec,
        ObjectSpec,
        RobotSpec,
        Scene,
        SceneSpec,
        build_scene,
        builtin_scene,
        load_scene_spec,
        load_scene_toml,
    )
    from .simulate import RunResult, simulate_continuous, simulate_sampled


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
    "Belief",
    "Controller",
    "ControllerConfig",
    "ControllerError",
    "ControllerNotReset",
    "CoopPinError",
    "DecentralizedController",
    "DesiredSignals",
    "Experiment",
    "ExperimentConfig",
    "ExperimentFinished",
    "FiguresNotDrawn",
    "FrameNotFound",
    "Gains",
    "GraspFrameError",
    "GraspOutOfReach",
    "GraspSpec",
    "GroundTruth",
    "InertiaScaledGains",
    "InitialStateError",
    "InvalidValue",
    "InverseKinematicsFailed",
    "JointNotFound",
    "JointPDController",
    "KernelNotBuilt",
    "LimitExceeded",
    "MeasurementError",
    "MeshNotFound",
    "MimicJoint",
    "MotionFileError",
    "MotionSpec",
    "MujocoConfig",
    "MujocoPlant",
    "NonPhysicalInertia",
    "ObjectNotRigid",
    "ObjectSpec",
    "OutputPathError",
    "OutputWriteError",
    "PlantNotReset",
    "PaperGains",
    "Plant",
    "PlantConfig",
    "PlantProtocol",
    "PostureChoice",
    "PostureOutsideLimits",
    "RobotDesired",
    "RobotLoadError",
    "RobotMeasurement",
    "RobotModel",
    "RobotSpec",
    "RunFolderError",
    "RunResult",
    "RunSummary",
    "SampleTimingError",
    "Scene",
    "SceneError",
    "SceneFileError",
    "SceneSpec",
    "SchedulerUnreachable",
    "SensorConfig",
    "SignalInterrupt",
    "SingularGrasp",
    "SweepError",
    "UnknownRobot",
    "UnsupportedJoint",
    "UrdfParseError",
    "ViewerError",
    "__version__",
    "build_experiment",
    "build_scene",
    "builtin_scene",
    "desired_signals",
    "example_robot_names",
    "find_posture",
    "initial_state",
    "knot_plan",
    "load_robot",
    "load_scene_spec",
    "load_scene_toml",
    "make_controllers",
    "make_pd_controllers",
    "read_run",
    "run_experiment",
    "scene_experiment",
    "simulate_continuous",
    "simulate_sampled",
]
