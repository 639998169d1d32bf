"""The `coop-pin` command: `main(argv=None)`."""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from .. import validation
from ..errors import (
    CoopPinError,
    FiguresNotDrawn,
    InvalidValue,
    OutputPathError,
    OutputWriteError,
    RunFolderError,
    SignalInterrupt,
    SweepError,
)
from .blas import one_thread_by_environment
from .interrupts import signals_as_ctrl_c

if TYPE_CHECKING:
    from ..scene import Scene, SceneSpec
    from .run import RunSummary


def _spec(name_or_path: str) -> SceneSpec:
    """A built-in scene or a scene file (the models' packages are imported here, not at start)."""
    from ..scene import load_scene_spec

    return load_scene_spec(name_or_path)


def _scene(name_or_path: str) -> Scene:
    """The built scene of a built-in name or a scene file."""
    from ..scene import build_scene

    return build_scene(_spec(name_or_path))


def _summary(name_or_path: str) -> str:
    """`coop-pin describe`'s text of a scene."""
    from ..compiled_loop import form
    from ..scene.summary import describe_scene

    return f"{describe_scene(_scene(name_or_path))}\n  loop: {form()}"


def _cmd_scenes(_: argparse.Namespace) -> int:
    from ..scene import BUILTIN_SCENES

    for name in sorted(BUILTIN_SCENES):
        print(f"{name:12s} {BUILTIN_SCENES[name]().description}")
    return 0


def _cmd_robots(_: argparse.Namespace) -> int:
    from ..robots import example_robot_names

    print("\n".join(example_robot_names()))
    return 0


def _cmd_describe(args: argparse.Namespace) -> int:
    if not args.toml:
        if args.set:
            raise SweepError("--set changes the run's values, which describe --toml writes")
        print(_summary(args.scene))
        return 0
    from ..experiments import ExperimentConfig, scene_experiment
    from ..experiments.effective import effective_spec
    from ..scene.toml import scene_toml
    from .checks import margin_report

    scene = _scene(args.scene)
    experiment = scene_experiment(scene, _with_sets(ExperimentConfig(), args.set, scene.spec))
    spec = effective_spec(experiment)
    print(f"# coop-pin describe {args.scene} --toml: every value the run uses, defaults included")
    print("\n".join(f"# {line}" for line in margin_report(experiment)))
    print(scene_toml(spec), end="")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from ..experiments import ExperimentConfig, scene_experiment
    from ..experiments.design import tune

    scene = _scene(args.scene)
    experiment = scene_experiment(
        scene, _with_sets(ExperimentConfig(duration=1.0), args.set, scene.spec)
    )

    def progress(gains: dict, trial) -> None:
        shown = ", ".join(f"{k} = {v:g}" for k, v in gains.items()) or "the scene's own gains"
        print(f"  tried {shown}: {trial.why}", file=sys.stderr, flush=True)

    print(
        "coop-pin tune: each candidate must hold the loop at T and 2 T; its score is the larger "
        "of the object's errors at the run's end over the [tracking] tolerances (< 1: converged)",
        file=sys.stderr,
    )

    found = tune(experiment, rounds=args.rounds, progress=progress, duration=args.duration)
    print(
        f"# coop-pin tune {args.scene}: {found.tried} candidates; these hold the loop at T and "
        f"2 T and track {1e3 * found.position_error:.3g} mm, "
        f"{1e3 * found.orientation_error:.3g} mrad over the last {found.window:g} s of a "
        f"{found.duration:g} s run"
    )
    print("\n".join(f"# {line}" for line in found.margin.lines()))
    if not found.gains:
        print("# no candidate did better than the scene's own gains: keep them (this empty table")
        print("# changes nothing)")
    print("[gains]")
    for key, value in found.gains.items():
        if "." not in key:
            print(f"{key} = {value!r}")
    for key, value in found.gains.items():
        if "." in key:
            robot, name = key.split(".", 1)
            print(f"# and in the [[robots]] table of '{robot}': gains = {{ {name} = {value!r} }}")
    return 0


