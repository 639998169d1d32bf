"""The linear velocity observer (24)-(25), fed back with the measured force error.

z = q - qh
d(qh)/dt = ph + (Lambda + l I) z                                          (24)
d(ph)/dt = ddq_r_hat + l Lambda z + M^-1 J' (Dlam + k_f DF)               (25)
dq_o = ph + l z = d(qh)/dt - Lambda z                                     (13)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ObserverOutput(NamedTuple):
    """z = q - qh, d(qh)/dt, and the observed velocity dq_o."""

    z: np.ndarray
    qh_dot: np.ndarray
    dq_o: np.ndarray


def observer_output(
    q: np.ndarray, qh: np.ndarray, ph: np.ndarray, Lambda: np.ndarray, ell: float
) -> ObserverOutput:
    """Equations (10), (24) and (13): what the observer says from q and its states."""
    z = q - qh
    dq_o = ph + ell * z
    return ObserverOutput(z, dq_o + Lambda @ z, dq_o)


def observer_momentum_rate(
    ddq_r_hat: np.ndarray,
    z: np.ndarray,
    Minv_Jt: np.ndarray,
    force_error: np.ndarray,
    force_integral: np.ndarray,
    Lambda: np.ndarray,
    ell: float,
    k_f: float,
) -> np.ndarray:
    """Equation (25): d(ph)/dt."""
    return ddq_r_hat + ell * (Lambda @ z) + Minv_Jt @ (force_error + k_f * force_integral)
