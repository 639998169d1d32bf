"""Run an experiment and write its folder: trajectory.npz, metadata.json, metrics.json, figures."""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._version import __version__
from .control.decentralized import DecentralizedController
from .experiment import Experiment
from .log import strict_json, write_json, write_npz
from .metrics import compute_metrics
from .scene import friction_vector


@dataclass(frozen=True)
class RunSummary:
    """Where a run was written, how it ended, and its metrics."""

    folder: Path
    status: str
    message: str
    metrics: dict[str, Any]


def metadata(experiment: Experiment) -> dict[str, Any]:
    """The scene and settings as run (JSON-ready)."""
    scene, config = experiment.scene, experiment.config
    robots = []
    for i, (robot, controller) in enumerate(zip(scene.robots, experiment.controllers, strict=True)):
        start = scene.robot_v_index[i]
        law = (
            {
                "gains": {
                    k: np.asarray(v).tolist()
                    for k, v in dataclasses.asdict(controller.gains).items()
                },
                "parameter_names": controller.regressor.names,
                "theta_true": experiment.theta_true[i].tolist(),
                "theta_hat_initial": controller.theta_hat_0.tolist(),
            }
            if isinstance(controller, DecentralizedController)
            else {}
        )
        robots.append(
            {
                "controller": type(controller).__name__,
                "name": robot.name,
                "urdf": str(Path(robot.urdf_path).resolve()),
                "base_position": robot.base_placement.translation.tolist(),
                "base_rotation": robot.base_placement.rotation.tolist(),
                "grasp_frame": robot.grasp_frame,
                "grasp_type": scene.grasps[i].type,
                "task_axes": list(scene.grasps[i].task_axes),
                "true_friction": friction_vector(scene)[start : start + robot.nq].tolist(),
            }
            | law
        )
    return {
        "package_version": __version__,
        "scene": scene.spec.name,
        "scene_spec": portable_spec(dataclasses.asdict(scene.spec)),
        "object_urdf": str(Path(scene.object.urdf_path).resolve()),
        "object_root_joint": scene.object.root_joint,
        "gravity": list(scene.spec.gravity),
        "robots": robots,
        "mode": config.mode,
        "loop": config.loop,
        "literal_forces": config.literal_forces,
        "baseline": config.baseline,
        "duration": config.duration,
        "control_period": config.control_period,
        "simulator": config.simulator,
        "plant_step": config.plant.dt,
        "integrator": config.plant.integrator,
        "baumgarte": dataclasses.asdict(config.plant.baumgarte),
        "sensors": dataclasses.asdict(config.plant.sensors),
        "internal_force": experiment.desired.internal_force,
        "parameter_scale": config.parameter_scale,
        "object_offset": list(config.object_offset),
        "seed": config.plant.sensors.seed,
    }


def portable_spec(spec: dict[str, Any]) -> dict[str, Any]:
    """A scene spec (`dataclasses.asdict`) whose file paths are absolute.

    A source that names an existing file (relative to the working directory, as the scene was
    built) and the `package_dirs` become absolute, so that `plot` and `play` rebuild the scene
    from any directory; shipped and example-robot-data names stay names.
    """

    def absolute(source: str) -> str:
        path = Path(source).expanduser()
        return str(path.resolve()) if path.is_file() else source

    spec = dict(spec)
    spec["object"] = dict(spec["object"], source=absolute(spec["object"]["source"]))
    spec["robots"] = [
        dict(
            r,
            source=absolute(r["source"]),
            package_dirs=[str(Path(d).expanduser().resolve()) for d in r["package_dirs"]],
        )
        for r in spec["robots"]
    ]
    return spec


def progress_printer(duration: float, stream: Any = sys.stderr) -> Callable[[float], None]:
    """A progress line: simulated time and the real-time factor, refreshed every 0.25 s."""
    start = time.perf_counter()
    last = [0.0]

    def show(t: float) -> None:
        now = time.perf_counter()
        if now - last[0] < 0.25 and t < duration - 1e-9:
            return
        last[0] = now
        elapsed = max(now - start, 1e-9)
        filled = int(30 * min(t / duration, 1.0))
        stream.write(
            f"\r[{'#' * filled}{'.' * (30 - filled)}] t = {t:6.3f} / {duration:.3f} s, "
            f"{t / elapsed:5.2f}x real time"
        )
        stream.flush()

    return show


def run_experiment(
    experiment: Experiment,
    folder: Path | str,
    plots: bool = True,
    progress: Callable[[float], None] | None = None,
) -> RunSummary:
    """Simulate, then write the run folder (also after a divergence or Ctrl-C)."""
    experiment.check_path()  # a path out of reach fails here, before the run and its folder
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    described = metadata(experiment)  # before the run: paths resolve against today's directory
    started = time.perf_counter()
    result = experiment.run(progress)
    wall = time.perf_counter() - started
    names = [r.name for r in experiment.scene.robots]
    write_npz(folder / "trajectory.npz", result.arrays)
    meta = described | {
        "status": result.status,
        "message": result.message,
        "wall_time": wall,
        "samples": int(result.arrays["t"].size),
    }
    write_json(folder / "metadata.json", meta)
    metrics = compute_metrics(result.arrays, names) if result.arrays["t"].size else {}
    metrics = strict_json(metrics | {"status": result.status})  # as on disk: undefined is None
    write_json(folder / "metrics.json", metrics)
    if plots and result.arrays["t"].size > 1:
        from .plots import write_figures

        write_figures(result.arrays, names, folder)
    return RunSummary(folder, result.status, result.message, metrics)
