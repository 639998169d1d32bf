"""This tree against another checkout of coop-pin, on this machine, in the same minutes.

`python benchmarks/against.py OTHER [--rounds N]`, OTHER a checkout of another revision, e.g.
`git worktree add /tmp/base 969db9f && python benchmarks/against.py /tmp/base`. Its kernels are
compiled in place first when it has none (this needs Cython: `pip install cython`), and both
trees' bytecode is compiled (`commands.compile_bytecode`'s reason). Each round runs, for each
tree in turn (one fresh process each, `PYTHONPATH` set to the tree):

- a sample of `Experiment.run` on its plan (2 s runs, the faster of two per process), paper and
  Panda pair;
- the whole command `coop-pin run SCENE --duration 6 --no-plots`, timed from outside;
- with `--figures`, also the whole command that draws the run's figures (no `--no-plots`).

The first round warms the caches and is not counted; the table gives medians and the ratio
this tree / OTHER. Machines drift over minutes: only the ratios of one run compare.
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
from pathlib import Path

from commands import compile_bytecode

SCENES = ("paper", "panda_pair")
HERE = Path(__file__).resolve().parents[1]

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
    """Compile the tree's Cython kernels in place when none is there (as its install would)."""
    sources = sorted(tree.glob("coop_pin/**/_*_kernel.pyx"))
    if all(list(s.parent.glob(f"{s.stem}.*.so")) for s in sources):
        return
    sys.path.insert(0, str(HERE))  # this tree's build hook
    try:
        from hatch_build import compile_kernels

        kernels = ["/".join(s.relative_to(tree).with_suffix("").parts) for s in sources]
        compile_kernels(tree, kernels, tempfile.mkdtemp())
    except ImportError as e:
        raise SystemExit(f"{tree} has no compiled kernels and they cannot be built ({e})") from e
    finally:
        sys.path.pop(0)


def _python(tree: Path, arguments: list[str], cwd: str) -> subprocess.CompletedProcess:
    env = os.environ | {"PYTHONPATH": str(tree)}
    return subprocess.run(
        [sys.executable, *arguments], env=env, cwd=cwd, capture_output=True, text=True, check=True
    )


def compare(other: Path, rounds: int, figures: bool = False) -> dict[str, dict[str, list[float]]]:
    """Per measurement, per tree ("this", "other"), the values over the counted rounds [s]."""
    trees = {"this": HERE, "other": other}
    for tree in trees.values():
        build_kernels(tree)
        compile_bytecode(tree / "coop_pin")
    results: dict[str, dict[str, list[float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:  # (the working directory: no coop_pin in it)
        for round_ in range(rounds + 1):
            for scene in SCENES:
                for name, tree in trees.items():
                    sample = json.loads(_python(tree, ["-c", _SAMPLE, scene], tmp).stdout)
                    start = time.perf_counter()
                    run = ["-m", "coop_pin", "run", scene, "--duration", "6", "--no-plots"]
                    _python(tree, [*run, "--quiet", "--out", f"{tmp}/{name}-{scene}"], tmp)
                    measured = [
                        (f"{scene}: sample", sample),
                        (f"{scene}: run", time.perf_counter() - start),
                    ]
                    if figures:
                        start = time.perf_counter()
                        run = [*run[:-1], "--quiet", "--out", f"{tmp}/{name}-{scene}-figures"]
                        _python(tree, run, tmp)
                        measured.append((f"{scene}: run with figures", time.perf_counter() - start))
                    if round_:
                        for what, value in measured:
                            results.setdefault(what, {}).setdefault(name, []).append(value)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="a checkout of another revision")
    parser.add_argument("--rounds", type=int, default=5, help="counted rounds (default 5)")
    parser.add_argument("--figures", action="store_true", help="also time runs with figures")
    args = parser.parse_args(argv)
    results = compare(args.other.resolve(), args.rounds, args.figures)
    print(f"| measurement (median of {args.rounds}) | this tree | {args.other} | this / other |")
    print("|---|---|---|---|")
    for what, by_tree in results.items():
        this, other = (statistics.median(by_tree[k]) for k in ("this", "other"))
        scale, unit, digits = (1e6, "us", 1) if what.endswith("sample") else (1.0, "s", 2)
        print(
            f"| {what} | {scale * this:.{digits}f} {unit} | {scale * other:.{digits}f} {unit} | "
            f"{this / other:.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
