"""The plan's knots kept by content: a scene, motion and grid solved once (`coop_pin.cache`).

The key digests everything the knots are solved from (`DesiredSignals.content`: the models, the
grasps, the trajectory, the settings, the warm start), the instants, the knot step and the
tolerance, with coop-pin's source and the libraries' versions. The entry holds the knots, the
error estimate and the whole table, so that a kept plan is the plan `knot_plan` computed, bit for
bit, read in a few milliseconds; a table larger than `WHOLE_BYTES` (a run of minutes) is kept at
its knots only and interpolated again between them (`plan_from_knots`, bit for bit too). A
trajectory or redundancy of the user's own (not coop-pin's classes) has no key: its plan is
solved each time.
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
WHOLE_BYTES = 64 * 2**20  # a table up to this size is kept whole (a 6 s run's: 4-6 MB)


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
            if len(table.object_reference) == times.size:  # the whole table
                plan = KnotPlan(dataclasses.replace(table, times=times), knots, estimate)
                desired.resume(float(times[0]), plan.table.row(0))  # as `knot_plan` leaves it
            else:
                plan = plan_from_knots(desired, times, knots, table, estimate)
            return plan._replace(table=dataclasses.replace(plan.table, kept=True))
    plan = knot_plan(desired, times)
    cache.store(KIND, key, _entry(plan))
    return plan


def _entry(plan: KnotPlan) -> dict[str, np.ndarray]:
    """The arrays kept of a plan: its knots, its table (whole, or at the knots), the estimate."""
    table = plan.table
    size = table.object_reference.nbytes + sum(a.nbytes for c in table.robots for a in c.values())
    rows = slice(None) if size <= WHOLE_BYTES else plan.knots
    arrays = {"knots": plan.knots, "reference": table.object_reference[rows]}
    for i, columns in enumerate(table.robots):
        arrays |= {f"robot{i}.{f}": columns[f][rows] for f in FIELDS}
    return arrays | {f"estimate.{name}": e for name, e in plan.error_estimate.items()}


def _solved(
    entry: dict[str, np.ndarray], robots: int, samples: int
) -> tuple[np.ndarray, DesiredTable, dict[str, np.ndarray]] | None:
    """The knots, the table (all samples' rows or the knots') and the estimate; None if broken."""
    try:
        knots = entry["knots"]
        columns = tuple({f: entry[f"robot{i}.{f}"] for f in FIELDS} for i in range(robots))
        reference = entry["reference"]
    except KeyError:
        return None
    rows = reference.shape[0] if reference.ndim == 2 else -1
    whole = (
        knots.ndim == 1 and knots.dtype.kind == "i" and knots.size >= 2
        and knots[0] == 0 and knots[-1] == samples - 1 and bool(np.all(np.diff(knots) > 0))
        and f"robot{robots}.q" not in entry and rows in (knots.size, samples)
        and reference.shape == (rows, 13)
        and all(a.shape[0] == rows for c in columns for a in c.values())
    )  # fmt: skip
    if not whole:
        return None
    estimate = {n[len("estimate.") :]: a for n, a in entry.items() if n.startswith("estimate.")}
    return knots, DesiredTable(np.empty(0), columns, reference), estimate
