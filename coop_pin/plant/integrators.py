"""One step on the configuration manifold (`pin.integrate`): Lie-group RK4 or semi-implicit Euler.

The state is (q, y): q on the model's configuration manifold, y = [v; x] Euclidean, where v
(the first nv entries) is q's velocity and x any extra states (controller states in continuous
mode). `derivative(t, q, y) -> dy/dt`. An integrator is an object called as
`step(model, t, q, y, dt, derivative) -> (q+, y+)`; `make_integrator(name)` builds one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

Derivative = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


class LieGroupRK4:
    """Fourth-order commutator-free Lie-group Runge-Kutta step (CF4) [dt in s].

    Pinocchio's velocities are body (right-trivialised) for a planar or free root joint, so the
    classical RK4 that sums stage velocities taken at different points is only second order there.
    CF4 (Celledoni, Marthinsen and Owren, 2003) composes two exponentials instead; on Euclidean
    joints it is exactly the classical RK4. Body velocities act on the right, so the update is
    q+ = q exp(h sum a_k v_k) exp(h sum b_k v_k), the mirror image of the left-action form.

    With v the velocity part of y (its first nv entries) and h the step:

        k1 = f(t, q, y)
        q2 = q exp(h/2 v),                    y2 = y + h/2 k1,   k2 = f(t + h/2, q2, y2)
        q3 = q exp(h/2 v2),                   y3 = y + h/2 k2,   k3 = f(t + h/2, q3, y3)
        q4 = q2 exp(h v3 - h/2 v),            y4 = y + h k3,     k4 = f(t + h, q4, y4)
        q+ = q exp(h/2 v + c (k1 + k2 - k3)) exp(h/2 v + c (k1 + k2 + 3 k3)),  c = h^2 / 12
        y+ = y + h/6 (k1 + k4) + h/3 (k2 + k3)

    (the two exponents are h/12 (3 y + 2 y2 + 2 y3 - y4) and h/12 (-y + 2 y2 + 2 y3 + 3 y4)).
    Each line is elementwise, in this order: the compiled loop's step is the same operations.
    """

    def __call__(
        self,
        model: pin.Model,
        t: float,
        q: np.ndarray,
        y: np.ndarray,
        dt: float,
        derivative: Derivative,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, y) one step of dt later."""
        nv, h, half, integrate = model.nv, dt, 0.5 * dt, pin.integrate
        c = h * h / 12.0
        v = y[:nv]
        k1 = np.array(derivative(t, q, y))  # a copy: the solver returns its own storage
        q2 = integrate(model, q, half * v)
        y2 = y + half * k1
        k2 = np.array(derivative(t + half, q2, y2))
        q3 = integrate(model, q, half * y2[:nv])
        y3 = y + half * k2
        k3 = np.array(derivative(t + half, q3, y3))
        q4 = integrate(model, q2, h * y3[:nv] - half * v)
        y4 = y + h * k3
        k4 = derivative(t + h, q4, y4)
        both = k1 + k2
        first = half * v + c * (both - k3)[:nv]
        second = half * v + c * (both + 3.0 * k3)[:nv]
        y_next = y + (h / 6.0) * (k1 + k4) + (h / 3.0) * (k2 + k3)
        return integrate(model, integrate(model, q, first), second), y_next


class SemiImplicitEuler:
    """Symplectic Euler: y+ = y + dt f(t, q, y), q+ = q (+) dt v+ [dt in s]."""

    def __init__(self) -> None:
        self._dt, self._step = float("nan"), np.array(0.0)  # nan: not yet set

    def __call__(
        self,
        model: pin.Model,
        t: float,
        q: np.ndarray,
        y: np.ndarray,
        dt: float,
        derivative: Derivative,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, y) one step of dt later."""
        if dt != self._dt:  # a 0-d array multiplies faster than a Python float
            self._dt, self._step = dt, np.array(dt)
        y_next = y + self._step * derivative(t, q, y)
        return pin.integrate(model, q, self._step * y_next[: model.nv]), y_next


INTEGRATORS: dict[str, type[LieGroupRK4] | type[SemiImplicitEuler]] = {
    "rk4": LieGroupRK4,
    "euler": SemiImplicitEuler,
}


def make_integrator(name: str) -> LieGroupRK4 | SemiImplicitEuler:
    """A new integrator by name ("rk4" or "euler"); each keeps its own buffers."""
    return INTEGRATORS[name]()
