"""Benchmarks: `make bench` (or `python benchmarks/run.py`). Prints a markdown table, writes JSON.

Medians over repeats after a warm-up; each cost is set beside the bare Pinocchio calls it makes,
timed in the same run (the ratio is what the code adds on top of Pinocchio).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from coop_pin.experiment import ExperimentConfig, paper_experiment
from coop_pin.plant.initial import consistent_state, object_configuration
from coop_pin.plant.plant import Plant, PlantConfig
from coop_pin.plant.statics import gravity_compensation
from coop_pin.scene import build_scene, panda_pair_scene, paper_scene


def median_time(call: Callable[[], object], inner: int, repeats: int = 7, warmup: int = 1) -> float:
    """Median over `repeats` of the mean time of `inner` calls [s]."""
    samples = []
    for k in range(warmup + repeats):
        start = time.perf_counter()
        for _ in range(inner):
            call()
        if k >= warmup:
            samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)


def plant_rows(name: str, scene, state, inner: int) -> list[dict]:
    """One RK4 and one Euler plant step, beside the bare constraintDynamics calls they make."""
    rows = []
    plant = Plant(scene)
    plant.reset(*state)
    plant.set_torques(gravity_compensation(scene, plant.q).torques)
    d = plant.dynamics
    q, v, tau = plant.q.copy(), plant.v.copy(), plant.tau.copy()

    def bare() -> None:
        pin.constraintDynamics(
            d.model, d.data, q, v, tau, d.constraint_models, d.constraint_datas, d.settings
        )

    floor = median_time(bare, inner)
    for integrator, calls in (("rk4", 4), ("euler", 1)):
        p = Plant(scene, PlantConfig(integrator=integrator))
        p.reset(*state)
        p.set_torques(gravity_compensation(scene, p.q).torques)
        step = median_time(p.advance, inner)
        rows.append(
            {
                "what": f"{name}: plant step ({integrator})",
                "median_us": step * 1e6,
                "floor_us": calls * floor * 1e6,
                "ratio": step / (calls * floor),
                "note": f"{calls} x constraintDynamics",
            }
        )
    return rows


def closed_loop_rows(seconds: float) -> list[dict]:
    """The whole sampled closed loop at a 1 ms control period, as a real-time factor."""
    from coop_pin.experiment import scene_experiment

    rows = []
    for name, build in (
        ("paper", lambda c: paper_experiment(c)),
        ("panda_pair", lambda c: scene_experiment(build_scene(panda_pair_scene()), c)),
    ):
        experiment = build(ExperimentConfig(duration=seconds))
        start = time.perf_counter()
        experiment.run()
        per_step = (time.perf_counter() - start) / round(seconds / 1e-3)
        target = 10.0 if name == "paper" else 5.0
        rows.append(
            {
                "what": f"{name}: closed-loop step at 1 ms (controllers, desired, RK4, log)",
                "median_us": per_step * 1e6,
                "floor_us": float("nan"),
                "ratio": float("nan"),
                "note": f"real-time factor {1e-3 / per_step:.2f}x (target >= {target:g}x)",
            }
        )
    return rows


def controller_rows(repeats: int) -> list[dict]:
    """One controller update (Section 3 steps 1-6), median and 99th percentile."""
    from coop_pin.experiment import scene_experiment

    rows = []
    for name, experiment, target in (
        ("paper 3R", paper_experiment(ExperimentConfig(duration=0.01)), 50.0),
        (
            "Panda 7-DOF",
            scene_experiment(build_scene(panda_pair_scene()), ExperimentConfig(duration=0.01)),
            100.0,
        ),
    ):
        controller = experiment.controllers[0]
        reading = experiment.plant.measure()[0]
        desired = experiment.desired(0.0)[0]
        force = reading.wrench_in_world[controller.axes]
        samples = []
        for k in range(repeats + 100):
            start = time.perf_counter()
            controller.update(reading.q, force, desired)
            if k >= 100:
                samples.append(time.perf_counter() - start)
        samples_us = np.array(samples) * 1e6
        rows.append(
            {
                "what": f"controller update, {name}",
                "median_us": float(np.median(samples_us)),
                "floor_us": float("nan"),
                "ratio": float("nan"),
                "note": f"p99 {np.percentile(samples_us, 99):.1f} us (target p99 <= {target:g} us)",
            }
        )
    return rows


def html_rows(tmp: Path) -> list[dict]:
    """Export of the paper run's playback: size and time."""
    from coop_pin.run import run_experiment
    from coop_pin.viewer.playback import export_html

    folder = tmp / "paper"
    run_experiment(paper_experiment(ExperimentConfig(duration=6.0)), folder, plots=False)
    start = time.perf_counter()
    export = export_html(folder, tmp / "paper.html")
    seconds = time.perf_counter() - start
    return [
        {
            "what": "HTML export of the paper run (6 s, 354 frames)",
            "median_us": seconds * 1e6,
            "floor_us": float("nan"),
            "ratio": float("nan"),
            "note": f"{export.size_bytes / 1e6:.2f} MB (limit 5 MB)",
        }
    ]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; print the table; write benchmarks/results.json."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer iterations")
    parser.add_argument("--json", default=str(Path(__file__).with_name("results.json")))
    args = parser.parse_args(argv)
    inner = 50 if args.quick else 300
    paper = build_scene(paper_scene())
    paper_state = consistent_state(
        paper, object_configuration(paper, (1.25, 1.0, 0.0), (0, 0, 0)), np.zeros(3)
    )
    panda = build_scene(panda_pair_scene())
    panda_state = consistent_state(
        panda, object_configuration(panda, (0.0, 0.0, 0.4), (0, 0, 0)), np.zeros(6)
    )
    rows = plant_rows("paper", paper, paper_state, inner)
    rows += plant_rows("panda_pair", panda, panda_state, inner)
    rows += controller_rows(300 if args.quick else 2000)
    rows += closed_loop_rows(0.2 if args.quick else 1.0)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        rows += html_rows(Path(tmp))
    machine = f"{platform.machine()}, python {platform.python_version()}, pin {pin.__version__}"
    print(f"machine: {machine}")
    print("| what | median [us] | floor [us] | ratio | note |")
    print("|---|---|---|---|---|")
    for r in rows:
        cells = f"{r['median_us']:.1f} | {r['floor_us']:.1f} | {r['ratio']:.2f}"
        print(f"| {r['what']} | {cells} | {r['note']} |")
    Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
