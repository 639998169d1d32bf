"""The plan from knots against the exact plan: cost per sample and error per field (theory §4.9).

`python benchmarks/plan.py [--spacing 20] [--tolerance 1e-10]` prints, for Section V's 6 s run
and the Panda pair's 3.5 s, the plan's cost per sample (the exact plan timed first, then the plan
from knots, from the same desired signals, in the same process) and, per field, the largest
error over every sample beside the largest bound the plan's own check gave.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from coop_pin.desired.knots import TOLERANCE, knot_plan
from coop_pin.desired.table import tabulate
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.scene import build_scene, panda_pair_scene

FIELDS = ("q", "dq", "ddq", "translation", "rotation", "dp", "ddp", "force", "wrench")


def experiments() -> dict:
    """The scenes measured, each with its run's duration."""
    return {
        "paper": paper_experiment(ExperimentConfig(duration=6.0)),
        "panda_pair": scene_experiment(
            build_scene(panda_pair_scene()), ExperimentConfig(duration=3.5)
        ),
    }


def errors(fast, exact) -> dict[str, float]:
    """The largest error of each field over the samples and robots (quaternions up to sign)."""
    out = {
        name: max(
            float(np.abs(a[name] - b[name]).max())
            for a, b in zip(fast.robots, exact.robots, strict=True)
        )
        for name in FIELDS
    }
    got, want = fast.object_reference, exact.object_reference
    flip = np.minimum(np.abs(got[:, 3:7] - want[:, 3:7]), np.abs(got[:, 3:7] + want[:, 3:7]))
    out["pose"] = max(float(np.abs(got[:, :3] - want[:, :3]).max()), float(flip.max()))
    out["velocity"] = float(np.abs(got[:, 7:] - want[:, 7:]).max())
    return out


def measure(name: str, experiment, spacing: int | None, tolerance: float) -> None:
    """Print one scene's costs and errors."""
    c = experiment.config
    samples = round(c.duration / c.control_period) + 1
    times = experiment.plant.t + c.control_period * np.arange(samples)
    exact_desired, fast_desired = experiment.desired.fresh(), experiment.desired.fresh()
    start = time.perf_counter()
    exact = tabulate(exact_desired, times)
    exact_s = (time.perf_counter() - start) / times.size
    start = time.perf_counter()
    fast = knot_plan(fast_desired, times, spacing, tolerance)
    fast_s = (time.perf_counter() - start) / times.size
    print(
        f"\n{name}: {times.size} samples, {fast.knots.size} knots; per sample: exact "
        f"{exact_s * 1e6:.1f} us, from knots {fast_s * 1e6:.1f} us ({fast_s / exact_s:.3f}x)"
    )
    print("| field | largest error | largest bound |")
    print("|---|---|---|")
    for field, error in errors(fast.table, exact).items():
        print(f"| {field} | {error:.2e} | {fast.error_estimate[field].max():.2e} |")


def main() -> None:
    """Measure every scene with the settings of the command line."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--spacing", type=int, default=None, help="samples between knots (default: 20 ms)"
    )
    parser.add_argument("--tolerance", type=float, default=TOLERANCE, help="on q [rad]")
    args = parser.parse_args()
    for name, experiment in experiments().items():
        measure(name, experiment, args.spacing, args.tolerance)


if __name__ == "__main__":
    main()
