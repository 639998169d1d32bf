"""What the stability margin costs `coop-pin check`: the margin beside one second of the run.

`python benchmarks/margin.py [--rounds N]`. Per scene, in this process: `experiment_margin`
(the one-sample map linearized every 0.2 s of the motion, its eigenvalues) and, as the
baseline measured in the same run, the sampled loop of one simulated second of the same
experiment (`Experiment.run` with its plan made first, not timed). Medians over the rounds.
"""

from __future__ import annotations

import argparse
import statistics
import time

from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.experiments.design import experiment_margin
from coop_pin.scene import build_scene, builtin_scene

SCENES = ("paper", "panda_pair")


def _timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def margin_times(scene_name: str, rounds: int) -> tuple[float, float, int]:
    """Median seconds of the margin and of 1 s of loop, and the margin's instants."""
    scene = build_scene(builtin_scene(scene_name))
    margins, loops = [], []
    for _ in range(rounds):
        experiment = scene_experiment(scene, ExperimentConfig(duration=1.0, gain_design=False))
        margins.append(_timed(lambda e=experiment: experiment_margin(e)))
        plan = experiment.plan()
        loops.append(_timed(lambda e=experiment, p=plan: e.run(plan=p)))
    margin = experiment_margin(scene_experiment(scene, ExperimentConfig(duration=1.0)))
    return statistics.median(margins), statistics.median(loops), len(margin.times)


def margin_rows(rounds: int) -> list[dict]:
    """One row per scene: the margin's and the loop's medians [s] and the margin's instants."""
    rows = []
    for name in SCENES:
        margin, loop, instants = margin_times(name, rounds)
        rows.append({"scene": name, "margin_s": margin, "instants": instants, "loop_1s_s": loop})
    return rows


def margin_table(rows: list[dict]) -> str:
    """The rows as a Markdown table, the margin's cost as a ratio to 1 s of loop."""
    lines = [
        "| scene | margin [s] | instants | 1 s of loop [s] | margin / 1 s of loop |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['margin_s']:.3f} | {r['instants']} | {r['loop_1s_s']:.3f} | "
            f"{r['margin_s'] / r['loop_1s_s']:.2f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    print(margin_table(margin_rows(args.rounds)))


if __name__ == "__main__":
    main()
