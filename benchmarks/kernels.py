"""What each compiled kernel saves: the closed-loop step with every kernel, and with each one off.

`python benchmarks/kernels.py` runs, for the paper scene and the Panda pair, one process per
configuration (the kernels are chosen at import: `COOP_PIN_NO_KERNELS`), each timing a 2 s
sampled run on its plan (median of 3 after a warm-up run); the configurations are interleaved
over `--rounds` rounds (default 3) and the table gives each one's median over the rounds: the
loop step [us] and what switching that kernel off costs, relative to the step with all kernels.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

CONFIGURATIONS = ("", "law", "step", "row")


def _measure(scene: str, seconds: float = 2.0, repeats: int = 3) -> float:
    """Median loop step [s] of the scene's sampled run on its plan (this process's kernels)."""
    from coop_pin.experiment import ExperimentConfig, scene_experiment
    from coop_pin.scene import build_scene, builtin_scene

    built = build_scene(builtin_scene(scene))
    config = ExperimentConfig(duration=seconds)
    plan = scene_experiment(built, config).plan()
    steps, samples = round(seconds / config.control_period), []
    for k in range(repeats + 1):
        experiment = scene_experiment(built, config)
        start = time.perf_counter()
        experiment.run(plan=plan)
        if k:
            samples.append((time.perf_counter() - start) / steps)
    return statistics.median(samples)


def _child(scene: str, off: str) -> float:
    env = os.environ | {"COOP_PIN_NO_KERNELS": off}
    done = subprocess.run(
        [sys.executable, __file__, "--child", scene], env=env, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    return float(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        print(json.dumps(_measure(sys.argv[2])))
        return
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
    print("| scene | kernel switched off | loop step [us] | cost of switching it off |")
    print("|---|---|---|---|")
    for scene in ("paper", "panda_pair"):
        samples: dict[str, list[float]] = {off: [] for off in CONFIGURATIONS}
        for _ in range(rounds):
            for off in CONFIGURATIONS:
                samples[off].append(_child(scene, off))
        steps = {off: statistics.median(values) for off, values in samples.items()}
        for off, step in steps.items():
            label = off or "none (all kernels)"
            extra = "" if not off else f"{100 * (step / steps[''] - 1):+.1f} %"
            print(f"| {scene} | {label} | {1e6 * step:.1f} | {extra} |", flush=True)


if __name__ == "__main__":
    main()
