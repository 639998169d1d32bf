"""Where a whole run's time goes: imports, models, plan, loop, metrics and files.

`python benchmarks/stages.py [--rounds N]`. Each round runs, per scene, a fresh Python process
that does what `coop-pin run SCENE --duration 6 --no-plots` does, timing each stage from inside:
the imports of the command's modules, building the scene and the experiment (models, postures,
controllers, the gain design), the checks `run` makes first, the plan (`Experiment.plan`), the
loop (`Experiment.run` on the plan, with the law's signals added to the log) and the metrics and
the run folder (`run_experiment`'s rest). The interpreter's own start (`python -c pass`) is
timed beside them, and so is the floor no command can go below: `import numpy, pinocchio`
(less the interpreter's start). The results kept by content (`coop_pin.cache`) are in a
folder of this run's own, filled by a first round that is not counted: the rows are a scene's
second and later runs (`against.py` times the first too). Medians over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from commands import compile_bytecode

STAGES = ("interpreter", "imports", "models", "checks", "plan", "loop", "metrics and files")
FLOOR = "of the imports: numpy and pinocchio alone"
SCENES = ("paper", "panda_pair")
DURATION = 6.0

_PROBE = """
import json, sys, time
start = time.perf_counter()
from coop_pin.app.cli import _refused_by_check, single_threaded_blas
single_threaded_blas()  # as the command does, before numpy is imported
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.app.run import run_experiment
from coop_pin.scene import build_scene, load_scene_spec
imported = time.perf_counter()
experiment = scene_experiment(
    build_scene(load_scene_spec(sys.argv[1])), ExperimentConfig(duration=float(sys.argv[2]))
)
built = time.perf_counter()
_refused_by_check(experiment, False)
checked = time.perf_counter()
spent = {"plan": 0.0, "loop": 0.0}
plan, run = experiment.plan, experiment.run

def timed(stage, call):
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return call(*args, **kwargs)
        finally:
            spent[stage] += time.perf_counter() - t
    return wrapper

experiment.plan, experiment.run = timed("plan", plan), timed("loop", run)
run_experiment(experiment, sys.argv[3], plots=False)
done = time.perf_counter()
print(json.dumps({
    "imports": imported - start, "models": built - imported, "checks": checked - built,
    "plan": spent["plan"], "loop": spent["loop"],
    "metrics and files": done - checked - spent["plan"] - spent["loop"],
}))
"""


def _wall(code: str) -> float:
    """Wall time of `python -c CODE` [s]."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - start


def stage_times(rounds: int = 3) -> dict[str, dict[str, float]]:
    """Per scene, the median time of each stage [s] over `rounds` fresh processes (and a floor)."""
    compile_bytecode()  # as installed (`commands.compile_bytecode`)
    samples: dict[str, list[dict[str, float]]] = {scene: [] for scene in SCENES}
    with tempfile.TemporaryDirectory() as tmp:
        env = os.environ | {"COOP_PIN_CACHE": f"{tmp}/cache"}
        for k in range(rounds + 1):  # the first fills the cache: not counted
            for scene in SCENES:
                out = f"{tmp}/{scene}-{k}"
                command = [sys.executable, "-c", _PROBE, scene, str(DURATION), out]
                done = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
                times = json.loads(done.stdout.strip().splitlines()[-1])
                interpreter = _wall("pass")
                floor = _wall("import numpy, pinocchio") - interpreter
                if k:
                    samples[scene].append(times | {"interpreter": interpreter, FLOOR: floor})
    return {
        scene: {stage: statistics.median(s[stage] for s in rows) for stage in (*STAGES, FLOOR)}
        for scene, rows in samples.items()
    }


def stage_table(times: dict[str, dict[str, float]]) -> str:
    """A markdown table: one row per stage, one column per scene, and their sum."""
    lines = [
        f"| stage of `coop-pin run SCENE --duration {DURATION:g} --no-plots` | "
        + " | ".join(f"{scene} [s]" for scene in times)
        + " |",
        "|---" * (len(times) + 1) + "|",
    ]
    for stage in STAGES:
        lines.append(f"| {stage} | " + " | ".join(f"{t[stage]:.3f}" for t in times.values()) + " |")
    total = " | ".join(f"{sum(t[stage] for stage in STAGES):.3f}" for t in times.values())
    lines.append(f"| sum | {total} |")
    lines.append(f"| ({FLOOR}) | " + " | ".join(f"{t[FLOOR]:.3f}" for t in times.values()) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="fresh processes per scene")
    args = parser.parse_args(argv)
    print(stage_table(stage_times(args.rounds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
