"""The paper's controllers on the MuJoCo plant against the same run on coop-pin's own plant.

`python benchmarks/mujoco_agreement.py` prints: the paper scenario (6 s) on both plants (maximum
difference of the object trajectories, final object and force errors), the Panda pair (4 s) on
MuJoCo, the solver table (settings x agreement, residual, cost) and the per-step cost of
`advance(1)` on both plants. `--quick` skips the table.

The sampled loop here is written by hand (the library's `simulate_sampled` drives coop-pin's own
plant): at each 1 ms sample, measure, one controller update per robot, set the torques, one step.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from coop_pin.experiment import Experiment, ExperimentConfig, paper_experiment, scene_experiment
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


@dataclass
class LoopLog:
    """What the hand-written loop records per sample (world axes)."""

    t: np.ndarray
    object_pose: np.ndarray  # (N, 7) xyz + quat xyzw
    wrenches: np.ndarray  # (N, m, 6), true
    desired_wrenches: np.ndarray  # (N, m, 6)
    residual: np.ndarray  # (N, m) grasp position residuals [m]
    seconds: float  # wall time of the loop


def run_on_mujoco(experiment: Experiment, config: MujocoConfig | None = None) -> LoopLog:
    """Drive `experiment`'s (fresh) controllers on a MuJoCo plant from its initial state."""
    scene, period = experiment.scene, experiment.config.control_period
    plant = MujocoPlant(scene, config)
    plant.reset(experiment.plant.q, experiment.plant.v, experiment.plant.t)
    steps = max(1, round(period / plant.dt))
    samples = round(experiment.config.duration / period) + 1
    axes = [list(grasp.task_axes) for grasp in scene.grasps]
    m = len(scene.grasps)
    log = LoopLog(
        np.empty(samples), np.empty((samples, 7)), np.empty((samples, m, 6)),
        np.empty((samples, m, 6)), np.empty((samples, m)), 0.0,
    )  # fmt: skip
    start = time.perf_counter()
    for k in range(samples):
        t = experiment.plant.t + k * period
        readings = plant.measure()
        truth = plant.ground_truth()
        desired = experiment.desired(t)
        taus = [
            controller.update(reading.q, reading.wrench_in_world[a], d)
            for controller, reading, d, a in zip(
                experiment.controllers, readings, desired, axes, strict=True
            )
        ]
        log.t[k], log.object_pose[k], log.wrenches[k] = t, truth.object_pose, truth.wrenches
        log.desired_wrenches[k] = [d.wrench for d in desired]
        log.residual[k] = truth.residual_position
        if k < samples - 1:
            plant.set_torques(taus)
            plant.advance(steps)
    log.seconds = time.perf_counter() - start
    return log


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
    reference = paper_experiment(ExperimentConfig(duration=duration))
    start = time.perf_counter()
    result = reference.run()
    pinocchio_seconds = time.perf_counter() - start
    assert result.status == "completed", result.message
    arrays = result.arrays
    log = run_on_mujoco(paper_experiment(ExperimentConfig(duration=duration)), config)
    pose = arrays["object.pose"]
    difference = np.linalg.norm(pose[:, :3] - log.object_pose[:, :3], axis=1)
    desired_pose = arrays["object.pose_d"]
    mujoco_errors = np.linalg.norm(log.object_pose[-1, :3] - desired_pose[-1, :3])
    pinocchio_errors = object_errors(arrays)[0][-1]
    forces = []
    for i, robot in enumerate(reference.scene.robots):
        own = np.linalg.norm(
            arrays[f"{robot.name}.wrench"][-1] - arrays[f"{robot.name}.wrench_d"][-1]
        )
        theirs = np.linalg.norm(log.wrenches[-1, i] - log.desired_wrenches[-1, i])
        forces.append((float(own), float(theirs)))
    return Agreement(
        float(difference.max()),
        (float(pinocchio_errors), float(mujoco_errors)),
        tuple(forces),
        float(log.residual.max()),
        (pinocchio_seconds, log.seconds),
    )


def panda_errors(config: MujocoConfig | None = None, duration: float = 4.0) -> np.ndarray:
    """The Panda pair on MuJoCo: object position error [m] per sample of the last second."""
    scene = build_scene(builtin_scene("panda_pair"))
    experiment = scene_experiment(scene, ExperimentConfig(duration=duration))
    log = run_on_mujoco(experiment, config)
    desired = np.array([experiment.desired.object_motion(float(t)).q[:3] for t in log.t])
    errors = np.linalg.norm(log.object_pose[:, :3] - desired, axis=1)
    return errors[log.t >= log.t[-1] - 1.0]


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
