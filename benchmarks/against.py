"""This tree against other checkouts of coop-pin, on this machine, in the same minutes.

`python benchmarks/against.py OTHER [OTHER ...] [--rounds N]`, each OTHER a checkout of another
revision, e.g. `git worktree add /tmp/base 969db9f && python benchmarks/against.py /tmp/base`.
An older tree's Cython kernels are
compiled in place first when it has none (this needs Cython: `pip install cython`), and every tree's
bytecode is compiled (`commands.compile_bytecode`'s reason). Each round runs, for each
tree in turn (one fresh process each, `PYTHONPATH` set to the tree):

- a sample of `Experiment.run` on its plan (2 s runs, the faster of two per process), paper and
  Panda pair;
- the whole command `coop-pin run SCENE --duration 6 --no-plots`, timed from outside: its wall
  time, and its CPU time (which another process's load on a shared machine lengthens less);
- with `--figures`, also the whole command that draws the run's figures (no `--no-plots`);
- the same command with nothing kept (`COOP_PIN_CACHE=off`: the plan, the gain design and the
  checks computed, as at a scene's first run; a tree without the cache computes them always);
- once per round, a sweep of eight 6 s paper runs on 2 local workers (`coop-pin sweep paper
  --grid parameter_scale=... --workers 2`), timed from outside, and its real-time factor.

The cache of results kept by content (`coop_pin.cache`) is a temporary folder of the run's own.

The first round warms the caches and is not counted; the table gives medians and the ratio
this tree / each OTHER. Machines drift over minutes: only the ratios of one run compare.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from commands import compile_bytecode

SCENES = ("paper", "panda_pair")
SWEEP = [
    "-m", "coop_pin", "sweep", "paper", "--grid",
    "parameter_scale=1,1.05,1.1,1.15,1.2,1.25,1.3,1.35", "--duration", "6", "--workers", "2",
    "--quiet",
]  # fmt: skip
HERE = Path(__file__).resolve().parents[1]
REAL_TIME = {  # simulated seconds of each timed measurement (this tree first, then the others)
    "paper: run": 6.0, "panda_pair: run": 6.0, "paper: run, nothing kept": 6.0,
    "panda_pair: run, nothing kept": 6.0, "sweep: 8 x 6 s, 2 workers": 48.0,
}  # fmt: skip

_SAMPLE = """
import json, sys, time
from coop_pin.app.cli import single_threaded_blas
single_threaded_blas()
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.scene import build_scene, load_scene_spec
times = []
for _ in range(2):
    e = scene_experiment(build_scene(load_scene_spec(sys.argv[1])), ExperimentConfig(duration=2.0))
    plan = e.plan()
    start = time.perf_counter()
    e.run(plan=plan)
    times.append((time.perf_counter() - start) / (plan.times.size - 1))
