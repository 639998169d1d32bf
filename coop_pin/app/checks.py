"""`coop-pin check`: load a scene, close its grasps, follow its desired path, weigh its gains."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SceneError
from ..geometry import grasp_targets, object_configuration
from ..limits import check_joint_limits, describe_demands
from ..postures import PostureChoice, find_postures
from ..scene import Scene, SceneSpec, build_scene
from ..scene.summary import describe_scene
from .urdf_second_parser import second_parser_lines

if TYPE_CHECKING:
    from ..desired.signals import DesiredSignals
    from ..experiments import Experiment, ExperimentConfig


def check_scene(spec: SceneSpec, config: ExperimentConfig | None = None) -> str:
    """A report of the scene's checks; raises the package's errors on the first failure.

    Every scene: the models and their meshes load (a run loads no mesh; the playback does) and
    the grasps close at the object's initial pose. A scene with
    a `[motion]` also: its desired path stays reachable and non-singular (one period of the
    paper's motion, or up to the last waypoint), the desired forces move the object as its
    dynamics ask, and the sufficient conditions (35)-(37) are evaluated for its gains along
    that path, and the sampled loop's stability margin at its gains (`coop_pin.margin`: raises
    `UnstableGains` when a mode grows). `config` carries the run's settings (`--set`). The
    URDF files are read by a second parser too (yourdfpy), which reports what it finds without
    failing the check (`urdf_second_parser`).
    """
    scene = build_scene(spec)
    lines = [describe_scene(scene)]
    visuals = len(scene.visual_model.geometryObjects)
    lines.append(f"  visual and collision geometry load: ok ({visuals} visual objects)")
    lines.extend(
        second_parser_lines([r.urdf_path for r in scene.robots] + [scene.object.urdf_path])
    )
    if spec.motion is None:
        q_object = object_configuration(scene, spec.object.position, spec.object.rpy)
        targets = [t for t, _ in grasp_targets(scene, q_object, np.zeros(scene.object.model.nv))]
        postures = find_postures(scene, targets, q_object, "at the object's pose")
        lines.append("  grasps close at the object's initial pose: ok")
        lines.extend(_posture_lines(scene, postures))
        lines.append("  sampled-loop margin: not computed (no [motion]: it is taken along one)")
        return "\n".join(lines)
    lines.extend(_motion_checks(scene, config))
    return "\n".join(lines)


def _posture_lines(scene: Scene, postures: Sequence[PostureChoice]) -> list[str]:
    """Each robot's start posture, as a `posture = [...]` line to freeze it with."""
    lines = []
    for robot, choice in zip(scene.robots, postures, strict=True):
        how = "given" if choice.seed == "given" else f"found from the {choice.seed} seed"
        how += f", as {choice.note}" if choice.note else ""
        lines.append(
            f"  {robot.name}: start posture {how} (manipulability {choice.manipulability:.3g}, "
            f"{100 * choice.limit_margin:.0f} % of a range from a joint limit); to freeze it:"
        )
        lines.append(f"    posture = {(np.round(choice.q, 6) + 0.0).tolist()}")  # no -0.0
    return lines


def _motion_checks(scene: Scene, config: ExperimentConfig | None) -> list[str]:
    from ..control.conditions import check_conditions
    from ..experiments import ExperimentConfig, scene_experiment

    experiment = scene_experiment(scene, config or ExperimentConfig(duration=0.1))
    lines, path = refusals(experiment)
    for i, controller in enumerate(experiment.laws()):
        configurations = [p[i].q for p in path[::10]]
        report = check_conditions(
            controller.model, controller.frame, controller.axes, controller.gains,
            configurations, x_max=0.1, v_r=3.0, a_max=3.0, b_max=3.0,
        )  # fmt: skip
        verdict = "hold" if report.holds else "do not hold"
        lines.append(
            f"  {controller.robot.name}: the paper's sufficient conditions (35)-(37) {verdict} "
            "(sufficient for its proof, not a verdict on the run: the margin below is)"
        )
        lines.append(str(report))
    head, *modes = margin_report(experiment, refuse=True)  # UnstableGains names a gain
    return [*lines, f"  {head}", *(f"    {line}" for line in modes)]


