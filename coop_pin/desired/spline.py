"""Minimum-jerk splines through knots: piecewise quintics, C4 (C3 where velocities are given).

Among the curves x(t) through the knots (t_k, p_k) with the end conditions below, the one that
minimises the integral of |x'''|^2 is a quintic on each interval whose jerk and snap are
continuous at the interior knots; with a velocity given at every knot, only the jerk is (theory
§4.3.1). Each interval is a quintic in Hermite form from (p, v, a) at its two ends, so one banded
linear system for the knots' velocities and accelerations fixes the whole curve. Ends:

- "rest": the velocity (zero, or the given one) and a zero acceleration at the first and last knot;
- "free": a zero acceleration and a zero snap there (the velocity is what the knots make it).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence, Sized
from typing import Literal, NamedTuple

import numpy as np

from ..errors import SceneError
from ..scene.spec import MIN_INTERVAL

Ends = Literal["rest", "free"]


class SplineSample(NamedTuple):
    """The spline's value and its first two time derivatives at one instant."""

    value: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def hermite_matrix(h: float) -> np.ndarray:
    """M with [c_0..c_5] = M [p0, v0, a0, p1, v1, a1]: the quintic on [0, h] (theory §4.3.1)."""
    return np.array(
        [
            [1, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, 0],
            [0, 0, 0.5, 0, 0, 0],
            [-10 / h**3, -6 / h**2, -1.5 / h, 10 / h**3, -4 / h**2, 0.5 / h],
            [15 / h**4, 8 / h**3, 1.5 / h**2, -15 / h**4, 7 / h**3, -1 / h**2],
            [-6 / h**5, -3 / h**4, -0.5 / h**3, 6 / h**5, -3 / h**4, 0.5 / h**3],
        ]
    )


def derivative_row(order: int, s: float) -> np.ndarray:
    """D with D [c_0..c_5] = d^order/ds^order of sum_j c_j s^j at s."""
    return np.array(
        [
            math.factorial(j) / math.factorial(j - order) * s ** (j - order) if j >= order else 0.0
            for j in range(6)
        ]
    )


UNIT_HERMITE = hermite_matrix(1.0)


def derivative_rows(order: int, s: np.ndarray) -> np.ndarray:
    """`derivative_row` at each of the points s, one row per point, shape (len(s), 6)."""
    exponents = np.maximum(np.arange(6) - order, 0)
    weights = [
        math.factorial(j) / math.factorial(j - order) if j >= order else 0.0 for j in range(6)
    ]
    return np.asarray(s, dtype=float)[:, None] ** exponents * np.array(weights)