def _with_sets(config, sets: Sequence[str] | None, spec, options: dict | None = None):
    """The config with `options` ({scene-file setting: value}) and `--set NAME=VALUE` applied."""
    from .settings import check_point, parse_setting, target_of

    options = options or {}
    point: dict = dict(options)
    for item in sets or ():
        name, equals, value = (part.strip() for part in item.partition("="))
        if not equals or not name or not value:
            raise SweepError(f"--set takes NAME=VALUE (got '{item}')")
        if target_of(name) in options:
            option = _OPTION_OF[target_of(name)]
            raise SweepError(f"--{option} and --set {name} set the same thing; give it once")
        if name in point:
            raise SweepError(f"--set names {name} twice; give it once")
        try:
            point[name] = parse_setting(name, value)
        except SweepError as e:
            raise SweepError(f"--set {item}: {e}") from None
    return check_point(point, config, spec)


def _experiment_for(args: argparse.Namespace):
    from ..experiments import ExperimentConfig, scene_experiment

    options = {
        setting: getattr(args, option)
        for option, setting in _OPTION_SETS.items()
        if getattr(args, option) is not None
    }
    if "plant.torque_limits" in options:  # --no-limits
        options["plant.torque_limits"] = False
    scene = _scene(args.scene)
    return scene_experiment(scene, _with_sets(ExperimentConfig(), args.set, scene.spec, options))


# `run` and `demo`'s options -> the scene-file setting each sets (None: the scene's)
_OPTION_SETS = {
    "duration": "run.duration", "mode": "run.mode", "loop": "run.loop",
    "baseline": "run.baseline", "seed": "sensors.seed", "no_limits": "plant.torque_limits",
    "plant": "run.simulator",
}  # fmt: skip
_OPTION_OF = {setting: option.replace("_", "-") for option, setting in _OPTION_SETS.items()}


def _inputs(scene: str) -> list[Path]:
    """The files a command on `scene` reads (its scene file, the URDFs it names): no output."""
    from ..scene.build import input_files

    return input_files(_spec(scene), scene)


def _cmd_run(args: argparse.Namespace) -> int:
    from ..verdict import exit_code, status_line
    from .run import progress_printer, run_experiment
    from .runs import check_run_target

    out = f"runs/{Path(args.scene).stem}" if args.out is None else args.out
    inputs = _inputs(args.scene)
    check_run_target(out, inputs)  # before the scene is built: a wrong path costs no computation
    if args.html is not None:
        _check_html_target(args.html, out, inputs)
    experiment = _experiment_for(args)
    experiment.check_memory()  # before the checks' work: a log that cannot fit costs nothing
    if args.html is not None:  # the playback's meshes: one that does not load fails before the run
        experiment.scene.visual_model  # noqa: B018 (loaded on first read)
    refused = _refused_by_check(experiment, args.force)
    progress = None if args.quiet else progress_printer(experiment.config.run.duration)
    try:
        try:
            summary = run_experiment(
                experiment, out, plots=not args.no_plots, progress=progress, refused=refused
            )
        finally:  # the progress line ends before whatever is printed next (a signal's line too)
            if progress is not None:
                print(file=sys.stderr)
    except OutputWriteError as e:
        if e.metrics is None:  # refused before the run: nothing was computed
            raise
        print(f"coop-pin: error: {e}", file=sys.stderr)
        print(f"run {status_line(e.metrics['status'])}, not written to {out}")
        _print_metrics(e.metrics)
        return 2
    except SignalInterrupt as e:  # it waited for the folder: the run's summary, then the signal
        if e.summary is not None:
            _print_run(e.summary, args)
        raise
    _print_run(summary, args)
    if args.html:
        _export_html(summary.folder, args.html, args.fps)
    return exit_code(summary.status, summary.signal)


