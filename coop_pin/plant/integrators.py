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

from ..errors import KernelNotBuilt
from ..kernels import cf4_kernel, euler_kernel

CF4Stages = cf4_kernel()
euler_step = euler_kernel()

Derivative = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


class LieGroupRK4:
    """Fourth-order commutator-free Lie-group Runge-Kutta step (CF4) [dt in s].

    Pinocchio's velocities are body (right-trivialised) for a planar or free root joint, so the
    classical RK4 that sums stage velocities taken at different points is only second order there.
    CF4 (Celledoni, Marthinsen and Owren, 2003) composes two exponentials instead; on Euclidean
    joints it is exactly the classical RK4. Body velocities act on the right, so the update is
    q+ = q exp(h sum a_k v_k) exp(h sum b_k v_k), the mirror image of the left-action form.

    Every stage input and the update are fixed combinations of the rows of one stage matrix
    S = [k1; k2; k3; k4; y] (5 x size), so each is one small product with a weight vector
    (`_weights`). `step_numpy` makes them numpy products; a call runs the same step with the
    combinations compiled (`_step_kernel.pyx`) when the kernel was built at install.

    Args:
        compiled: Use the compiled kernel (default: when it was built); False: `step_numpy`.
    """

    def __init__(self, compiled: bool | None = None) -> None:
        if compiled and CF4Stages is None:
            raise KernelNotBuilt("CF4 step")
        self.compiled = CF4Stages is not None and compiled is not False
        self._size, self._dt = -1, float("nan")  # nan: no step prepared yet

    def _prepare(self, nv: int, size: int, dt: float) -> None:
        """Stage matrix and weights for states of `size` entries (nv of them velocities)."""
        self._size, self._dt = size, dt
        self._stages = np.zeros((5, size))
        self._velocities = self._stages[:, :nv]  # a view: products with it give nv entries
        self._weights = _weights(dt)
        self._kernel = (
            CF4Stages(nv, size, np.concatenate([w.ravel() for w in self._weights]), dt)
            if self.compiled and CF4Stages is not None
            else None
        )

    def __call__(
        self,
        model: pin.Model,
        t: float,
        q: np.ndarray,
        y: np.ndarray,
        dt: float,
        derivative: Derivative,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, y) one step of dt later (`step_numpy`, compiled when the kernel is there)."""
        if y.size != self._size or dt != self._dt:
            self._prepare(model.nv, y.size, dt)
        if self._kernel is None:
            return self.step_numpy(model, t, q, y, dt, derivative)
        return self._kernel.step(model, t, q, y, derivative, pin.integrate)

    def step_numpy(
        self,
        model: pin.Model,
        t: float,
        q: np.ndarray,
        y: np.ndarray,
        dt: float,
        derivative: Derivative,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, y) one step of dt later, the combinations as numpy products."""
        if y.size != self._size or dt != self._dt:
            self._prepare(model.nv, y.size, dt)
        S, V, integrate, half = self._stages, self._velocities, pin.integrate, 0.5 * dt
        v1, y2, v2, y3, v4, y4, exponents, update = self._weights
        S[4] = y
        S[0] = derivative(t, q, y)
        q2 = integrate(model, q, v1.dot(V))
        S[1] = derivative(t + half, q2, y2.dot(S))
        q3 = integrate(model, q, v2.dot(V))
        S[2] = derivative(t + half, q3, y3.dot(S))
        q4 = integrate(model, q2, v4.dot(V))
        S[3] = derivative(t + dt, q4, y4.dot(S))
        both = exponents.dot(V)  # indexing its rows is faster than unpacking them
        return integrate(model, integrate(model, q, both[0]), both[1]), update.dot(S)


def _weights(h: float) -> tuple[np.ndarray, ...]:
    """The weights of CF4 on the stage matrix rows [k1, k2, k3, k4, y], step h.

    Stage states: y2 = y + h/2 k1, y3 = y + h/2 k2, y4 = y + h k3. Stage configurations:
    q2 = q exp(h/2 v), q3 = q exp(h/2 v2), q4 = q2 exp(h v3 - h/2 v). The two exponents
    h/12 (3 y + 2 y2 + 2 y3 - y4) and h/12 (-y + 2 y2 + 2 y3 + 3 y4) (velocity parts) are
    h/2 v + h^2/12 (k1 + k2 - k3) and h/2 v + h^2/12 (k1 + k2 + 3 k3);
    y+ = y + h/6 (k1 + 2 k2 + 2 k3 + k4).

    Returns:
        (v1, y2, v2, y3, v4, y4, exponents, update): v1, v2, v4 the velocities integrated
        to q2, q3, q4; y2, y3, y4 the stage states; the two exponents (2 x 5); y+.
    """
    half, c = 0.5 * h, h * h / 12.0
    y2 = np.array([half, 0.0, 0.0, 0.0, 1.0])
    return (
        np.array([0.0, 0.0, 0.0, 0.0, half]),
        y2,
        half * y2,
        np.array([0.0, half, 0.0, 0.0, 1.0]),
        np.array([0.0, h * half, 0.0, 0.0, half]),  # h y3 - h/2 y
        np.array([0.0, 0.0, h, 0.0, 1.0]),
        np.array([[c, c, -c, 0.0, half], [c, c, 3.0 * c, 0.0, half]]),
        np.array([h / 6.0, h / 3.0, h / 3.0, h / 6.0, 1.0]),
    )


class SemiImplicitEuler:
    """Symplectic Euler: y+ = y + dt f(t, q, y), q+ = q (+) dt v+ [dt in s].

    Args:
        compiled: Use the compiled step (default: when it was built); False: `step_numpy`.
    """

    def __init__(self, compiled: bool | None = None) -> None:
        if compiled and euler_step is None:
            raise KernelNotBuilt("Euler step")
        self.compiled = euler_step is not None and compiled is not False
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
        """(q, y) one step of dt later (`step_numpy`, compiled when the kernel is there)."""
        if self.compiled and euler_step is not None:
            return euler_step(model, t, q, y, dt, derivative, pin.integrate)
        return self.step_numpy(model, t, q, y, dt, derivative)

    def step_numpy(
        self,
        model: pin.Model,
        t: float,
        q: np.ndarray,
        y: np.ndarray,
        dt: float,
        derivative: Derivative,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, y) one step of dt later, in numpy."""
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