print(json.dumps(min(times)))
"""


def build_kernels(tree: Path) -> None:
    """Compile an older tree's Cython kernels in place when none is there (as its install did).

    (This tree has none: its compiled part is the C++ its install builds. Needs Cython.)
    """
    sources = sorted(tree.glob("coop_pin/**/_*_kernel.pyx"))
    if all(list(s.parent.glob(f"{s.stem}.*.so")) for s in sources):
        return
    try:
        import numpy
        from Cython.Build import cythonize
        from setuptools import Distribution, Extension
    except ImportError as e:
        raise SystemExit(f"{tree} has no compiled kernels and they cannot be built ({e})") from e
    extensions = [
        Extension(
            ".".join(s.relative_to(tree).with_suffix("").parts), [str(s)],
            include_dirs=[numpy.get_include()], extra_compile_args=["-O3"],
        )
        for s in sources
    ]  # fmt: skip
    command = Distribution(
        {"ext_modules": cythonize(extensions, quiet=True, include_path=[str(tree)])}
    ).get_command_obj("build_ext")
    command.inplace, command.build_temp = True, tempfile.mkdtemp()
    cwd = os.getcwd()
    os.chdir(tree)
    try:
        command.ensure_finalized()
        command.run()
    finally:
        os.chdir(cwd)


def _python(
    tree: Path, arguments: list[str], cwd: str, kept: bool = True
) -> subprocess.CompletedProcess:
    cache = f"{cwd}/cache" if kept else "off"
    env = os.environ | {"PYTHONPATH": str(tree), "COOP_PIN_CACHE": cache}
    return subprocess.run(
        [sys.executable, *arguments], env=env, cwd=cwd, capture_output=True, text=True, check=True
    )


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def compare(
    others: list[Path], rounds: int, figures: bool = False
) -> dict[str, dict[str, list[float]]]:
    """Per measurement, per tree ("this", then each other's path), the counted rounds' values."""
    trees = {"this": HERE} | {str(other): other for other in others}
    for tree in trees.values():
        build_kernels(tree)
        compile_bytecode(tree / "coop_pin")
    results: dict[str, dict[str, list[float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:  # (the working directory: no coop_pin in it)
        for round_ in range(rounds + 1):
            for scene in SCENES:
                for name, tree in trees.items():
                    sample = json.loads(_python(tree, ["-c", _SAMPLE, scene], tmp).stdout)
                    cpu, start = _children_cpu(), time.perf_counter()
                    run = ["-m", "coop_pin", "run", scene, "--duration", "6", "--no-plots"]
                    out = f"{tmp}/{len(results)}-{scene}"
                    _python(tree, [*run, "--quiet", "--out", out], tmp)
                    measured = [
                        (f"{scene}: sample", sample),
                        (f"{scene}: run", time.perf_counter() - start),
                        (f"{scene}: run, CPU", _children_cpu() - cpu),
                    ]
                    start = time.perf_counter()
                    _python(tree, [*run, "--quiet", "--out", f"{out}-cold"], tmp, kept=False)
                    measured.append((f"{scene}: run, nothing kept", time.perf_counter() - start))
                    if figures:
                        start = time.perf_counter()
                        run = [*run[:-1], "--quiet", "--out", f"{out}-figures"]
                        _python(tree, run, tmp)
                        measured.append((f"{scene}: run with figures", time.perf_counter() - start))
                    if round_:
                        for what, value in measured:
                            results.setdefault(what, {}).setdefault(name, []).append(value)
            for name, tree in trees.items():
                start = time.perf_counter()
                _python(tree, [*SWEEP, "--out", f"{tmp}/sweep-{round_}.csv"], tmp)
                if round_:
                    wall = time.perf_counter() - start
                    results.setdefault("sweep: 8 x 6 s, 2 workers", {}).setdefault(name, []).append(
                        wall
                    )
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("others", type=Path, nargs="+", help="checkouts of other revisions")
    parser.add_argument("--rounds", type=int, default=5, help="counted rounds (default 5)")
    parser.add_argument("--figures", action="store_true", help="also time runs with figures")
    args = parser.parse_args(argv)
    others = [other.resolve() for other in args.others]
    results = compare(others, args.rounds, args.figures)
    names = [str(other) for other in others]
    ratios = "".join(f" this / {name} |" for name in names)
    print(f"| measurement (median of {args.rounds}) | this tree | {' | '.join(names)} |{ratios}")
    print("|---|---|" + "---|" * 2 * len(names))
    for what, by_tree in results.items():
        this = statistics.median(by_tree["this"])
        medians = [statistics.median(by_tree[name]) for name in names]
        scale, unit, digits = (1e6, "us", 1) if what.endswith("sample") else (1.0, "s", 2)
        cells = " | ".join(f"{scale * value:.{digits}f} {unit}" for value in [this, *medians])
        print(f"| {what} | {cells} |" + "".join(f" {this / m:.3f} |" for m in medians))
    print()  # simulated seconds per wall second, from the same medians
    for what, simulated in REAL_TIME.items():
        if what in results:
            factors = [simulated / statistics.median(results[what][n]) for n in ["this", *names]]
            print(f"- {what}: real-time factor " + ", ".join(f"{f:.1f}x" for f in factors))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
