"""Scenes: description as data (spec), the TOML file format, built-in scenes, and model building."""

from pathlib import Path

from .build import (
    Grasp,
    ObjectModel,
    Scene,
    build_scene,
    friction_vector,
    placement,
    validate_spec,
)
from .builtin import BUILTIN_SCENES, builtin_scene, panda_pair_scene, paper_scene
from .spec import (
    ControlSpec,
    GraspSpec,
    MotionSpec,
    ObjectSpec,
    PlantSpec,
    RobotSpec,
    SceneSpec,
    TrackingSpec,
    UncertaintySpec,
)
from .toml import load_scene_toml, parse_scene_toml


def load_scene_spec(name_or_path: str) -> SceneSpec:
    """A built-in scene by name, or a scene TOML file by path."""
    if name_or_path in BUILTIN_SCENES:
        return builtin_scene(name_or_path)
    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        return load_scene_toml(name_or_path)
    return builtin_scene(name_or_path)


__all__ = [
    "BUILTIN_SCENES",
    "ControlSpec",
    "Grasp",
    "GraspSpec",
    "MotionSpec",
    "ObjectModel",
    "ObjectSpec",
    "PlantSpec",
    "RobotSpec",
    "Scene",
    "SceneSpec",
    "TrackingSpec",
    "UncertaintySpec",
    "build_scene",
    "builtin_scene",
    "friction_vector",
    "load_scene_spec",
    "load_scene_toml",
    "panda_pair_scene",
    "paper_scene",
    "parse_scene_toml",
    "placement",
    "validate_spec",
]
