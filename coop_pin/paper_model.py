"""Closed forms of the paper's Section V system (docs/theory.md 4.1-4.2).

The planar 3R robot (l1 = l2 = 1 m, l3 = 0) and the bar, as the TRUE plant: every inertial quantity
is 0.7 x nominal. These are the references the Pinocchio models are tested against, and the paper's
own 6-parameter regressor.
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81
SCALE = 0.7  # true plant = 0.7 x nominal (theory §4.1 "0.7 factor")
A1, A2, A3, A4 = 5.0, 3.0, 3.05, 0.05  # nominal a1..a4 [kg m^2]
BAR_MASS, BAR_INERTIA, BAR_HALF_LENGTH = 1.0, 0.25, 0.5  # nominal m_o [kg], I_o [kg m^2], [m]

# theta = [th_C, th_G1, th_G2, d1, d2, d3] of the paper's regressor (4.1), true values.
THETA_TRUE = np.array([SCALE * A2, SCALE * A1 * GRAVITY, SCALE * A2 * GRAVITY, 0.0, 0.0, 0.0])
THETA_NOMINAL = THETA_TRUE / SCALE * np.array([1, 1, 1, 0, 0, 0])


def end_effector_position(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Phi_i(q) = b_i + [c1 + c12; s1 + s12] [m] (4.1)."""
    q1, q12 = q[0], q[0] + q[1]
    return np.asarray(base[:2], dtype=float) + np.array(
        [np.cos(q1) + np.cos(q12), np.sin(q1) + np.sin(q12)]
    )


def jacobian(q: np.ndarray) -> np.ndarray:
    """J_i = dPhi_i/dq (2 x 3), third column zero (4.1)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[-s1 - s12, -s12, 0.0], [c1 + c12, c12, 0.0]])


def jacobian_time_derivative(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Jdot_i(q, dq) (2 x 3), the time derivative of `jacobian` along dq."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    w1, w12 = dq[0], dq[0] + dq[1]
    return np.array(
        [[-c1 * w1 - c12 * w12, -c12 * w12, 0.0], [-s1 * w1 - s12 * w12, -s12 * w12, 0.0]]
    )


def mass_matrix(q: np.ndarray) -> np.ndarray:
    """M_i(q) = 0.7 [[a1 + 2 a2 c2 + a3, a2 c2 + a3, a4], [., a3, a4], [a4, a4, a4]] (4.1)."""
    c2 = np.cos(q[1])
    return SCALE * np.array(
        [
            [A1 + 2 * A2 * c2 + A3, A2 * c2 + A3, A4],
            [A2 * c2 + A3, A3, A4],
            [A4, A4, A4],
        ]
    )


def coriolis_matrix(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Christoffel C_i(q, dq) = 0.7 [[-a2 s2 dq2, -a2 s2 (dq1 + dq2), 0], [a2 s2 dq1, 0, 0], 0].

    theory §4.1.
    """
    s2 = np.sin(q[1])
    return SCALE * np.array(
        [
            [-A2 * s2 * dq[1], -A2 * s2 * (dq[0] + dq[1]), 0.0],
            [A2 * s2 * dq[0], 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ]
    )


def gravity_torque(q: np.ndarray) -> np.ndarray:
    """G_i(q) = 0.7 g [a1 c1 + a2 c12; a2 c12; 0] [N m] (4.1)."""
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    return SCALE * GRAVITY * np.array([A1 * c1 + A2 * c12, A2 * c12, 0.0])


def regressor(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The paper's Y(q, u) (3 x 6) with Y theta = C(q, u) u + D u + G(q) (4.1)."""
    s2, c1, c12 = np.sin(q[1]), np.cos(q[0]), np.cos(q[0] + q[1])
    return np.array(
        [
            [-s2 * (2 * u[0] * u[1] + u[1] ** 2), c1, c12, u[0], 0.0, 0.0],
            [s2 * u[0] ** 2, 0.0, c12, 0.0, u[1], 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, u[2]],
        ]
    )


def grasp_sign(robot: int) -> float:
    """-1 for robot 1 (grasp at the bar's left end), +1 for robot 2."""
    return -1.0 if robot == 1 else 1.0


def grasp_position(x_o: np.ndarray, robot: int) -> np.ndarray:
    """psi_i(x_o) = [x -+ 0.5 cos th; y -+ 0.5 sin th] (4.2); x_o = [x, y, th]."""
    k = grasp_sign(robot) * BAR_HALF_LENGTH
    return np.array([x_o[0] + k * np.cos(x_o[2]), x_o[1] + k * np.sin(x_o[2])])


def grasp_map(x_o: np.ndarray, robot: int) -> np.ndarray:
    """A_i = d psi_i / d x_o (2 x 3) (4.2)."""
    k = grasp_sign(robot) * BAR_HALF_LENGTH
    return np.array([[1.0, 0.0, -k * np.sin(x_o[2])], [0.0, 1.0, k * np.cos(x_o[2])]])


def grasp_map_drift(x_o: np.ndarray, dx_o: np.ndarray, robot: int) -> np.ndarray:
    """Adot_i xdot_o = -+ 0.5 thdot^2 [cos th; sin th] (4.2)."""
    k = grasp_sign(robot) * BAR_HALF_LENGTH
    return -k * dx_o[2] ** 2 * np.array([np.cos(x_o[2]), np.sin(x_o[2])])


def object_mass_matrix() -> np.ndarray:
    """M_o = 0.7 diag(m_o, m_o, I_o) (4.2)."""
    return SCALE * np.diag([BAR_MASS, BAR_MASS, BAR_INERTIA])


def object_gravity() -> np.ndarray:
    """g_o = 0.7 [0; m_o g; 0] [N, N, N m] (4.2)."""
    return SCALE * np.array([0.0, BAR_MASS * GRAVITY, 0.0])
