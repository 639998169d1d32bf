"""Desired signals: object motions, each robot's desired joints, grasp motion and forces, plans."""

from .knots import KnotPlan, knot_plan
from .motion import desired_signals, initial_state, motion_trajectory
from .signals import DesiredPathError, DesiredSignals
from .table import DesiredTable, tabulate

__all__ = [
    "DesiredPathError",
    "DesiredSignals",
    "DesiredTable",
    "KnotPlan",
    "desired_signals",
    "initial_state",
    "knot_plan",
    "motion_trajectory",
    "tabulate",
]