def _refused_by_check(experiment, force: bool) -> str | None:
    """What `coop-pin check` refuses in the scene, raised; with `--force`, warned and returned.

    Checks passed are kept by content (`checks.passed_key`): the same scene, settings and files
    pass again without the work. A refusal is not kept: it is found again, and said, each time.
    """
    import numpy as np

    from .. import cache
    from ..experiments.design import designs_gains
    from .checks import margin_report, passed_key, refusals

    if experiment.scene.spec.motion is None:
        return None
    key = passed_key(experiment)
    if key is not None and cache.load(_PASSED, key) is not None:
        return None
    try:
        refusals(experiment)
        if not designs_gains(experiment.scene, experiment.config):  # designed: they hold it
            margin_report(experiment, refuse=True)  # UnstableGains names a gain that holds
    except CoopPinError as e:
        if not force:
            raise
        print(f"coop-pin: warning: check refuses this scene; running it anyway (--force): {e}",
              file=sys.stderr)  # fmt: skip
        return str(e)
    if key is not None:
        cache.store(_PASSED, key, {"passed": np.array(True)})
    return None


_PASSED = "run checks"  # the cache's kind for checks passed


def _print_run(summary: RunSummary, args: argparse.Namespace) -> None:
    """What `run` prints of a written run: status, files, figures left out, metrics."""
    from ..verdict import status_line

    saturated = summary.status == "completed" and summary.metrics.get("saturated")
    traceback = f" (traceback: {summary.folder}/error.txt)" if summary.fault else ""
    print(
        f"run {status_line(summary.status)}{': ' + summary.message if summary.message else ''}"
        + (", with torques saturated at the effort limits" if saturated else "")
        + traceback
    )
    files = "trajectory.npz, metadata.json, metrics.json, manifest.json"
    files += ", error.txt" if summary.fault else ""
    print(f"wrote {summary.folder}/ ({files}{'' if args.no_plots else ', figures'})")
    print(f"ran on {summary.ran}")
    for name, why in summary.figures_not_drawn.items():
        print(f"figure {name} not drawn ({why}); the log and the other figures are written")
    _print_metrics(summary.metrics)  # before the export: a failed export keeps the numbers shown


def _number(value: float | None, unit: str) -> str:
    """A metric for the terminal: None (undefined, e.g. after the settle time) is n/a."""
    return "n/a" if value is None else f"{value:.3g} {unit}".rstrip()


def _print_metrics(metrics: dict) -> None:
    """The summary lines of a run's metrics (as in metrics.json: undefined values are None)."""
    if "object_position_error_final" not in metrics:
        return
    for quantity, unit in (("position", "m"), ("orientation", "rad")):
        print(_object_error_line(metrics, quantity, unit))
    within = True
    for name, m in metrics["robots"].items():
        print(
            f"{name}: force error final {_number(m['force_error_final'], 'N')}, "
            f"|s| {_number(m.get('s_final'), '')}, |r| {_number(m.get('r_final'), '')}, "
            f"torque RMS {_number(m['torque_rms'], 'N m')}"
        )
        over = _over_limits(m)
        if m.get("saturated_fraction"):
            print(
                f"{name}: SATURATED {m['saturated_fraction']:.1%} of the samples "
                f"({m['saturated_time']:.3g} s): {', '.join(over)}"
            )
        elif over:  # a run without limits (--no-limits)
            print(
                f"{name}: commanded torques above the effort limits, applied unsaturated: "
                + ", ".join(over)
            )
        within = within and not over
    if within and metrics.get("saturated") is False:
        print("torques within the effort limits throughout (no saturation)")


