"""Reference velocity (11) and its computable acceleration (17): no joint velocity needed.

a = dq_d - alpha (qh - q_d),     b = dp_d - beta Dp + gamma DF
dq_r = Q a + J^+ b                                                          (11)
ddq_r_hat = Qdot(dq_o) a + J+dot(dq_o) b + Q (ddq_d - alpha (d(qh)/dt - dq_d))
            + J^+ (ddp_d - beta (J dq_o - dp_d) + gamma Dlam)                 (17)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .projector import Projector


class Reference(NamedTuple):
    """dq_r (11), the force-free part of ddq_r_hat, and ddq_r_hat (17) [rad/s, rad/s^2]."""

    dq_r: np.ndarray
    ddq_r0: np.ndarray
    ddq_r_hat: np.ndarray


def reference(
    P: Projector,
    J: np.ndarray,
    qh: np.ndarray,
    qh_dot: np.ndarray,
    dq_o: np.ndarray,
    q_d: np.ndarray,
    dq_d: np.ndarray,
    ddq_d: np.ndarray,
    Dp: np.ndarray,
    dp_d: np.ndarray,
    ddp_d: np.ndarray,
    DF: np.ndarray,
    Dlam: np.ndarray,
    alpha: np.ndarray,
    beta: np.ndarray,
    gamma: np.ndarray,
) -> Reference:
    """Equations (11) and (17); `P` holds J^+, Q and their rates at (q, dq_o)."""
    a = dq_d - alpha @ (qh - q_d)
    b = dp_d - beta @ Dp + gamma @ DF
    dq_r = P.null @ a + P.pinv @ b
    ddq_r0 = (
        P.null_dot @ a
        + P.pinv_dot @ b
        + P.null @ (ddq_d - alpha @ (qh_dot - dq_d))
        + P.pinv @ (ddp_d - beta @ (J @ dq_o - dp_d))
    )
    return Reference(dq_r, ddq_r0, ddq_r0 + P.pinv @ (gamma @ Dlam))
