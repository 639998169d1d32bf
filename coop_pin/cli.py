"""The `coop-pin` command: `main(argv=None)`."""

from __future__ import annotations

import argparse
import errno
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from .exceptions import CoopPinError, OutputWriteError, RunFolderError, SceneError, SignalInterrupt
from .interrupts import signals_as_ctrl_c
from .scene import BUILTIN_SCENES, build_scene, load_scene_spec
from .scene.summary import describe_scene


def _cmd_scenes(_: argparse.Namespace) -> int:
    for name in sorted(BUILTIN_SCENES):
        print(f"{name:12s} {BUILTIN_SCENES[name]().description}")
    return 0


def _cmd_robots(_: argparse.Namespace) -> int:
    from .robots import example_robot_names

    print("\n".join(example_robot_names()))
    return 0


def _cmd_describe(args: argparse.Namespace) -> int:
    print(describe_scene(build_scene(load_scene_spec(args.scene))))
    return 0


def _experiment_for(args: argparse.Namespace):
    from .experiment import ExperimentConfig, scene_experiment
    from .plant.plant import PlantConfig
    from .plant.sensors import SensorConfig

    config = ExperimentConfig(
        duration=args.duration,
        mode=args.mode,
        loop=args.loop,
        baseline=args.baseline,
        plant=PlantConfig(sensors=SensorConfig(seed=args.seed)),
        simulator=args.plant,
    )
    return scene_experiment(build_scene(load_scene_spec(args.scene)), config)


def _cmd_run(args: argparse.Namespace) -> int:
    from .log import check_file_target, check_run_target
    from .run import progress_printer, run_experiment

    out = args.out or f"runs/{Path(args.scene).stem}"
    check_run_target(out)  # before the scene is built: a wrong path costs no computation
    if args.html:
        check_file_target(args.html)
    experiment = _experiment_for(args)
    progress = None if args.quiet else progress_printer(args.duration)
    try:
        summary = run_experiment(experiment, out, plots=not args.no_plots, progress=progress)
    except OutputWriteError as e:
        if e.metrics is None:  # refused before the run: nothing was computed
            raise
        if progress is not None:
            print(file=sys.stderr)
        print(f"coop-pin: error: {e}", file=sys.stderr)
        print(f"run {e.metrics['status']}, not written to {out}")
        _print_metrics(e.metrics)
        return 2
    if progress is not None:
        print(file=sys.stderr)
    print(f"run {summary.status}{': ' + summary.message if summary.message else ''}")
    print(f"wrote {summary.folder}/ (trajectory.npz, metadata.json, metrics.json, figures)")
    _print_metrics(summary.metrics)  # before the export: a failed export keeps the numbers shown
    if args.html:
        _report_html(export_html_of(summary.folder, args.html))
    return 0 if summary.status == "completed" else 1


def _number(value: float | None, unit: str) -> str:
    """A metric for the terminal: None (undefined, e.g. after the settle time) is n/a."""
    return "n/a" if value is None else f"{value:.3g} {unit}".rstrip()


def _print_metrics(metrics: dict) -> None:
    """The summary lines of a run's metrics (as in metrics.json: undefined values are None)."""
    if "object_position_error_final" not in metrics:
        return
    print(
        f"object position error: final {_number(metrics['object_position_error_final'], 'm')}, "
        f"max after {metrics['settle_time']:g} s "
        f"{_number(metrics['object_position_error_max_after_settle'], 'm')}"
    )
    for name, m in metrics["robots"].items():
        print(
            f"{name}: force error final {_number(m['force_error_final'], 'N')}, "
            f"|s| {_number(m.get('s_final'), '')}, |r| {_number(m.get('r_final'), '')}, "
            f"torque RMS {_number(m['torque_rms'], 'N m')}"
        )


def export_html_of(folder: Path, html: str):
    """Export the playback of a run folder (imports the viewer only when asked for)."""
    from .viewer.playback import export_html

    return export_html(folder, html)


def _report_html(export) -> None:
    print(
        f"wrote {export.path} ({export.size_bytes / 1e6:.2f} MB, {export.frames} frames at "
        f"{export.fps:.0f} fps; opens with no server)"
    )


def _cmd_play(args: argparse.Namespace) -> int:
    import time

    folder = Path(args.run_dir)
    if args.html:
        _report_html(export_html_of(folder, args.html))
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
    """The figures again, from the checked log, written one by one into the same folder.

    The figures are not in the manifest (they are drawn from the log it checks): the data files
    and the manifest are left as they are.
    """
    from .log import RunFolder
    from .plots import write_figures

    with RunFolder(args.run_dir) as folder:
        run = folder.read()
        try:
            paths = write_figures(run.arrays, run.robots, folder.path, dir_fd=folder.fd)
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
    from .checks import check_scene

    print(check_scene(load_scene_spec(args.scene)))
    return 0


def _parse_axes(specs: Sequence[str]) -> dict[str, list]:
    """'name=v1,v2,...' strings to {name: [values]} (numbers where they parse)."""
    axes: dict[str, list] = {}
    for spec in specs:
        name, _, values = spec.partition("=")
        if not name or not values:
            raise SceneError(f"--grid takes NAME=V1,V2,... (got '{spec}')")
        axes[name.strip()] = [_number_or_text(v) for v in values.split(",")]
    return axes


def _number_or_text(text: str) -> float | int | str:
    try:
        number = float(text)
    except ValueError:
        return text.strip()
    return int(number) if number.is_integer() and "." not in text else number


