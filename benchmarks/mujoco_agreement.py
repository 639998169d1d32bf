"""The paper's controllers on the MuJoCo plant against the same run on coop-pin's own plant.

`python benchmarks/mujoco_agreement.py` prints: the paper scenario (6 s) on both plants (maximum
difference of the object trajectories, final object and force errors), the Panda pair (4 s) on
MuJoCo, the solver table (settings x agreement, residual, cost) and the per-step cost of
`advance(1)` on both plants. `--quick` skips the table.

Both runs go through the library's sampled loop (`coop-pin run paper --plant mujoco` is the
same from the shell): the same factory controllers, plan and initial state on either plant.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.metrics import object_errors
from coop_pin.plant.mujoco import MujocoConfig, MujocoPlant
from coop_pin.plant.statics import gravity_compensation
from coop_pin.scene import build_scene, builtin_scene

SETTINGS: dict[str, MujocoConfig] = {
    "RK4, stiff (default)": MujocoConfig(),
    "RK4, MuJoCo default solref/solimp": MujocoConfig(
        solref=(0.02, 1.0), solimp=(0.9, 0.95, 0.001, 0.5, 2.0)
    ),
    "RK4, stiff, 0.5 ms step, solref 0.001": MujocoConfig(dt=5e-4, solref=(0.001, 1.0)),
    "implicitfast, stiff": MujocoConfig(integrator="implicitfast"),
    "Euler, stiff": MujocoConfig(integrator="Euler"),
}


def run_on_mujoco(config: ExperimentConfig, mujoco: MujocoConfig | None = None, scene=None):
    """The experiment of `config` (the paper's, or `scene`'s) on a MuJoCo plant: RunResult, seconds.

    The same factory controllers, plan and initial state as on coop-pin's plant; the library's
    sampled loop drives it (`simulate_sampled` through `Experiment.run`).
    """
    experiment = (
        paper_experiment(replace(config, simulator="mujoco"))
        if scene is None
        else scene_experiment(scene, replace(config, simulator="mujoco"))
    )
    if mujoco is not None:  # other solver settings than the experiment's defaults
        plant = MujocoPlant(experiment.scene, mujoco)
        plant.reset(experiment.plant.q, experiment.plant.v, experiment.plant.t)  # type: ignore[attr-defined]
        experiment.plant = plant
    start = time.perf_counter()
    result = experiment.run()
    return result, time.perf_counter() - start


@dataclass(frozen=True)
class Agreement:
    """MuJoCo run against coop-pin's run of the same experiment."""

    max_object_difference: float  # [m], object position over the run
    object_error_final: tuple[float, float]  # [m] (coop-pin, MuJoCo), against the desired pose
    force_error_final: tuple[tuple[float, float], ...]  # [N] per robot (coop-pin, MuJoCo)
    residual_max: float  # [m] MuJoCo's worst grasp residual
    seconds: tuple[float, float]  # wall time of the runs (coop-pin, MuJoCo) [s]


def compare_paper(config: MujocoConfig | None = None, duration: float = 6.0) -> Agreement:
    """The paper scenario on both plants."""
    settings = ExperimentConfig(duration=duration)
    start = time.perf_counter()
    result = paper_experiment(settings).run()
    pinocchio_seconds = time.perf_counter() - start
    mujoco, mujoco_seconds = run_on_mujoco(settings, config)
    for run in (result, mujoco):
        assert run.status == "completed", run.message
    ours, theirs = result.arrays, mujoco.arrays
    difference = np.linalg.norm(ours["object.pose"][:, :3] - theirs["object.pose"][:, :3], axis=1)
    forces = []
    for name in ("robot1", "robot2"):
        errors = [
            float(np.linalg.norm(a[f"{name}.wrench"][-1] - a[f"{name}.wrench_d"][-1]))
            for a in (ours, theirs)
        ]
        forces.append((errors[0], errors[1]))
    return Agreement(
        float(difference.max()),
        (float(object_errors(ours)[0][-1]), float(object_errors(theirs)[0][-1])),
        tuple(forces),
        float(theirs["residual.position"].max()),
        (pinocchio_seconds, mujoco_seconds),
    )


def panda_errors(config: MujocoConfig | None = None, duration: float = 4.0) -> np.ndarray:
    """The Panda pair on MuJoCo: object position error [m] per sample of the last second."""
    scene = build_scene(builtin_scene("panda_pair"))
    result, _ = run_on_mujoco(ExperimentConfig(duration=duration), config, scene)
    assert result.status == "completed", result.message
    t = result.arrays["t"]
    return object_errors(result.arrays)[0][t >= t[-1] - 1.0]


def median_step_cost(advance: Callable[[], None], inner: int = 200, repeats: int = 7) -> float:
    """Median over `repeats` of the mean time of `inner` calls [s] (one warm-up)."""
    samples = []
    for k in range(repeats + 1):
        start = time.perf_counter()
        for _ in range(inner):
            advance()
        if k:
            samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)


def step_costs(config: MujocoConfig | None = None) -> tuple[float, float]:
    """Median cost of `advance(1)` [s]: (coop-pin's plant, MuJoCo), paper scene, held still."""
    experiment = paper_experiment(ExperimentConfig(duration=1.0))
    pinocchio_plant = experiment.plant
    mujoco_plant = MujocoPlant(experiment.scene, config)
    mujoco_plant.reset(pinocchio_plant.q, pinocchio_plant.v)
    torques = gravity_compensation(experiment.scene, pinocchio_plant.q).torques
    pinocchio_plant.set_torques(torques)
    mujoco_plant.set_torques(torques)
    return median_step_cost(pinocchio_plant.advance), median_step_cost(mujoco_plant.advance)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="default settings only")
    args = parser.parse_args()
    settings = {"RK4, stiff (default)": MujocoConfig()} if args.quick else SETTINGS
    print(
        "| settings | max object difference [m] | final object error coop-pin / MuJoCo [m] "
        "| final force error per robot [N] | grasp residual max [m] | advance(1) [us] |"
    )
    print("|---|---|---|---|---|---|")
    for name, config in settings.items():
        agreement = compare_paper(config)
        _, mujoco_cost = step_costs(config)
        forces = ", ".join(f"{a:.4f} / {b:.4f}" for a, b in agreement.force_error_final)
        own, theirs = agreement.object_error_final
        print(
            f"| {name} | {agreement.max_object_difference:.2e} | {own:.3e} / {theirs:.3e} "
            f"| {forces} | {agreement.residual_max:.1e} | {1e6 * mujoco_cost:.1f} |"
        )
    print(f"\nrun times (coop-pin, MuJoCo loop) [s]: {agreement.seconds}")
    pinocchio_cost, mujoco_cost = step_costs()
    print(
        f"advance(1), paper scene, medians: coop-pin RK4 {1e6 * pinocchio_cost:.1f} us, "
        f"MuJoCo RK4 {1e6 * mujoco_cost:.1f} us"
    )
    start = time.perf_counter()
    last_second = panda_errors()
    print(
        f"Panda pair on MuJoCo, object position error over the last second: max "
        f"{last_second.max():.2e} m, final {last_second[-1]:.2e} m "
        f"({time.perf_counter() - start:.1f} s)"
    )


if __name__ == "__main__":
    main()
