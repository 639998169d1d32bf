"""The generic and the fused sampled loop on the same build, for the tests that compare them."""

from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.scene import build_scene, builtin_scene
from coop_pin.simulate import _FusedLoop, simulate_sampled


def experiment(scene: str, **config):
    """A built-in scene's experiment with these `ExperimentConfig` settings."""
    settings = ExperimentConfig(**config)
    if scene == "paper":
        return paper_experiment(settings)
    return scene_experiment(build_scene(builtin_scene(scene)), settings)


def both_loops(scene: str, **config):
    """(generic, fused) results and experiments of the same build."""
    out = []
    for fused in (False, None):
        e = experiment(scene, **config)
        assert _FusedLoop.fits(e.plant, e.controllers)
        c = e.config
        result = simulate_sampled(
            e.plant, e.controllers, e.desired, c.duration, c.control_period, c.velocity_source,
            None, e.plan(), fused=fused,
        )  # fmt: skip
        out.append((result, e))
    return out
