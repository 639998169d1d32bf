"""Postures and motions aware of collisions and limits (issue #28 item 5).

The collision geometry is tested here independently of `coop_pin.collisions`: Pinocchio's
combined `GeometryModel` of the scene with its own pairs, and coal's distances.
"""

import math
import re
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from test_gain_design import robot_toml

from coop_pin.app.cli import main
from coop_pin.errors import CollisionOnPath, InitialStateError, PostureCollides
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.geometry import object_configuration, task_error
from coop_pin.postures import find_posture, find_postures, position_limits
from coop_pin.scene import build_scene, builtin_scene, load_scene_spec
from coop_pin.scene.toml import scene_toml

PI = math.pi
# the Kinova's hand turned sideways (its tool z across the hand, not along it): its forearm
# goes through the box in every posture that closes the grasp
SIDEWAYS = (-PI / 2, PI, 0.0)


def pair_scene(tmp_path: Path, left: str, right: str, distance: float, tool_rpy=None):
    """Two arms of tests/test_gain_design.py `distance` [m] either side of the box's centre,
    welded to its grasp frames (their tool rpy `tool_rpy` if given), with no motion."""
    text = "\n\n".join([
        f'name = "{left}_{right}_{distance}"',
        '[object]\nurdf = "box"\nroot_joint = "free"\nposition = [0.0, 0.0, 0.4]',
        robot_toml("left", left, -distance, tool_rpy),
        robot_toml("right", right, distance, tool_rpy),
        '[[grasps]]\nrobot = "left"\nobject_frame = "grasp_1"\ntype = "weld"',
        '[[grasps]]\nrobot = "right"\nobject_frame = "grasp_2"\ntype = "weld"',
    ])  # fmt: skip
    path = tmp_path / f"{left}_{right}_{distance}.toml"
    path.write_text(text)
    return build_scene(load_scene_spec(str(path)))


def _start(scene):
    """The held frames' targets and the object's configuration at its start pose."""
    q_object = object_configuration(scene, scene.spec.object.position, scene.spec.object.rpy)
    data = scene.object.model.createData()
    pin.framesForwardKinematics(scene.object.model, data, q_object)
    targets = [data.oMf[g.object_frame_id_in_object].copy() for g in scene.grasps]
    return targets, q_object


def independent_contacts(scene, q_robots, q_object):
    """Names of the intersecting pairs, by Pinocchio's combined geometry and coal's distances.

    Robots of two robots; a robot's link and the object unless the link is on the joint that
    carries its grasp frame; a robot's link not fixed to the world and the floor z = 0.
    """
    model, geometry = scene.model, scene.collision_model.copy()
    geometry.removeAllCollisionPairs()  # appendModel pairs every part with the next: ours only
    q = pin.neutral(model)
    for start, q_i in zip(scene.robot_q_index, q_robots, strict=True):
        q[start : start + len(q_i)] = q_i
    q[scene.object_q_index : scene.object_q_index + len(q_object)] = q_object
    objects = list(geometry.geometryObjects)
    owner = [o.name.split("/", 1)[0] for o in objects]
    grasp_joint = {
        scene.robots[g.robot_index].name: model.frames[g.robot_frame_id].parentJoint
        for g in scene.grasps
    }
    for a in range(len(objects)):
        for b in range(a + 1, len(objects)):
            if owner[a] == owner[b]:
                continue
            if "object" in (owner[a], owner[b]):
                robot_side = a if owner[b] == "object" else b
                if objects[robot_side].parentJoint == grasp_joint[owner[robot_side]]:
                    continue
            geometry.addCollisionPair(pin.CollisionPair(a, b))
    data, geometry_data = model.createData(), geometry.createData()
    pin.computeDistances(model, data, geometry, geometry_data, q)
    found = [
        (objects[p.first].name, objects[p.second].name)
        for p, result in zip(geometry.collisionPairs, geometry_data.distanceResults, strict=True)
        if result.min_distance <= 0
    ]
    floor = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    for k, o in enumerate(objects):
        if owner[k] != "object" and o.parentJoint > 0:
            placed = geometry_data.oMg[k]
            at = coal.Transform3s(placed.rotation, placed.translation)
            result = coal.DistanceResult()
            coal.distance(o.geometry, at, floor, coal.Transform3s(), coal.DistanceRequest(), result)
            if result.min_distance <= 0:
                found.append((o.name, "floor"))
    return found


