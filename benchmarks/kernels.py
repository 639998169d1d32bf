"""What each compiled kernel saves: the loop step and the plan with every kernel, and each one off.

`python benchmarks/kernels.py` runs, for the paper scene and the Panda pair, one process per
configuration (the kernels are chosen at import: `COOP_PIN_NO_KERNELS`), each timing a 2 s
sampled run on its plan (median of 3 after a warm-up run) and the plan of a 6 s run (median of
3 after a warm-up); the configurations are interleaved over `--rounds` rounds (default 3) and
the table gives each one's median over the rounds: the loop step [us], the plan [ms], and what
switching that kernel off costs each, relative to every kernel on.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

CONFIGURATIONS = ("", "law", "step", "row", "plan")


def _measure(scene: str, seconds: float = 2.0, repeats: int = 3) -> tuple[float, float]:
    """Medians: the loop step of the scene's run of `seconds` on its plan, and a 6 s run's plan.

    With this process's kernels.
    """
    from coop_pin.experiments import ExperimentConfig, scene_experiment
    from coop_pin.scene import build_scene, builtin_scene

    built = build_scene(builtin_scene(scene))
    config = ExperimentConfig(duration=seconds)
    first = scene_experiment(built, config)
    plan = first.plan()
    steps, samples, plans = round(seconds / first.config.period), [], []
    for k in range(repeats + 1):
        experiment = scene_experiment(built, config)
        start = time.perf_counter()
        experiment.run(plan=plan)
        if k:
            samples.append((time.perf_counter() - start) / steps)
        experiment = scene_experiment(built, ExperimentConfig(duration=6.0))
        start = time.perf_counter()
        experiment.plan()
        if k:
            plans.append(time.perf_counter() - start)
    return statistics.median(samples), statistics.median(plans)


def _child(scene: str, off: str) -> tuple[float, float]:
    env = os.environ | {"COOP_PIN_NO_KERNELS": off}
    done = subprocess.run(
        [sys.executable, __file__, "--child", scene], env=env, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    step, plan = json.loads(done.stdout.strip().splitlines()[-1])
    return float(step), float(plan)


def _cost(value: float, base: float, off: str) -> str:
    return "" if not off else f"{100 * (value / base - 1):+.1f} %"


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        print(json.dumps(_measure(sys.argv[2])))
        return
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
    print("| scene | kernel switched off | loop step [us] | its cost | 6 s plan [ms] | its cost |")
    print("|---|---|---|---|---|---|")
    for scene in ("paper", "panda_pair"):
        samples: dict[str, list[tuple[float, float]]] = {off: [] for off in CONFIGURATIONS}
        for _ in range(rounds):
            for off in CONFIGURATIONS:
                samples[off].append(_child(scene, off))
        steps = {off: statistics.median(v[0] for v in values) for off, values in samples.items()}
        plans = {off: statistics.median(v[1] for v in values) for off, values in samples.items()}
        for off in CONFIGURATIONS:
            label = off or "none (all kernels)"
            step, plan = steps[off], plans[off]
            print(
                f"| {scene} | {label} | {1e6 * step:.1f} | {_cost(step, steps[''], off)}"
                f" | {1e3 * plan:.0f} | {_cost(plan, plans[''], off)} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