def refusals(experiment: Experiment) -> tuple[list[str], list]:
    """The checks a scene with a motion must pass: `coop-pin run` refuses what they refuse.

    The grasps close at the start (every axis, not only those a planar scene constrains), the
    desired path stays reachable, non-singular and within the joint limits, and the desired
    forces move the object (a grasp matrix that spans its motion). `check` runs these, then
    weighs the gains; `run` also holds its gains to the margin (`coop_pin.experiments.design`).

    Returns:
        The report's lines, and the desired path at 81 instants of the motion.

    Raises:
        SceneError, DesiredPathError, LimitExceeded: The first check that fails, named.
    """
    from ..desired.motion import motion_duration

    scene = experiment.scene
    # a copy: the run's own keeps no history of these instants; the true object's forces, to
    # weigh the grasps (a believed object's are off the true one's by design)
    desired = experiment.desired.fresh(believed=False)
    lines = ["  grasps close on the desired path at t = 0: ok", *_closed_at_start(experiment)]
    lines.extend(_posture_lines(scene, desired.start_postures()))
    end = motion_duration(scene)
    times = np.linspace(0.0, end, 81)
    path = [desired(t) for t in times]  # raises DesiredPathError with robot and time
    lines.append(f"  desired path 0-{end:g} s (81 samples): reachable, not singular")
    limited = experiment.config.plant.limited  # the torques are clipped at the effort limits
    demands = check_joint_limits(scene, times, path, limited)  # raises LimitExceeded
    lines.extend(describe_demands(demands))
    lines.append(_collision_walk(scene, desired, times, path))
    lines.extend(_force_consistency(desired, times[::2]))
    return lines, path


def _collision_walk(scene: Scene, desired: DesiredSignals, times: np.ndarray, path: list) -> str:
    """Refuse a desired path whose bodies intersect at an instant of it (`check_path`).

    The instants are the path's, and more between them where the bodies move fast, so that no
    point moves more than `WALK_STEP` from one to the next (`walk_times`, by the desired joint
    speeds and the object's velocity); an arm with a prismatic joint is walked at the path's.
    Between the path's samples the joints follow its q and dq (`hermite`), the object its
    trajectory.
    """
    from ..collisions import WALK_STEP, SceneCollisions, check_path, joints_between, walk_instants

    collisions = SceneCollisions(scene)
    if not collisions.any():
        return "  collisions along the path: none to test (no <collision> in the URDFs)"
    instants = walk_instants(scene, collisions, times, path, lambda t: desired.object_motion(t).v)
    q_object = [desired.object_motion(float(t)).q.copy() for t in instants]
    q_robots = joints_between(times, path, instants)  # (no inverse kinematics between)
    given = any(r.posture is not None for r in scene.spec.robots)
    check_path(collisions, instants, q_robots, q_object, given)  # CollisionOnPath
    return (
        f"  collisions along the path ({len(instants)} instants, no point moving more than "
        f"{100 * WALK_STEP:g} cm between two): none between robots, the object (but at its "
        "grasps) and the floor"
    )


CLOSED = 1e-6  # [m or rad]: a grasp apart by more at the start does not close


