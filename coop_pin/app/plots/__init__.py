"""Figures of a run, drawn from its log arrays (and its metadata's description of the scene).

Planar scenes get the paper's Figs. 1-4; scenes whose object moves in space get their pose in
space, each robot's constrained wrench and its torques against the URDF's effort limits
(`coop_pin.app.plots.write`). One figure per function; `write_figures` writes them all.
"""

from __future__ import annotations

# The figures are matplotlib `Figure`s drawn on their own canvas (no pyplot): a notebook's
# backend and its inline plots are left as they are.
from .object import (
    figure_object,
    figure_object_spatial,
    orientation_error_in_world,
    planar_pose,
)
from .robot import figure_torque, figure_wrench
from .series import figure_lyapunov, figure_series
from .setup import FigureSetup, RobotFigures, figure_setup
from .write import run_jobs, write_figures

__all__ = [
    "FigureSetup", "RobotFigures", "figure_lyapunov", "figure_object", "figure_object_spatial",
    "figure_series", "figure_setup", "figure_torque", "figure_wrench",
    "orientation_error_in_world", "planar_pose", "run_jobs", "write_figures",
]  # fmt: skip
