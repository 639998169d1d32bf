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
"""

from ._version import __version__
from .control.baselines import JointPDController
from .control.belief import Belief
from .control.decentralized import DecentralizedController
from .control.factory import ControllerConfig, make_controllers, make_pd_controllers
from .control.gains import Gains
from .control.policies import InertiaScaledGains, PaperGains
from .desired.motion import desired_signals, initial_state
from .desired.signals import DesiredSignals
from .exceptions import (
    ControllerError,
    ControllerNotReset,
    CoopPinError,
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
from .experiment import (
    Experiment,
    ExperimentConfig,
    ExperimentFinished,
    build_experiment,
    scene_experiment,
)
from .interfaces import Controller, GroundTruth, RobotDesired, RobotMeasurement
from .interfaces import Plant as PlantProtocol
from .log import read_run
from .plant.plant import Plant, PlantConfig
from .plant.sensors import SensorConfig
from .postures import PostureChoice, find_posture
from .robots import RobotModel, example_robot_names, load_robot
from .run import RunSummary, run_experiment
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


def __getattr__(name: str):
    """`MujocoPlant` and `MujocoConfig` load MuJoCo (an optional extra) when first asked for."""
    if name in ("MujocoPlant", "MujocoConfig"):
        from .plant import mujoco

        return getattr(mujoco, name)
    raise AttributeError(f"module 'coop_pin' has no attribute '{name}'")


__all__ = [
    "Belief",
    "Controller",
    "ControllerConfig",
    "ControllerError",
    "ControllerNotReset",
    "CoopPinError",
    "DecentralizedController",
    "DesiredSignals",
    "PostureChoice",
    "find_posture",
    "Experiment",
    "ExperimentConfig",
    "ExperimentFinished",
    "FrameNotFound",
    "Gains",
    "GraspFrameError",
    "GraspSpec",
    "GroundTruth",
    "InertiaScaledGains",
    "InitialStateError",
    "GraspOutOfReach",
    "PostureOutsideLimits",
    "SingularGrasp",
    "InverseKinematicsFailed",
    "InvalidValue",
    "JointNotFound",
    "JointPDController",
    "KernelNotBuilt",
    "LimitExceeded",
    "MeasurementError",
    "MeshNotFound",
    "MotionFileError",
    "MimicJoint",
    "MotionSpec",
    "MujocoConfig",
    "MujocoPlant",
    "NonPhysicalInertia",
    "ObjectNotRigid",
    "ObjectSpec",
    "OutputPathError",
    "OutputWriteError",
    "PaperGains",
    "Plant",
    "PlantConfig",
    "PlantProtocol",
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
    "SweepError",
    "SignalInterrupt",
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
    "initial_state",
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