def _object_error_line(metrics: dict, quantity: str, unit: str) -> str:
    """`object position error: final ..., max over the last 1 s ..., max after 4 s ..., max ...`."""
    key = f"object_{quantity}_error"
    after, settle = metrics[f"{key}_max_after_settle"], metrics["settle_time"]
    shorter = " (run shorter than the settle time)" if metrics["duration"] < settle else ""
    window, late, whole = metrics.get("window"), "", ""
    if window is not None and f"{key}_late" in metrics:
        late = f", max over the last {window:g} s {_number(metrics[f'{key}_late'], unit)}"
    if f"{key}_max" in metrics:
        whole = f", max over the run {_number(metrics[f'{key}_max'], unit)}"
    return (
        f"object {quantity} error: final {_number(metrics[f'{key}_final'], unit)}{late}, "
        f"max after {settle:g} s {_number(after, unit)}{shorter if after is None else ''}{whole}"
    )


def _over_limits(m: dict) -> list[str]:
    """A robot's joints whose peak |commanded torque| passed the effort limit, in words."""
    peaks, limits = m.get("torque_peak", []), m.get("torque_limit") or []
    names = m.get("joints") or [f"joint {j + 1}" for j in range(len(peaks))]
    return [
        f"{joint} peak {peak:.3g} > limit {limit:.3g} N m"
        for joint, peak, limit in zip(names, peaks, limits, strict=False)
        if limit is not None and peak is not None and peak > limit
    ]


def _export_html(folder: Path, html: str, fps: float) -> None:
    """Export a run folder's playback and say so (the viewer imported only when asked for)."""
    from .viewer.playback import export_html

    export = export_html(folder, html, fps)
    print(
        f"wrote {export.path} ({export.size_bytes / 1e6:.2f} MB, {export.frames} frames at "
        f"{export.fps:.0f} fps, {export.meshes} distinct meshes; opens with no server)"
    )


def _check_html_target(html: str, run_folder: Path | str, inputs: Sequence[Path] = ()) -> None:
    """Refuse an HTML path that is not a regular file's, one of `inputs`, or in the run folder."""
    from .runs import check_file_target
    from .viewer.page import PLAYBACK

    if not html:
        raise OutputPathError("--html '' is empty; give the path of the HTML file to write")
    target = check_file_target(html, inputs, PLAYBACK)
    folder = Path(os.path.realpath(run_folder))
    if folder in Path(os.path.realpath(target)).parents:
        raise OutputPathError(
            f"--html {html} is inside the run folder {run_folder} (its files are one run and are "
            "replaced together); write the playback beside it, e.g. "
            f"{folder.parent / (folder.name + '.html')}"
        )


def _cmd_play(args: argparse.Namespace) -> int:
    import time

    folder = Path(args.run_dir)
    if args.html is not None:
        _check_html_target(args.html, folder)
        _export_html(folder, args.html, args.fps)
        return 0
    from .viewer.playback import play_live

    server = play_live(folder, host=args.host, open_browser=args.open)
    print(f"viewer: {server.web_url} (listening on {args.host}; Ctrl-C stops)", flush=True)
    try:
        deadline = time.monotonic() + args.seconds if args.seconds else None
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    """The figures again, from the checked log, into the same folder (the manifest left as is)."""
    from .plots import write_figures
    from .runs import RunFolder

    with RunFolder(args.run_dir) as folder:
        run = folder.read()
        try:
            paths = write_figures(run.arrays, run.metadata, folder.path, dir_fd=folder.fd)
        except FiguresNotDrawn as e:
            print(f"wrote {len(e.paths)} figures into {folder.path}/")
            raise
        except OutputWriteError as e:
            if e.errno != errno.ENOENT:
                raise
            raise RunFolderError(
                f"{folder.path} was replaced by another run while its figures were drawn; the "
                f"new run keeps its own: coop-pin plot {folder.path} draws them again"
            ) from None
    print(f"wrote {len(paths)} figures into {folder.path}/")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from ..experiments import ExperimentConfig
    from .checks import check_scene

    spec = _spec(args.scene)
    print(check_scene(spec, _with_sets(ExperimentConfig(duration=0.1), args.set, spec)))
    return 0