def _inside_and_closed(scene, choices, targets):
    """Every posture strictly inside its joint limits, with its grasp closed."""
    for robot, grasp, choice, target in zip(
        scene.robots, scene.grasps, choices, targets, strict=True
    ):
        lower, upper, bounded = position_limits(robot)
        assert np.all((lower < choice.q) & (choice.q < upper) | ~bounded), robot.name
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, choice.q)
        error = task_error(data.oMf[robot.grasp_frame_id], target, grasp.task_axes)
        assert np.linalg.norm(error) < 1e-12


def test_the_first_solutions_collide_and_the_chosen_ones_do_not(tmp_path):
    """Two UR3s 0.35 m from the box: each arm's best-ranked posture puts the upper arms together."""
    scene = pair_scene(tmp_path, "ur3", "ur3", 0.35)
    targets, q_object = _start(scene)
    first = [
        find_posture(robot, grasp.task_axes, target)
        for robot, grasp, target in zip(scene.robots, scene.grasps, targets, strict=True)
    ]
    collided = independent_contacts(scene, [c.q for c in first], q_object)
    assert ("left/upper_arm_link_0", "right/upper_arm_link_0") in collided
    chosen = find_postures(scene, targets, q_object)
    assert any(np.linalg.norm(c.q - f.q) > 1e-3 for c, f in zip(chosen, first, strict=True))
    _inside_and_closed(scene, chosen, targets)
    assert independent_contacts(scene, [c.q for c in chosen], q_object) == []
    # the pair that collided, now apart by coal's own distance
    model, geometry = scene.model, scene.collision_model
    q = pin.neutral(model)
    for start, choice in zip(scene.robot_q_index, chosen, strict=True):
        q[start : start + 6] = choice.q
    q[scene.object_q_index :] = q_object
    data, geometry_data = model.createData(), geometry.createData()
    pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
    a, b = (geometry.getGeometryId(n) for n in collided[0])
    shapes = [geometry.geometryObjects[k].geometry for k in (a, b)]
    at = [
        coal.Transform3s(geometry_data.oMg[k].rotation, geometry_data.oMg[k].translation)
        for k in (a, b)
    ]
    result = coal.DistanceResult()
    coal.distance(shapes[0], at[0], shapes[1], at[1], coal.DistanceRequest(), result)
    assert result.min_distance > 0


PAIRS = [
    ("panda", "panda"),
    ("ur5", "ur5"),
    ("xarm7", "xarm7"),
    ("bravo7_no_ee", "bravo7_no_ee"),
    ("panda", "ur5"),
]


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize(("left", "right"), PAIRS, ids=[f"{a}-{b}" for a, b in PAIRS])
def test_pairs_at_several_distances_get_clear_postures_inside_their_limits_or_say_why(
    tmp_path, left, right
):
    outcomes = []
    for distance in (0.3, 0.45, 0.6):
        scene = pair_scene(tmp_path, left, right, distance)
        targets, q_object = _start(scene)
        try:
            chosen = find_postures(scene, targets, q_object)
        except InitialStateError as refusal:
            message = str(refusal)
            assert re.match(r"robot '(left|right)': ", message), message
            assert "inf" not in message and "nan" not in message, message
            if isinstance(refusal, PostureCollides):
                assert re.search(r"puts '[^']+' and '[^']+' into each other; move a base", message)
            outcomes.append(type(refusal).__name__)
            continue
        _inside_and_closed(scene, chosen, targets)
        assert independent_contacts(scene, [c.q for c in chosen], q_object) == [], distance
        again = find_postures(build_scene(scene.spec), targets, q_object)
        for c, d in zip(chosen, again, strict=True):
            np.testing.assert_array_equal(c.q, d.q)  # bit for bit
        outcomes.append("clear")
    assert "clear" in outcomes  # each pair has a distance that works


