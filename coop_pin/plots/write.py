"""Every figure of a run, written whole into its folder.

A planar scene gets the paper's Figs. 1-4 (`fig1_object.png` ... `fig4_torque.png`, of the first
robot, as in the paper); a scene whose object moves in space gets Fig. 1 in space, each robot's
full constrained wrench and its torques against the effort limits. Every robot after the first
gets its own Figs. 2-4 (`fig2_force_<robot>.png`, ...). Then V_i, the first robot's parameter
estimates and the grasp residuals, when the log has them.

Drawing is a fifth of a second a figure, one core each: on Linux, with a second core free and no
other thread in the process, a forked process draws every other figure (`_draw_forked`).
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..exceptions import OutputPathError, OutputWriteError
from ..log import atomic_write
from .object import figure_object, figure_object_spatial
from .robot import figure_torque, figure_wrench
from .series import figure_lyapunov, figure_series
from .setup import FigureSetup, RobotFigures, figure_setup

Jobs = dict[str, Callable[[], plt.Figure]]


def file_labels(names: Sequence[str]) -> list[str]:
    """Robot names as parts of file names: other characters than [A-Za-z0-9_.-] become "_"."""
    labels = [re.sub(r"[^A-Za-z0-9_.-]+", "_", name) for name in names]
    if len(set(labels)) < len(labels):  # two names alike once cleaned: number them
        labels = [f"{k + 1}_{label}" for k, label in enumerate(labels)]
    return labels


def robot_jobs(
    arrays: Mapping[str, np.ndarray], robot: RobotFigures, spatial: bool, suffix: str
) -> Jobs:
    """Figs. 2-4 of one robot (Fig. 3 when the log has its s), files named with `suffix`."""
    name = robot.name
    jobs: Jobs = {f"fig2_force{suffix}.png": lambda: figure_wrench(arrays, name, robot.task_axes)}
    if f"{name}.s" in arrays:
        jobs[f"fig3_residual_s{suffix}.png"] = lambda: figure_series(
            arrays, f"{name}.s", f"Fig. 3: residual s of {name}", "s [rad/s]"
        )

    def torque() -> plt.Figure:  # the paper's Fig. 4 in the plane; in space, with the limits
        if spatial:
            return figure_torque(arrays, name, robot.effort_limit)
        return figure_series(arrays, f"{name}.tau", f"Fig. 4: torques of {name}", "tau [N m]")

    jobs[f"fig4_torque{suffix}.png"] = torque
    return jobs


def run_jobs(arrays: Mapping[str, np.ndarray], setup: FigureSetup) -> Jobs:
    """The run's figures by file name, each drawn when called.

    A controller other than the paper's law logs no s, V or theta_hat: those figures are left out.
    """
    names = [r.name for r in setup.robots]
    first = names[0]
    jobs: Jobs = {
        "fig1_object.png": lambda: (figure_object_spatial if setup.spatial else figure_object)(
            arrays
        )
    }
    for k, (robot, label) in enumerate(zip(setup.robots, file_labels(names), strict=True)):
        jobs |= robot_jobs(arrays, robot, setup.spatial, "" if k == 0 else f"_{label}")
    if f"{first}.V" in arrays:
        jobs["lyapunov.png"] = lambda: figure_lyapunov(arrays, names)
    if f"{first}.theta_hat" in arrays:
        jobs["parameters.png"] = lambda: figure_series(
            arrays, f"{first}.theta_hat", f"parameter estimates of {first}", "theta_hat"
        )
    if "residual.position" in arrays:
        weld = any(a >= 3 for r in setup.robots for a in r.task_axes)
        jobs["constraint_residual.png"] = lambda: figure_series(
            arrays, "residual.position", "grasp constraint residual",
            "[m, rad] (weld: |log6|)" if weld else "[m]", log=True, labels=names,
        )  # fmt: skip
    return jobs


def _save(fig: plt.Figure, path: Path, dir_fd: int | None) -> None:
    """Write a figure as a PNG, whole (`coop_pin.log.atomic_write`), and close it."""
    try:
        fig.tight_layout()
        atomic_write(path, lambda h: fig.savefig(h, format="png", dpi=110), dir_fd=dir_fd)
    finally:
        plt.close(fig)


def write_figures(
    arrays: Mapping[str, np.ndarray],
    metadata: Mapping[str, Any],
    folder: Path,
    dir_fd: int | None = None,
    processes: int | None = None,
) -> list[Path]:
    """Every figure of a run into `folder`, each written whole; returns their paths.

    Args:
        arrays: The log (`coop_pin.log`).
        metadata: The run's metadata (`metadata.json`): the robots, their grasps' task axes and
            effort limits, the object's root joint (`coop_pin.plots.setup`).
        folder: Where the figures go.
        dir_fd: A descriptor of `folder` (`coop_pin.log.RunFolder`): the figures land in the
            folder that was read, even if another run replaces it meanwhile.
        processes: 1 draws every figure here; 2 forks a process that draws every other one;
            None (default) forks when it can help and is safe (`can_fork`).
    """
    jobs = run_jobs(arrays, figure_setup(metadata))
    names = list(jobs)
    if processes is None:
        processes = 2 if can_fork() and len(names) > 1 else 1
    if processes not in (1, 2):
        raise ValueError(f"processes must be 1, 2 or None, got {processes!r}")
    if processes == 2:
        _draw_forked(jobs, folder, dir_fd)
    else:
        for name in names:
            _save(jobs[name](), folder / name, dir_fd)
    return [folder / name for name in names]


def can_fork() -> bool:
    """Whether a forked figure process helps and is safe: Linux, two cores, one thread.

    A fork copies only the calling thread: with another thread alive (a notebook's kernel, a
    Dask worker) a lock it holds would stay held in the child, so figures are then drawn here.
    """
    if sys.platform != "linux" or not hasattr(os, "fork"):
        return False
    return len(os.sched_getaffinity(0)) > 1 and threading.active_count() == 1


def _draw_forked(jobs: Jobs, folder: Path, dir_fd: int | None) -> None:
    """Draw the even-numbered figures here and the odd-numbered ones in a forked process.

    The child ignores SIGINT, SIGTERM and SIGHUP: they are the parent's, which lets a run's
    folder be written before it acts on them (`coop_pin.interrupts`). It ends with `os._exit`
    (no handlers run, no buffer flushed twice) and reports a failure through a pipe; the parent
    raises it as drawing here would have (an output error keeps its type and errno). A child
    that ended without a report (killed from outside) leaves its figures to the parent. If the
    parent fails or is interrupted, it kills the child first.
    """
    names = list(jobs)
    sys.stdout.flush()
    sys.stderr.flush()
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read_end)
        for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(number, signal.SIG_IGN)
        os._exit(_child_draws(jobs, names[1::2], folder, dir_fd, write_end))
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        try:
            for name in names[0::2]:
                _save(jobs[name](), folder / name, dir_fd)
            report = pipe.read()  # until the child closes its end: it has drawn or failed
        except BaseException:  # a figure failed, or a signal: the child ends with this call
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise
    _, status = os.waitpid(pid, 0)
    if report:
        raise _child_error(json.loads(report))
    if status != 0:  # killed before it reported: its figures are drawn here
        for name in names[1::2]:
            _save(jobs[name](), folder / name, dir_fd)


def _child_draws(
    jobs: Jobs, names: Sequence[str], folder: Path, dir_fd: int | None, report: int
) -> int:
    """In the forked process: draw `names`; on failure write what failed to `report`; 0 or 1."""
    try:
        for name in names:
            _save(jobs[name](), folder / name, dir_fd)
        return 0
    except BaseException as e:  # everything: the child must reach os._exit
        fields = {"type": type(e).__name__, "message": str(e), "errno": getattr(e, "errno", None)}
        fields["path"] = str(getattr(e, "path", "") or "")
        os.write(report, json.dumps(fields).encode())
        return 1
    finally:
        os.close(report)


def _child_error(fields: dict[str, Any]) -> Exception:
    """The exception the forked process reported, as the serial drawing would have raised it."""
    message = fields["message"]
    if fields["type"] == "OutputWriteError":
        return OutputWriteError(message, fields["path"], fields["errno"])
    if fields["type"] == "OutputPathError":
        return OutputPathError(message)
    return RuntimeError(f"drawing a figure failed: {fields['type']}: {message}")