def _parse_axes(specs: Sequence[str], option: str = "--grid") -> dict[str, list]:
    """'NAME=V1,V2,...' strings to {name: [values]}, each value of the kind NAME takes.

    Raises:
        SweepError: A bad item, a name given twice, or `parse_value`'s, naming the option.
    """
    from .settings import parse_value

    axes: dict[str, list] = {}
    for spec in specs:
        name, equals, values = (part.strip() for part in spec.partition("="))
        if not equals or not name or not values:
            raise SweepError(f"{option} takes NAME=V1,V2,... (got '{spec}')")
        if name in axes:
            raise SweepError(
                f"{option} names {name} twice; give all its values once: {option} {name}=V1,V2"
            )
        try:
            axes[name] = [parse_value(name, item) for item in values.split(",")]
        except SweepError as e:
            raise SweepError(f"{option} {spec}: {e}") from None
    return axes


def _parse_ranges(specs: Sequence[str]) -> dict[str, tuple[float, float]]:
    """'NAME=LOW,HIGH' strings to {name: (low, high)}, for settings that take a number."""
    from .settings import parameters

    ranges = {}
    for name, values in _parse_axes(specs, "--random").items():
        kind = parameters().get(name, "gain")  # parsed already: else gains.ROBOT.NAME
        if kind not in ("number", "gain"):
            raise SweepError(
                f"--random {name}: {name} takes {kind} values; --random draws numbers in a range "
                "(e.g. parameter_scale, gains.ell); sweep it with --grid"
            )
        if len(values) != 2:
            raise SweepError(f"--random {name}: give two numbers, LOW,HIGH (got {len(values)})")
        ranges[name] = (float(values[0]), float(values[1]))
    return ranges


def _cmd_sweep(args: argparse.Namespace) -> int:
    import json
    import time

    from ..experiments import ExperimentConfig
    from . import sweep
    from .settings import describe_point

    sweep.check_output(args.out, _inputs(args.scene))
    if args.grid and args.random:
        raise SweepError("--grid and --random are alternatives; give one of them")
    if args.random:
        points = sweep.random_points(args.samples, _parse_ranges(args.random), args.seed)
    else:  # (a duration is checked as --duration's by `parse_value`)
        points = sweep.grid(**_parse_axes(args.grid or ["seed=0"]))
    base = ExperimentConfig(duration=args.duration)
    progress = None if args.quiet else sweep.ProgressPrinter(sys.stderr)
    start, before = time.perf_counter(), _file_state(args.out)
    try:
        rows = sweep.run_sweep(
            args.scene, points, base, args.scheduler, args.workers, args.out, progress=progress
        )
    except KeyboardInterrupt:  # where the table stands, then the signal's own line
        if progress is not None:
            progress.close()
        table = (
            "is as it was: no row had finished"
            if before
            else "was not written: no row had finished"
        )
        if _file_state(args.out) != before:
            table = "holds the rows that finished"
        print(f"coop-pin: the sweep stopped; {args.out} {table}", file=sys.stderr)
        raise
    finally:  # a stopped sweep's progress line ends before the message that says so
        if progress is not None:
            progress.close()
    summary = sweep.summarize(rows, wall_time=time.perf_counter() - start)
    print(f"wrote {args.out} ({len(rows)} runs)")
    print(_sweep_throughput(summary))
    print(json.dumps(summary, indent=2))
    failed = sweep.failed_points(rows)
    for row in failed:
        point = describe_point({k: row[k] for k in points[row["point"]]})
        print(f"coop-pin: point {row['point']} ({point}) failed: {row['message']}", file=sys.stderr)
    return 1 if failed else 0


def _file_state(path: str) -> tuple[int, int] | None:
    """(inode, modification time) of a file, None when there is none: a replaced file differs."""
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_ino, info.st_mtime_ns


