"""A built-in scene's experiment, and its sampled loop run on its plan, for the loop's tests."""

from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.scene import build_scene, builtin_scene
from coop_pin.simulate import simulate_sampled


def experiment(scene: str, **config):
    """A built-in scene's experiment with these `ExperimentConfig` settings."""
    settings = ExperimentConfig(**config)
    if scene == "paper":
        return paper_experiment(settings)
    return scene_experiment(build_scene(builtin_scene(scene)), settings)


def sampled_run(scene: str, planned: bool = True, **config):
    """(result, experiment): `simulate_sampled` on the experiment's plan (or without one)."""
    e = experiment(scene, **config)
    c = e.config
    result = simulate_sampled(
        e.plant, e.controllers, e.desired, c.duration, c.control_period, c.velocity_source,
        None, e.plan() if planned else None,
    )  # fmt: skip
    return result, e
