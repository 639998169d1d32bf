"""Work-precision of the plants on the paper scene (Section V): cost against accuracy.

`python benchmarks/work_precision.py` runs the paper scenario (6 s, the paper's controllers in
the sampled loop) on coop-pin's plant (Lie-group RK4, semi-implicit Euler) and on MuJoCo's (RK4,
implicitfast, Euler; stiff and MuJoCo's default grasp settings) at plant steps of 0.25, 0.5, 1
and 2 ms, in one process; prints a markdown table, writes benchmarks/work_precision.json and the
diagram docs/work_precision.png.

What is measured:
- cost: wall time of the plant's calls made by the loop (`advance`, `measure`, `ground_truth`:
  the steps, the sensors and what the log reads) per simulated second; beside it `advance`
  alone and the whole sampled loop (controllers and log included; the plan is made before).
  Medians over `--repeats` runs after a warm-up run, every configuration once per round and the
  order rotated from round to round, so that a slow spell of the machine falls on all of them.
  The ratio is against coop-pin's RK4 at 1 ms, the default plant, in the same rounds. The
  plant calls' CPU time (this thread's) is given too: on a shared machine it moves far less
  than the wall time, which counts the time the process waits for a core.
- object error: the largest distance, over the logged samples, of the object's position from
  that of the reference run (coop-pin's RK4 at 0.0625 ms, same controllers, same control
  period); the reference's own error is estimated by its distance to RK4 at 0.125 ms.
- grasp residual: the largest entry of the log's `residual.position` (how far a grasp opens).

The control period is the paper's 1 ms for the steps that divide it. A 2 ms step cannot hold
a torque for 1 ms, so those runs control every 2 ms and are compared with a reference at the
same 2 ms control period: their error is the plant's alone, and the table's notes give how far
the slower controller itself moves the object (the 2 ms reference against the 1 ms one).
MuJoCo's stiff setting is solref (0.002, 1) with solimp (0.9999, 0.9999, 0.001, 0.5, 2), the
`MujocoPlant` default; MuJoCo refuses a time constant below two steps, so at the 2 ms step it is
solref (0.004, 1). Its default setting is MuJoCo's own: solref (0.02, 1), solimp (0.9, 0.95,
0.001, 0.5, 2).
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coop_pin.app.runs.files import atomic_write
from coop_pin.desired.table import DesiredTable
from coop_pin.experiments import Experiment, ExperimentConfig, scene_experiment
from coop_pin.plant.mujoco import STIFF_SOLIMP, STIFF_SOLREF, MujocoConfig, MujocoPlant
from coop_pin.plant.plant import PlantConfig
from coop_pin.scene import Scene, build_scene, paper_scene
from coop_pin.simulate import RunResult

STEPS = (2.5e-4, 5e-4, 1e-3, 2e-3)  # plant steps [s]
PAPER_PERIOD = 1e-3  # the paper's control period [s]
REFERENCE_STEP = 6.25e-5  # [s]
CHECK_STEP = 1.25e-4  # [s]: the reference's own error is its distance to this run
MUJOCO_DEFAULT_SOLREF = (0.02, 1.0)
MUJOCO_DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
FLOOR_FACTOR = 10.0  # an error within this factor of the reference's own is not resolved
BASELINE = ("coop-pin", "RK4", "rigid", 1e-3)  # the ratios' denominator
HERE = Path(__file__).resolve().parent
JSON_PATH = HERE / "work_precision.json"
FIGURE_PATH = HERE.parent / "docs" / "work_precision.png"


@dataclass(frozen=True)
class Configuration:
    """One plant setting: which plant, its integrator, its grasp constraints, its step.

    Attributes:
        plant: "coop-pin" or "MuJoCo".
        integrator: "RK4" or "Euler" (coop-pin: semi-implicit); MuJoCo also "implicitfast".
        constraints: "rigid" (coop-pin's constraint solve, drift corrected at 30 rad/s), "stiff" or
            "default" (MuJoCo's soft equality settings, see the module docstring).
        dt: Plant step [s].
    """

    plant: str
    integrator: str
    constraints: str
    dt: float

    @property
    def key(self) -> tuple[str, str, str, float]:
        return (self.plant, self.integrator, self.constraints, self.dt)

    @property
    def series(self) -> str:
        """The diagram's series: everything but the step."""
        return f"{self.plant} {self.integrator}, {self.constraints}"

    @property
    def control_period(self) -> float:
        """1 ms where the step divides it, else the step itself [s]."""
        return PAPER_PERIOD if self.dt <= PAPER_PERIOD else self.dt

    def mujoco(self) -> MujocoConfig:
        """MuJoCo's settings of this configuration."""
        if self.constraints == "stiff":
            solref = (max(STIFF_SOLREF[0], 2 * self.dt), STIFF_SOLREF[1])
            return MujocoConfig(self.integrator, self.dt, solref, STIFF_SOLIMP)
        return MujocoConfig(self.integrator, self.dt, MUJOCO_DEFAULT_SOLREF, MUJOCO_DEFAULT_SOLIMP)

    def experiment(self, scene: Scene, duration: float) -> Experiment:
        """The paper's experiment on this plant, at this step and control period."""
        integrator = self.integrator.lower() if self.plant == "coop-pin" else "rk4"
        plant = PlantConfig(integrator=integrator, dt=self.dt)
        config = ExperimentConfig(
            duration=duration, control_period=self.control_period, plant=plant
        )
        experiment = scene_experiment(scene, config)
        if self.plant == "MuJoCo":  # the same controllers and initial state on MuJoCo's plant
            own = experiment.plant
            mujoco = MujocoPlant(scene, self.mujoco())
            mujoco.reset(own.q, own.v, own.t)
            experiment.plant = mujoco
        return experiment


def configurations(steps: Sequence[float] = STEPS, mujoco: bool = True) -> list[Configuration]:
    """Every plant setting of the comparison, at each step (`mujoco` False: coop-pin's only)."""
    settings = [("coop-pin", i, "rigid") for i in ("RK4", "Euler")]
    if not mujoco:
        return [Configuration(p, i, c, dt) for p, i, c in settings for dt in steps]
    settings += [
        ("MuJoCo", i, c) for c in ("stiff", "default") for i in ("RK4", "implicitfast", "Euler")
    ]
    return [Configuration(p, i, c, dt) for p, i, c in settings for dt in steps]


@dataclass
class Timing:
    """Wall time of one run's parts [s], and the CPU time of its plant calls [s]."""

    advance: float = 0.0
    sensing: float = 0.0  # measure and ground_truth
    loop: float = 0.0
    plant_cpu: float = 0.0  # this thread's CPU time in advance, measure and ground_truth

    @property
    def plant(self) -> float:
        return self.advance + self.sensing


def _timed(call: Callable, timing: Timing, part: str) -> Callable:
    """`call`, adding the wall time of each call to `timing.<part>`, its CPU time to plant_cpu."""
    wall, cpu = time.perf_counter, time.thread_time

    def timed(*args, **kwargs):
        start, start_cpu = wall(), cpu()
        out = call(*args, **kwargs)
        timing.plant_cpu += cpu() - start_cpu
        setattr(timing, part, getattr(timing, part) + wall() - start)
        return out

    return timed


def timed_run(experiment: Experiment, plan: DesiredTable) -> tuple[RunResult, Timing]:
    """Run `experiment` on `plan` with its plant's calls timed (about 0.7 us added per call)."""
    timing, plant = Timing(), experiment.plant
    plant.advance = _timed(plant.advance, timing, "advance")  # type: ignore[method-assign]
    plant.measure = _timed(plant.measure, timing, "sensing")  # type: ignore[method-assign]
    plant.ground_truth = _timed(plant.ground_truth, timing, "sensing")  # type: ignore[method-assign]
    start = time.perf_counter()
    result = experiment.run(plan=plan)
    timing.loop = time.perf_counter() - start
    return result, timing


def object_distance(run: dict, reference: dict) -> float:
    """Largest distance of the object positions of two logs at their common samples [m]."""
    n = min(run["t"].size, reference["t"].size)
    if not np.allclose(run["t"][:n], reference["t"][:n], rtol=0.0, atol=1e-9):
        raise ValueError("the two logs are not sampled at the same instants")
    difference = run["object.pose"][:n, :3] - reference["object.pose"][:n, :3]
    return float(np.linalg.norm(difference, axis=1).max())


@dataclass(frozen=True)
class Reference:
    """The reference run of one control period, and what bounds its own error."""

    control_period: float  # [s]
    arrays: dict = field(repr=False)
    self_error: float  # [m]: distance to RK4 at CHECK_STEP


def reference(scene: Scene, control_period: float, duration: float) -> Reference:
    """coop-pin's RK4 at `REFERENCE_STEP`, with its distance to RK4 at `CHECK_STEP`."""
    runs = []
    for dt in (REFERENCE_STEP, CHECK_STEP):
        config = ExperimentConfig(
            duration=duration, control_period=control_period, plant=PlantConfig(dt=dt)
        )
        result = scene_experiment(scene, config).run()
        if result.status != "completed":
            raise RuntimeError(f"reference run did not complete: {result.message}")
        runs.append(result.arrays)
    return Reference(control_period, runs[0], object_distance(runs[1], runs[0]))


@dataclass
class Row:
    """One configuration's results."""

    configuration: Configuration
    status: str = ""
    object_error: float = float("nan")  # [m]
    residual_max: float = float("nan")  # [m]
    timings: list[Timing] = field(default_factory=list)

    def median(self, part: str) -> float:
        """Median over the timed runs of `part` [s of wall time per simulated s]."""
        return statistics.median(getattr(t, part) for t in self.timings)


def measure(
    configs: Sequence[Configuration], duration: float, repeats: int = 3, warmup: int = 1
) -> tuple[list[Row], dict[float, Reference]]:
    """Run every configuration `warmup + repeats` times, interleaved; errors of the first run.

    Timings are per simulated second (the run's wall time / `duration`); the first `warmup`
    rounds are not kept.
    """
    if repeats < 1 or warmup < 0:
        raise ValueError(f"repeats must be >= 1 and warmup >= 0, got {repeats} and {warmup}")
    scene = build_scene(paper_scene())
    periods = sorted({c.control_period for c in configs})
    references = {T: reference(scene, T, duration) for T in periods}
    plans = {T: _plan(scene, T, duration) for T in periods}
    rows = {c.key: Row(c) for c in configs}
    for round_ in range(warmup + repeats):
        shift = round_ % len(configs)
        for c in list(configs[shift:]) + list(configs[:shift]):
            result, timing = timed_run(c.experiment(scene, duration), plans[c.control_period])
            row = rows[c.key]
            if round_ == 0:
                _errors(row, result, references[c.control_period])
            if round_ >= warmup:
                scale = 1.0 / duration
                row.timings.append(Timing(*(scale * x for x in vars(timing).values())))
    return list(rows.values()), references


def _plan(scene: Scene, control_period: float, duration: float) -> DesiredTable:
    config = ExperimentConfig(duration=duration, control_period=control_period)
    return scene_experiment(scene, config).plan()


def _errors(row: Row, result: RunResult, ref: Reference) -> None:
    row.status = (
        result.status if result.status == "completed" else f"{result.status}: {result.message}"
    )
    if result.status == "completed":
        row.object_error = object_distance(result.arrays, ref.arrays)
        row.residual_max = float(result.arrays["residual.position"].max())


def baseline_cost(rows: Sequence[Row]) -> float:
    """The plant cost of `BASELINE` (nan when it was not run) [s per simulated s]."""
    for row in rows:
        if row.configuration.key == BASELINE:
            return row.median("plant")
    return float("nan")


TABLE_HEADER = (
    "| plant | integrator | grasps | step [ms] | control period [ms] | plant cost [ms/s] "
    "| cost ratio | plant CPU [ms/s] | advance [ms/s] | whole loop [ms/s] | object error [m] "
    "| grasp residual [m] |"
)


def table(rows: Sequence[Row], references: dict[float, Reference]) -> str:
    """The markdown table, with the notes on the references under it."""
    base = baseline_cost(rows)
    lines = [TABLE_HEADER, "|" + "---|" * 12]
    for row in rows:
        c = row.configuration
        cells = [
            c.plant, c.integrator, c.constraints, f"{c.dt * 1e3:g}", f"{c.control_period * 1e3:g}",
            f"{row.median('plant') * 1e3:.1f}", f"{row.median('plant') / base:.2f}",
            f"{row.median('plant_cpu') * 1e3:.1f}",
            f"{row.median('advance') * 1e3:.1f}", f"{row.median('loop') * 1e3:.1f}",
            _error_cell(row, references[c.control_period]),
            f"{row.residual_max:.1e}",
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        f"(floor): within {FLOOR_FACTOR:g}x the reference's own error, so not resolved by it"
    )
    for T, ref in sorted(references.items()):
        lines.append(
            f"reference at {T * 1e3:g} ms control: coop-pin RK4 at {REFERENCE_STEP * 1e3:g} ms; "
            f"its distance to RK4 at {CHECK_STEP * 1e3:g} ms: {ref.self_error:.1e} m"
        )
    if len(references) > 1:
        periods = sorted(references)
        coarse, fine = references[periods[-1]], references[periods[0]]
        stride = round(periods[-1] / periods[0])
        moved = _strided_distance(coarse.arrays, fine.arrays, stride)
        lines.append(
            f"controlling every {periods[-1] * 1e3:g} ms instead of {periods[0] * 1e3:g} ms "
            f"moves the object by up to {moved:.1e} m (the two references)"
        )
    return "\n".join(lines)


def _error_cell(row: Row, ref: Reference) -> str:
    """The object error, marked where the reference cannot resolve it; or why there is none."""
    if row.status != "completed":
        return row.status
    floor = " (floor)" if row.object_error < FLOOR_FACTOR * ref.self_error else ""
    return f"{row.object_error:.1e}{floor}"


def _strided_distance(coarse: dict, fine: dict, stride: int) -> float:
    """`object_distance` of a log against every `stride`-th sample of a finer one [m]."""
    sampled = {"t": fine["t"][::stride], "object.pose": fine["object.pose"][::stride]}
    return object_distance(coarse, sampled)


def as_json(rows: Sequence[Row], references: dict[float, Reference], duration: float) -> dict:
    """What the JSON file holds: the definitions, every row, every timed run."""
    base = baseline_cost(rows)
    return {
        "scene": "paper",
        "duration_s": duration,
        "cost": "wall time of the plant's advance + measure + ground_truth per simulated second",
        "reference": {
            f"{T:g}": {"step_s": REFERENCE_STEP, "distance_to_check_step_m": r.self_error}
            for T, r in references.items()
        },
        "rows": [
            {
                "plant": r.configuration.plant,
                "integrator": r.configuration.integrator,
                "grasps": r.configuration.constraints,
                "step_s": r.configuration.dt,
                "control_period_s": r.configuration.control_period,
                "status": r.status,
                "plant_cost_s_per_s": r.median("plant"),
                "cost_ratio": r.median("plant") / base,
                "advance_s_per_s": r.median("advance"),
                "loop_s_per_s": r.median("loop"),
                "plant_cpu_s_per_s": r.median("plant_cpu"),
                "object_error_m": r.object_error,
                "residual_max_m": r.residual_max,
                "runs": [vars(t) for t in r.timings],
            }
            for r in rows
        ],
    }


def rows_from_json(document: dict) -> tuple[list[Row], float, float]:
    """The rows of an `as_json` document, the references' own error [m], the duration [s]."""
    rows = [
        Row(
            Configuration(r["plant"], r["integrator"], r["grasps"], r["step_s"]),
            r["status"],
            r["object_error_m"],
            r["residual_max_m"],
            [Timing(**run) for run in r["runs"]],
        )  # fmt: skip
        for r in document["rows"]
    ]
    floor = max(r["distance_to_check_step_m"] for r in document["reference"].values())
    return rows, floor, document["duration_s"]


def diagram(rows: Sequence[Row], floor: float, duration: float, path: Path) -> None:
    """Log-log work-precision diagram: plant cost against each error, one series per setting.

    Args:
        rows: The measured configurations.
        floor: The references' own error (drawn as a line) [m].
        duration: Simulated time of the runs [s].
        path: The PNG file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 5.6), sharey=True)
    series: dict[str, list[Row]] = {}
    for row in rows:
        if row.status == "completed":
            series.setdefault(row.configuration.series, []).append(row)
    for name, members in series.items():
        style = _style(members[0].configuration)
        cost = [1e3 * r.median("plant") for r in members]
        for ax, error in zip(axes, ("object_error", "residual_max"), strict=True):
            x = [getattr(r, error) for r in members]
            ax.loglog(x, cost, label=name, **style)
            for r, xi, yi in zip(members, x, cost, strict=True):
                ax.annotate(f"{r.configuration.dt * 1e3:g}", (xi, yi), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")  # fmt: skip
    axes[0].axvline(floor, color="grey", linestyle=":", linewidth=1)
    axes[0].annotate("the reference's own error", (floor, 0.02), xycoords=("data", "axes fraction"),
                     rotation=90, fontsize=6, color="grey")  # fmt: skip
    axes[0].set_xlabel("object position error from the reference, max over the run [m]")
    axes[1].set_xlabel("grasp residual, max over the run [m]")
    axes[0].set_ylabel("plant cost [ms of wall time per simulated s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=4, fontsize=7)
    figure.suptitle(
        f"Paper scene (Section V), {duration:g} s closed loop: work-precision of the plants "
        "(labels: plant step [ms]; 2 ms runs control every 2 ms)",
        fontsize=9,
    )
    figure.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120)
    plt.close(figure)
    atomic_write(path, lambda handle: handle.write(buffer.getvalue()))


def _style(c: Configuration) -> dict:
    markers = {"RK4": "o", "Euler": "v", "implicitfast": "^"}
    colours = {
        ("coop-pin", "RK4"): "C0", ("coop-pin", "Euler"): "C9",
        ("MuJoCo", "RK4"): "C3", ("MuJoCo", "implicitfast"): "C1", ("MuJoCo", "Euler"): "C2",
    }  # fmt: skip
    filled = c.plant == "coop-pin" or c.constraints == "stiff"
    return {
        "marker": markers[c.integrator],
        "color": colours[(c.plant, c.integrator)],
        "linestyle": "-" if filled else "--",
        "markerfacecolor": None if filled else "none",
    }


def main(argv: list[str] | None = None) -> int:
    """Measure, print the table, write the JSON and the diagram."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs after the warm-up")
    parser.add_argument("--json", default=str(JSON_PATH))
    parser.add_argument("--figure", default=str(FIGURE_PATH))
    parser.add_argument(
        "--redraw",
        action="store_true",
        help="only draw the diagram again from --json (this script's or make bench's)",
    )
    args = parser.parse_args(argv)
    if args.redraw:
        document = json.loads(Path(args.json).read_text())  # or results.json of `make bench`
        rows, floor, duration = rows_from_json(document.get("work_precision", document))
        diagram(rows, floor, duration, Path(args.figure))
        return 0
    start = time.perf_counter()
    rows, references = measure(configurations(), args.duration, args.repeats)
    print(table(rows, references))
    print(f"({time.perf_counter() - start:.0f} s)")
    document = json.dumps(as_json(rows, references, args.duration), indent=2)
    atomic_write(args.json, lambda handle: handle.write(document.encode()))
    floor = max(r.self_error for r in references.values())
    diagram(rows, floor, args.duration, Path(args.figure))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
