"""Experiments: a scene's settings (`ExperimentConfig`), their assembly, and the run."""

from ..scene.spec import BASELINES, LOOPS, MODES
from .build import build_experiment, experiment, paper_experiment, scene_experiment
from .built import Experiment, ExperimentFinished
from .config import ExperimentConfig

__all__ = [
    "BASELINES",
    "LOOPS",
    "MODES",
    "Experiment",
    "ExperimentConfig",
    "ExperimentFinished",
    "build_experiment",
    "experiment",
    "paper_experiment",
    "scene_experiment",
]
