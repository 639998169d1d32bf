"""The plan's knots kept by content: a scene, motion and grid solved once (`coop_pin.cache`).

The key digests everything the knots are solved from (`DesiredSignals.content`: the models, the
grasps, the trajectory, the settings, the warm start), the instants, the knot step and the
tolerance, with coop-pin's source and the libraries' versions. The entry holds the knots and the
signals solved there; the samples between them are interpolated again (`plan_from_knots`), so a
kept plan is the plan `knot_plan` computes, bit for bit. A trajectory or redundancy of the
user's own (not coop-pin's classes) has no key: its plan is solved each time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .. import cache
from .knots import TOLERANCE, KnotPlan, knot_plan, plan_from_knots
from .signals import DesiredSignals
from .table import FIELDS, DesiredTable

KIND = "plan"


def kept_knot_plan(desired: DesiredSignals, times: Sequence[float] | np.ndarray) -> KnotPlan:
    """`knot_plan(desired, times)`, its knots read from the cache when solved before.

    Its table's `kept` is True when the knots came from the cache. Raises what
    `knot_plan` raises (a path out of reach is solved, and refused, each time: not kept).
    """
    times = np.asarray(times, dtype=float)
    try:
        key = cache.digest("knot plan", desired.content(), times, TOLERANCE)
    except cache.Uncacheable:
        return knot_plan(desired, times)
    entry = cache.load(KIND, key)
    if entry is not None:
        solved = _solved(entry, len(desired.scene.robots), times.size)
        if solved is not None:
            knots, table, estimate = solved
            plan = plan_from_knots(desired, times, knots, table, estimate)
            return plan._replace(table=dataclasses.replace(plan.table, kept=True))
    plan = knot_plan(desired, times)
    cache.store(KIND, key, _entry(plan))
    return plan


def _entry(plan: KnotPlan) -> dict[str, np.ndarray]:
    """The arrays kept of a plan: its knots, the signals there, the error estimate."""
    k = plan.knots
    arrays = {"knots": k, "reference": plan.table.object_reference[k]}
    for i, columns in enumerate(plan.table.robots):
        arrays |= {f"robot{i}.{f}": columns[f][k] for f in FIELDS}
    return arrays | {f"estimate.{name}": e for name, e in plan.error_estimate.items()}


def _solved(
    entry: dict[str, np.ndarray], robots: int, samples: int
) -> tuple[np.ndarray, DesiredTable, dict[str, np.ndarray]] | None:
    """The knots, their signals and the estimate of an entry; None when it is not whole."""
    try:
        knots = entry["knots"]
        columns = tuple({f: entry[f"robot{i}.{f}"] for f in FIELDS} for i in range(robots))
        reference = entry["reference"]
    except KeyError:
        return None
    whole = (
        knots.ndim == 1 and knots.dtype.kind == "i" and knots.size >= 2
        and knots[0] == 0 and knots[-1] == samples - 1 and bool(np.all(np.diff(knots) > 0))
        and f"robot{robots}.q" not in entry and reference.shape == (knots.size, 13)
        and all(a.shape[0] == knots.size for c in columns for a in c.values())
    )  # fmt: skip
    if not whole:
        return None
    estimate = {n[len("estimate.") :]: a for n, a in entry.items() if n.startswith("estimate.")}
    return knots, DesiredTable(np.empty(0), columns, reference), estimate