def test_a_given_posture_that_collides_is_replaced_when_a_search_runs(tmp_path):
    """The right UR3 given its best-ranked posture, which collides with the left one's."""
    scene = pair_scene(tmp_path, "ur3", "ur3", 0.35)
    targets, q_object = _start(scene)
    left, right = (
        find_posture(robot, grasp.task_axes, target)
        for robot, grasp, target in zip(scene.robots, scene.grasps, targets, strict=True)
    )
    assert independent_contacts(scene, [left.q, right.q], q_object)
    text = (tmp_path / "ur3_ur3_0.35.toml").read_text()
    text = text.replace('name = "right"', f'name = "right"\nposture = {right.q.tolist()}')
    path = tmp_path / "given.toml"
    path.write_text(text)
    given = build_scene(load_scene_spec(str(path)))
    chosen = find_postures(given, targets, q_object)
    np.testing.assert_array_equal(chosen[0].q, left.q)  # the left one's best, placed first
    assert chosen[1].seed != "given"
    assert re.fullmatch(
        r"its given posture collides \('right/\w+' and 'left/\w+'\)", chosen[1].note
    )
    assert independent_contacts(given, [c.q for c in chosen], q_object) == []


def _panda_pair_file(tmp_path, times: str, poses: str) -> str:
    text = scene_toml(builtin_scene("panda_pair"))
    text = re.sub(r"^times = .*$", f"times = {times}", text, flags=re.M)
    text = re.sub(r"^poses = .*$", f"poses = {poses}", text, flags=re.M)
    path = tmp_path / "panda_pair.toml"
    path.write_text(text)
    return str(path)


YAW = "[[0.0, 0.0, 0.4, 0.0, 0.0, 0.0], [0.0, 0.0, 0.4, 0.0, 0.0, 2.2]]"  # the arms cross
FAST = "[[0.0, 0.0, 0.4, 0.0, 0.0, 0.0], [0.0, 0.0, 0.4, 0.0, 0.0, 0.3]]"  # in 0.25 s


@pytest.mark.parametrize(
    ("times", "poses", "refusal"),
    [
        ("[0.0, 3.0]", YAW, r"puts 'left/panda_link\d_0' and 'right/panda_link\d_0' into each "
         r"other at t = (\d\.\d+) s; robots 'left' and 'right' pass through each other: move"),
        ("[0.0, 0.25]", FAST, r"robot 'left': joint 'left/panda_joint7' at t = (\d\.\d+) s needs "
         r"a speed of [\d.]+ on the desired path, beyond its velocity limit 2.61; slow the motion"),
    ],
    ids=["arms-cross", "too-fast"],
)  # fmt: skip
def test_check_and_run_refuse_a_motion_that_collides_or_is_too_fast(
    tmp_path, capsys, times, poses, refusal
):
    scene = _panda_pair_file(tmp_path, times, poses)
    assert main(["check", scene]) == 2
    checked = capsys.readouterr().err
    found = re.search(refusal, checked)
    assert found, checked
    out = tmp_path / "run"
    run = ["run", scene, "--duration", "0.05", "--no-plots", "--quiet", "--out", str(out)]
    assert main(run) == 2
    assert capsys.readouterr().err == checked
    assert not out.exists()


def test_the_collision_named_is_one_at_the_time_named(tmp_path):
    """The arms-crossing motion: at the time `check` names, the pair intersects; before, none."""
    from coop_pin.app.checks import refusals

    scene = build_scene(load_scene_spec(_panda_pair_file(tmp_path, "[0.0, 3.0]", YAW)))
    experiment = scene_experiment(scene, ExperimentConfig(duration=0.1))
    with pytest.raises(CollisionOnPath) as caught:
        refusals(experiment)
    error, desired = caught.value, experiment.desired.fresh()
    times = [*np.linspace(0.0, error.t, 60)[:-1], error.t]  # (in order: warm starts)
    for t in times:
        row = desired(float(t))
        contacts = independent_contacts(scene, [r.q for r in row], desired.object_motion(t).q)
        assert (contacts != []) == (t == error.t), t
    assert (error.first, error.second) in contacts


def test_velocity_limits_of_zero_or_absent_are_none(panda_pair):
    robot = panda_pair.robots[0]
    assert np.all(robot.velocity_limits == np.array(robot.model.velocityLimit))
    model = robot.model.copy()
    model.velocityLimit = np.zeros(robot.nq)
    from dataclasses import replace

    assert np.all(np.isinf(replace(robot, model=model).velocity_limits))


