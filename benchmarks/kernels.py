"""What each compiled form saves (the loop, the law's step): the loop step, the plan, the run.

The configurations: everything compiled; the compiled loop off ("loop": the Python loop, with the
law's compiled step); both off ("loop,law": the numpy forms). The compiled loop runs only
controllers whose law is compiled, so "law" alone also runs the Python loop.

`python benchmarks/kernels.py [--rounds N]` runs, for the paper scene and the Panda pair, one
process per configuration (the kernels are chosen at import: `COOP_PIN_NO_KERNELS`), each
timing a 2 s sampled run on its plan (median of 3 after a warm-up run) and the plan of a 6 s run
(median of 3 after a warm-up); then the whole command `coop-pin run SCENE --duration 6
--no-plots`, from outside, with the same kernels. The configurations are interleaved over the
rounds (default 3) and the table gives each one's median over the rounds, and what switching
that kernel (or those kernels) off costs relative to every kernel on.

Each is CPU time (the process's, one BLAS thread as the command sets it): on a shared machine
another process's load lengthens the wall times by far more than a kernel saves. The whole
command's wall time is given beside it.

`--interleaved` measures in one process instead, the configurations alternating run by run
(each kernel switched off by putting its numpy form in its module's place, as
`COOP_PIN_NO_KERNELS` does at import): a 6 s run's plan and its loop on it, `--rounds` times
each, wall time; the table gives the medians, and what switching off costs relative to every
kernel on in the same rounds. Load that comes and goes falls on every configuration alike.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

CONFIGURATIONS = ("", "loop", "loop,law")
ONE_THREAD = {name: "1" for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}
COLUMNS = ("loop step [us]", "6 s plan [ms]", "whole run, CPU [s]", "whole run, wall [s]")
SCALES = (1e6, 1e3, 1.0, 1.0)


def _measure(scene: str, seconds: float = 2.0, repeats: int = 3) -> tuple[float, float]:
    """CPU medians: a loop step of the scene's run of `seconds` on its plan, a 6 s run's plan.

    With this process's kernels.
    """
    from coop_pin.experiments import ExperimentConfig, scene_experiment
    from coop_pin.scene import build_scene, builtin_scene

    built = build_scene(builtin_scene(scene))
    config = ExperimentConfig(duration=seconds)
    first = scene_experiment(built, config)
    plan = first.plan()
    steps, samples, plans = round(seconds / first.config.period), [], []
    clock = time.process_time
    for k in range(repeats + 1):
        experiment = scene_experiment(built, config)
        start = clock()
        experiment.run(plan=plan)
        if k:
            samples.append((clock() - start) / steps)
        experiment = scene_experiment(built, ExperimentConfig(duration=6.0))
        start = clock()
        experiment.plan()
        if k:
            plans.append(clock() - start)
    return statistics.median(samples), statistics.median(plans)


def _numpy_forms(off: str) -> list[tuple[object, str, object]]:
    """(module, name, numpy form) for each kernel named in `off` (comma-separated)."""
    from coop_pin import kernels
    from coop_pin.control import sampled

    forms = {
        "law": [(sampled, "law_step", lambda: None)],
        "loop": [(kernels, "_loop", [None])],  # as `kernels.python_loop` does
    }
    return [form for name in off.split(",") if name for form in forms[name]]


def _interleaved(scene: str, rounds: int) -> dict[str, list[tuple[float, float]]]:
    """Per configuration, (6 s plan, its run's loop step) [s] of each round, in one process."""
    from coop_pin.experiments import ExperimentConfig, scene_experiment
    from coop_pin.scene import build_scene, builtin_scene

    built, config = build_scene(builtin_scene(scene)), ExperimentConfig(duration=6.0)
    clock = time.perf_counter
    out: dict[str, list[tuple[float, float]]] = {off: [] for off in CONFIGURATIONS}
    for k in range(rounds + 1):  # the first round warms up
        for off in CONFIGURATIONS:
            forms = _numpy_forms(off)
            kept = [getattr(module, name) for module, name, _ in forms]
            for module, name, form in forms:
                setattr(module, name, form)
            try:
                experiment = scene_experiment(built, config)  # its plant and laws built so
                start = clock()
                plan = experiment.plan()
                planned = clock()
                experiment.run(plan=plan)
                ran = clock()
            finally:
                for (module, name, _), value in zip(forms, kept, strict=True):
                    setattr(module, name, value)
            if k:
                steps = plan.times.size - 1
                out[off].append((planned - start, (ran - planned) / steps))
    return out


def interleaved_table(rounds: int) -> str:
    """The markdown table of `_interleaved` for the paper scene and the Panda pair."""
    lines = [
        "| scene | kernels switched off | 6 s plan [ms] | its cost | loop step [us] | its cost"
        " | plan + loop [s] | its cost |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scene in ("paper", "panda_pair"):
        times = _interleaved(scene, rounds)
        steps = round(6.0 / 1e-3)
        medians = {
            off: (
                statistics.median(p for p, _ in values),
                statistics.median(s for _, s in values),
                statistics.median(p + steps * s for p, s in values),
            )
            for off, values in times.items()
        }
        base = medians[""]
        for off in CONFIGURATIONS:
            plan, step, both = medians[off]
            lines.append(
                f"| {scene} | {off or 'none (all kernels)'} | {1e3 * plan:.0f}"
                f" | {_cost(plan, base[0], off)} | {1e6 * step:.1f} | {_cost(step, base[1], off)}"
                f" | {both:.2f} | {_cost(both, base[2], off)} |"
            )
    return "\n".join(lines)


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _child(scene: str, off: str) -> tuple[float, float, float, float]:
    """(loop step, plan, whole run's CPU, its wall time) [s], the kernels `off` switched off."""
    env = os.environ | ONE_THREAD | {"COOP_PIN_NO_KERNELS": off}
    done = subprocess.run(
        [sys.executable, __file__, "--child", scene], env=env, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    step, plan = json.loads(done.stdout.strip().splitlines()[-1])
    with tempfile.TemporaryDirectory() as tmp:
        run = ["-m", "coop_pin", "run", scene, "--duration", "6", "--no-plots", "--quiet"]
        cpu, start = _children_cpu(), time.perf_counter()
        subprocess.run(
            [sys.executable, *run, "--out", f"{tmp}/run"], env=env, cwd=tmp,
            capture_output=True, check=True,
        )  # fmt: skip
        wall, cpu = time.perf_counter() - start, _children_cpu() - cpu
    return float(step), float(plan), cpu, wall


def _cost(value: float, base: float, off: str) -> str:
    return "" if not off else f"{100 * (value / base - 1):+.1f} %"


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        print(json.dumps(_measure(sys.argv[2])))
        return
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
    if "--interleaved" in sys.argv:
        print(interleaved_table(rounds))
        return
    header = "".join(f" | {column} | its cost" for column in COLUMNS)
    print(f"| scene | kernels switched off{header} |")
    print("|---|---" + "|---|---" * len(COLUMNS) + "|")
    for scene in ("paper", "panda_pair"):
        samples: dict[str, list[tuple[float, ...]]] = {off: [] for off in CONFIGURATIONS}
        for _ in range(rounds):
            for off in CONFIGURATIONS:
                samples[off].append(_child(scene, off))
        medians = {
            off: [statistics.median(v[i] for v in values) for i in range(len(COLUMNS))]
            for off, values in samples.items()
        }
        for off in CONFIGURATIONS:
            cells = "".join(
                f" | {scale * value:.{1 if scale == 1e6 else 0 if scale == 1e3 else 2}f}"
                f" | {_cost(value, base, off)}"
                for value, base, scale in zip(medians[off], medians[""], SCALES, strict=True)
            )
            print(f"| {scene} | {off or 'none (all kernels)'}{cells} |", flush=True)


if __name__ == "__main__":
    main()