def _sweep_throughput(summary: dict[str, Any]) -> str:
    """`40 runs (1 failed) in 312.0 s: 7.7 runs/min; simulated time per wall time ...`."""
    return (
        f"{summary['runs']} runs ({summary['failed']} failed) in {summary['wall_time']:.1f} s: "
        f"{summary['runs_per_minute']:.1f} runs/min; simulated time per wall time "
        f"{summary['real_time_factor_mean']:.2f} per run (mean), "
        f"{summary['real_time_factor_sweep']:.2f} for the whole sweep"
    )


def _cmd_demo(args: argparse.Namespace) -> int:
    """The main job: the scene's summary, then the paper's Section V run into runs/paper."""
    print(_summary(args.scene))
    status = _cmd_run(args)
    folder = Path(args.out or f"runs/{Path(args.scene).stem}").resolve()
    print(f"figures: {folder}/fig1_object.png ... fig4_torque.png; log: {folder}/trajectory.npz")
    return status


def _cmd_compare(args: argparse.Namespace) -> int:
    from ..experiments import ExperimentConfig
    from .compare import compare_baselines, markdown_table

    scene = _scene(args.scene)
    if args.sensors:
        from ..plant.plant import PlantConfig
        from ..plant.sensors import SensorConfig
        from .compare import sensor_table

        sensors = SensorConfig(encoder_counts_per_revolution=2**16, force_noise=0.05, seed=1)
        config = ExperimentConfig(duration=args.duration, plant=PlantConfig(sensors=sensors))
        print(
            "16-bit encoders (65536 counts per revolution), force sensors with 0.05 N noise:\n"
            + sensor_table(compare_baselines(config, ["none", "finite_difference"], scene))
        )
        return 0
    rows = compare_baselines(ExperimentConfig(duration=args.duration), scene=scene)
    print(markdown_table(rows))
    return 0


MAX_WORKERS = 256  # local worker processes of a sweep


class _DefaultsShown(argparse.HelpFormatter):
    """Help that ends with an option's default, when it has one worth saying (not None/False)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text:
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one line, and whose help shows the options' defaults."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(formatter_class=_DefaultsShown, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Print `coop-pin: error: MESSAGE (see 'coop-pin CMD --help')` and exit 2."""
        line = validation.one_line(f"{message} (see '{self.prog} --help')")
        self.exit(2, f"coop-pin: error: {line}\n")


def _option(convert: Callable[[str], Any], check: Callable[[Any], Any]) -> Callable[[str], Any]:
    """An option's `type=`: `check(convert(text))`, its `InvalidValue` argparse's error (exit 2).

    A text that does not convert is checked as it is, for the check to name it.
    """

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            value = text
        try:
            return check(value)
        except InvalidValue as e:
            raise argparse.ArgumentTypeError(e.problem) from None

    return parse


def _run_duration(value: Any) -> float:
    """As the scene file's `[run] duration` is declared (> 0, at most 3600 s)."""
    from ..scene.spec import setting_named

    return setting_named("run.duration").convert(value, "duration")


def _frame_rate(value: Any) -> float:
    """Frames per second of the HTML playback, > 0 and at most the viewer's maximum."""
    from .viewer.frames import check_fps

    return check_fps(value)


def _points(value: Any) -> int:
    """Random points, from 1 to the sweep's `MAX_POINTS`."""
    from .settings import MAX_POINTS

    return validation.integer(value, "samples", at_least=1, at_most=MAX_POINTS)


_duration = _option(float, _run_duration)
_fps = _option(float, _frame_rate)
_samples = _option(int, _points)
_rounds = _option(int, lambda v: validation.integer(v, "rounds", at_least=1, at_most=10))
_seconds = _option(float, lambda v: validation.bounded(v, "seconds", at_least=0.0, unit="s"))
_seed = _option(int, lambda v: validation.integer(v, "seed", at_least=0))
_workers = _option(int, lambda v: validation.integer(v, "workers", at_least=1, at_most=MAX_WORKERS))


def _host(text: str) -> str:
    """--host: an address of this machine's (`check_host`: resolved, and bindable at once)."""
    from .viewer.server import check_host

    try:
        return check_host(text)
    except CoopPinError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


