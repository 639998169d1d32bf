"""Every figure of a run, written whole into its folder.

A planar scene gets the paper's Figs. 1-4 (`fig1_object.png` ... `fig4_torque.png`, of the first
robot, as in the paper); a scene whose object moves in space gets Fig. 1 in space, each robot's
full constrained wrench and its torques against the effort limits. Every robot after the first
gets its own Figs. 2-4 (`fig2_force_<robot>.png`, ...). Then V_i, the first robot's parameter
estimates and the grasp residuals, when the log has them (a log without the plant's ground truth
has no object pose, s, V or residuals: those figures are left out).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ...errors import FiguresNotDrawn, OutputPathError, OutputWriteError
from ..runs import atomic_write
from ..runs.contract import robot_suffixes
from .layout import png
from .object import figure_object, figure_object_spatial
from .robot import figure_torque, figure_wrench
from .series import figure_lyapunov, figure_series
from .setup import FigureSetup, RobotFigures, figure_setup

Jobs = dict[str, Callable[[], Figure]]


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

    def torque() -> Figure:  # the paper's Fig. 4 in the plane; in space, with the limits
        if spatial:
            return figure_torque(arrays, name, robot.effort_limit)
        return figure_series(arrays, f"{name}.tau", f"Fig. 4: torques of {name}", "tau [N m]")

    jobs[f"fig4_torque{suffix}.png"] = torque
    return jobs


def run_jobs(arrays: Mapping[str, np.ndarray], setup: FigureSetup) -> Jobs:
    """The run's figures by file name, each drawn when called.

    A controller other than the paper's law logs no s, V or theta_hat, a plant without ground
    truth no object pose (Fig. 1), s, V or residual: those figures are left out.
    """
    names = [r.name for r in setup.robots]
    first = names[0]
    jobs: Jobs = {}
    if "object.pose" in arrays:
        draw = figure_object_spatial if setup.spatial else figure_object
        jobs["fig1_object.png"] = lambda: draw(arrays)
    for robot, suffix in zip(setup.robots, robot_suffixes(names), strict=True):
        jobs |= robot_jobs(arrays, robot, setup.spatial, suffix)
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


def _save(fig: Figure, path: Path, dir_fd: int | None) -> None:
    """Write a figure as a PNG (`coop_pin.app.plots.layout.png`), whole, and close it."""
    try:
        drawn = png(fig)
        atomic_write(path, lambda h: h.write(drawn), dir_fd=dir_fd)
    finally:
        fig.clear()


def write_figures(
    arrays: Mapping[str, np.ndarray],
    metadata: Mapping[str, Any],
    folder: Path,
    dir_fd: int | None = None,
) -> list[Path]:
    """Every figure of a run into `folder`, each written whole; returns their paths.

    A figure that fails to draw (a diverged run's values beyond what a plot can show, a bug) is
    left out and the others are drawn; then `FiguresNotDrawn` says which and why. An error of
    the file system (`OutputWriteError`, `OutputPathError`) stops the drawing and is raised.

    Args:
        arrays: The log (`coop_pin.log`).
        metadata: The run's metadata (`metadata.json`): the robots, their grasps' task axes and
            effort limits, the object's root joint (`coop_pin.app.plots.setup`).
        folder: Where the figures go.
        dir_fd: A descriptor of `folder` (`coop_pin.app.runs.RunFolder`): the figures land in the
            folder that was read, even if another run replaces it meanwhile.

    Raises:
        FiguresNotDrawn: Some figures failed (the others are written).
    """
    jobs = run_jobs(arrays, figure_setup(metadata))
    failed: dict[str, str] = {}
    for name, job in jobs.items():
        try:
            _save(job(), folder / name, dir_fd)
        except (OutputWriteError, OutputPathError):
            raise
        except Exception as e:  # this figure only: the others, and the run, are still wanted
            failed[name] = f"{type(e).__name__}: {e}"
    paths = [folder / name for name in jobs if name not in failed]
    if failed:
        raise FiguresNotDrawn(failed, paths)
    return paths
