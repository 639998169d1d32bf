"""Logged arrays against time: one line per column (Fig. 3's s, the estimates, the residuals)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .layout import fixed_margins, new_figure

LOG_TOP = 1e200  # matplotlib's log axis overflows on its ticks beyond about 1e260
LOG_BOTTOM = 1e-300


def log_drawable(values: np.ndarray) -> tuple[np.ndarray, bool]:
    """Values for a log axis: clipped to [LOG_BOTTOM, LOG_TOP]; and whether any was above.

    Non-finite values become NaN (a gap). A diverged run's values can reach 1e274, where
    matplotlib's tick computation overflows: they are drawn at LOG_TOP and the title says so.
    """
    values = np.where(np.isfinite(values), values, np.nan)
    above = bool(np.any(values > LOG_TOP))
    return np.clip(values, LOG_BOTTOM, LOG_TOP), above


def figure_series(
    arrays: Mapping[str, np.ndarray],
    key: str,
    title: str,
    ylabel: str,
    log: bool = False,
    labels: Sequence[str] = (),
) -> Figure:
    """One logged array against time, a line per column (labelled 1, 2, ... or by `labels`)."""
    t, values = arrays["t"], np.atleast_2d(arrays[key].T).T
    names = list(labels) or [f"{j + 1}" for j in range(values.shape[1])]
    fig = new_figure((7, 3.6))
    ax = fig.subplots()
    capped = False
    for j in range(values.shape[1]):
        column = values[:, j]
        if log:
            column, clipped = log_drawable(np.abs(column))
            capped |= clipped
        ax.plot(t, column, label=names[j])
    if log:
        ax.set_yscale("log")
    if values.shape[1] > 1:
        ax.legend(loc="upper right", ncol=min(values.shape[1], 5), fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title + (f", capped at {LOG_TOP:.0e}" if capped else ""))
    fixed_margins(fig)
    return fig


def figure_lyapunov(arrays: Mapping[str, np.ndarray], robots: Sequence[str]) -> Figure:
    """V_i(t) of every robot, log scale (`log_drawable`: a diverged run's V is capped)."""
    fig = new_figure((7, 3.6))
    ax = fig.subplots()
    capped = False
    for name in robots:
        values, clipped = log_drawable(arrays[f"{name}.V"])
        capped |= clipped
        ax.semilogy(arrays["t"], values, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V_i")
    ax.set_title("Lyapunov functions (32)" + (f", capped at {LOG_TOP:.0e}" if capped else ""))
    ax.legend()
    fixed_margins(fig)
    return fig