def test_found_postures_stay_inside_the_limits_by_a_margin():
    """The paper's robot 1 limited to [-1.8, 1.8] on joint 2, which its grasp needs at +-1.791:
    inside the range but within the 1 % the search keeps, so it is refused, naming the joint."""
    from dataclasses import replace

    from coop_pin.errors import PostureOutsideLimits

    paper = build_scene(builtin_scene("paper"))
    robot, axes = paper.robots[0], paper.grasps[0].task_axes
    model = robot.model.copy()
    model.lowerPositionLimit = np.array([-6.0, -1.8, -6.0])
    model.upperPositionLimit = np.array([6.0, 1.8, 6.0])
    targets, _ = _start(paper)
    with pytest.raises(
        PostureOutsideLimits,
        match=r"joint 'joint2' at -?1\.79\d \(limits \[-1.800, 1.800\], within the 1 %",
    ):
        find_posture(replace(robot, model=model), axes, targets[0])


def test_a_kinova_whose_every_posture_goes_through_the_box_is_refused_naming_the_pair(tmp_path):
    """The Kinova 0.35 m from the box, its tool turned sideways: each posture that closes its
    grasp passes its forearm through the box (its best-ranked one by the independent check)."""
    scene = pair_scene(tmp_path, "kinova", "kinova", 0.35, SIDEWAYS)
    targets, q_object = _start(scene)
    message = r"robot 'left': every posture that closes its grasp at t = 0 \(\d+ found\) "
    message += r"intersects the object: the best-ranked one puts '(left/j2s6s200_link_\d_0)' and "
    message += r"'object/box_0' into each other; move a base"
    with pytest.raises(PostureCollides, match=message) as caught:
        find_postures(scene, targets, q_object)
    link = re.search(message, str(caught.value)).group(1)
    best = [
        find_posture(robot, grasp.task_axes, target)
        for robot, grasp, target in zip(scene.robots, scene.grasps, targets, strict=True)
    ]
    assert (link, "object/box_0") in independent_contacts(scene, [c.q for c in best], q_object)


def test_the_walk_moves_no_point_of_a_body_more_than_its_step(panda_pair):
    """The collision walk's instants along the Panda pair's motion: between two, no corner of
    a collision object's box (robots' and the object's, placed by Pinocchio) moves more than
    WALK_STEP, by the speed levers' bound; so a collision deeper than twice it is at one. The
    joints the walk tests between the path's samples (cubic Hermite) are the exact ones."""
    from coop_pin.collisions import (
        WALK_STEP,
        SceneCollisions,
        joints_between,
        walk_instants,
        walk_times,
    )
    from coop_pin.desired.motion import motion_duration

    np.testing.assert_allclose(np.diff(walk_times(np.array([0.0, 1.0]), np.ones(2), 0.01)),
                               1 / 150)  # fmt: skip
    experiment = scene_experiment(panda_pair, ExperimentConfig(duration=0.1))
    desired = experiment.desired.fresh(believed=False)
    times = np.linspace(0.0, motion_duration(panda_pair), 81)
    path = [desired(float(t)) for t in times]
    collisions = SceneCollisions(panda_pair)
    instants = walk_instants(
        panda_pair, collisions, times, path, lambda t: desired.object_motion(t).v
    )
    assert len(instants) > 3 * len(times)
    walk = experiment.desired.fresh(believed=False)
    between = joints_between(times, path, instants)  # (the walk's), against the exact ones
    parts = [(r.model, r.collision_model) for r in panda_pair.robots]
    parts.append((panda_pair.object.model, panda_pair.object.collision_model))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    before = None
    for k, t in enumerate(instants):
        row = walk(float(t))
        for i in range(2):
            np.testing.assert_allclose(between[k][i], row[i].q, atol=1e-5)
        configurations = [s.q for s in row] + [walk.object_motion(float(t)).q]
        points = []
        for (model, geometry), q in zip(parts, configurations, strict=True):
            data, placed = model.createData(), geometry.createData()
            pin.updateGeometryPlacements(model, data, geometry, placed, q)
            for item, at in zip(geometry.geometryObjects, placed.oMg, strict=True):
                box = item.geometry.aabb_local
                half = (np.asarray(box.max_) - np.asarray(box.min_)) / 2
                middle = (np.asarray(box.max_) + np.asarray(box.min_)) / 2
                points += [at.act(middle + half * c) for c in corners]
        points = np.array(points)
        if before is not None:
            assert np.linalg.norm(points - before, axis=1).max() <= WALK_STEP, t
        before = points
