"""The constraint Jacobian's right pseudo-inverse, the null-space projector, and their rates.

(4)  J^+ = J'(J J')^-1,   Q = I - J^+ J
(17) J+dot(v) = Jdot'(JJ')^-1 - J^+ (Jdot J' + J Jdot')(JJ')^-1,   Qdot(v) = -(J+dot J + J^+ Jdot)

(JJ')^-1 is applied through a Cholesky factorisation (LAPACK potrf/potrs), never `pinv`.
scipy is imported at the first solve, not with the module: the compiled law, which needs
neither, then starts without it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import CoopPinError


class SingularConstraint(CoopPinError, ArithmeticError):
    """J J' is not positive definite: the robot is at a singularity of its grasp."""


class Projector(NamedTuple):
    """J^+ (n x O), Q (n x n) and their time derivatives along the velocity used for Jdot."""

    pinv: np.ndarray
    null: np.ndarray
    pinv_dot: np.ndarray
    null_dot: np.ndarray


def _cholesky_solve(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve gram X = rhs for symmetric positive definite `gram` (X same shape as rhs)."""
    from scipy.linalg import lapack

    factor, info = lapack.dpotrf(gram, lower=1)
    if info != 0:
        raise SingularConstraint(f"J J' is not positive definite (LAPACK potrf info {info})")
    solution, _ = lapack.dpotrs(factor, rhs, lower=1)
    return solution


def spd_solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve matrix X = rhs for a symmetric positive definite matrix (LAPACK posv)."""
    from scipy.linalg import lapack

    _, solution, info = lapack.dposv(matrix, rhs, lower=1)
    if info != 0:
        raise SingularConstraint(f"matrix is not positive definite (LAPACK posv info {info})")
    return solution


def projector(J: np.ndarray, Jdot: np.ndarray) -> Projector:
    """J^+, Q, J+dot and Qdot from J (O x n) and Jdot (O x n), equations (4) and (17)."""
    gram = J @ J.T
    # (JJ')^-1 J = (J^+)', so J^+ = solve(JJ', J)'.
    pinv = _cholesky_solve(gram, J).T
    n = J.shape[1]
    null = np.eye(n) - pinv @ J
    gram_dot = Jdot @ J.T + J @ Jdot.T
    # gram_dot is symmetric: solve(gram, gram_dot)' = gram_dot (JJ')^-1.
    pinv_dot = _cholesky_solve(gram, Jdot).T - pinv @ _cholesky_solve(gram, gram_dot).T
    null_dot = -(pinv_dot @ J + pinv @ Jdot)
    return Projector(pinv, null, pinv_dot, null_dot)