def _closed_at_start(experiment: Experiment) -> list[str]:
    """Refuse a grasp that the start state leaves open on an axis the scene does not constrain.

    A planar scene closes its grasps on the plane's axes only; a tool offset, a grasp point out
    of the plane, or a weld turned out of it leaves the frames apart, and the run would end as
    "diverged" (the grasp open) at t = 0.
    """
    import pinocchio as pin

    from ..plant.constraints import grasp_residuals

    scene = experiment.scene
    data = scene.model.createData()
    pin.forwardKinematics(scene.model, data, *experiment.initial_state)
    pin.updateFramePlacements(scene.model, data)
    apart, _ = grasp_residuals(scene.model, data, scene.grasps)
    for grasp, gap in zip(scene.grasps, apart, strict=True):
        if gap > CLOSED:
            robot = scene.robots[grasp.robot_index].name
            raise SceneError(
                f"scene '{scene.spec.name}': the {grasp.type} grasp of robot '{robot}' does not "
                f"close at the start: its frames are {gap:.3g} m (or rad) apart on axes the "
                f"{scene.object.root_joint} object's grasps do not constrain; put the grasp "
                "point, the tool offset (tool_xyz, tool_rpy) and the weld's orientation in the "
                "plane the scene moves in"
            )
    return ["  grasps close at the start on every axis: ok"]


def passed_key(experiment: Experiment) -> str | None:
    """The cache key of `run`'s checks passed on `experiment` (None: an input not digestible).

    The content of what the checks read (`Experiment.content`: the spec, its files, the models,
    the desired signals' inputs, the start state, the laws) and of the collision meshes.
    """
    from .. import cache

    meshes = sorted({g.meshPath for g in experiment.scene.collision_model.geometryObjects})
    try:
        content = experiment.content()
    except cache.Uncacheable:
        return None
    return cache.digest("run checks passed", content, [(m, cache.file_digest(m)) for m in meshes])


def margin_report(experiment: Experiment, refuse: bool = False) -> list[str]:
    """The sampled loop's margin in words: a headline, then a line per robot.

    `refuse`: gains the loop cannot hold raise `UnstableGains` (`check_margin`).
    """
    from ..experiments.design import check_margin, experiment_margin

    if experiment.config.mode != "A" or len(experiment.laws()) != len(experiment.controllers):
        return ["sampled-loop margin: not analysed (Mode A and the paper's law only)"]
    margin = check_margin(experiment) if refuse else experiment_margin(experiment)
    verdict = "holds" if margin.stable else "does NOT hold (coop-pin check names a gain)"
    return [
        f"sampled-loop margin (the one-sample map every 0.2 s of the motion, T = "
        f"{1e3 * margin.control_period:g} ms) of {gains_origin(experiment)}: {verdict}",
        *margin.lines(),
    ]


def gains_origin(experiment: Experiment) -> str:
    """Where the gains come from: the scene's, or the default policy's held to the margin."""
    from ..experiments.design import designs_gains

    changed = ", ".join(f"{k} = {v:g}" for k, v in experiment.design.items())
    if changed:
        return f"the default gains, changed to hold at twice the control period ({changed})"
    if designs_gains(experiment.scene, experiment.config):
        return "the default gains (they hold at twice the control period unchanged)"
    return "the scene's gains (as given)"


def _force_consistency(desired: DesiredSignals, times: np.ndarray) -> list[str]:
    """How far the desired forces (and the paper's literal ones) are from moving the object."""
    from ..desired.motion import desired_signals
    from ..desired.signals import paper_force_axes

    internal = desired.internal_force
    used = max(desired.object_residual(t) for t in times)
    if used >= 1e-6:
        raise SceneError(
            f"scene '{desired.scene.spec.name}': the grasps cannot move the object along its "
            f"motion (the desired forces leave up to {used:.3g} N unbalanced); add robots or "
            "grasps, or use weld grasps, so that the grasp matrix spans the object's motion"
        )
    lines = [
        f"  desired forces (load share + {internal:g} N internal): object residual {used:.2g} N: "
        "consistent"
    ]
    if desired.scene.spec.motion.kind == "paper" and paper_force_axes(desired.scene):  # type: ignore[union-attr]
        literal = desired_signals(desired.scene, literal_forces=True)
        paper = max(literal.object_residual(t) for t in times)
        lines.append(
            f"  the paper's literal lambda_d1 = lambda_d2 = 40 [cos; sin]: residual {paper:.3g} "
            "N: INCONSISTENT in Mode A (usable in Mode B only)"
        )
    return lines
