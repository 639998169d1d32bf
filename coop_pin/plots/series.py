"""Logged arrays against time: one line per column (Fig. 3's s, the estimates, the residuals)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np


def figure_series(
    arrays: Mapping[str, np.ndarray],
    key: str,
    title: str,
    ylabel: str,
    log: bool = False,
    labels: Sequence[str] = (),
) -> plt.Figure:
    """One logged array against time, a line per column (labelled 1, 2, ... or by `labels`)."""
    t, values = arrays["t"], np.atleast_2d(arrays[key].T).T
    names = list(labels) or [f"{j + 1}" for j in range(values.shape[1])]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for j in range(values.shape[1]):
        ax.plot(t, np.abs(values[:, j]) if log else values[:, j], label=names[j])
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
