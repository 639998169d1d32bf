# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The plant steps of `coop_pin.plant.integrators`, with their vector arithmetic compiled.

`CF4Stages.step` takes the stages, weights and Pinocchio calls of `LieGroupRK4.step_numpy`: each
stage input and the update are fixed combinations of the rows of the stage matrix
[k1; k2; k3; k4; y], here loops over one buffer instead of a numpy product each. `euler_step` is
`SemiImplicitEuler.step_numpy`. The derivative and `pin.integrate` are called as in Python; every
array they return is checked (float64, C-contiguous, its size).
"""

cimport numpy as cnp
from coop_pin._arrays cimport checked_data
from libc.string cimport memcpy

import numpy as np

cnp.import_array()


cdef class ConstrainedAcceleration:
    """(t, q, v) -> `pin.constraintDynamics(model, data, q, v, tau, ...)` under the torques held
    in `tau` (read at each call): `ClosedChainDynamics.accelerator`, called by the steps below
    without a Python frame between them and Pinocchio.
    """

    cdef object dynamics, model, data, tau, constraint_models, constraint_datas, settings

    def __init__(self, dynamics, model, data, tau, constraint_models, constraint_datas, settings):
        self.dynamics, self.model, self.data, self.tau = dynamics, model, data, tau
        self.constraint_models, self.constraint_datas = constraint_models, constraint_datas
        self.settings = settings

    cdef object evaluate(self, q, v):
        return self.dynamics(
            self.model, self.data, q, v, self.tau, self.constraint_models, self.constraint_datas,
            self.settings,
        )

    def __call__(self, double t, q, v):
        return self.evaluate(q, v)


cdef inline object _derivative(object derivative, double t, object q, object y):
    """derivative(t, q, y), directly when it is a `ConstrainedAcceleration`."""
    if type(derivative) is ConstrainedAcceleration:
        return (<ConstrainedAcceleration> derivative).evaluate(q, y)
    return derivative(t, q, y)


cdef class CF4Stages:
    """The stage buffer and weights of CF4 for states of `size` entries, `nv` of them velocities.

    Args:
        nv: Velocities (the first entries of the state).
        size: Entries of the state y = [v; x].
        weights: `integrators._weights(dt)`, flattened in their order (8 x 5 + 5 entries).
        dt: Step [s].
    """

    cdef int nv, size
    cdef double dt
    cdef object _stages, _weights, _velocities, _states
    cdef double* S
    cdef double* W

    def __init__(self, int nv, int size, weights, double dt):
        self.nv, self.size, self.dt = nv, size, dt
        self._stages = np.zeros((5, size))
        # the combinations only read by the calls they are passed to, reused each step: the
        # five velocities `pin.integrate` takes, and the three stage states a
        # `ConstrainedAcceleration` takes (another derivative may keep them: new arrays)
        self._velocities = [np.zeros(nv) for _ in range(5)]
        self._states = [np.zeros(size) for _ in range(3)]
        self._weights = np.ascontiguousarray(weights, dtype=float)
        if self._weights.size != 45:
            raise ValueError(f"CF4 has 45 weights, got {self._weights.size}")
        self.S = <double*> cnp.PyArray_DATA(self._stages)
        self.W = <double*> cnp.PyArray_DATA(self._weights)

    cdef object _combine(self, int weight_row, int entries):
        """A new array: sum_k W[row, k] S[k, :entries]."""
        return self._combine_into(weight_row, entries, np.empty(entries))

    cdef object _combine_into(self, int weight_row, int entries, cnp.ndarray out):
        """`out` := sum_k W[row, k] S[k, :entries]."""
        cdef double* o = <double*> cnp.PyArray_DATA(out)
        cdef const double* w = self.W + 5 * weight_row
        cdef const double* S = self.S
        cdef int j, size = self.size
        for j in range(entries):
            o[j] = w[0] * S[j] + w[1] * S[size + j] + w[2] * S[2 * size + j] \
                + w[3] * S[3 * size + j] + w[4] * S[4 * size + j]
        return out

    cdef object _state(self, int weight_row, int k, object derivative):
        """A stage state: into buffer k when the derivative only reads it, else a new array."""
        if type(derivative) is ConstrainedAcceleration:
            return self._combine_into(weight_row, self.size, self._states[k])
        return self._combine(weight_row, self.size)

    cdef void _store(self, int row, object value, str name) except *:
        memcpy(self.S + row * self.size, checked_data(value, self.size, name), self.size * sizeof(double))

    def step(self, model, double t, q, y, derivative, integrate):
        """(q, y) one step later: the body of `LieGroupRK4.step_numpy`."""
        cdef int nv = self.nv, size = self.size
        cdef double half = 0.5 * self.dt
        # weight rows: 0 v1, 1 y2, 2 v2, 3 y3, 4 v4, 5 y4, 6-7 the two exponents, 8 the update
        cdef list v = self._velocities
        self._store(4, y, "y")
        self._store(0, _derivative(derivative, t, q, y), "derivative")
        q2 = integrate(model, q, self._combine_into(0, nv, v[0]))
        self._store(1, _derivative(derivative, t + half, q2, self._state(1, 0, derivative)), "derivative")
        q3 = integrate(model, q, self._combine_into(2, nv, v[1]))
        self._store(2, _derivative(derivative, t + half, q3, self._state(3, 1, derivative)), "derivative")
        q4 = integrate(model, q2, self._combine_into(4, nv, v[2]))
        self._store(3, _derivative(derivative, t + self.dt, q4, self._state(5, 2, derivative)), "derivative")
        q_exp = integrate(model, q, self._combine_into(6, nv, v[3]))
        q_next = integrate(model, q_exp, self._combine_into(7, nv, v[4]))
        return q_next, self._combine(8, size)


def euler_step(model, double t, q, y, double dt, derivative, integrate):
    """Symplectic Euler: y+ = y + dt f(t, q, y), q+ = q (+) dt v+ (`SemiImplicitEuler`)."""
    cdef int j, size = y.size, nv = model.nv
    derivative_value = _derivative(derivative, t, q, y)  # held: `rate` points into it
    cdef const double* rate = checked_data(derivative_value, size, "derivative")
    cdef const double* state = checked_data(y, size, "y")
    cdef cnp.ndarray y_next = np.empty(size)
    cdef cnp.ndarray step = np.empty(nv)
    cdef double* yn = <double*> cnp.PyArray_DATA(y_next)
    cdef double* dq = <double*> cnp.PyArray_DATA(step)
    for j in range(size):
        yn[j] = state[j] + dt * rate[j]
    for j in range(nv):
        dq[j] = dt * yn[j]
    return integrate(model, q, step), y_next
