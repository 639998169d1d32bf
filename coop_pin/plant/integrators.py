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


_WEIGHTS_Y = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
_WEIGHTS_FIRST = np.array([3.0, 2.0, 2.0, -1.0]) / 12.0
_WEIGHTS_SECOND = np.array([-1.0, 2.0, 2.0, 3.0]) / 12.0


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
    k = np.empty((4, y.size))
    stages = np.empty((4, y.size))
    stages[0] = y
    k[0] = derivative(t, q, y)
    q2 = pin.integrate(model, q, (0.5 * h) * y[:nv])
    stages[1] = y + (0.5 * h) * k[0]
    k[1] = derivative(t + 0.5 * h, q2, stages[1])
    q3 = pin.integrate(model, q, (0.5 * h) * stages[1, :nv])
    stages[2] = y + (0.5 * h) * k[1]
    k[2] = derivative(t + 0.5 * h, q3, stages[2])
    q4 = pin.integrate(model, q2, h * (stages[2, :nv] - 0.5 * y[:nv]))
    stages[3] = y + h * k[2]
    k[3] = derivative(t + h, q4, stages[3])
    velocities = stages[:, :nv]
    first = pin.integrate(model, q, h * (_WEIGHTS_FIRST @ velocities))
    q_next = pin.integrate(model, first, h * (_WEIGHTS_SECOND @ velocities))
    return q_next, y + h * (_WEIGHTS_Y @ k)


def semi_implicit_euler_step(
    model: pin.Model, t: float, q: np.ndarray, y: np.ndarray, dt: float, derivative: Derivative
) -> tuple[np.ndarray, np.ndarray]:
    """Symplectic Euler: y+ = y + dt f(t, q, y), q+ = q (+) dt v+ [dt in s]."""
    y_next = y + dt * derivative(t, q, y)
    return pin.integrate(model, q, dt * y_next[: model.nv]), y_next


INTEGRATORS = {"rk4": rk4_step, "euler": semi_implicit_euler_step}
