"""Parameter sweeps and Monte Carlo studies: many runs of one scene, one table of metrics.

A point is a dict of settings of `ExperimentConfig` (e.g. `parameter_scale`, `duration`) and of
gains (`gains.ell`, `gains.K`, ...), plus `seed`. `grid` and `random_points` make points;
`run_sweep` runs them on local worker processes, or on a Dask cluster when given a scheduler
address (or a `dask.distributed.Client`), with no other change; every run is reproducible from its
point. `summarize` and `write_csv` turn the rows into figures and a file.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import SceneError
from .log import _atomic_write

CONVERGED = 2e-3  # [m]: a run converged when its object error after the settle time stays below


def grid(**axes: Sequence[Any]) -> list[dict[str, Any]]:
    """Every combination of the given values (one keyword per axis, a list of values each)."""
    names = list(axes)
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*axes.values())]


def random_points(
    count: int, ranges: Mapping[str, tuple[float, float]], seed: int = 0
) -> list[dict[str, Any]]:
    """`count` points drawn uniformly in `ranges`, each with its own seed (reproducible)."""
    rng = np.random.default_rng(seed)
    return [
        {name: float(rng.uniform(low, high)) for name, (low, high) in ranges.items()}
        | {"seed": int(seed * 100003 + k)}
        for k in range(count)
    ]


def _config(point: Mapping[str, Any], base: Any) -> Any:
    """The ExperimentConfig of a point: 'gains.NAME', 'sensors.NAME', 'seed' or a config field.

    `seed` seeds the sensor noise (`sensors.seed`), so that a point reproduces its run exactly.
    """
    known = {f.name for f in fields(base)} | {"seed"}
    gains, sensors = dict(base.gains), {}
    settings: dict[str, Any] = {}
    for key, value in point.items():
        if key == "seed":
            sensors["seed"] = int(value)
        elif key.startswith("gains."):
            gains[key[len("gains.") :]] = value
        elif key.startswith("sensors."):
            sensors[key[len("sensors.") :]] = value
        elif key in known:
            settings[key] = value
        else:
            raise SceneError(
                f"sweep parameter '{key}' unknown; use gains.NAME, sensors.NAME or one of "
                f"{sorted(known)}"
            )
    plant = replace(base.plant, sensors=replace(base.plant.sensors, **sensors))
    return replace(base, gains=gains, plant=plant, **settings)


_PLANS: dict[tuple, Any] = {}  # per worker process: plans shared by the runs of a sweep


def _shared_plan(experiment: Any) -> Any:
    """The experiment's plan, made once per process for every run with the same desired signals.

    The desired signals depend on the scene, the motion's duration and sampling, and the desired
    forces, not on gains, parameter errors, initial offsets or sensors (theory §4.3-4.5);
    the plan is the one the run would compute itself, so a row does not depend on its neighbours.
    """
    c = experiment.config
    if c.loop != "sampled":
        return None
    # the scene as loaded (not its name): a worker that outlives an edited scene file re-plans
    key = (
        repr(experiment.scene.spec), c.duration, c.control_period, c.internal_force,
        c.literal_forces,
    )  # fmt: skip
    if key not in _PLANS:
        _PLANS.clear()  # one study at a time: keep memory bounded
        _PLANS[key] = experiment.plan()
    return _PLANS[key]


def run_point(scene: str, point: Mapping[str, Any], base: Any = None) -> dict[str, Any]:
    """Run one point of a sweep (in whatever process calls it); returns a flat row of metrics."""
    from .experiment import ExperimentConfig, scene_experiment
    from .metrics import compute_metrics
    from .scene import build_scene, load_scene_spec

    config = _config(point, base or ExperimentConfig())
    experiment = scene_experiment(build_scene(load_scene_spec(scene)), config)
    result = experiment.run(plan=_shared_plan(experiment))
    names = [r.name for r in experiment.scene.robots]
    metrics = compute_metrics(result.arrays, names, settle_time=min(4.0, 2.0 * config.duration / 3))
    row: dict[str, Any] = dict(point) | {"status": result.status}
    row["object_error_final"] = metrics["object_position_error_final"]
    row["settle_time"] = metrics["settle_time"]
    row["object_error_max_after_settle"] = metrics["object_position_error_max_after_settle"]
    row["force_error_final_max"] = max(m["force_error_final"] for m in metrics["robots"].values())
    row["torque_rms_max"] = max(m["torque_rms"] for m in metrics["robots"].values())
    after = row["object_error_max_after_settle"]
    row["converged"] = bool(
        result.status == "completed" and math.isfinite(after) and after < CONVERGED
    )
    return row


def run_sweep(
    scene: str,
    points: Iterable[Mapping[str, Any]],
    base: Any = None,
    scheduler: Any = None,
    workers: int | None = None,
) -> list[dict[str, Any]]:
    """Run every point; rows come back in the points' order.

    Args:
        scene: Built-in scene name or TOML path (every worker loads it).
        points: The settings of each run.
        base: The ExperimentConfig the points modify (default: the default config).
        scheduler: None (local processes), a Dask scheduler address, or a Dask Client.
        workers: Local worker processes (default: the machine's cores).
    """
    points = [dict(p) for p in points]
    if scheduler is None:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(run_point, [scene] * len(points), points, [base] * len(points)))
    from dask.distributed import Client

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    futures = client.map(run_point, [scene] * len(points), points, [base] * len(points), pure=False)
    return list(client.gather(futures))


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Fraction converged and percentiles (5, 50, 95) of the final object and force errors."""

    def percentiles(key: str) -> list[float]:
        values = np.array([r[key] for r in rows], dtype=float)
        values = values[np.isfinite(values)]
        return np.percentile(values, [5, 50, 95]).tolist() if values.size else [math.nan] * 3

    return {
        "runs": len(rows),
        "fraction_converged": float(np.mean([r["converged"] for r in rows])) if rows else math.nan,
        "object_error_final_p5_p50_p95": percentiles("object_error_final"),
        "force_error_final_p5_p50_p95": percentiles("force_error_final_max"),
    }


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path | str) -> None:
    """All rows as one CSV table (written atomically)."""
    columns: list[str] = []
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(v) for k, v in row.items()})
    _atomic_write(Path(path), lambda h: h.write(buffer.getvalue().encode()), ".csv")


def _cell(value: Any) -> Any:
    return value.tolist() if isinstance(value, np.ndarray) else value
