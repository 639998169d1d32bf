"""The plan from exact knots and interpolation between them, its error checked (theory §4.9).

`tabulate` solves the desired signals (inverse kinematics, Jdot, the load share) at every sample
instant. Here they are solved only at knots: every `spacing`-th sample, the first and the last,
and the samples at or beside the motion's breakpoints (`breakpoints`), where its higher
derivatives may jump. The knots split the run into smooth pieces. Between two knots:

- q, dq, ddq: the quintic Hermite interpolant of (q, dq, ddq) at the interval's two ends, so dq
  and ddq are its derivatives and all three are exact at the knots;
- the other fields (grasp translation and rotation, dp, ddp, force, wrench, the object's pose
  and velocity): the quintic through six neighbouring knots of the same piece; a rotation as
  R_k exp(phi), phi interpolated in the tangent space at the interval's first knot R_k.

Both errors fall as h^6 with the knot spacing h. Each interior knot is also predicted by the
interpolants that leave it out (twice the spacing there): the knot is exact, so that error costs
nothing, and it bounds the error of the interpolants that use the knot. Where it exceeds the
tolerance, the spacing beside the knot is halved and the check made again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from ..errors import InvalidValue
from ..numerics import median
from ..validation import bounded, integer
from .interpolation import RowMap, hermite_maps, lagrange_weights, tangent_rotations
from .signals import DesiredSignals
from .table import DesiredTable, PlanArrays

KNOT_STEP = 0.02  # [s] between knots (20 samples at the 1 ms control period)
_BLOCK = 20_000  # samples interpolated at once: bounds the temporary arrays' memory
TOLERANCE = 1e-10  # [rad] on q; every field's tolerance is this times its _SCALES entry
# per field, its tolerance over q's, in its units ([m], [N], [rad/s], ...): the error of a
# derivative of order r is about c_r / h^r times its value's (c_1 = 3.4, c_2 = 24: theory §4.9),
# 170 and 6e4 at h = 20 ms, rounded up to a power of ten; the others alike, from measured errors
_SCALES = {
    "q": 1.0, "dq": 1e3, "ddq": 1e5, "translation": 10.0, "rotation": 10.0, "dp": 1e2,
    "ddp": 1e4, "force": 1e3, "wrench": 1e3, "pose": 10.0, "velocity": 1e2,
}  # fmt: skip
# the leave-one-out error over the bound it gives: the ratio of the errors at twice the spacing
# and at the spacing (Hermite: 2^(6 - r); six-knot quintic: 7 to 10) over a safety factor of 4
# (Hermite) or 2 to 3 (six-knot quintic) (theory §4.9); dq's bound comes from q's, below
_SHRINK = {"q": 16.0, "ddq": 4.0}
_SHRINK_STENCIL = 3.0
# the Hermite error is f^(6)/720 (t - t_k)^3 (t - t_k+1)^3: its slope vanishes mid-interval, where
# the knot left out sits, so dq's bound comes from q's: max|w'| / max|w| = 3.435 / h
_SLOPE_OVER_VALUE = 3.435
_STENCIL = 6  # knots of the quintic through neighbouring knots
_ON_BREAKPOINT = 1e-9  # [s]: a breakpoint this close to a sample is on it
_VECTORS = ("translation", "dp", "ddp", "force", "wrench")  # interpolated as vectors


class KnotPlan(NamedTuple):
    """A plan from knots, and what its a posteriori check found.

    Attributes:
        table: The desired signals at every sample (exact at the knots).
        knots: Sample indices of the knots, increasing.
        error_estimate: Per field (`_SCALES`' names), per interval between knots, the bound on
            its error from the leave-one-out errors at its interior end knots (`_SHRINK`; 0
            where the interval has no sample between its knots).
    """

    table: DesiredTable
    knots: np.ndarray
    error_estimate: dict[str, np.ndarray]


def breakpoints(trajectory: Callable[[float], object]) -> tuple[float, ...]:
    """The times [s] where a trajectory's higher derivatives may jump (none if it says none)."""
    return tuple(getattr(trajectory, "breakpoints", ()))


def knot_plan(
    desired: DesiredSignals,
    times: Sequence[float] | np.ndarray,
    spacing: int | None = None,
    tolerance: float = TOLERANCE,
) -> KnotPlan:
    """The desired signals at `times` from exact knots and interpolation (module docstring).

    Args:
        desired: The desired signals (evaluated at the knots, in time order).
        times: Sample instants [s], increasing.
        spacing: Samples between knots before refinement (at least 1); default: `KNOT_STEP`
            in samples of `times` (the tolerances' scales assume knots about 20 ms apart).
        tolerance: Error allowed on q [rad] (the other fields' by `_SCALES`).

    `desired` is left warm-started at the first instant (its solution there), as if it had
    just evaluated it: a loop that evaluates it afterwards starts from there.

    Raises:
        InvalidValue: Instants that are not finite and increasing, a spacing below 1 or a
            tolerance <= 0 (before any evaluation).
        DesiredPathError: The path leaves a robot's workspace or passes a singularity: the robot
            and the first knot where it does (at most `spacing` samples after the first sample
            that does), before any simulation.
    """
    times = _checked_times(times)
    spacing = integer(default_spacing(times) if spacing is None else spacing, "spacing", at_least=1)
    tolerance = bounded(tolerance, "tolerance", above=0.0, unit="rad")
    builder = _Builder(desired, times)
    knots, bounds = initial_knots(times, breakpoints(desired.trajectory), spacing)
    for k in knots:
        builder.evaluate(int(k))
    while True:
        estimate = builder.leave_one_out(knots, bounds, tolerance)
        added = _refinements(knots, estimate)
        if not added.size:
            break
        for k in added:
            builder.evaluate(int(k), resume_from=int(knots[np.searchsorted(knots, k) - 1]))
        knots = np.union1d(knots, added)
    builder.interpolate(knots, bounds)
    return KnotPlan(builder.finish(), knots, _per_interval(knots, estimate))


def plan_from_knots(
    desired: DesiredSignals,
    times: np.ndarray,
    knots: np.ndarray,
    solved: DesiredTable,
    error_estimate: dict[str, np.ndarray],
) -> KnotPlan:
    """The plan `knot_plan` made, from its knots and the signals it solved there.

    `solved` holds one row per knot (`DesiredTable` of `times[knots]`); the samples between are
    interpolated as `knot_plan` does, so the plan is the same bit for bit. `desired` is left
    warm-started at the first instant, as by `knot_plan`.
    """
    builder = _Builder(desired, times)
    builder.robots = [
        {f: np.empty((times.size, *a.shape[1:])) for f, a in columns.items()}
        for columns in solved.robots
    ]
    builder.table = DesiredTable(times, tuple(builder.robots), builder.reference)
    for columns, at_knots in zip(builder.robots, solved.robots, strict=True):
        for f, array in at_knots.items():
            columns[f][knots] = array
    builder.reference[knots] = solved.object_reference
    bounds = initial_knots(times, breakpoints(desired.trajectory), default_spacing(times))[1]
    builder.interpolate(knots, bounds)
    return KnotPlan(builder.finish(), knots, error_estimate)


def default_spacing(times: np.ndarray) -> int:
    """Samples between knots before refinement: `KNOT_STEP` in samples of `times`.

    The step is the median of the instants' differences.
    """
    if times.size < 2:
        return 1
    return max(1, round(KNOT_STEP / median(np.diff(times))))


def _checked_times(times: Sequence[float] | np.ndarray) -> np.ndarray:
    """The instants as an array; `InvalidValue` unless one or more, finite, increasing."""
    array = np.asarray(times, dtype=float)
    if array.ndim != 1 or not array.size or not np.all(np.isfinite(array)):
        raise InvalidValue("times", "must be one or more finite instants [s]")
    if np.any(np.diff(array) <= 0):
        raise InvalidValue("times", "must increase strictly [s]")
    return array


def initial_knots(
    times: np.ndarray, breaks: Sequence[float], spacing: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices of the first knots, and of the pieces' bounds (ends and breakpoints).

    A breakpoint on a sample bounds two pieces there; one between samples bounds them at both
    neighbours (nothing is interpolated across it). Each piece gets at least `_STENCIL` + 1
    knots, evenly spread at most `spacing` apart, or all its samples.
    """
    last = times.size - 1
    bounds = {0, last}
    for b in breaks:
        if times[0] < b < times[-1]:
            after = int(np.searchsorted(times, b))
            nearest = after if times[after] - b < b - times[after - 1] else after - 1
            on = abs(times[nearest] - b) <= _ON_BREAKPOINT
            bounds.update((nearest,) if on else (after - 1, after))
    ordered = sorted(bounds)
    knots = set(ordered)
    for a, b in zip(ordered[:-1], ordered[1:], strict=True):
        intervals = max(_STENCIL, math.ceil((b - a) / spacing))
        if intervals >= b - a:
            knots.update(range(a, b + 1))
        else:
            knots.update(np.rint(np.linspace(a, b, intervals + 1)).astype(int).tolist())
    return np.array(sorted(knots)), np.array(ordered)


class _Queries(NamedTuple):
    """Instants to interpolate at: the Hermite interval's ends, six knots, the tangent base.

    All are positions in the knot array, one row per instant.
    """

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray
    stencil: np.ndarray
    base: np.ndarray


class _Builder(PlanArrays):
    """The plan's arrays, filled at the knots exactly and between them by interpolation."""

    def interpolate(self, knots: np.ndarray, bounds: np.ndarray) -> None:
        """Fill every sample between knots (module docstring), `_BLOCK` samples at a time."""
        between = np.setdiff1d(np.arange(self.times.size), knots)
        for start in range(0, between.size, _BLOCK):
            self._interpolate_samples(knots, bounds, between[start : start + _BLOCK])

    def _interpolate_samples(self, knots: np.ndarray, bounds: np.ndarray, between: np.ndarray):
        """Fill the samples `between` (none of them a knot)."""
        left = np.searchsorted(knots, between) - 1
        lo, hi = _piece(knots, bounds, left, left + 1)
        start = np.clip(left - 2, lo, hi - (_STENCIL - 1))
        stencil = start[:, None] + np.arange(_STENCIL)
        values = self._values(knots, _Queries(self.times[between], left, left + 1, stencil, left))
        for i, columns in enumerate(self.robots):
            for name, array in values[i].items():
                columns[name][between] = array
        self.reference[between] = values[-1]["reference"]

    def leave_one_out(
        self, knots: np.ndarray, bounds: np.ndarray, tolerance: float
    ) -> dict[str, np.ndarray]:
        """Per field, the error bound [its units] beside each knot from its leave-one-out error.

        The knot's error as predicted without it, over `_SHRINK` (0 at the bounds and where
        no sample is beside the knot); also "worst": the largest bound over its field's
        tolerance (`_SCALES`).
        """
        estimate = {name: np.zeros(knots.size) for name in (*_SCALES, "worst")}
        inner = np.setdiff1d(np.arange(1, knots.size - 1), np.searchsorted(knots, bounds))
        inner = inner[knots[inner + 1] - knots[inner - 1] > 2]  # an interval holds a sample
        if inner.size:
            for name, error in self._prediction_errors(knots, bounds, inner).items():
                estimate[name][inner] = error / _SHRINK.get(name, _SHRINK_STENCIL)
            t = self.times[knots]
            h = np.minimum(t[inner] - t[inner - 1], t[inner + 1] - t[inner])
            estimate["dq"][inner] = _SLOPE_OVER_VALUE / h * estimate["q"][inner]
        estimate["worst"] = np.max([estimate[n] / _SCALES[n] for n in _SCALES], axis=0) / tolerance
        return estimate

    def _prediction_errors(
        self, knots: np.ndarray, bounds: np.ndarray, inner: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Per field, each inner knot's error when interpolated from the knots around it."""
        lo, hi = _piece(knots, bounds, inner, inner)
        start = np.clip(inner - 3, lo, hi - _STENCIL)
        seven = start[:, None] + np.arange(_STENCIL + 1)
        stencil = seven[seven != inner[:, None]].reshape(inner.size, _STENCIL)
        rows = knots[inner]
        queries = _Queries(self.times[rows], inner - 1, inner + 1, stencil, inner - 1)
        values = self._values(knots, queries)
        errors = _reference_errors(values[-1]["reference"], self.reference[rows])
        for i, columns in enumerate(self.robots):
            for name, array in values[i].items():
                error = np.abs(array - columns[name][rows]).reshape(rows.size, -1).max(axis=1)
                errors[name] = np.maximum(errors.get(name, 0.0), error)
        return errors

    def _values(self, knots: np.ndarray, queries: _Queries) -> list[dict[str, np.ndarray]]:
        """Per robot the interpolated fields at the queries; last, {"reference": n x 13}."""
        t_knots, M, n = self.times[knots], knots.size, queries.t.size
        maps = hermite_maps(t_knots, queries.left, queries.right, queries.t)
        joints = np.hstack(
            [np.vstack([c[f][knots] for f in ("q", "dq", "ddq")]) for c in self.robots]
        )
        hermite = [m @ joints for m in maps]
        weights = lagrange_weights(t_knots[queries.stencil], queries.t)
        signs = _hemisphere(self.reference[knots, 3:7])
        vectors = [c[f][knots].reshape(M, -1) for c in self.robots for f in _VECTORS]
        vectors.append(self.reference[knots].copy())
        vectors[-1][:, 3:7] *= signs[:, None]
        stencil = RowMap(queries.stencil, weights) @ np.hstack(vectors)
        out: list[dict[str, np.ndarray]] = []
        joint_at, vector_at = 0, 0
        for c in self.robots:
            width = c["q"].shape[1]
            values = {
                f: h[:, joint_at : joint_at + width]
                for f, h in zip(("q", "dq", "ddq"), hermite, strict=True)
            }
            joint_at += width
            for f in _VECTORS:
                size = int(np.prod(c[f].shape[1:]))
                values[f] = stencil[:, vector_at : vector_at + size].reshape(n, *c[f].shape[1:])
                vector_at += size
            values["rotation"] = tangent_rotations(
                c["rotation"][knots], queries.base, queries.stencil, weights
            )
            out.append(values)
        reference = stencil[:, vector_at:]
        reference[:, 3:7] *= (signs[queries.base] / np.linalg.norm(reference[:, 3:7], axis=1))[
            :, None
        ]
        out.append({"reference": reference})
        return out


def _hemisphere(quaternions: np.ndarray) -> np.ndarray:
    """Signs making consecutive quaternions (rows) point the same way (q and -q: one rotation)."""
    dots = np.einsum("nk,nk->n", quaternions[1:], quaternions[:-1])
    return np.cumprod(np.r_[1.0, np.where(dots < 0, -1.0, 1.0)])


def _piece(
    knots: np.ndarray, bounds: np.ndarray, first: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Knot positions of the bounds of the piece holding knots first..last (arrays)."""
    at = np.searchsorted(knots, bounds)
    lo = at[np.searchsorted(at, first, side="right") - 1]
    hi = at[np.searchsorted(at, last, side="left")]
    return lo, hi


def _reference_errors(got: np.ndarray, want: np.ndarray) -> dict[str, np.ndarray]:
    """The object reference's pose error (quaternions up to sign) and velocity error, per row."""
    position = np.abs(got[:, :3] - want[:, :3]).max(axis=1)
    same = np.abs(got[:, 3:7] - want[:, 3:7]).max(axis=1)
    flipped = np.abs(got[:, 3:7] + want[:, 3:7]).max(axis=1)
    pose = np.maximum(position, np.minimum(same, flipped))
    return {"pose": pose, "velocity": np.abs(got[:, 7:] - want[:, 7:]).max(axis=1)}


def _refinements(knots: np.ndarray, estimate: dict[str, np.ndarray]) -> np.ndarray:
    """Samples halving the intervals beside each knot whose estimate exceeds the tolerance."""
    bad = np.flatnonzero(estimate["worst"] > 1.0)
    middles = np.concatenate(
        [(knots[bad - 1] + knots[bad]) // 2, (knots[bad] + knots[bad + 1]) // 2]
    )
    return np.setdiff1d(middles, knots)


def _per_interval(knots: np.ndarray, estimate: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per field, each interval's bound: the larger estimate of its two end knots."""
    return {
        name: np.maximum(values[:-1], values[1:]) * (np.diff(knots) > 1)
        for name, values in estimate.items()
        if name != "worst"
    }
