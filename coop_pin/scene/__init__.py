"""Scenes: description as data (spec), the TOML file format, built-in scenes, and model building."""

from .build import Grasp, ObjectModel, Scene, build_scene, placement, validate_spec
from .builtin import BUILTIN_SCENES, builtin_scene, panda_pair_scene, paper_scene
from .spec import GraspSpec, MotionSpec, ObjectSpec, RobotSpec, SceneSpec
from .toml import load_scene_toml, parse_scene_toml

__all__ = [
    "BUILTIN_SCENES",
    "Grasp",
    "GraspSpec",
    "MotionSpec",
    "ObjectModel",
    "ObjectSpec",
    "RobotSpec",
    "Scene",
    "SceneSpec",
    "build_scene",
    "builtin_scene",
    "load_scene_toml",
    "panda_pair_scene",
    "paper_scene",
    "parse_scene_toml",
    "placement",
    "validate_spec",
]