_DESCRIPTION = (
    "Several robot arms holding one object, each under its own output-feedback adaptive "
    "controller (Sadati and Elhamifar, 2005): simulate, check, sweep, plot and play back. "
    "'coop-pin demo' runs the paper's Section V example."
)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="coop-pin", description=_DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("scenes", help="list the built-in scenes").set_defaults(run=_cmd_scenes)
    sub.add_parser("robots", help="list the example-robot-data names").set_defaults(run=_cmd_robots)
    compare = sub.add_parser("compare", help="the law against its baselines, as a table")
    compare.add_argument("scene", nargs="?", default="paper")
    compare.add_argument(
        "--duration", type=_duration, help="simulated time [s] (default: the scene's, 6)"
    )
    compare.add_argument(
        "--sensors", action="store_true", help="observer against encoder finite differences"
    )
    compare.set_defaults(run=_cmd_compare)
    play = sub.add_parser("play", help="3D playback of a run (live viewer, or --html FILE)")
    play.add_argument("run_dir")
    play.add_argument("--html", help="write a self-contained HTML file instead")
    play.add_argument("--fps", type=_fps, default=30.0, help="frames per second of the HTML file")
    play.add_argument(
        "--host", type=_host, default="127.0.0.1", help="address (of this machine) to listen on"
    )
    play.add_argument("--open", action="store_true", help="open the viewer in a browser")
    play.add_argument(
        "--seconds", type=_seconds, default=0.0, help="stop after this long (0: Ctrl-C)"
    )
    play.set_defaults(run=_cmd_play)
    plot = sub.add_parser("plot", help="the figures of a run again, from its log")
    plot.add_argument("run_dir")
    plot.set_defaults(run=_cmd_plot)
    check = sub.add_parser("check", help="load a scene, check reachability and gain conditions")
    check.add_argument("scene", help=_SCENE)
    check.add_argument("--set", **_SET)
    check.set_defaults(run=_cmd_check)
    sweep = sub.add_parser("sweep", help="run a scene over a grid or random samples; one table")
    sweep.add_argument("scene", help=_SCENE)
    sweep.add_argument("--grid", action="append", help="NAME=V1,V2,... (repeat for more axes)")
    sweep.add_argument("--random", action="append", help="NAME=LOW,HIGH (uniform samples)")
    sweep.add_argument("--samples", type=_samples, default=10, help="number of random samples")
    sweep.add_argument("--seed", type=_seed, default=0, help="seed of the random samples")
    sweep.add_argument(
        "--duration", type=_duration, help="simulated time per run [s] (default: the scene's, 6)"
    )
    sweep.add_argument("--out", default="sweep.csv", help="the CSV table")
    sweep.add_argument("--scheduler", help="Dask scheduler address (default: local)")
    sweep.add_argument("--workers", type=_workers, help="local worker processes")
    sweep.add_argument("--quiet", action="store_true", help="no progress display")
    sweep.set_defaults(run=_cmd_sweep)
    tune = sub.add_parser(
        "tune", help="search gains for margin and tracking; print them as a [gains] table"
    )
    tune.add_argument("scene", help=_SCENE)
    tune.add_argument("--set", **_SET)
    tune.add_argument(
        "--duration", type=_duration, help="each trial run [s] (default: motion + 2 s)"
    )
    tune.add_argument("--rounds", type=_rounds, default=2, help="rounds of the search (default 2)")
    tune.set_defaults(run=_cmd_tune)
    describe = sub.add_parser("describe", help="load a scene and print its models")
    describe.add_argument("scene", nargs="?", default="paper", help=_SCENE)
    describe.add_argument(
        "--toml", action="store_true", help="print the scene with every value a run uses"
    )
    describe.add_argument("--set", **_SET)
    describe.set_defaults(run=_cmd_describe)
    for name, text in (
        ("run", "simulate a scene and write its run folder"),
        ("demo", "describe a scene, run it and name its figures (the paper's Section V)"),
    ):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument("scene", nargs="?", default="paper", help=_SCENE)
        cmd.add_argument(
            "--duration", type=_duration, help="simulated time [s] (default: [run]'s, 6)"
        )
        cmd.add_argument(
            "--mode", choices=["A", "B"], help="A (default): closed chain; B: prescribed paths"
        )
        cmd.add_argument(
            "--loop",
            choices=["sampled", "continuous"],
            help="sampled (default): the controllers run every control period (zero-order hold); "
            "continuous: their laws integrated with the plant",
        )
        cmd.add_argument(
            "--plant",
            choices=["pinocchio", "mujoco"],
            help="the simulator: coop-pin's closed chain (pinocchio, default), or MuJoCo "
            "(pip install coop-pin[mujoco])",
        )
        cmd.add_argument(
            "--baseline",
            choices=["none", "no_adaptation", "true_velocity", "finite_difference"],
            help="none (default): the paper's law; or without adaptation, with the true joint "
            "velocities, or with encoder finite differences instead of the observer",
        )
        cmd.add_argument("--out", help="run folder (default runs/SCENE)")
        cmd.add_argument("--no-plots", action="store_true", help="skip the figures")
        cmd.add_argument(
            "--no-limits",
            action="store_const",
            const=True,
            help="apply the commanded torques unsaturated (the ideal law; default: clip each "
            "joint at its URDF effort limit)",
        )
        cmd.add_argument("--seed", type=_seed, help="seed of the sensor noise (default 0)")
        cmd.add_argument("--quiet", action="store_true", help="no progress bar")
        cmd.add_argument("--html", help="also export the playback to this HTML file")
        cmd.add_argument(
            "--force",
            action="store_true",
            help="run a scene that `coop-pin check` refuses (recorded in metadata.json)",
        )
        cmd.add_argument("--set", **_SET)
        cmd.add_argument(
            "--fps", type=_fps, default=30.0, help="frames per second of the HTML playback"
        )
        cmd.set_defaults(run=_cmd_run if name == "run" else _cmd_demo)
    return parser


