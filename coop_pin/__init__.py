"""coop-pin: decentralized output-feedback adaptive control of cooperative robots, on Pinocchio.

Data flows one way: a scene description (`SceneSpec`, a TOML file or a built-in) is built into
models (`build_scene`), which the plant and the per-robot controllers use; runs are logged, and
plots and playback read the logs.
"""

from .exceptions import (
    CoopPinError,
    FrameNotFound,
    InitialStateError,
    JointNotFound,
    KernelNotBuilt,
    MeshNotFound,
    NonPhysicalInertia,
    RobotLoadError,
    SceneError,
    SceneFileError,
    UnknownRobot,
    UnsupportedJoint,
    UrdfParseError,
)
from .robots import RobotModel, example_robot_names, load_robot
from .scene import (
    GraspSpec,
    ObjectSpec,
    RobotSpec,
    Scene,
    SceneSpec,
    build_scene,
    builtin_scene,
    load_scene_toml,
)

__version__ = "0.1.0"

__all__ = [
    "CoopPinError",
    "FrameNotFound",
    "GraspSpec",
    "InitialStateError",
    "KernelNotBuilt",
    "JointNotFound",
    "MeshNotFound",
    "NonPhysicalInertia",
    "ObjectSpec",
    "RobotLoadError",
    "RobotModel",
    "RobotSpec",
    "Scene",
    "SceneError",
    "SceneFileError",
    "SceneSpec",
    "UnknownRobot",
    "UnsupportedJoint",
    "UrdfParseError",
    "__version__",
    "build_scene",
    "builtin_scene",
    "example_robot_names",
    "load_robot",
    "load_scene_toml",
]
