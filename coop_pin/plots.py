"""Figures of a run, drawn from its log arrays only (Figs. 1-4 of the paper and more)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .log import atomic_write  # noqa: E402


def _planar_pose(pose: np.ndarray) -> np.ndarray:
    """x, y and yaw from xyz + quaternion xyzw rows."""
    qx, qy, qz, qw = pose[:, 3], pose[:, 4], pose[:, 5], pose[:, 6]
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
    return np.column_stack([pose[:, 0], pose[:, 1], yaw])


def _save(fig: plt.Figure, path: Path, dir_fd: int | None) -> None:
    """Write a figure as a PNG, whole (`coop_pin.log.atomic_write`), and close it."""
    try:
        fig.tight_layout()
        atomic_write(path, lambda h: fig.savefig(h, format="png", dpi=110), dir_fd=dir_fd)
    finally:
        plt.close(fig)


def figure_object(arrays: Mapping[str, np.ndarray]) -> plt.Figure:
    """Fig. 1: the object's x, y and orientation against the desired ones."""
    t = arrays["t"]
    actual, desired = _planar_pose(arrays["object.pose"]), _planar_pose(arrays["object.pose_d"])
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for k, label in enumerate(("x [m]", "y [m]", "theta (yaw) [rad]")):
        axes[k].plot(t, desired[:, k], "k--", label="desired")
        axes[k].plot(t, actual[:, k], "C0", label="actual")
        axes[k].set_ylabel(label)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("Fig. 1: object pose")
    return fig


def figure_force(arrays: Mapping[str, np.ndarray], robot: str) -> plt.Figure:
    """Fig. 2: the robot's wrist force against the desired force (world axes)."""
    t = arrays["t"]
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for k, label in enumerate(("f_x [N]", "f_y [N]")):
        axes[k].plot(t, arrays[f"{robot}.wrench_d"][:, k], "k--", label="desired")
        axes[k].plot(t, arrays[f"{robot}.wrench"][:, k], "C1", label="measured")
        axes[k].set_ylabel(label)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"Fig. 2: force on {robot} by the object")
    return fig


def figure_series(
    arrays: Mapping[str, np.ndarray],
    key: str,
    title: str,
    ylabel: str,
    log: bool = False,
) -> plt.Figure:
    """One logged array against time, a line per column."""
    t, values = arrays["t"], np.atleast_2d(arrays[key].T).T
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for j in range(values.shape[1]):
        ax.plot(t, np.abs(values[:, j]) if log else values[:, j], label=f"{j + 1}")
    if log:
        ax.set_yscale("log")
    if values.shape[1] > 1:
        ax.legend(loc="upper right", ncol=min(values.shape[1], 5), fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return fig


def figure_lyapunov(arrays: Mapping[str, np.ndarray], robots: Sequence[str]) -> plt.Figure:
    """V_i(t) of every robot, log scale."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name in robots:
        ax.semilogy(arrays["t"], np.maximum(arrays[f"{name}.V"], 1e-300), label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V_i")
    ax.set_title("Lyapunov functions (32)")
    ax.legend()
    return fig


def write_figures(
    arrays: Mapping[str, np.ndarray],
    robots: Sequence[str],
    folder: Path,
    dir_fd: int | None = None,
) -> list[Path]:
    """Every figure of a run into `folder`, each written whole; returns their paths.

    Args:
        arrays: The log (`coop_pin.log`).
        robots: The robots' names; Figs. 2-4 show the first.
        folder: Where the figures go.
        dir_fd: A descriptor of `folder` (`coop_pin.log.RunFolder`): the figures land in the
            folder that was read, even if another run replaces it meanwhile.
    """
    first = robots[0]
    jobs = {
        "fig1_object.png": lambda: figure_object(arrays),
        "fig2_force.png": lambda: figure_force(arrays, first),
        "fig3_residual_s.png": lambda: figure_series(
            arrays, f"{first}.s", f"Fig. 3: residual s of {first}", "s [rad/s]"
        ),
        "fig4_torque.png": lambda: figure_series(
            arrays, f"{first}.tau", f"Fig. 4: torques of {first}", "tau [N m]"
        ),
        "lyapunov.png": lambda: figure_lyapunov(arrays, robots),
        "parameters.png": lambda: figure_series(
            arrays, f"{first}.theta_hat", f"parameter estimates of {first}", "theta_hat"
        ),
        "constraint_residual.png": lambda: figure_series(
            arrays, "residual.position", "grasp constraint residual", "[m]", log=True
        ),
    }
    # a controller other than the paper's law logs no s, V or theta_hat: those figures are left out
    needs = {
        "fig3_residual_s.png": f"{first}.s",
        "lyapunov.png": f"{first}.V",
        "parameters.png": f"{first}.theta_hat",
        "constraint_residual.png": "residual.position",
    }
    paths = []
    for name, job in jobs.items():
        if name in needs and needs[name] not in arrays:
            continue
        _save(job(), folder / name, dir_fd)
        paths.append(folder / name)
    return paths
