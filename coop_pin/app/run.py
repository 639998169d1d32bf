"""Run an experiment and write its folder: trajectory.npz, metadata.json, metrics.json, figures.

A run whose loop met an exception (a controller or plant of the user's that raised) is written
as well, with every sample before it: status "failed", metadata.json's `error` (type, message,
sample, time, where) and its traceback in error.txt.

The folder is checked before anything is computed (`runs.check_run_target`) and written
whole after the run (`runs.RunWriter`): every data file into a staging folder beside it,
then one swap. When the file system refuses after the run (full disk, quota, read-only), the run
is saved instead in the system's temporary directory, and the error says where (or, when that
fails too, carries the metrics so that the numbers are not lost).

The figures are drawn in this process once the folder is in place, each written whole into it
(`plots.write_figures`): a figure that cannot be drawn, even for a full disk, is left out
and named in the summary; the data files are already written.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from signal import SIGINT
from typing import Any

import numpy as np

from .._version import __version__
from ..control.decentralized import DecentralizedController
from ..desired import knots
from ..errors import FiguresNotDrawn, OutputPathError, OutputWriteError
from ..experiments import Experiment
from ..scene import friction_vector
from ..scene.build import input_files
from ..simulate import RunFault, RunResult
from .interrupts import RunSignals, stop_on_signals
from .runs import RunWriter, check_run_target, strict_json, write_error
from .runs.contract import ERROR_FILE


@dataclass(frozen=True)
class RunSummary:
    """Where a run was written, how it ended, its metrics (as in metrics.json) and its id.

    `fault`: for a run that failed on an exception inside its loop, what raised (its traceback
    is the folder's error.txt); else None. `signal`: for an interrupted run, the number of the
    signal that stopped it (SIGINT for a Ctrl-C); else None. `ran`: on which plant and in which
    loop it ran (metadata.json's `simulator` and `loop_form`).
    """

    folder: Path
    status: str
    message: str
    metrics: dict[str, Any]
    run_id: str = ""
    figures_not_drawn: dict[str, str] = dataclasses.field(default_factory=dict)
    fault: RunFault | None = None
    signal: int | None = None
    ran: str = ""  # the plant and the loop's form: "MuJoCo's plant, compiled loop"


def metadata(experiment: Experiment) -> dict[str, Any]:
    """The scene and settings as run (JSON-ready)."""
    scene, config = experiment.scene, experiment.config
    own_plant = _own_plant(experiment.plant)
    robots = []
    for i, (robot, controller) in enumerate(zip(scene.robots, experiment.controllers, strict=True)):
        start = scene.robot_v_index[i]
        law = (
            {
                "gains": {
                    k: np.asarray(v).tolist()
                    for k, v in dataclasses.asdict(controller.gains).items()
                },
                "parameter_names": controller.regressor.names,
                "theta_true": experiment.theta_true[i].tolist(),
                "theta_hat_initial": controller.theta_hat_0.tolist(),
            }
            if isinstance(controller, DecentralizedController)
            else {}
        )
        robots.append(
            {
                "controller": type(controller).__name__,
                "name": robot.name,
                "urdf": str(Path(robot.urdf_path).resolve()),
                "base_position": robot.base_placement.translation.tolist(),
                "base_rotation": robot.base_placement.rotation.tolist(),
                "grasp_frame": robot.grasp_frame,
                "grasp_type": scene.grasps[i].type,
                "task_axes": list(scene.grasps[i].task_axes),
                "effort_limit": robot.model.effortLimit.tolist(),  # [N m], for the figures
                "true_friction": friction_vector(scene)[start : start + robot.nq].tolist(),
                "effort_limits": robot.effort_limits.tolist(),  # inf (null): unlimited
            }
            | law
        )
    return {
        "package_version": __version__,
        "scene": scene.spec.name,
        "scene_spec": portable_spec(dataclasses.asdict(scene.spec)),
        "object_urdf": str(Path(scene.object.urdf_path).resolve()),
        "object_root_joint": scene.object.root_joint,
        "gravity": list(scene.spec.gravity),
        "robots": robots,
        "mode": config.mode,
        "loop": config.loop,
        "literal_forces": config.literal_forces,
        "baseline": config.baseline,
        "duration": config.duration,
        "control_period": config.control_period,
        "simulator": config.simulator if own_plant is None else "own",
        "plant": own_plant or {"type": type(experiment.plant).__qualname__},
        "plant_step": float(experiment.plant.dt),
        "integrator": config.plant.integrator if own_plant is None else None,
        "mujoco_solref": _plant_setting(experiment, "solref"),
        "mujoco_solimp": _plant_setting(experiment, "solimp"),
        "torque_limits": config.plant.torque_limits,
        "baumgarte": dataclasses.asdict(config.plant.baumgarte),
        "sensors": dataclasses.asdict(config.plant.sensor_settings),
        "internal_force": experiment.desired.internal_force,
        "parameter_scale": config.parameter_scale,
        "object_offset": list(config.object_offset or ()),
        "uncertainty": {
            "parameter_scale": config.parameter_scale,
            "friction_estimate": config.friction_estimate,
            "object_offset": list(config.object_offset or ()),
            "redundant_offset": config.redundant_offset,
            "belief_sources": list(config.belief_sources),
            "object_mass_scale": config.object_mass_scale,
            "object_com_offset": list(config.object_com_offset or ()),
            "object_inertia_scale": config.object_inertia_scale,
            "object_urdf": config.object_urdf,
        },
        "gain_policy": scene.spec.gain_policy,
        "gain_overrides": {k: np.asarray(v).tolist() for k, v in config.gains.items()},
        "designed_gains": dict(experiment.design),
        "adaptation_gain_scale": config.adaptation_gain_scale,
        "seed": config.plant.sensor_settings.seed,
        # how the sampled loop's desired signals were made (theory §4.9); the continuous loop
        # evaluates them at its own instants (its plan only checks the path first)
        "plan": (
            {"method": "knots", "knot_step": knots.KNOT_STEP, "tolerance_q": knots.TOLERANCE}
            if config.loop == "sampled"
            else {"method": "exact, at each instant (the path checked at knots first)"}
        ),
    }


def _own_plant(plant: object) -> dict[str, str] | None:
    """A user's plant as metadata names it (its class); None: one of coop-pin's plants."""
    kind = type(plant)
    if kind.__module__.startswith("coop_pin."):
        return None
    return {"type": f"{kind.__module__}.{kind.__qualname__}"}


def _plant_setting(experiment: Experiment, name: str) -> list[float] | None:
    """The MuJoCo plant's grasp setting `name` (solref, solimp) as it ran; None: not MuJoCo."""
    value = getattr(getattr(experiment.plant, "config", None), name, None)
    return None if value is None else [float(x) for x in value]


def portable_spec(spec: dict[str, Any]) -> dict[str, Any]:
    """A scene spec (`dataclasses.asdict`) whose file paths are absolute.

    A source that names an existing file (relative to the working directory, as the scene was
    built) and the `package_dirs` become absolute, so that `plot` and `play` rebuild the scene
    from any directory; shipped and example-robot-data names stay names.
    """

    def absolute(source: str) -> str:
        path = Path(source).expanduser()
        return str(path.resolve()) if path.is_file() else source

    spec = dict(spec)
    spec["object"] = dict(spec["object"], source=absolute(spec["object"]["source"]))
    spec["robots"] = [
        dict(
            r,
            source=absolute(r["source"]),
            package_dirs=[str(Path(d).expanduser().resolve()) for d in r["package_dirs"]],
        )
        for r in spec["robots"]
    ]
    return spec


def progress_printer(duration: float, stream: Any = sys.stderr) -> Callable[[float], None]:
    """A progress line: simulated time and the real-time factor, refreshed every 0.25 s."""
    start = time.perf_counter()
    last = [0.0]

    def show(t: float) -> None:
        now = time.perf_counter()
        if now - last[0] < 0.25 and t < duration - 1e-9:
            return
        last[0] = now
        elapsed = max(now - start, 1e-9)
        filled = int(30 * min(t / duration, 1.0))
        stream.write(
            f"\r[{'#' * filled}{'.' * (30 - filled)}] t = {t:6.3f} / {duration:.3f} s, "
            f"{t / elapsed:5.2f}x real time"
        )
        stream.flush()

    return show


def run_experiment(
    experiment: Experiment,
    folder: Path | str,
    plots: bool = True,
    progress: Callable[[float], None] | None = None,
    refused: str | None = None,
) -> RunSummary:
    """Simulate, then write the run folder whole (also after a divergence or a stop).

    The summary's status is the loop's ("completed", "diverged", "interrupted", "failed"), or
    "not_converged" for a completed run whose object did not track within the scene's
    `[tracking]` tolerances (`coop_pin.verdict.judge`).

    A controller or plant that raises inside the loop ends the run "failed": the folder keeps
    every sample before it, metadata.json names the error (`error`: type, one-line message,
    sample, time, where), error.txt holds its traceback, and the metrics are those of the kept
    samples. One that raises at the first sample raises here, and nothing is written.

    SIGINT (Ctrl-C), SIGTERM and SIGHUP stop the run at the next sample and the folder keeps
    every sample so far (status "interrupted"); one that comes while the folder is written or
    its figures drawn waits until they are complete, then acts as it would have
    (`coop_pin.app.interrupts`). The previous signal handlers are back when this returns.

    Args:
        experiment: A built experiment that has not run yet.
        folder: The run folder: absent, empty or a run folder of only its run's files
            (replaced as a whole).
        plots: Also draw the figures into the folder (after its data files are written).
        progress: Called with the simulated time [s] after each sample.
        refused: What `coop-pin check` refuses in the scene, for a run forced anyway
            (metadata.json's `check`).

    Raises:
        OutputPathError: Before the run, a `folder` that must not be replaced (a file, FIFO,
            device, link, mount point, a folder of other files, or one holding the scene's
            URDFs).
        OutputWriteError: Before the run, a place that cannot be written; after it, a folder
            that could not be written (`rescued` and `metrics` say what was kept).
        DesiredPathError: Before the run, a desired path out of reach.
        SignalInterrupt: A signal before the loop (nothing was written), or one that waited for
            the folder and reached a handler that raises (`written` names the folder, and
            `summary` is the run's).
    """
    inputs = input_files(experiment.scene.spec)
    target = check_run_target(folder, inputs)  # a bad output path costs no computation
    with stop_on_signals() as signals:
        summary = _run_and_write(
            experiment, target, Path(folder), plots, progress, signals, refused
        )
        signals.written, signals.summary = target, summary
    return summary


def _run_and_write(
    experiment: Experiment,
    target: Path,
    folder: Path,
    plots: bool,
    progress: Callable[[float], None] | None,
    signals: RunSignals,
    refused: str | None = None,
) -> RunSummary:
    """The run and its folder, inside `stop_on_signals` (signals wait once the loop is over)."""
    started = time.perf_counter()  # the wall time counts the plan: a run without one makes it
    plan = experiment.plan()  # a path out of reach fails here, before the run and its folder
    planned = time.perf_counter()
    run_id = uuid.uuid4().hex
    described = metadata(experiment)  # before the run: paths resolve against today's directory
    signals.phase = "loop"
    try:
        result = experiment.run(progress, plan, stop=signals.stop)
    except BaseException:
        signals.loop_ended(interrupted=True)  # what raised answers the signal: nothing waits
        raise
    signals.loop_ended(interrupted=result.status == "interrupted")
    wall = time.perf_counter() - started
    plan_time = planned - started
    names = [r.name for r in experiment.scene.robots]
    samples = int(result.arrays["t"].size)
    metrics = experiment.metrics(result)
    status, message = metrics["status"], metrics.pop("message")
    metrics = strict_json(metrics | {"run_id": run_id})  # None: undefined
    if result.fault is None:  # a run that raised did not fail for its torques
        message += saturation_note(status, metrics)
    meta = described | {
        "run_id": run_id,
        "status": status,
        "message": message,
        "wall_time": wall,  # [s]: the plan's and the loop's
        "plan_time": plan_time,
        "samples": samples,
        "check": "passed" if refused is None else f"refused, run with --force: {refused}",
        "ground_truth": "object.pose" in result.arrays,  # false: a plant without ground_truth
        "loop_form": result.loop,  # the form that ran it: compiled, python, or both in turn
    }
    if experiment.config.loop == "sampled":  # its knots solved now, or kept (`plan_cache`)
        meta["plan"] = described["plan"] | {"knots_from_cache": plan.kept}
    fault = result.fault
    if fault is not None:
        meta["error"] = fault.summary() | {"traceback": ERROR_FILE}
    files = _RunFiles(run_id, result.arrays, meta, metrics, names if plots else [], fault)
    try:
        not_drawn = files.write(target)
    except OutputWriteError as e:
        raise files.rescue(e, target) from None
    stopped_by = (signals.asked or SIGINT) if status == "interrupted" else None
    plant = _PLANTS.get(str(described["simulator"]), "your own plant")
    ran = f"{plant}, {result.loop} loop"
    return RunSummary(folder, status, message, metrics, run_id, not_drawn, fault, stopped_by, ran)


_PLANTS = {"pinocchio": "coop-pin's plant", "mujoco": "MuJoCo's plant"}


def error_text(run_id: str, fault: RunFault) -> str:
    """error.txt of a failed run: which run, where the loop was, then the traceback."""
    return (
        f"coop-pin run {run_id} failed at sample {fault.sample} (t = {fault.t:.6g} s): "
        f"{fault.type} raised by {fault.where}; the {fault.sample} samples before it are kept\n\n"
        f"{fault.traceback}"
    )


def saturation_note(status: str, metrics: dict[str, Any]) -> str:
    """For a run that did not complete while its torques saturated: which robots, how long.

    Saturation is then the likely cause (the arms cannot give the torques the law asks for); ""
    for a completed run, or one that never saturated.
    """
    if status == "completed" or not metrics.get("saturated"):
        return ""
    robots = [
        f"'{name}' {m['saturated_fraction']:.0%} of the samples"
        for name, m in metrics["robots"].items()
        if m.get("saturated_fraction")
    ]
    return (
        f" (the torques were saturated at the effort limits before: {', '.join(robots)}; the "
        "arms may be unable to carry this load: coop-pin check compares the torques the motion "
        "needs with the limits)"
    )


@dataclass(frozen=True)
class _RunFiles:
    """The content of a run folder, ready to be written (`robots`: draw their figures).

    `fault`: what raised in a failed run's loop; its traceback is written as error.txt.
    """

    run_id: str
    arrays: dict[str, np.ndarray]
    metadata: dict[str, Any]
    metrics: dict[str, Any]
    robots: list[str]
    fault: RunFault | None = None

    def write(self, target: Path, figures: bool = True) -> dict[str, str]:
        """Write the folder whole at `target` (`runs.RunWriter`), then its figures.

        Returns the figures that could not be drawn, and why: they are drawn into the folder
        once its data files and manifest are in place, so the run never depends on them.
        """
        samples = int(self.arrays["t"].size)
        with RunWriter(target, self.run_id) as writer:
            writer.add_npz("trajectory.npz", self.arrays)
            writer.add_json("metadata.json", self.metadata)
            writer.add_json("metrics.json", self.metrics)
            if self.fault is not None:
                writer.add_unlisted(ERROR_FILE, error_text(self.run_id, self.fault).encode())
            writer.commit(samples)
            if figures and self.robots and samples > 1:
                return _draw_figures(self.arrays, self.metadata, target, writer.folder_fd)
        return {}

    def rescue(self, error: OutputWriteError, target: Path) -> OutputWriteError:
        """After `target` could not be written: save the run (no figures) in the temp directory.

        Returns the error to raise: it says where the run went, or that only the metrics (which
        it carries) are left.
        """
        spare = Path(tempfile.gettempdir()) / f"coop-pin-rescue-{self.run_id}"
        unchanged = f"{target} is unchanged"
        try:
            self.write(spare, figures=False)
        except (OutputWriteError, OutputPathError) as again:
            rescued = None
            then = (
                f"saving it in {spare.parent} failed too ({_reason(again)}): the trajectory is "
                f"lost, its metrics follow; {unchanged}"
            )
        else:
            rescued = spare
            then = (
                f"the run was saved in {spare}/ instead (coop-pin plot {spare} draws its "
                f"figures; move it where it belongs); {unchanged}"
            )
        cause = error.__cause__
        message = str(write_error(cause, target, then)) if isinstance(cause, OSError) else then
        return OutputWriteError(message, target, error.errno, rescued, self.metrics)


def draw_figures(experiment: Experiment, result: RunResult, folder: Path | str) -> list[Path]:
    """The figures of a run of `experiment` (any plant, any controllers) into `folder`, as PNG.

    The folder is made if missing; a figure of the same name there is replaced (each is written
    whole). A figure that cannot be drawn from this log (e.g. the law's signals of a controller
    of your own) is left out and the others are drawn: `FiguresNotDrawn` then says which.
    """
    from .plots import write_figures  # matplotlib: only to draw

    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    return write_figures(result.arrays, metadata(experiment), target)


def _draw_figures(
    arrays: dict[str, np.ndarray], metadata: dict[str, Any], folder: Path, dir_fd: int
) -> dict[str, str]:
    """Every figure of a written run into its folder (`dir_fd`); those not drawn, and why.

    A figure that fails is left out (`FiguresNotDrawn`); an output error (a full disk) stops the
    drawing, and every figure not written by then is left out with its reason.
    """
    from .plots import figure_setup, run_jobs, write_figures  # matplotlib: only to draw

    try:
        write_figures(arrays, metadata, folder, dir_fd=dir_fd)
    except FiguresNotDrawn as e:
        return e.failed
    except (OutputWriteError, OutputPathError) as e:
        written, why = set(os.listdir(dir_fd)), f"{type(e).__name__}: {_reason(e)}"
        names = run_jobs(arrays, figure_setup(metadata))
        return {name: why for name in names if name not in written}
    return {}


def _reason(error: Exception) -> str:
    """The part of an output error that says why (before its advice)."""
    return str(error).split(";")[0].split(": ", 1)[-1]
