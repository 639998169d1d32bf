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


def closed_loop_rows(inner: int) -> list[dict]:
    """The whole sampled closed loop of the paper scene at a 1 ms control period."""
    experiment = paper_experiment(ExperimentConfig(duration=inner * 1e-3))
    start = time.perf_counter()
    experiment.run()
    wall = time.perf_counter() - start
    per_step = wall / inner
    return [
        {
            "what": "paper: closed-loop step (2 controllers + RK4 + log), 1 ms",
            "median_us": per_step * 1e6,
            "floor_us": float("nan"),
            "ratio": float("nan"),
            "note": f"real-time factor {1e-3 / per_step:.2f}x",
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
    rows += closed_loop_rows(1000 if not args.quick else 200)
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
