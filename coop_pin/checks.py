"""`coop-pin check`: load a scene, close its grasps, follow its desired path, weigh its gains."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .plant.initial import consistent_state, object_configuration
from .scene import SceneSpec, build_scene
from .scene.summary import describe_scene

if TYPE_CHECKING:
    from .experiment import Experiment


def check_scene(spec: SceneSpec) -> str:
    """A report of the scene's checks; raises the package's errors on the first failure.

    Every scene: the models load and the grasps close at the object's initial pose. The paper
    scene also: its desired path stays reachable and non-singular over one period, and the
    sufficient conditions (35)-(37) are evaluated for its gains along that path.
    """
    scene = build_scene(spec)
    lines = [describe_scene(scene)]
    q_object = object_configuration(scene, spec.object.position, spec.object.rpy)
    consistent_state(scene, q_object, np.zeros(scene.object.model.nv))
    lines.append("  grasps close at the object's initial pose: ok")
    if spec.name == "paper":
        lines.extend(_paper_checks())
    return "\n".join(lines)


def _paper_checks() -> list[str]:
    from .control.conditions import check_conditions
    from .experiment import ExperimentConfig, paper_experiment

    experiment = paper_experiment(ExperimentConfig(duration=0.1))
    times = np.linspace(0.0, 4.0, 81)
    path = [experiment.desired(t) for t in times]  # raises DesiredPathError with robot and time
    lines = ["  desired path over one period (0-4 s, 81 samples): reachable, not singular"]
    lines.extend(_force_consistency(experiment))
    for i, controller in enumerate(experiment.controllers):
        configurations = [p[i].q for p in path[::10]]
        report = check_conditions(
            controller.model, controller.frame, controller.axes, controller.gains,
            configurations, x_max=0.1, v_r=3.0, a_max=3.0, b_max=3.0,
        )  # fmt: skip
        verdict = (
            "hold" if report.holds else "do not hold (sufficient only; the run may still converge)"
        )
        lines.append(f"  {controller.robot.name}: sufficient conditions (35)-(37) {verdict}")
        lines.append(str(report))
    return lines


def _force_consistency(experiment: Experiment) -> list[str]:
    """How far the consistent and the paper's literal desired forces are from moving the bar."""
    from .desired.signals import DesiredSignals
    from .desired.trajectory import paper_trajectory

    literal = DesiredSignals(experiment.scene, paper_trajectory, literal_paper_forces=True)
    times = np.linspace(0.0, 4.0, 41)
    used = max(experiment.desired.object_residual(t) for t in times)
    paper = max(literal.object_residual(t) for t in times)
    return [
        f"  desired forces (load share + 40 N internal): object residual {used:.2g} N: consistent",
        f"  the paper's literal lambda_d1 = lambda_d2 = 40 [cos; sin]: residual {paper:.3g} N: "
        "INCONSISTENT in Mode A (usable in Mode B only)",
    ]
