"""The parts of one closed-loop sample, timed in place: where the loop's time goes.

`python benchmarks/loop_parts.py [--seconds S]`. The paper scene's sampled loop is written out
(as `simulate_sampled` runs it: measure, ground truth, the plan's row, the two controller
updates, the torques held, the controllers' log values, the plant's steps) and each part is
timed at every sample; the table gives each part's median over the samples. A run of the same
experiment through `simulate_sampled` (which adds the log row, the divergence check and the
loop's bookkeeping, then the law's signals as `Experiment.run` adds them) is timed beside it;
the difference is the rest. That run takes the Python loop, whose parts these are; the same run
in the compiled loop is the last row.
"""

from __future__ import annotations

import argparse
import contextlib
import time

import numpy as np

from coop_pin.compiled_loop import python_loop
from coop_pin.experiments import ExperimentConfig, paper_experiment
from coop_pin.metrics import add_law_signals
from coop_pin.simulate import simulate_sampled

PARTS = (
    "sensors (plant.measure)",
    "ground truth for the log",
    "the plan's row",
    "two controller updates",
    "torques held (set_torques)",
    "controllers' log values",
    "plant step (RK4)",
)


def part_medians(seconds: float = 3.0) -> dict[str, float]:
    """Median time of each part of a sample [s], and the rest of a sample of the loop."""
    experiment = paper_experiment(ExperimentConfig(duration=seconds))
    plan = experiment.plan()
    plant, controllers = experiment.plant, experiment.controllers
    clock = time.perf_counter
    samples = plan.times.size - 1
    spent = np.zeros((samples, len(PARTS)))
    for k in range(samples):
        t0 = clock()
        readings = plant.measure()
        t1 = clock()
        plant.ground_truth()
        t2 = clock()
        desired = plan.row(k)
        t3 = clock()
        taus = [
            c.update(m.q, m.wrench_in_world, d, t=m.t)
            for c, m, d in zip(controllers, readings, desired, strict=True)
        ]
        t4 = clock()
        plant.set_torques(taus)
        t5 = clock()
        plant.applied_torques()
        for c in controllers:
            c.log_values()
        t6 = clock()
        plant.advance(1)
        t7 = clock()
        spent[k] = np.diff([t0, t1, t2, t3, t4, t5, t6, t7])
    medians = dict(zip(PARTS, np.median(spent, axis=0), strict=True))
    per_sample = {}
    for form in ("python", "compiled"):
        timed = paper_experiment(ExperimentConfig(duration=seconds))
        timed_plan = timed.plan()
        c = timed.config
        with python_loop() if form == "python" else contextlib.nullcontext():
            start = clock()
            result = simulate_sampled(
                timed.plant, timed.controllers, timed.desired, c.duration, c.control_period,
                c.velocity_source, None, timed_plan,
            )  # fmt: skip
            add_law_signals(result.arrays, timed.laws(), timed.theta_true)
            per_sample[form] = (clock() - start) / (timed_plan.times.size - 1)
        assert result.loop == form, result.loop
    rest = per_sample["python"] - sum(medians.values())  # a mean less medians: outliers here
    medians["the rest: log row, checks, the loop, the law's signals"] = rest
    medians["one sample of the loop (Python)"] = per_sample["python"]
    medians["one sample of the compiled loop (the same run)"] = per_sample["compiled"]
    return medians


def parts_table(medians: dict[str, float]) -> str:
    """A markdown table of `part_medians`."""
    lines = ["| part of a closed-loop sample, paper scene | median [us] |", "|---|---|"]
    lines += [f"| {part} | {seconds * 1e6:.1f} |" for part, seconds in medians.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated time per run")
    args = parser.parse_args(argv)
    print(parts_table(part_medians(args.seconds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