def _cmd_sweep(args: argparse.Namespace) -> int:
    import json

    from .experiment import ExperimentConfig
    from .sweep import grid, random_points, run_sweep, summarize, write_csv

    if args.random:
        ranges = {k: (float(v[0]), float(v[1])) for k, v in _parse_axes(args.random).items()}
        points = random_points(args.samples, ranges, args.seed)
    else:
        points = grid(**_parse_axes(args.grid or ["seed=0"]))
    rows = run_sweep(
        args.scene, points, ExperimentConfig(duration=args.duration), args.scheduler, args.workers
    )
    write_csv(rows, args.out)
    print(f"wrote {args.out} ({len(rows)} runs)")
    print(json.dumps(summarize(rows), indent=2))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    """The main job: the scene's summary, then the paper's Section V run into runs/paper."""
    _cmd_describe(args)
    status = _cmd_run(args)
    folder = Path(args.out or f"runs/{Path(args.scene).stem}").resolve()
    print(f"figures: {folder}/fig1_object.png ... fig4_torque.png; log: {folder}/trajectory.npz")
    return status


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare_baselines, markdown_table
    from .experiment import ExperimentConfig

    scene = build_scene(load_scene_spec(args.scene))
    if args.sensors:
        from .compare import sensor_table
        from .plant.plant import PlantConfig
        from .plant.sensors import SensorConfig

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


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="coop-pin", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("scenes", help="list the built-in scenes").set_defaults(run=_cmd_scenes)
    sub.add_parser("robots", help="list the example-robot-data names").set_defaults(run=_cmd_robots)
    compare = sub.add_parser("compare", help="the law against its baselines, as a table")
    compare.add_argument("scene", nargs="?", default="paper")
    compare.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    compare.add_argument(
        "--sensors", action="store_true", help="observer against encoder finite differences"
    )
    compare.set_defaults(run=_cmd_compare)
    play = sub.add_parser("play", help="3D playback of a run (live viewer, or --html FILE)")
    play.add_argument("run_dir")
    play.add_argument("--html", default=None, help="write a self-contained HTML file instead")
    play.add_argument("--host", default="127.0.0.1", help="address the viewer listens on")
    play.add_argument("--open", action="store_true", help="open the viewer in a browser")
    play.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: Ctrl-C)")
    play.set_defaults(run=_cmd_play)
    plot = sub.add_parser("plot", help="the figures of a run again, from its log")
    plot.add_argument("run_dir")
    plot.set_defaults(run=_cmd_plot)
    check = sub.add_parser("check", help="load a scene, check reachability and gain conditions")
    check.add_argument("scene", help="built-in name or TOML path")
    check.set_defaults(run=_cmd_check)
    sweep = sub.add_parser("sweep", help="run a scene over a grid or random samples; one table")
    sweep.add_argument("scene", help="built-in name or TOML path")
    sweep.add_argument("--grid", action="append", help="NAME=V1,V2,... (repeat for more axes)")
    sweep.add_argument("--random", action="append", help="NAME=LOW,HIGH (uniform samples)")
    sweep.add_argument("--samples", type=int, default=10, help="number of random samples")
    sweep.add_argument("--seed", type=int, default=0, help="seed of the random samples")
    sweep.add_argument("--duration", type=float, default=6.0, help="simulated time per run [s]")
    sweep.add_argument("--out", default="sweep.csv", help="the CSV table")
    sweep.add_argument("--scheduler", default=None, help="Dask scheduler address (default: local)")
    sweep.add_argument("--workers", type=int, default=None, help="local worker processes")
    sweep.set_defaults(run=_cmd_sweep)
    describe = sub.add_parser("describe", help="load a scene and print its models")
    describe.add_argument("scene", nargs="?", default="paper", help="built-in name or TOML path")
    describe.set_defaults(run=_cmd_describe)
    for name, text in (
        ("run", "simulate a scene and write its run folder"),
        ("demo", "the main job"),
    ):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument("scene", nargs="?", default="paper", help="built-in name or TOML path")
        cmd.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
        cmd.add_argument(
            "--mode", default="A", choices=["A", "B"], help="A: closed chain; B: prescribed paths"
        )
        cmd.add_argument("--loop", default="sampled", choices=["sampled", "continuous"])
        cmd.add_argument(
            "--plant",
            default="pinocchio",
            choices=["pinocchio", "mujoco"],
            help="the simulator: coop-pin's closed chain, or MuJoCo (pip install coop-pin[mujoco])",
        )
        cmd.add_argument(
            "--baseline",
            default="none",
            choices=["none", "no_adaptation", "true_velocity", "finite_difference"],
        )
        cmd.add_argument("--out", default=None, help="run folder (default runs/SCENE)")
        cmd.add_argument("--no-plots", action="store_true", help="skip the figures")
        cmd.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
        cmd.add_argument("--quiet", action="store_true", help="no progress bar")
        cmd.add_argument("--html", default=None, help="also export the playback to this HTML file")
        cmd.set_defaults(run=_cmd_run if name == "run" else _cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; errors of the package exit 2 with a one-line message.

    A run stopped by SIGINT, SIGTERM or SIGHUP writes its folder and exits 1 (status
    "interrupted"); a signal outside a run's loop (before it, or while the folder is written,
    which it then waits for) exits 128 + N with one line.
    """
    args = _parser().parse_args(argv)
    try:
        with signals_as_ctrl_c():  # SIGTERM and SIGHUP end a command as Ctrl-C does
            return int(args.run(args))
    except CoopPinError as e:
        print(f"coop-pin: error: {' '.join(str(e).split())}", file=sys.stderr)  # one line
        return 2
    except KeyboardInterrupt as e:  # outside a run's loop (the loop stops and keeps its log)
        signum = e.signum if isinstance(e, SignalInterrupt) else signal.SIGINT
        print(
            f"coop-pin: {e if isinstance(e, SignalInterrupt) else 'interrupted'}", file=sys.stderr
        )
        return 128 + signum


if __name__ == "__main__":
    raise SystemExit(main())
