"""The Lyapunov function (32)/(38) of one robot, from ground truth (for analysis only).

V1 = 1/2 s'M s + 1/2 r'M r + 1/2 DF' gamma DF,    V2 = 1/2 tht' Gamma^-1 tht,   V = V1 + V2
"""

from __future__ import annotations

import numpy as np


def lyapunov(
    M: np.ndarray,
    s: np.ndarray,
    r: np.ndarray,
    DF: np.ndarray,
    gamma: np.ndarray,
    theta_error: np.ndarray,
    Gamma: np.ndarray,
) -> float:
    """V of (32); V2 is left out when adaptation is off (Gamma = 0)."""
    v1 = 0.5 * (s @ M @ s + r @ M @ r + DF @ gamma @ DF)
    if not Gamma.any():
        return float(v1)
    return float(v1 + 0.5 * theta_error @ np.linalg.solve(Gamma, theta_error))


def lyapunov_series(
    M: np.ndarray,
    s: np.ndarray,
    r: np.ndarray,
    DF: np.ndarray,
    gamma: np.ndarray,
    theta_error: np.ndarray,
    Gamma: np.ndarray,
) -> np.ndarray:
    """V of (32) at every sample of a log: M (N x n x n), s, r (N x n), DF (N x O), tht (N x p)."""
    v1 = 0.5 * (
        np.einsum("ki,kij,kj->k", s, M, s)
        + np.einsum("ki,kij,kj->k", r, M, r)
        + np.einsum("ki,ij,kj->k", DF, gamma, DF)
    )
    if not Gamma.any() or theta_error.shape[0] == 0:
        return v1
    return v1 + 0.5 * np.einsum("ki,ik->k", theta_error, np.linalg.solve(Gamma, theta_error.T))
