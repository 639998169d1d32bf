"""Fig. 1: the object's pose against the desired one, in the plane (the paper's) or in space.

The log's `object.pose` rows are xyz + quaternion xyzw. In space the orientation is shown as
its error: the rotation vector e = log3(R R_d^T) [rad], in world axes (the rotation that takes the
desired orientation R_d to the actual R, about world x, y, z; the controllers' task error uses
the same convention, and its norm is the orientation error of `coop_pin.metrics`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from .layout import fixed_margins, new_figure


def planar_pose(pose: np.ndarray) -> np.ndarray:
    """x, y and yaw from xyz + quaternion xyzw rows."""
    qx, qy, qz, qw = pose[:, 3], pose[:, 4], pose[:, 5], pose[:, 6]
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
    return np.column_stack([pose[:, 0], pose[:, 1], yaw])


def orientation_error_in_world(pose: np.ndarray, pose_d: np.ndarray) -> np.ndarray:
    """Per row, log3(R R_d^T) [rad] (world axes) from xyz + quaternion xyzw rows.

    The error quaternion q q_d^* (Hamilton product, q_d^* the conjugate), taken with w >= 0, is
    (cos(a/2), sin(a/2) u): its rotation vector is a u, a = 2 atan2(|v|, w) in [0, pi]
    (a / |v| -> 2 as |v| -> 0).
    """
    q = pose[:, 3:7] / np.linalg.norm(pose[:, 3:7], axis=1, keepdims=True)
    q_d = pose_d[:, 3:7] / np.linalg.norm(pose_d[:, 3:7], axis=1, keepdims=True)
    v, w, v_d, w_d = q[:, :3], q[:, 3], q_d[:, :3], q_d[:, 3]
    w_e = w * w_d + np.sum(v * v_d, axis=1)
    v_e = w_d[:, None] * v - w[:, None] * v_d - np.cross(v, v_d)
    sign = np.where(w_e < 0, -1.0, 1.0)
    w_e, v_e = sign * w_e, sign[:, None] * v_e
    norm = np.linalg.norm(v_e, axis=1)
    angle = 2 * np.arctan2(norm, w_e)
    scale = np.divide(angle, norm, out=np.full_like(norm, 2.0), where=norm > 1e-12)  # a / |v|
    return scale[:, None] * v_e


def figure_object(arrays: Mapping[str, np.ndarray]) -> Figure:
    """Fig. 1: the object's x, y and orientation against the desired ones."""
    t = arrays["t"]
    actual, desired = planar_pose(arrays["object.pose"]), planar_pose(arrays["object.pose_d"])
    fig = new_figure((7, 7))
    axes = fig.subplots(3, 1, sharex=True)
    for k, label in enumerate(("x [m]", "y [m]", "theta (yaw) [rad]")):
        axes[k].plot(t, desired[:, k], "k--", label="desired")
        axes[k].plot(t, actual[:, k], "C0", label="actual")
        axes[k].set_ylabel(label)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("Fig. 1: object pose")
    fixed_margins(fig)
    return fig


def figure_object_spatial(arrays: Mapping[str, np.ndarray]) -> Figure:
    """Fig. 1 in space: x, y, z against the desired ones, and the orientation error (world axes)."""
    t, pose, pose_d = arrays["t"], arrays["object.pose"], arrays["object.pose_d"]
    error = orientation_error_in_world(pose, pose_d)
    fig = new_figure((11, 7))
    axes = fig.subplots(3, 2, sharex=True)
    for k, axis in enumerate("xyz"):
        axes[k, 0].plot(t, pose_d[:, k], "k--", label="desired")
        axes[k, 0].plot(t, pose[:, k], "C0", label="actual")
        axes[k, 0].set_ylabel(f"{axis} [m]")
        axes[k, 1].plot(t, np.zeros_like(t), "k--", label="desired")
        axes[k, 1].plot(t, error[:, k], "C0", label="actual")
        axes[k, 1].set_ylabel(f"e_{axis} [rad]")
    axes[0, 0].legend(loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_title("Fig. 1: object position")
    axes[0, 1].set_title("orientation error log3(R R_d^T), world axes")
    fixed_margins(fig)
    return fig
