"""The adaptation law (41) and its velocity-free discrete form (47) (theory §2.7).

d(thh)/dt = -Gamma Y' (s + r)                                               (41)
thh_{k+1} = thh_k - Gamma Y_k' (sigma_{k+1} - sigma_k)                      (47), discrete
sigma_{k+1} - sigma_k = (q_{k+1} - q_k) + (z_{k+1} - z_k)
                        - int dq_r + Lambda int z      (trapezoid over [t_k, t_{k+1}])
"""

from __future__ import annotations

import numpy as np


def sigma_increment(
    q_prev: np.ndarray,
    q: np.ndarray,
    z_prev: np.ndarray,
    z: np.ndarray,
    dq_r_prev: np.ndarray,
    dq_r: np.ndarray,
    Lambda: np.ndarray,
    dt: float,
) -> np.ndarray:
    """sigma_{k+1} - sigma_k = int_{t_k}^{t_k+1} (s + r), from positions only (theory §2.7)."""
    integral_dq_r = 0.5 * dt * (dq_r_prev + dq_r)
    integral_z = 0.5 * dt * (z_prev + z)
    return (q - q_prev) + (z - z_prev) - integral_dq_r + Lambda @ integral_z


def discrete_update(
    theta_hat: np.ndarray, Gamma: np.ndarray, Y_prev: np.ndarray, d_sigma: np.ndarray
) -> np.ndarray:
    """(47), discrete: thh_{k+1} = thh_k - Gamma Y_k' (sigma_{k+1} - sigma_k)."""
    return theta_hat - Gamma @ (Y_prev.T @ d_sigma)


def abel_form(
    theta_hat_0: np.ndarray, Gamma: np.ndarray, Y: list[np.ndarray], sigma: list[np.ndarray]
) -> np.ndarray:
    """The nested-integral (Abel summation) form of the discrete law after N steps.

    thh_N = thh_0 - Gamma Y_{N-1}' sigma_N + Gamma sum_{k=1}^{N-1} (Y_k - Y_{k-1})' sigma_k,
    with sigma_0 = 0; `Y` holds Y_0..Y_{N-1} and `sigma` holds sigma_0..sigma_N.
    """
    N = len(Y)
    total = -Y[N - 1].T @ sigma[N]
    for k in range(1, N):
        total += (Y[k] - Y[k - 1]).T @ sigma[k]
    return theta_hat_0 + Gamma @ total


def continuous_rate(Gamma: np.ndarray, Y: np.ndarray, s_plus_r: np.ndarray) -> np.ndarray:
    """(41): d(thh)/dt = -Gamma Y' (s + r)."""
    return -Gamma @ (Y.T @ s_plus_r)
