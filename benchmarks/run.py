"""Benchmarks: `make bench` (or `python benchmarks/run.py`). Prints markdown tables, writes JSON.

Three parts, each measured in this run, on the machine named first:
- what the user waits for: whole commands (`coop-pin run paper`, the Panda pair, `--help`, the
  controller's import) timed from outside over interleaved rounds, median and spread
  (`commands.py`);
- per-step costs: medians over repeats after a warm-up, each beside the bare Pinocchio calls it
  makes, timed in the same run (the ratio is what the code adds on top of Pinocchio);
- the plants' work-precision on the paper scene (`work_precision.py`; its diagram is written by
  `python benchmarks/work_precision.py`).
`--quick` takes fewer iterations, rounds and a shorter work-precision run (a minute or so).
The printed tables are also written, stamped with the machine, the date and the commit, to
docs/benchmarks/latest.md, which the docs' Benchmarks page includes (`--markdown ''`: not).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from coop_pin.app.runs.files import atomic_write
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.geometry import consistent_state, object_configuration
from coop_pin.plant.mujoco import MujocoNotInstalled, MujocoPlant, import_mujoco
from coop_pin.plant.plant import Plant, PlantConfig
from coop_pin.plant.statics import gravity_compensation
from coop_pin.scene import build_scene, panda_pair_scene, paper_scene


def median_time(call: Callable[[], object], inner: int, repeats: int = 7, warmup: int = 1) -> float:
    """Median over `repeats` of the mean time of `inner` calls [s]."""
    samples = []
    for k in range(warmup + repeats):
        start = time.perf_counter()
        for _ in range(inner):
            call()
        if k >= warmup:
            samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)


def _row(what: str, median_s: float, floor_s: float, note: str) -> dict:
    return {
        "what": what,
        "median_us": median_s * 1e6,
        "floor_us": floor_s * 1e6,
        "ratio": median_s / floor_s if floor_s == floor_s else float("nan"),
        "note": note,
    }


def _bare_dynamics(plant: Plant) -> tuple[Callable[[], object], Callable[[], object]]:
    """The bare Pinocchio calls of a plant step: constraintDynamics and integrate."""
    d, q, v, tau = plant.dynamics, plant.q.copy(), plant.v.copy(), plant.tau.copy()

    def dynamics() -> None:
        pin.constraintDynamics(
            d.model, d.data, q, v, tau, d.constraint_models, d.constraint_datas, d.settings
        )

    return dynamics, lambda: pin.integrate(plant.model, q, v)


def plant_rows(name: str, scene, state, inner: int) -> list[dict]:
    """One RK4 and one Euler plant step, beside the bare Pinocchio calls they make."""
    rows = []
    plant = Plant(scene)
    plant.reset(*state)
    plant.set_torques(gravity_compensation(scene, plant.q).torques)
    dynamics, integrate = _bare_dynamics(plant)
    dynamics_s, integrate_s = median_time(dynamics, inner), median_time(integrate, inner)
    for integrator, calls, integrations in (("rk4", 4, 5), ("euler", 1, 1)):
        p = Plant(scene, PlantConfig(integrator=integrator))
        p.reset(*state)
        p.set_torques(gravity_compensation(scene, p.q).torques)
        floor = calls * dynamics_s + integrations * integrate_s
        note = f"{calls} x constraintDynamics + {integrations} x integrate (target <= 1.5x)"
        rows.append(
            _row(f"{name}: plant step ({integrator})", median_time(p.advance, inner), floor, note)
        )
    return rows


def controller_floor(controller, q: np.ndarray, inner: int) -> float:
    """The bare Pinocchio calls of one controller update [s] (`SampledLaw.step`)."""
    law = controller._sampled
    model, data, frame, lwa = law.model, law.model.createData(), law.frame, pin.LOCAL_WORLD_ALIGNED
    regressor = controller.regressor
    regressor_data, zero = regressor.model.createData(), np.zeros(model.nv)
    target, relative_rotation = pin.SE3.Identity(), np.eye(3)

    def calls() -> None:  # Pinocchio's calls only: the product R R_d' is numpy's
        pin.computeJointJacobiansTimeVariation(model, data, q, zero)
        placement = pin.updateFramePlacement(model, data, frame)
        pin.getFrameJacobian(model, data, frame, lwa)
        pin.getFrameJacobianTimeVariation(model, data, frame, lwa)
        _ = placement.translation, target.translation
        if law.orientation:
            _ = placement.rotation, target.rotation, pin.log3(relative_rotation)
        pin.computeJointTorqueRegressor(regressor.model, regressor_data, q, zero, zero)
        pin.crba(model, data, q)

    return median_time(calls, inner)


def _timed_updates(experiment) -> list[float]:
    """Run the experiment with every controller update timed; the durations [s]."""
    samples: list[float] = []
    for controller in experiment.controllers:
        update = controller.update

        def timed(*args, update=update, **kwargs):
            start = time.perf_counter()
            torque = update(*args, **kwargs)
            samples.append(time.perf_counter() - start)
            return torque

        controller.update = timed
    experiment.run(plan=experiment.plan())
    return samples


def controller_rows(seconds: float, inner: int) -> list[dict]:
    """Controller updates (Section 3 steps 1-6) inside a run: median and 99th percentile."""
    rows = []
    for name, build, target in (
        ("paper 3R", lambda s: paper_experiment(ExperimentConfig(duration=s)), 50.0),
        ("Panda 7-DOF", _panda_experiment, 100.0),
    ):
        experiment = build(seconds)
        floor = controller_floor(
            experiment.controllers[0], experiment.plant.robot_position(0), inner
        )
        samples = np.array(_timed_updates(experiment))[100:]  # after a warm-up
        note = (
            f"p99 {np.percentile(samples, 99) * 1e6:.1f} us (target p99 <= {target:g} us), "
            f"{samples.size} updates of a run"
        )
        rows.append(_row(f"controller update, {name}", float(np.median(samples)), floor, note))
    return rows


def _panda_experiment(seconds: float):
    return scene_experiment(build_scene(panda_pair_scene()), ExperimentConfig(duration=seconds))


def closed_loop_floor(experiment, inner: int) -> float:
    """The bare Pinocchio calls of one closed-loop step [s], each timed alone.

    The plant's RK4 step (4 constraint solves, 5 integrations); the sensors (a constraint solve,
    its multipliers, each grasp frame's placement from the solve's joint placements); each
    robot's desired grasp placement (an SE3); the log (forward kinematics for the object's pose
    and twist, each grasp's position and velocity error); each controller's calls
    (`controller_floor`); and the mass matrices the log's V needs (one per robot and sample,
    computed after the run).
    """
    plant = experiment.plant
    dynamics, integrate = _bare_dynamics(plant)
    d, model = plant.dynamics, plant.model
    kinematics = model.createData()
    q, v = plant.q.copy(), plant.v.copy()
    frames = [grasp.robot_frame_id for grasp in plant.scene.grasps]
    joint = model.getJointId(f"{plant.scene.object.name}/root_joint")
    rotation, translation = np.eye(3), np.zeros(3)
    sizes = [6 if grasp.type == "weld" else 3 for grasp in plant.scene.grasps]
    errors = [
        (c, "vector" if size == 6 else "linear")
        for c, size in zip(d.constraint_datas, sizes, strict=True)
    ]

    def sensors_and_log() -> None:
        _ = d.data.lambda_c
        for frame in frames:
            pin.updateFramePlacement(model, d.data, frame)
            pin.SE3(rotation, translation)
        pin.forwardKinematics(model, kinematics, q, v)
        pin.SE3ToXYZQUAT(kinematics.oMi[joint])
        _ = pin.getVelocity(model, kinematics, joint, pin.LOCAL_WORLD_ALIGNED).vector
        for c, part in errors:
            _ = getattr(c.contact_placement_error, part), getattr(c.contact_velocity_error, part)

    plant_s = 5 * median_time(dynamics, inner) + 5 * median_time(integrate, inner)
    plant_s += median_time(sensors_and_log, inner)
    controllers_s = sum(
        controller_floor(c, plant.robot_position(i), inner)
        for i, c in enumerate(experiment.controllers)
    )
    # after the run, each robot's mass matrix at each logged sample (for V)
    log_s = 0.0
    for i, c in enumerate(experiment.controllers):
        q_robot = plant.robot_position(i)
        log_s += median_time(lambda c=c, q=q_robot: pin.crba(c.model, c.data, q), inner)
    return plant_s + controllers_s + log_s


def compiled_plant_step(experiment, steps: int) -> float:
    """The compiled loop's plant step alone (with held torques, no sample) [s per step].

    The floor the compiled closed loop is held to: its plant (coop-pin's RK4 step, or MuJoCo's
    mj_step), with the controllers, sensors and log left out. `steps` steps with the initial
    torques held (a fall, from the run's initial state), after a warm-up of 100 of them.
    """
    from coop_pin import compiled_loop

    loaded, plant = compiled_loop.loop_module(), experiment.plant
    if isinstance(plant, MujocoPlant):
        loop = loaded.MujocoLoop(plant.loop_layout(1))
    else:
        loop = compiled_loop.pinocchio_loop(loaded, plant, 1)
    loop.advance_steps(100)
    start = time.perf_counter()
    loop.advance_steps(steps)
    return (time.perf_counter() - start) / steps


def _run_per_sample(experiment, plan, steps: int, compiled: bool) -> float:
    """`Experiment.run` on the plan, in the compiled or the Python loop [s per sample]."""
    from coop_pin.compiled_loop import python_loop

    with contextlib.nullcontext() if compiled else python_loop():
        start = time.perf_counter()
        result = experiment.run(plan=plan)
        spent = (time.perf_counter() - start) / steps
    if result.status != "completed" or result.loop != ("compiled" if compiled else "python"):
        raise RuntimeError(f"benchmark run: {result.status} in {result.loop}: {result.message}")
    return spent


def _loop_per_sample(experiment, plan, steps: int) -> float:
    """The compiled closed loop alone (`simulate_sampled` on the plan) [s per sample].

    Its set-up, its samples and the range checks, progress and signals between its blocks; not
    the law's s, r and V computed from the log after it (`Experiment.run` adds them).
    """
    from coop_pin.simulate import simulate_sampled

    e, c = experiment, experiment.config
    start = time.perf_counter()
    result = simulate_sampled(
        e.plant, e.controllers, e.desired, c.duration, c.control_period, c.velocity_source,
        None, plan,
    )  # fmt: skip
    spent = (time.perf_counter() - start) / steps
    if result.status != "completed" or result.loop != "compiled":
        raise RuntimeError(f"benchmark loop: {result.status} in {result.loop}: {result.message}")
    return spent


def _loop_timing(build: Callable[[float], object], seconds: float, inner: int, rounds: int):
    """Per sample [s]: fast plan, exact plan, compiled run, Python run, their floors, the loop.

    The exact plan (every sample solved, `plan(exact=True)`) is timed first, then the plan from
    knots (`plan()`, what a run uses) on the same experiment; the runs use the latter. The
    Python loop's floor is its bare Pinocchio calls (`closed_loop_floor`), the compiled loop's
    its own plant step (`compiled_plant_step`). Whole runs of `seconds` (their set-up and the
    law's signals after them included), each form and the compiled plant step in turn over
    `rounds` rounds (machines drift over seconds): medians; and the compiled loop alone
    (`_loop_per_sample`) in the same rounds.
    """
    experiment = build(seconds)
    floor = closed_loop_floor(experiment, inner)
    steps = round(seconds / experiment.config.control_period)
    planning = []
    for exact in (True, False):
        start = time.perf_counter()
        plan = experiment.plan(exact=exact)
        planning.append((time.perf_counter() - start) / (steps + 1))
    compiled, python, plant_step, loop = [], [], [], []
    for _ in range(rounds):
        compiled.append(_run_per_sample(build(seconds), plan, steps, True))
        python.append(_run_per_sample(build(seconds), plan, steps, False))
        plant_step.append(compiled_plant_step(build(seconds), steps))
        loop.append(_loop_per_sample(build(seconds), plan, steps))
    median = statistics.median
    return (
        planning[1], planning[0], median(compiled), median(python), floor, median(plant_step),
        median(loop),
    )  # fmt: skip


def closed_loop_rows(seconds: float, inner: int, rounds: int) -> list[dict]:
    """The sampled closed loop at a 1 ms control period: both forms, planning, real-time factors."""
    rows = []
    for name, build in (
        ("paper", lambda s: paper_experiment(ExperimentConfig(duration=s))),
        ("panda_pair", _panda_experiment),
    ):
        planning, exact, compiled, loop, floor, plant_step, alone = _loop_timing(
            build, seconds, inner, rounds
        )
        rows.append(
            _row(
                f"{name}: closed-loop sample at 1 ms, compiled loop alone (controllers, RK4 "
                "plant, sensors, log: simulate_sampled)",
                alone,
                plant_step,
                f"against its own plant step (the floor, target <= 1.5x); a whole run "
                f"(Experiment.run: s, r, V after the loop) {compiled * 1e6:.1f} us a sample, "
                f"{compiled / plant_step:.2f}x",
            )
        )
        rows.append(
            _row(
                f"{name}: closed-loop sample at 1 ms, a whole compiled run (Experiment.run)",
                compiled,
                plant_step,
                f"real-time factor {1e-3 / compiled:.2f}x; the Python loop {loop / compiled:.2f}x "
                "slower",
            )
        )
        rows.append(
            _row(
                f"{name}: closed-loop sample at 1 ms, Python loop (the fallback)",
                loop,
                floor,
                f"real-time factor {1e-3 / loop:.2f}x; against its bare Pinocchio calls",
            )
        )
        rows.append(
            _row(
                f"{name}: desired signals per sample (the plan from knots, made once per run "
                "or sweep)",
                planning,
                float("nan"),
                f"the exact plan (every sample solved) {exact * 1e6:.1f} us in the same run: "
                f"{planning / exact:.2f}x; loop and plan in process: "
                f"{1e-3 / (compiled + planning):.2f}x real time",
            )
        )
    return rows


def mujoco_rows(seconds: float, rounds: int) -> list[dict]:
    """The sampled closed loop on MuJoCo's plant (RK4, 1 ms): both forms, against mj_step alone."""
    rows = []
    panda = build_scene(panda_pair_scene())
    for name, build in (
        ("paper", lambda s: paper_experiment(ExperimentConfig(duration=s, simulator="mujoco"))),
        (
            "panda_pair",
            lambda s: scene_experiment(panda, ExperimentConfig(duration=s, simulator="mujoco")),
        ),
    ):
        plan = build(seconds).plan()
        steps = round(seconds / 1e-3)
        compiled, python, plant_step = [], [], []
        for _ in range(rounds):
            compiled.append(_run_per_sample(build(seconds), plan, steps, True))
            python.append(_run_per_sample(build(seconds), plan, steps, False))
            plant_step.append(compiled_plant_step(build(seconds), steps))
        compiled_s, python_s = statistics.median(compiled), statistics.median(python)
        rows.append(
            _row(
                f"{name} on MuJoCo: closed-loop sample at 1 ms, compiled (against mj_step alone)",
                compiled_s,
                statistics.median(plant_step),
                f"real-time factor {1e-3 / compiled_s:.2f}x; the Python loop "
                f"{python_s / compiled_s:.2f}x slower ({python_s * 1e6:.1f} us)",
            )
        )
    return rows


def scaling_rows(seconds: float, inner: int, rounds: int) -> list[dict]:
    """Closed-loop step with m = 2, 4, 8 planar arms around one plate, per robot."""
    from ring import ring_scene

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for m in (2, 4, 8):
            scene = build_scene(ring_scene(m, Path(tmp)))

            def build(s: float, scene=scene):
                return scene_experiment(scene, ExperimentConfig(duration=s))

            _, _, compiled, _, _, plant_step, _ = _loop_timing(build, seconds, inner, rounds)
            note = f"{compiled / m * 1e6:.1f} us per robot (target: linear in m)"
            rows.append(
                _row(
                    f"ring of {m} arms: closed-loop sample at 1 ms, compiled (against its plant "
                    "step)", compiled, plant_step, note,
                )
            )  # fmt: skip
    return rows


def html_rows(tmp: Path) -> list[dict]:
    """Export of the paper run's playback: size and time."""
    from coop_pin.app.run import run_experiment
    from coop_pin.app.viewer.playback import export_html

    folder = tmp / "paper"
    run_experiment(paper_experiment(ExperimentConfig(duration=8.0)), folder, plots=False)
    start = time.perf_counter()
    export = export_html(folder, tmp / "paper.html")
    seconds = time.perf_counter() - start
    return [
        {
            "what": f"HTML export of the paper run (8 s, {export.frames} frames)",
            "median_us": seconds * 1e6,
            "floor_us": float("nan"),
            "ratio": float("nan"),
            "note": f"{export.size_bytes / 1e6:.2f} MB (limit 2 MB)",
        }
    ]


MARKDOWN = Path(__file__).resolve().parent.parent / "docs" / "benchmarks" / "latest.md"


class Report:
    """What the benchmarks print, kept to be written as the page docs/benchmarks/latest.md."""

    def __init__(self) -> None:
        self.parts: list[str] = []

    def table(self, title: str, text: str) -> None:
        """Print a titled table (and keep it under its title)."""
        print(f"\n{title}:" if title else "", flush=True)
        print(text, flush=True)
        # a note under a table is a paragraph of its own (markdown would join the lines)
        body = "\n".join(x if x.startswith("|") or not x else f"{x}\n" for x in text.splitlines())
        self.parts.append(f"### {title[:1].upper()}{title[1:]}\n\n{body}" if title else body)

    def markdown(self, host: dict, argv: list[str]) -> str:
        """The page: how and where it was measured, then the tables as printed."""
        command = " ".join(["python benchmarks/run.py", *argv])
        head = [
            "<!-- Written by `make bench` (benchmarks/run.py): do not edit by hand. -->",
            "",
            f"Measured by `{command}` on {host['date_utc']} UTC, at commit {_commit()}.",
            "",
            f"Machine: {host['platform']}, {host['cpu']}, {host['cores']} cores; Python "
            f"{host['python']}, Pinocchio {host['pinocchio']}, numpy {host['numpy']}.",
            "",
        ]
        return "\n".join(head) + "\n" + "\n\n".join(self.parts) + "\n"


def _commit() -> str:
    """The checkout's commit (short), and whether its tree had changes, for the page."""
    import subprocess

    def git(*args: str) -> str:
        result = subprocess.run(
            ["git", *args], capture_output=True, text=True, cwd=Path(__file__).parent
        )
        return result.stdout.strip() if result.returncode == 0 else ""

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    return f"{commit} (with uncommitted changes)" if git("status", "--porcelain") else commit


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; print the tables; write benchmarks/results.json and the docs' page."""
    import sys

    import work_precision
    from commands import command_rows, command_table, machine, machine_line
    from loop_parts import part_medians, parts_table
    from margin import margin_rows, margin_table
    from stages import stage_table, stage_times

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations and rounds")
    parser.add_argument("--rounds", type=int, help="rounds of the whole commands (default 5)")
    parser.add_argument("--json", default=str(Path(__file__).with_name("results.json")))
    parser.add_argument(
        "--markdown", default=str(MARKDOWN), help="the tables as a page of the docs ('': none)"
    )
    args = parser.parse_args(argv)
    given = sys.argv[1:] if argv is None else argv
    inner = 50 if args.quick else 300
    host = machine()
    report = Report()
    print(machine_line(host), flush=True)
    commands = command_rows(args.rounds or (2 if args.quick else 5))
    report.table(
        "the whole commands, timed from outside (benchmarks/commands.py)", command_table(commands)
    )
    stages = stage_times(1 if args.quick else 3)
    report.table("where a whole run's time goes (python benchmarks/stages.py)", stage_table(stages))
    parts = part_medians(0.5 if args.quick else 3.0)
    report.table(
        "where a loop sample's time goes (python benchmarks/loop_parts.py)", parts_table(parts)
    )
    margins = margin_rows(1 if args.quick else 3)
    report.table(
        "the stability margin that coop-pin check computes (python benchmarks/margin.py)",
        margin_table(margins),
    )
    paper = build_scene(paper_scene())
    paper_state = consistent_state(
        paper, object_configuration(paper, (1.25, 1.0, 0.0), (0, 0, 0)), np.zeros(3)
    )
    panda = build_scene(panda_pair_scene())
    panda_state = consistent_state(
        panda, object_configuration(panda, (0.0, 0.0, 0.4), (0, 0, 0)), np.zeros(6)
    )
    rows = plant_rows("paper", paper, paper_state, inner)
    rows += plant_rows("panda_pair", panda, panda_state, inner)
    rows += controller_rows(0.5 if args.quick else 3.0, inner)
    rows += closed_loop_rows(1.0 if args.quick else 6.0, inner, 1 if args.quick else 5)
    rows += scaling_rows(0.2 if args.quick else 2.0, inner, 1 if args.quick else 3)
    from coop_pin.compiled_loop import loop_module, mujoco_form

    if loop_module() is not None and mujoco_form(loop_module()) == "compiled":
        rows += mujoco_rows(1.0 if args.quick else 6.0, 1 if args.quick else 5)
    with tempfile.TemporaryDirectory() as tmp:
        rows += html_rows(Path(tmp))
    lines = ["| what | median [us] | floor [us] | ratio | note |", "|---|---|---|---|---|"]
    for r in rows:
        floor, ratio = r["floor_us"], r["ratio"]
        known = floor == floor  # no floor (NaN): blank cells
        cells = (
            f"{r['median_us']:.1f} | {floor:.1f} | {ratio:.2f}"
            if known
            else (f"{r['median_us']:.1f} | | ")
        )
        lines.append(f"| {r['what']} | {cells} | {r['note']} |")
    report.table("per-step costs, each beside its floor (benchmarks/run.py)", "\n".join(lines))
    duration = 1.0 if args.quick else 6.0
    try:
        import_mujoco()
        with_mujoco = True
        only = ""
    except MujocoNotInstalled as missing:
        with_mujoco = False
        only = f"(coop-pin's plant only: {missing})\n\n"
    plants, references = work_precision.measure(
        work_precision.configurations(mujoco=with_mujoco), duration, repeats=1 if args.quick else 3
    )
    report.table(
        f"work-precision, paper scene, {duration:g} s (python benchmarks/work_precision.py)",
        only + work_precision.table(plants, references),
    )
    document = {
        "machine": host,
        "commands": commands,
        "stages": stages,
        "loop_parts_s": parts,
        "margin": margins,
        "steps": rows,
        "work_precision": work_precision.as_json(plants, references, duration),
    }
    text = json.dumps(document, indent=2)
    atomic_write(args.json, lambda handle: handle.write(text.encode()))
    if args.markdown:
        page = report.markdown(host, given)
        atomic_write(args.markdown, lambda handle: handle.write(page.encode()))
        print(f"\nwrote {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
