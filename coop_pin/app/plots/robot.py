"""Figs. 2 and 4 of one robot: its wrist wrench against the desired one, its joint torques.

The logged wrench `R.wrench` (and `R.wrench_d`) is on the robot by the object, in world axes:
columns f_x, f_y, f_z [N], m_x, m_y, m_z [N m]. A grasp constrains some of them (its task axes:
f_x, f_y for the paper's planar point grasp; the three forces for a point grasp in space; all
six for a weld in space), and those are drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .layout import fixed_margins, new_figure

LEGEND_RIGHT = 0.9  # [in]: the torque legend's room, right of the plot
WRENCH_LABELS = ("f_x [N]", "f_y [N]", "f_z [N]", "m_x [N m]", "m_y [N m]", "m_z [N m]")


def figure_wrench(
    arrays: Mapping[str, np.ndarray], robot: str, task_axes: Sequence[int] = (0, 1)
) -> Figure:
    """Fig. 2: the wrench components `task_axes` on `robot`, measured (solid) and desired (dashed).

    With the paper's axes (f_x, f_y) this is its Fig. 2, "force on robot by the object".
    """
    t, rows = arrays["t"], len(task_axes)
    fig = new_figure((7, 1.6 * rows + 1.8))
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)
    for ax, k in zip(axes[:, 0], task_axes, strict=True):
        ax.plot(t, arrays[f"{robot}.wrench_d"][:, k], "k--", label="desired")
        ax.plot(t, arrays[f"{robot}.wrench"][:, k], "C1", label="measured")
        ax.set_ylabel(WRENCH_LABELS[k])
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    what = "wrench" if any(k >= 3 for k in task_axes) else "force"
    axes[0, 0].set_title(f"Fig. 2: {what} on {robot} by the object")
    fixed_margins(fig)
    return fig


def figure_torque(
    arrays: Mapping[str, np.ndarray], robot: str, effort_limit: Sequence[float | None]
) -> Figure:
    """Fig. 4 with limits: each joint's torque, and its effort limit +-L (dotted, same colour).

    Args:
        arrays: The log.
        robot: The robot's name.
        effort_limit: Per joint, the URDF's limit [N m], None where no line is drawn.
    """
    t, tau = arrays["t"], arrays[f"{robot}.tau"]
    fig = new_figure((8, 4.2))
    ax = fig.subplots()
    for j in range(tau.shape[1]):
        ax.plot(t, tau[:, j], f"C{j}", label=f"{j + 1}")
        limit = effort_limit[j] if j < len(effort_limit) else None
        if limit is not None:
            for sign, bound in (("+", limit), ("-", -limit)):  # "_": not in the legend
                ax.axhline(bound, color=f"C{j}", linestyle=":", label=f"_limit {j + 1} {sign}")
    ax.legend(title="joint", loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tau [N m]")
    ax.set_title(f"Fig. 4: torques of {robot} (effort limits dotted)")
    fixed_margins(fig, right=LEGEND_RIGHT)  # the legend outside the plot
    return fig
