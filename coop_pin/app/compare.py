"""Side-by-side runs of the paper scene: the law, adaptation off, true velocities, a classic PD.

`compare_baselines` runs the same scenario (Mode A, the 0.7 uncertainty, the 4.7 initial offsets)
several ways and returns one row per run; `markdown_table` prints them. "joint_pd" replaces the
paper's controllers by `JointPDController`s (joint PD, gravity compensation on the nominal model,
J' feedforward of the desired wrench): a controller written to the `Controller` protocol, run
through the same loop, log and metrics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from ..control.factory import make_pd_controllers
from ..experiments import ExperimentConfig, scene_experiment
from ..interfaces import Controller
from ..metrics import compute_metrics
from ..scene import Scene, build_scene, paper_scene

LABELS = {
    "none": "adaptive, observer (the paper's law)",
    "no_adaptation": "non-adaptive (Gamma = 0), observer",
    "true_velocity": "adaptive, true joint velocities",
    "finite_difference": "adaptive, finite differences of the encoders",
    "joint_pd": "joint PD + nominal gravity compensation + J' feedforward (no force feedback)",
}


def compare_baselines(
    config: ExperimentConfig | None = None,
    baselines: Sequence[str] = ("none", "no_adaptation", "true_velocity", "joint_pd"),
    scene: Scene | None = None,
) -> list[dict[str, Any]]:
    """One row per baseline on `scene` (default: the paper's): errors, torque RMS (robot 1)."""
    config = config or ExperimentConfig()
    scene = scene or build_scene(paper_scene())
    rows, plan = [], None
    for baseline in baselines:
        law = "none" if baseline == "joint_pd" else baseline
        experiment = scene_experiment(scene, replace(config, baseline=law))
        if baseline == "joint_pd":
            q0, _ = experiment.initial_state
            pd: list[Controller] = list(
                make_pd_controllers(  # the experiment's config: resolved against the scene
                    scene, q0, experiment.config.belief(), control_period=experiment.config.period
                )
            )
            experiment.controllers = pd
        if plan is None and config.loop == "sampled":
            plan = experiment.plan()  # the same desired signals for every baseline
        result = experiment.run(plan=plan)
        names = [r.name for r in experiment.scene.robots]
        metrics = compute_metrics(result.arrays, names)
        first = metrics["robots"][names[0]]
        rows.append(
            {
                "baseline": baseline,
                "label": LABELS[baseline],
                "status": result.status,
                "duration": metrics["duration"],
                "object_error_final": metrics["object_position_error_final"],
                "object_error_max_after_settle": metrics["object_position_error_max_after_settle"],
                "force_error_final": first["force_error_final"],
                "torque_rms": first["torque_rms"],
                "torque_chatter_rms": first["torque_chatter_rms"],
                "force_error_max_after_settle": first["force_error_max_after_settle"],
            }
        )
    return rows


def _number(value: float | None, spec: str) -> str:
    """A table cell: `value` formatted, or "n/a" when it is undefined (None or NaN)."""
    return "n/a" if value is None or not math.isfinite(value) else format(value, spec)


def _after_settle(row: Mapping[str, Any], settle_time: float) -> str:
    """The row's max object error after the settle time; a shorter run says so."""
    value = row["object_error_max_after_settle"]
    if (value is None or not math.isfinite(value)) and row.get("duration", 0.0) < settle_time:
        return f"n/a (run shorter than {settle_time:g} s)"
    return _number(value, ".2e")


def markdown_table(rows: Sequence[dict[str, Any]], settle_time: float = 4.0) -> str:
    """The rows as a markdown table (no NaN: an undefined figure is "n/a")."""
    lines = [
        f"| run | object error at the end [m] | max object error after {settle_time:g} s [m] "
        "| robot 1 force error at the end [N] | robot 1 torque RMS [N m] |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['label']} | {_number(row['object_error_final'], '.2e')} "
            f"| {_after_settle(row, settle_time)} | {_number(row['force_error_final'], '.3f')} "
            f"| {_number(row['torque_rms'], '.1f')} |"
        )
    return "\n".join(lines)


def sensor_table(rows: Sequence[dict[str, Any]], settle_time: float = 4.0) -> str:
    """Observer against finite differences under sensor realism, as a markdown table (no NaN)."""
    lines = [
        f"| velocity from | max object error after {settle_time:g} s [m] "
        "| robot 1 force error at the end [N] "
        "| robot 1 torque RMS [N m] | torque chatter RMS per sample [N m] |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['label']} | {_after_settle(row, settle_time)} "
            f"| {_number(row['force_error_final'], '.3f')} | {_number(row['torque_rms'], '.1f')} "
            f"| {_number(row['torque_chatter_rms'], '.3f')} |"
        )
    return "\n".join(lines)