_SCENE = "built-in name or TOML path"
_SET: dict[str, Any] = {
    "action": "append", "metavar": "NAME=VALUE",
    "help": "change one setting, as coop-pin sweep names it (gains.ell=60, gains.left.K_scale=2, "
    "uncertainty.parameter_scale=1.0, sensors.force_noise=0.1); repeat for more",
}  # fmt: skip


# One BLAS thread per process unless the user set a number (before numpy is imported; the
# benchmarks call it too): `coop_pin.app.blas`.
single_threaded_blas = one_thread_by_environment


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; errors of the package exit 2 with a one-line message.

    `run` exits by its run's status (`coop_pin.verdict.exit_code`): 0 completed, 1 diverged or
    failed, 3 not converged, 128 + N interrupted by signal N (SIGINT, SIGTERM, SIGHUP: the folder
    written); a signal outside a run's loop exits 128 + N too.
    """
    single_threaded_blas()
    try:
        try:  # (parsing imports the scene's modules: a Ctrl-C may come in it too)
            args = _parser().parse_args(argv)
        except SystemExit as e:  # --help (0), or a usage error already printed on one line (2)
            return e.code if isinstance(e.code, int) else 2
        with signals_as_ctrl_c():  # SIGTERM and SIGHUP end a command as Ctrl-C does
            return int(args.run(args))
    except CoopPinError as e:
        print(f"coop-pin: error: {validation.one_line(str(e))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader left (`coop-pin describe --toml | head`): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as e:  # outside a run's loop (the loop stops and keeps its log)
        signum = e.signum if isinstance(e, SignalInterrupt) else signal.SIGINT
        print(
            f"coop-pin: {e if isinstance(e, SignalInterrupt) else 'interrupted'}", file=sys.stderr
        )
        return 128 + signum


if __name__ == "__main__":
    raise SystemExit(main())
