"""The sufficient conditions (35)-(37) of the stability proof, evaluated for a robot and gains.

Bounds are taken over sampled configurations (e.g. along the desired path) within a ball
norm(x) <= x_max of the Lyapunov state x = [s; r; DF] (theory §2.6):

    k_c   >= norm(C(q, a)) / norm(a)                        (P4; Cauchy-Schwarz over a basis)
    delta_1 = k_c v_r,  delta_2 = k_c (x_max + v_r),  delta_3 = k_c (x_max + 2 v_r)     (35)
    h     >= norm(e(r)) / norm(r)   (e of (20) with norm(a) <= a_max, norm(b) <= b_max)    (31)
    M_e = lambda_max(M) h,   lambda_1 = 1/2 min lambda_min(T),  T = blockdiag(M, M, gamma)
    (36) lambda_min(K) >= delta_1 + eps,  eps > 0
    (37) l >= (rho_1^2 + 4 eps rho_2) / (4 eps lambda_1),
         rho_1 = M_e + delta_3 + mu + lambda_max(D),  rho_2 = delta_2 + mu + lambda_max(K)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .gains import Gains
from .projector import projector


@dataclass(frozen=True)
class ConditionReport:
    """The bounds used and whether (36) and (37) hold."""

    lambda_m: float
    lambda_M: float
    k_c: float
    v_r: float
    x_max: float
    delta: tuple[float, float, float]
    h: float
    M_e: float
    lambda_1: float
    eps: float
    rho_1: float
    rho_2: float
    ell_required: float
    ell: float
    holds_36: bool
    holds_37: bool

    @property
    def holds(self) -> bool:
        """Both sufficient conditions hold."""
        return self.holds_36 and self.holds_37

    def __str__(self) -> str:
        d1, d2, d3 = self.delta
        return "\n".join(
            [
                f"  M bounds: lambda_m = {self.lambda_m:.4g}, lambda_M = {self.lambda_M:.4g}",
                f"  k_c = {self.k_c:.4g}, sup |dq_r| = {self.v_r:.4g}, x_max = {self.x_max:.4g}",
                f"  delta_1..3 = {d1:.4g}, {d2:.4g}, {d3:.4g}; "
                f"h = {self.h:.4g}, M_e = {self.M_e:.4g}",
                f"  lambda_1 = {self.lambda_1:.4g}, eps = {self.eps:.4g}, "
                f"rho_1 = {self.rho_1:.4g}, rho_2 = {self.rho_2:.4g}",
                f"  (36) lambda_min(K) >= delta_1 + eps: {'holds' if self.holds_36 else 'FAILS'}",
                self._line_37(),
            ]
        )

    def _line_37(self) -> str:
        """(37), or why no l can satisfy it (eps <= 0: (36) fails, and (37) divides by eps)."""
        if self.eps <= 0:
            eps, ell = f"{self.eps:.4g}", f"{self.ell:.4g}"
            return f"  (37) no l suffices: eps = {eps} <= 0, as (36) fails (l = {ell})"
        verdict = "holds" if self.holds_37 else "FAILS"
        return f"  (37) l = {self.ell:.4g} >= {self.ell_required:.4g}: {verdict}"


def _coriolis_bound(model: pin.Model, data: pin.Data, q: np.ndarray) -> float:
    """sqrt(sum_k norm(C(q, e_k))^2) >= norm(C(q, a)) / norm(a)."""
    basis = np.eye(model.nv)
    return float(
        np.sqrt(
            sum(np.linalg.norm(pin.computeCoriolisMatrix(model, data, q, e), 2) ** 2 for e in basis)
        )
    )


def _e_bound(
    model: pin.Model, data: pin.Data, frame: int, axes: list[int], q: np.ndarray, gains: Gains,
    a_max: float, b_max: float,
) -> float:  # fmt: skip
    """A bound of norm(e(r)) / norm(r) at q, from (20) with norm(a) <= a_max, norm(b) <= b_max."""
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[axes]
    rate_q, rate_p = 0.0, 0.0
    for e in np.eye(model.nv):
        pin.computeJointJacobiansTimeVariation(model, data, q, e)
        Jdot = pin.getFrameJacobianTimeVariation(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[axes]
        P = projector(J, Jdot)
        rate_q += float(np.linalg.norm(P.null_dot, 2)) ** 2
        rate_p += float(np.linalg.norm(P.pinv_dot, 2)) ** 2
    P0 = projector(J, np.zeros_like(J))
    direct = np.linalg.norm(P0.pinv @ gains.beta @ J, 2)
    return float(direct + a_max * np.sqrt(rate_q) + b_max * np.sqrt(rate_p))


def check_conditions(
    model: pin.Model,
    frame: int,
    task_axes: Sequence[int],
    gains: Gains,
    configurations: Sequence[np.ndarray],
    *,
    x_max: float,
    v_r: float,
    a_max: float,
    b_max: float,
    mu: float = 0.0,
    friction_max: float = 0.0,
) -> ConditionReport:
    """Evaluate (35)-(37) over `configurations` (the robot's model as its controller knows it).

    Args:
        model: The robot's model.
        frame: Its grasp frame.
        task_axes: The grasp's rows.
        gains: The gains to check.
        configurations: Joint positions to take the bounds over (e.g. along the desired path).
        x_max: Radius of the ball of Lyapunov states the bounds hold in.
        v_r: Bound of norm(dq_r) there.
        a_max: Bound of norm(a) of (11) there.
        b_max: Bound of norm(b) of (11) there.
        mu: Assumption 4's constant (0 with the computable regressor argument, 2.5).
        friction_max: lambda_max(D) of the true friction.
    """
    data = model.createData()
    axes = list(task_axes)
    eig = np.array([np.linalg.eigvalsh(pin.crba(model, data, q)) for q in configurations])
    lambda_m, lambda_M = float(eig[:, 0].min()), float(eig[:, -1].max())
    k_c = max(_coriolis_bound(model, data, q) for q in configurations)
    h = max(_e_bound(model, data, frame, axes, q, gains, a_max, b_max) for q in configurations)
    delta = (k_c * v_r, k_c * (x_max + v_r), k_c * (x_max + 2 * v_r))
    K_min, K_max = np.linalg.eigvalsh(gains.K)[[0, -1]]
    gamma_min = float(np.linalg.eigvalsh(gains.gamma)[0])
    lambda_1 = 0.5 * min(lambda_m, gamma_min)
    eps = float(K_min - delta[0])
    M_e = lambda_M * h
    rho_1 = M_e + delta[2] + mu + friction_max
    rho_2 = delta[1] + mu + float(K_max)
    required = (rho_1**2 + 4 * eps * rho_2) / (4 * eps * lambda_1) if eps > 0 else float("inf")
    return ConditionReport(
        lambda_m, lambda_M, k_c, v_r, x_max, delta, h, M_e, lambda_1, eps, rho_1, rho_2,
        float(required), gains.ell, eps > 0, gains.ell >= required,
    )  # fmt: skip
