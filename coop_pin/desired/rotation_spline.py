"""A C2 curve on SO(3) through rotations R_k at times t_k: local quintics in the rotation vector.

On [t_k, t_k+1], R(t) = R_k exp(phi(t)) with phi a quintic from phi = 0 to theta_k =
log(R_k' R_k+1), whose end derivatives give the knots' angular velocity and acceleration exactly
(theory §4.3.1):

    omega_body = J_r(phi) phi',    alpha_body = J_r(phi) phi'' + (d/dt J_r(phi)) phi'

with J_r Pinocchio's `Jexp3`. The angular velocity and acceleration are therefore continuous at
the knots (C2); their values there come from the minimum-jerk spline (`spline.py`) of the
accumulated world rotation vectors psi_k+1 = psi_k + R_k theta_k, or from given angular velocities.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .spline import (
    Ends,
    check_finite,
    check_knots,
    hermite_data,
    hermite_derivative,
    knot_derivatives,
    locate,
)


def _jacobian_rates(theta: float) -> tuple[float, float, float]:
    """b(theta) = (theta - sin)/theta^3 and a'(theta)/theta, b'(theta)/theta of J_r's terms.

    J_r(phi) = I - a [phi]x + b [phi]x^2 with a = (1 - cos)/theta^2; series below 1e-2 rad.
    """
    t2 = theta * theta
    if theta < 1e-2:
        return (
            1 / 6 - t2 / 120 + t2 * t2 / 5040,
            -1 / 12 + t2 / 180 - t2 * t2 / 6720,
            -1 / 60 + t2 / 1260 - t2 * t2 / 60480,
        )
    s, one_minus_c = np.sin(theta), 2 * np.sin(theta / 2) ** 2
    return (
        (theta - s) / theta**3,
        s / theta**3 - 2 * one_minus_c / t2**2,
        one_minus_c / t2**2 - 3 * (theta - s) / theta**5,
    )


def jexp3_rate(phi: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
    """The rate (d/dt J_r(phi)) u for u = phi' (theory §4.3.1).

    With theta' = phi.u / theta it is
    -a' theta' (phi x u) + b' theta' phi x (phi x u) + b u x (phi x u)   (the a [u]x u term is 0).
    """
    b, a_rate, b_rate = _jacobian_rates(float(np.linalg.norm(phi)))
    dot = float(phi @ phi_dot)
    cross = pin.skew(phi) @ phi_dot  # np.cross is slow
    return (
        -a_rate * dot * cross + b_rate * dot * pin.skew(phi) @ cross + b * pin.skew(phi_dot) @ cross
    )


def accumulated_rotation_vectors(rotations: Sequence[np.ndarray]) -> np.ndarray:
    """psi_0 = 0, psi_k+1 = psi_k + R_k log(R_k' R_k+1): the world increments summed."""
    increments = [a @ pin.log3(a.T @ b) for a, b in zip(rotations[:-1], rotations[1:], strict=True)]
    return np.vstack([np.zeros(3), np.cumsum(increments, axis=0)])


class RotationSpline:
    """C2 rotations through R_k (module docstring); held at the end rotation outside the knots.

    Args:
        times: Strictly increasing knot times [s].
        rotations: One rotation matrix per time (world from body).
        angular_velocities: One angular velocity per time, world axes [rad/s], or None.
        ends: "rest" or "free" (as in `QuinticSpline`).
    """

    def __init__(
        self,
        times: Sequence[float],
        rotations: Sequence[np.ndarray],
        angular_velocities: np.ndarray | None = None,
        ends: Ends = "rest",
    ) -> None:
        self.rotations = [np.array(r, dtype=float) for r in rotations]
        self.times = check_knots(times, self.rotations, "rotation")
        self._times = self.times.tolist()
        psi = accumulated_rotation_vectors(self.rotations)
        self.knots = check_finite(knot_derivatives(self.times, psi, angular_velocities, ends))
        self.data = [self._interval(k) for k in range(len(self.times) - 1)]

    def _interval(self, k: int) -> np.ndarray:
        """The `hermite_data` of phi on interval k: (phi, phi', phi'') at both ends (§4.3.1)."""
        start, end = self.rotations[k], self.rotations[k + 1]
        theta = pin.log3(start.T @ end)
        jacobian_end = pin.Jexp3(theta)
        omega_start, alpha_start = self.knots[k] @ start  # rows R' w, R' alpha: body axes
        omega_end, alpha_end = self.knots[k + 1] @ end
        phi_dot_end = np.linalg.solve(jacobian_end, omega_end)
        phi_ddot_end = np.linalg.solve(jacobian_end, alpha_end - jexp3_rate(theta, phi_dot_end))
        start_data = np.vstack([np.zeros(3), omega_start, alpha_start])
        end_data = np.vstack([theta, phi_dot_end, phi_ddot_end])
        return check_finite(hermite_data(self.times[k + 1] - self.times[k], start_data, end_data))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R(t), its angular velocity and acceleration in world axes [rad/s, rad/s^2]."""
        if not self.times[0] <= t <= self.times[-1]:
            zero = np.zeros(3)
            return self.rotations[0 if t < self.times[0] else -1].copy(), zero, zero
        k, s = locate(self._times, t)
        h = self.times[k + 1] - self.times[k]
        phi, phi_dot, phi_ddot = (hermite_derivative(self.data[k], h, n, s) for n in range(3))
        rotation = self.rotations[k] @ pin.exp3(phi)
        jacobian = pin.Jexp3(phi)
        alpha_body = jacobian @ phi_ddot + jexp3_rate(phi, phi_dot)
        return rotation, rotation @ (jacobian @ phi_dot), rotation @ alpha_body
