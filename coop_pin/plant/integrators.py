"""One plant step on the configuration manifold (`pin.integrate`): RK4 or semi-implicit Euler.

`acceleration(q, v) -> a` is the closed-chain dynamics with the torque held (zero-order hold).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

Acceleration = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rk4_step(
    model: pin.Model, q: np.ndarray, v: np.ndarray, dt: float, acceleration: Acceleration
) -> tuple[np.ndarray, np.ndarray]:
    """Fourth-order commutator-free Lie-group Runge-Kutta step (CF4) [dt in s].

    Pinocchio's velocities are body (right-trivialised) for a planar or free root joint, so the
    classical RK4 that sums stage velocities taken at different points is only second order there.
    CF4 (Celledoni, Marthinsen and Owren, 2003) composes two exponentials instead; on Euclidean
    joints it is exactly the classical RK4.
    """
    h = dt
    a1 = acceleration(q, v).copy()
    q2, v2 = pin.integrate(model, q, 0.5 * h * v), v + 0.5 * h * a1
    a2 = acceleration(q2, v2).copy()
    q3, v3 = pin.integrate(model, q, 0.5 * h * v2), v + 0.5 * h * a2
    a3 = acceleration(q3, v3).copy()
    q4, v4 = pin.integrate(model, q2, h * (v3 - 0.5 * v)), v + h * a3
    a4 = acceleration(q4, v4)
    # Body velocities act on the right: q+ = q exp(A) exp(B), the mirror image of the
    # left-action CF4 update exp(B) exp(A) y.
    first = (h / 12.0) * (3.0 * v + 2.0 * v2 + 2.0 * v3 - v4)
    second = (h / 12.0) * (-v + 2.0 * v2 + 2.0 * v3 + 3.0 * v4)
    q_next = pin.integrate(model, pin.integrate(model, q, first), second)
    v_next = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q_next, v_next


def semi_implicit_euler_step(
    model: pin.Model, q: np.ndarray, v: np.ndarray, dt: float, acceleration: Acceleration
) -> tuple[np.ndarray, np.ndarray]:
    """Symplectic Euler: v+ = v + dt a(q, v), q+ = q (+) dt v+ [dt in s]."""
    v_next = v + dt * acceleration(q, v)
    return pin.integrate(model, q, dt * v_next), v_next


INTEGRATORS = {"rk4": rk4_step, "euler": semi_implicit_euler_step}
