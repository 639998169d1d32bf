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
    joints it is exactly the classical RK4. Body velocities act on the right, so the update is
    q+ = q exp(h sum a_k v_k) exp(h sum b_k v_k), the mirror image of the left-action form.
    """
    h, nv = dt, model.nv
    velocity = (lambda x: x) if y.size == nv else (lambda x: x[:nv])  # no slicing without extras
    half = 0.5 * h
    k1 = derivative(t, q, y)
    half_v = half * velocity(y)
    q2 = pin.integrate(model, q, half_v)
    y2 = y + half * k1
    k2 = derivative(t + half, q2, y2)
    q3 = pin.integrate(model, q, half * velocity(y2))
    y3 = y + half * k2
    k3 = derivative(t + half, q3, y3)
    q4 = pin.integrate(model, q2, h * velocity(y3) - half_v)
    k4 = derivative(t + h, q4, y + h * k3)
    # With y2 = y + h/2 k1, y3 = y + h/2 k2, y4 = y + h k3, the two CF4 exponents
    # h/12 (3 y + 2 y2 + 2 y3 - y4) and h/12 (-y + 2 y2 + 2 y3 + 3 y4) (velocity parts) are
    # h/2 v + h^2/12 (k1 + k2 - k3) and h/2 v + h^2/12 (k1 + k2 + 3 k3).
    c = h * h / 12.0
    first = half_v + c * velocity(k1 + k2 - k3)
    q_first = pin.integrate(model, q, first)
    q_next = pin.integrate(model, q_first, first + (4.0 * c) * velocity(k3))
    return q_next, y + (h / 6.0) * (k1 + k4 + 2.0 * (k2 + k3))


def semi_implicit_euler_step(
    model: pin.Model, t: float, q: np.ndarray, y: np.ndarray, dt: float, derivative: Derivative
) -> tuple[np.ndarray, np.ndarray]:
    """Symplectic Euler: y+ = y + dt f(t, q, y), q+ = q (+) dt v+ [dt in s]."""
    y_next = y + dt * derivative(t, q, y)
    return pin.integrate(model, q, dt * y_next[: model.nv]), y_next


INTEGRATORS = {"rk4": rk4_step, "euler": semi_implicit_euler_step}
