"""A library session's build, plan and run on one BLAS thread (coop-pin's) against two.

`python benchmarks/blas_threads.py [--rounds N]` runs, per scene, fresh processes that import
numpy first (as a notebook does, so OPENBLAS_NUM_THREADS set later is too late), then build a
6 s experiment, plan and run it, timing each: with coop-pin's limit (`coop_pin.app.blas`), with
OPENBLAS_NUM_THREADS=1 set before (what `coop-pin` does), and with OPENBLAS_NUM_THREADS=2, a
number the user chose, which coop-pin leaves as it is (what every library session had before
the limit, on 2 cores). Interleaved over the rounds (default 5); medians. `--busy` keeps every
core busy meanwhile (one spinning process per core), as a sweep's other workers or the user's
other work do: that is when a second BLAS thread costs, waiting for a core.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

from commands import compile_bytecode

_PROBE = """
import json, sys, time
import numpy
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.scene import build_scene, load_scene_spec
start = time.perf_counter()
experiment = scene_experiment(
    build_scene(load_scene_spec(sys.argv[1])), ExperimentConfig(duration=6.0)
)
built = time.perf_counter()
plan = experiment.plan()
planned = time.perf_counter()
experiment.run(plan=plan)
done = time.perf_counter()
print(json.dumps({"build": built - start, "plan": planned - built, "run": done - planned}))
"""
SETTINGS = {  # the variable's value in the child (None: unset, coop-pin limits)
    "one (coop-pin's limit)": None,
    "one (OPENBLAS_NUM_THREADS=1)": "1",
    "two (OPENBLAS_NUM_THREADS=2)": "2",
}
STAGES = ("build", "plan", "run")


def _child(scene: str, threads: str | None) -> dict[str, float]:
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = threads
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, scene], env=env, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--busy", action="store_true", help="keep every core busy meanwhile")
    arguments = parser.parse_args()
    compile_bytecode()
    spin = [sys.executable, "-c", "while True: pass"]
    cores = os.cpu_count() or 1
    spinners = [subprocess.Popen(spin) for _ in range(cores)] if arguments.busy else []
    try:
        _table(arguments.rounds)
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


def _table(rounds: int) -> None:
    print("| scene | BLAS threads | build [s] | plan [s] | run [s] |")
    print("|---|---|---|---|---|")
    for scene in ("paper", "panda_pair"):
        samples: dict[str, list[dict[str, float]]] = {name: [] for name in SETTINGS}
        for _ in range(rounds):
            for name, setting in SETTINGS.items():
                samples[name].append(_child(scene, setting))
        for name, values in samples.items():
            medians = [statistics.median(v[stage] for v in values) for stage in STAGES]
            cells = " | ".join(f"{m:.3f}" for m in medians)
            print(f"| {scene} | {name} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