def hermite_data(h: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """[p0, h v0, h^2 a0, p1, h v1, h^2 a1]: an interval's end data for its normalised time.

    Args:
        h: The interval's duration [s].
        start: (p, v, a) at its start, shape (3, d).
        end: (p, v, a) at its end, shape (3, d).
    """
    scale = np.array([1.0, h, h * h])[:, None]
    return np.vstack([scale * start, scale * end])


def hermite_derivative(data: np.ndarray, h: float, order: int, s: float) -> np.ndarray:
    """The order-th time derivative at s of the quintic with `hermite_data` (theory §4.3.1).

    Evaluated in the Hermite basis of tau = s / h, which is exactly 0 or 1 at tau = 0 and 1:
    the interval's ends are met to rounding whatever the size of the end derivatives.
    """
    return derivative_row(order, s / h) @ UNIT_HERMITE @ data / h**order


def _end_rows(h: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """The order-th derivative at the start and at the end of an interval, on its (p, v, a) data."""
    scale = np.array([1.0, h, h * h, 1.0, h, h * h]) / h**order
    return (
        derivative_row(order, 0.0) @ UNIT_HERMITE * scale,
        derivative_row(order, 1.0) @ UNIT_HERMITE * scale,
    )


class _System:
    """The linear equations in z = [v_0, a_0, v_1, a_1, ...] (one right side per coordinate)."""

    def __init__(self, values: np.ndarray) -> None:
        self.values = values
        self.entries: list[tuple[int, int, float]] = []
        self.rhs = np.zeros((2 * len(values), values.shape[1]))

    def add(self, equation: int, k: int, row: np.ndarray, sign: float = 1.0) -> None:
        """Add sign * row [p_k, v_k, a_k, p_k+1, v_k+1, a_k+1] to an equation's left side."""
        for column, weight in zip(range(2 * k, 2 * k + 4), row[[1, 2, 4, 5]], strict=True):
            self.entries.append((equation, column, sign * weight))
        self.rhs[equation] -= sign * (row[0] * self.values[k] + row[3] * self.values[k + 1])

    def fix(self, equation: int, column: int, value: np.ndarray | float) -> None:
        """The equation z[column] = value."""
        self.entries.append((equation, column, 1.0))
        self.rhs[equation] = value

    def solve(self) -> np.ndarray:
        """The solution z as (knots, 2, coordinates)."""
        from scipy.sparse import csc_matrix  # here: a run whose motion is no spline needs none
        from scipy.sparse.linalg import spsolve

        rows, columns, weights = zip(*self.entries, strict=True)
        size = self.rhs.shape[0]
        matrix = csc_matrix((weights, (rows, columns)), shape=(size, size))
        z = np.asarray(spsolve(matrix, self.rhs)).reshape(size, -1)
        return z.reshape(size // 2, 2, -1)


def knot_derivatives(
    times: np.ndarray, values: np.ndarray, velocities: np.ndarray | None, ends: Ends
) -> np.ndarray:
    """Velocities and accelerations at the knots, (knots, 2, coordinates) (theory §4.3.1).

    Interior knot k: jerk continuous, and snap continuous (or v_k given). Ends as `ends` says.
    """
    n, h = len(times), np.diff(times)
    system = _System(values)
    for k in range(1, n - 1):
        for order, equation in ((3, 2 * k), (4, 2 * k + 1)):
            if order == 4 and velocities is not None:
                system.fix(equation, 2 * k, velocities[k])
                continue
            system.add(equation, k - 1, _end_rows(h[k - 1], order)[1])
            system.add(equation, k, _end_rows(h[k], order)[0], -1.0)
    system.fix(1, 1, 0.0)
    system.fix(2 * n - 1, 2 * n - 1, 0.0)
    if ends == "free":
        system.add(0, 0, _end_rows(h[0], 4)[0])
        system.add(2 * n - 2, n - 2, _end_rows(h[-1], 4)[1])
    else:
        zero = np.zeros(values.shape[1])
        system.fix(0, 0, zero if velocities is None else velocities[0])
        system.fix(2 * n - 2, 2 * n - 2, zero if velocities is None else velocities[-1])
    return system.solve()


def locate(times: list[float], t: float) -> tuple[int, float]:
    """The interval k holding t and the local time s = t - t_k [s] (t inside [t_0, t_N])."""
    k = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
    return k, t - times[k]


def check_knots(times: Sequence[float], values: Sized, what: str) -> np.ndarray:
    """The times as an array; `SceneError` unless >= 2, one value each, MIN_INTERVAL apart."""
    array = np.asarray(times, dtype=float)
    if array.ndim != 1 or array.size < 2 or len(values) != array.size:
        raise SceneError(f"a spline needs >= 2 times and one {what} per time")
    if not np.all(np.isfinite(array)) or np.any(np.diff(array) < MIN_INTERVAL):
        raise SceneError(
            f"spline times must be finite and increase by >= {MIN_INTERVAL:g} s, got "
            f"{array.tolist()}"
        )
    return array


def check_finite(knots: np.ndarray) -> np.ndarray:
    """The knots' derivatives; `SceneError` when they overflow (absurd velocities or times)."""
    if not np.all(np.isfinite(knots)):
        raise SceneError(
            "the spline through these times and poses overflows; give velocities and pose "
            "changes that the time between the poses can carry"
        )
    return knots


class QuinticSpline:
    """The minimum-jerk spline through (t_k, p_k) in R^d (theory §4.3.1); held outside the knots.

    Args:
        times: Strictly increasing knot times [s].
        values: One point per time, shape (knots, d).
        velocities: One velocity per time (Hermite data), or None.
        ends: "rest" or "free" (module docstring).
    """

    def __init__(
        self,
        times: Sequence[float],
        values: np.ndarray,
        velocities: np.ndarray | None = None,
        ends: Ends = "rest",
    ) -> None:
        self.values = np.atleast_2d(np.asarray(values, dtype=float))
        self.times = check_knots(times, self.values, "point")
        self._times = self.times.tolist()
        if velocities is not None and np.shape(velocities) != self.values.shape:
            raise SceneError(f"spline velocities must have shape {self.values.shape}")
        self.knots = check_finite(knot_derivatives(self.times, self.values, velocities, ends))
        self.data = [self._interval(k) for k in range(len(self.times) - 1)]

    def _interval(self, k: int) -> np.ndarray:
        """Interval k's `hermite_data` from the knots' values, velocities and accelerations."""
        start = np.vstack([self.values[k], self.knots[k]])
        end = np.vstack([self.values[k + 1], self.knots[k + 1]])
        return hermite_data(self.times[k + 1] - self.times[k], start, end)

    def derivative(self, k: int, order: int, s: float) -> np.ndarray:
        """The order-th derivative of interval k's quintic at s [s] after its start."""
        return hermite_derivative(self.data[k], self.times[k + 1] - self.times[k], order, s)

    def __call__(self, t: float) -> SplineSample:
        """Value, velocity and acceleration at t; the end value at rest outside [t_0, t_N]."""
        if not self.times[0] <= t <= self.times[-1]:
            zero = np.zeros(self.values.shape[1])
            return SplineSample(self.values[0 if t < self.times[0] else -1].copy(), zero, zero)
        k, s = locate(self._times, t)
        return SplineSample(*(self.derivative(k, order, s) for order in range(3)))
