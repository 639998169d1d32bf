"""One step on the configuration manifold (`pin.integrate`): Lie-group RK4 or semi-implicit Euler.

The state is (q, y): q on the model's configuration manifold, y = [v; x] Euclidean, where v
(the first nv entries) is q's velocity and x any extra states (controller states in continuous
mode). `derivative(t, q, y) -> dy/dt`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

Derivative = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def rk4_step(
    model: pin.Model, t: float, q: np.ndarray, y: np.ndarray, dt: float, derivative: Derivative
) -> tuple[np.ndarray, np.ndarray]:
    """Fourth-order commutator-free Lie-group Runge-Kutta step (CF4) [dt in s].

    Pinocchio's velocities are body (right-trivialised) for a planar or free root joint, so the
    classical RK4 that sums stage velocities taken at different points is only second order there.
    CF4 (Celledoni, Marthinsen and Owren, 2003) composes two exponentials instead; on Euclidean
    joints it is exactly the classical RK4.
    """
    h, nv = dt, model.nv
    k1 = derivative(t, q, y).copy()
    q2, y2 = pin.integrate(model, q, 0.5 * h * y[:nv]), y + 0.5 * h * k1
    k2 = derivative(t + 0.5 * h, q2, y2).copy()
    q3, y3 = pin.integrate(model, q, 0.5 * h * y2[:nv]), y + 0.5 * h * k2
    k3 = derivative(t + 0.5 * h, q3, y3).copy()
    q4, y4 = pin.integrate(model, q2, h * (y3[:nv] - 0.5 * y[:nv])), y + h * k3
    k4 = derivative(t + h, q4, y4)
    v1, v2, v3, v4 = y[:nv], y2[:nv], y3[:nv], y4[:nv]
    # Body velocities act on the right: q+ = q exp(A) exp(B), the mirror image of the
    # left-action CF4 update exp(B) exp(A) y.
    first = (h / 12.0) * (3.0 * v1 + 2.0 * v2 + 2.0 * v3 - v4)
    second = (h / 12.0) * (-v1 + 2.0 * v2 + 2.0 * v3 + 3.0 * v4)
    q_next = pin.integrate(model, pin.integrate(model, q, first), second)
    return q_next, y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def semi_implicit_euler_step(
    model: pin.Model, t: float, q: np.ndarray, y: np.ndarray, dt: float, derivative: Derivative
) -> tuple[np.ndarray, np.ndarray]:
    """Symplectic Euler: y+ = y + dt f(t, q, y), q+ = q (+) dt v+ [dt in s]."""
    y_next = y + dt * derivative(t, q, y)
    return pin.integrate(model, q, dt * y_next[: model.nv]), y_next


INTEGRATORS = {"rk4": rk4_step, "euler": semi_implicit_euler_step}
