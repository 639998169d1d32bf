"""Whole commands timed from outside, as a user waits for them; and the machine they ran on.

Each command runs in a fresh Python process (`sys.executable`, so the environment's coop-pin):
start-up, imports, the plan, the loop, the files, exit. The commands are interleaved over the
rounds (one of each per round) so that a slow spell of a shared machine falls on all of them;
the median and the spread (min-max) of the rounds are reported. `python -c pass` is the floor
of the start-up times: the interpreter itself.
"""

from __future__ import annotations

import importlib.util
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Command:
    """A command line of the package, and the simulated time it covers (0: none).

    Attributes:
        what: The command as the user types it.
        arguments: The arguments after `python` (`-m coop_pin ...` stands for `coop-pin ...`).
        simulated: Simulated time of the run [s] (0 for start-up commands).
        target: The goal the issue sets: a real-time factor, or a wall time [s].
    """

    what: str
    arguments: tuple[str, ...]
    simulated: float = 0.0
    target: str = ""


def _run(scene: str, out: Path, figures: bool = False) -> tuple[str, ...]:
    run = ("-m", "coop_pin", "run", scene, "--duration", "6", "--out", str(out))
    return run if figures else (*run, "--no-plots")


def commands(out: Path) -> list[Command]:
    """The timed commands; the runs write their folders under `out`."""
    return [
        Command("python -c pass (the interpreter: the floor)", ("-c", "pass")),
        Command("coop-pin --help", ("-m", "coop_pin", "--help"), target="< 0.3 s"),
        Command(
            "python -c 'from coop_pin import DecentralizedController, make_controllers'",
            ("-c", "from coop_pin import DecentralizedController, make_controllers"),
            target="< 0.5 s",
        ),  # fmt: skip
        Command(
            "coop-pin run paper --duration 6 --no-plots",
            _run("paper", out / "paper"),
            6.0,
            ">= 10x real time",
        ),  # fmt: skip
        Command(
            "coop-pin run panda_pair --duration 6 --no-plots",
            _run("panda_pair", out / "panda_pair"),
            6.0,
            ">= 5x real time",
        ),  # fmt: skip
        Command(
            "coop-pin run paper --duration 6 (with its 10 figures)",
            _run("paper", out / "paper-figures", figures=True),
            6.0,
        ),  # fmt: skip
        Command(
            "coop-pin run panda_pair --duration 6 (with its 10 figures)",
            _run("panda_pair", out / "panda_pair-figures", figures=True),
            6.0,
        ),  # fmt: skip
    ]


def compile_bytecode(package: Path | None = None) -> Path:
    """Compile coop-pin's modules (or those in `package`) to bytecode, as a wheel's install
    does; the package folder.

    A wheel install compiles them (pip does), and an editable one writes them at the first
    import, unless PYTHONDONTWRITEBYTECODE is set (as on some machines): then each process
    would compile all of them again, which is not what an installed package costs. Python reads
    the bytecode whatever that setting.
    """
    if package is None:
        spec = importlib.util.find_spec("coop_pin")
        assert spec is not None and spec.submodule_search_locations, "coop_pin is not importable"
        package = Path(next(iter(spec.submodule_search_locations)))
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(package)], check=True)
    return package


def wall_time(arguments: Sequence[str]) -> float:
    """Wall time of `python ARGUMENTS` in a new process [s]; raises when it fails."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *arguments], capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"python {' '.join(arguments)} failed:\n{done.stderr[-2000:]}")
    return seconds


def command_rows(rounds: int) -> list[dict]:
    """Each command's wall times over `rounds` interleaved rounds (after one warm-up round)."""
    compile_bytecode()
    with tempfile.TemporaryDirectory() as tmp:
        timed = commands(Path(tmp))
        samples: dict[str, list[float]] = {c.what: [] for c in timed}
        for round_ in range(rounds + 1):  # the first round warms the file cache
            for c in timed:
                seconds = wall_time(c.arguments)
                if round_:
                    samples[c.what].append(seconds)
    floor = statistics.median(samples[timed[0].what])
    return [_command_row(c, samples[c.what], floor) for c in timed]


def _command_row(command: Command, seconds: list[float], floor: float) -> dict:
    median = statistics.median(seconds)
    row = {
        "what": command.what,
        "median_s": median,
        "min_s": min(seconds),
        "max_s": max(seconds),
        "runs": len(seconds),
        "seconds": seconds,
        "target": command.target,
    }
    if command.simulated:
        row["real_time_factor"] = command.simulated / median
        row["real_time_factor_range"] = (command.simulated / max(seconds),
                                         command.simulated / min(seconds))  # fmt: skip
    else:
        row["above_interpreter_s"] = median - floor
    return row


def command_table(rows: Sequence[dict]) -> str:
    """The markdown table of `command_rows`."""
    lines = [
        "| command (timed from outside) | median [s] | spread [s] | real-time factor | target |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        if "real_time_factor" in r:
            low, high = r["real_time_factor_range"]
            factor = f"{r['real_time_factor']:.2f}x ({low:.2f}-{high:.2f})"
        else:
            factor = f"start-up: {r['above_interpreter_s']:.2f} s above the interpreter"
        spread = f"{r['min_s']:.2f}-{r['max_s']:.2f} ({r['runs']} runs)"
        lines.append(f"| {r['what']} | {r['median_s']:.2f} | {spread} | {factor} | {r['target']} |")
    return "\n".join(lines)


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what `platform` says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> dict:
    """The machine the figures were measured on."""
    import numpy
    import pinocchio

    return {
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "pinocchio": pinocchio.__version__,
        "numpy": numpy.__version__,
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
    }


def machine_line(m: dict) -> str:
    """One line naming the machine."""
    return (
        f"machine: {m['platform']}, {m['cpu']}, {m['cores']} cores; python {m['python']}, "
        f"pin {m['pinocchio']}, numpy {m['numpy']}; {m['date_utc']} UTC"
    )
