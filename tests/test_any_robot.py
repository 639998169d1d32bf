"""Any robot without hand work: postures found, tool frames and grasp points given in the scene."""

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import build_scene
from coop_pin.errors import GraspOutOfReach, PostureOutsideLimits, SceneError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.geometry import task_error
from coop_pin.metrics import object_errors
from coop_pin.postures import find_posture, position_limits
from coop_pin.resources import urdf_dir
from coop_pin.scene import GraspSpec, builtin_scene, load_scene_toml

SCENES = Path(__file__).parent.parent / "examples" / "scenes"
PAIRS = ["panda_pair_found", "ur5_pair", "xarm7_pair", "panda_ur5"]


@pytest.fixture(scope="module")
def xarm_scene():
    return build_scene(load_scene_toml(SCENES / "xarm7_pair.toml"))


def _grasp_target(scene, i):
    desired = scene_experiment(scene, ExperimentConfig(duration=0.01)).desired
    return desired.grasp_path(0.0)[i][0]


def test_found_posture_closes_the_grasp_inside_the_limits_away_from_singularities(xarm_scene):
    robot, axes = xarm_scene.robots[0], xarm_scene.grasps[0].task_axes
    target = _grasp_target(xarm_scene, 0)
    choice = find_posture(robot, axes, target)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, choice.q)
    assert np.linalg.norm(task_error(data.oMf[robot.grasp_frame_id], target, axes)) < 1e-12
    lower, upper, bounded = position_limits(robot)
    assert np.all((choice.q >= lower) & (choice.q <= upper) | ~bounded)
    # the URDF's zero posture is singular for the xArm: the search does not stay there
    pin.computeJointJacobians(robot.model, data, np.zeros(robot.nq))
    J0 = pin.getFrameJacobian(robot.model, data, robot.grasp_frame_id, pin.LOCAL_WORLD_ALIGNED)
    assert np.linalg.svd(J0, compute_uv=False)[-1] < 1e-9
    assert choice.smallest_singular_value > 1e-2
    again = find_posture(robot, axes, target)
    np.testing.assert_array_equal(again.q, choice.q)  # fixed seeds: the same posture every time


def test_a_given_posture_that_works_is_kept(xarm_scene):
    robot, axes = xarm_scene.robots[0], xarm_scene.grasps[0].task_axes
    target = _grasp_target(xarm_scene, 0)
    found = find_posture(robot, axes, target)
    kept = find_posture(robot, axes, target, given=found.q)
    assert kept.seed == "given"
    np.testing.assert_allclose(kept.q, found.q, atol=1e-12)


def test_a_grasp_beyond_the_links_is_out_of_reach(xarm_scene):
    robot, axes = xarm_scene.robots[0], xarm_scene.grasps[0].task_axes
    far = pin.SE3(np.eye(3), np.array([3.0, 0.0, 0.4]))
    with pytest.raises(GraspOutOfReach, match=r"robot 'left': .* out of reach: .* reach only"):
        find_posture(robot, axes, far)


def test_a_grasp_that_needs_a_joint_past_its_limit_says_which(paper):
    """The paper's robot 1 with joint 2 limited to [-0.5, 0.5]: its grasp needs -1.79 there."""
    robot, axes = paper.robots[0], paper.grasps[0].task_axes
    model = robot.model.copy()
    model.lowerPositionLimit = np.array([-6.0, -0.5, -6.0])
    model.upperPositionLimit = np.array([6.0, 0.5, 6.0])
    limited = replace(robot, model=model)
    target = _grasp_target(paper, 0)
    message = r"joint 'joint2' at .* \(limits \[-0.500, 0.500"
    with pytest.raises(PostureOutsideLimits, match=message):
        find_posture(limited, axes, target)


def test_the_paper_postures_are_the_given_ones(paper):
    """Section V's scene gives its postures: they close the grasps and are kept unchanged."""
    desired = scene_experiment(paper, ExperimentConfig(duration=0.01)).desired
    for choice, spec in zip(desired.start_postures(), paper.spec.robots, strict=True):
        assert choice.seed == "given"
        np.testing.assert_allclose(choice.q, spec.posture, atol=2e-3)


def _written_box(tmp_path):
    """The shipped box without its grasp links (the scene gives the grasp points instead)."""
    text = (urdf_dir() / "box.urdf").read_text()
    plain = re.sub(r'<joint name="grasp_.*?</link>', "", text, flags=re.S)
    assert 'name="grasp_1"' not in plain
    path = tmp_path / "plain_box.urdf"
    path.write_text(plain)
    return path


def test_tool_frames_and_grasp_points_equal_the_frames_written_in_the_urdfs(tmp_path):
    """Pandas holding panda_hand + (0, 0, 0.1034) (its URDF's panda_hand_tcp) and the box at
    the points of its URDF's grasp links: the same run, to 1e-9."""
    spec = builtin_scene("panda_pair")
    tool = {"grasp_frame": "panda_hand", "tool_xyz": (0.0, 0.0, 0.1034)}
    given = replace(
        spec,
        robots=tuple(replace(r, **tool) for r in spec.robots),
        object=replace(spec.object, source=str(_written_box(tmp_path))),
        grasps=(
            GraspSpec("left", type="weld", object_point=(-0.12, 0, 0.1), object_rpy=(np.pi, 0, 0)),
            GraspSpec(
                "right", type="weld", object_point=(0.12, 0, 0.1), object_rpy=(np.pi, 0, np.pi)
            ),
        ),
    )
    config = ExperimentConfig(duration=0.3)
    written = scene_experiment(build_scene(spec), config).run().arrays
    offsets = scene_experiment(build_scene(given), config).run().arrays
    for key in ("object.pose", "left.q", "right.q", "left.tau", "left.wrench", "right.wrench"):
        np.testing.assert_allclose(offsets[key], written[key], atol=1e-9, rtol=0, err_msg=key)


def test_two_robots_on_one_object_point_are_refused():
    spec = builtin_scene("panda_pair")
    same = replace(spec, grasps=(spec.grasps[0], replace(spec.grasps[1], object_frame="grasp_1")))
    with pytest.raises(SceneError, match="'left' and 'right' hold the object at the same point"):
        build_scene(same)


@pytest.mark.parametrize("name", PAIRS)
def test_arm_pairs_without_postures_carry_the_box(name):
    """example-robot-data pairs from scene files with no posture converge (2 mm, last second)."""
    spec = load_scene_toml(SCENES / f"{name}.toml")
    assert all(r.posture is None for r in spec.robots)
    result = scene_experiment(build_scene(spec), ExperimentConfig(duration=4.0)).run()
    assert result.status == "completed"
    position, orientation = object_errors(result.arrays)
    last_second = result.arrays["t"] >= 3.0
    assert position[last_second].max() < 2e-3
    assert orientation[last_second].max() < 5e-3


def _paper_file(tmp_path, **replacements):
    """The paper scene as a file (`scene_toml`), with lines replaced; its path."""
    from coop_pin.scene.toml import scene_toml

    text = scene_toml(builtin_scene("paper"))
    for old, new in replacements.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return str(path)


def _bar_at(tmp_path, position):
    """The paper's robots around the bar at rest at `position` (no motion)."""
    from coop_pin.scene.toml import scene_toml

    spec = replace(builtin_scene("paper"), motion=None)
    spec = replace(spec, object=replace(spec.object, position=position))
    spec = replace(spec, robots=tuple(replace(r, posture=None) for r in spec.robots))
    path = tmp_path / "bar.toml"
    path.write_text(scene_toml(spec))
    return str(path)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda tmp: _bar_at(tmp, (2.5, 0.0, 0.0)),  # grasp_1 at (2, 0): the arm straight
            "robot 'robot1': every posture that closes its grasp at the object's pose is singular",
        ),
        (
            lambda tmp: _bar_at(tmp, (3.0, 2.0, 0.0)),
            "robot 'robot1': its grasp at the object's pose is out of reach: 3.202 m from its "
            "first joint, which its links reach only to 2.000 m",
        ),
        (
            lambda tmp: _paper_file(
                tmp,
                **{
                    'kind = "paper"': 'kind = "waypoints"\ntimes = [0.0, '
                    "nan]\nposes = [[1.25, 1.0, 0.0], [1.3, 1.0, 0.0]]"
                },
            ),
            "key 'motion.times': must be a list of finite numbers [s], got (0.0, nan)",
        ),
        (
            lambda tmp: _paper_file(
                tmp, **{'object_frame = "grasp_2"': 'object_frame = "grasp_1"'}
            ),
            "robots 'robot1' and 'robot2' hold the object at the same point",
        ),
    ],
    ids=["singular start", "out of reach", "NaN time", "one point twice"],
)
def test_check_refusals_exit_2_with_one_line(tmp_path, capsys, make, message):
    from coop_pin.app.cli import main

    path = make(tmp_path)
    assert main(["check", path]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and err.startswith("coop-pin: error: ")


def test_check_prints_the_found_posture_to_freeze(capsys):
    from coop_pin.app.cli import main

    assert main(["check", str(SCENES / "xarm7_pair.toml")]) == 0
    out = capsys.readouterr().out
    assert "left: start posture found from the" in out
    frozen = [line.strip() for line in out.splitlines() if line.strip().startswith("posture = [")]
    assert len(frozen) == 2


def test_an_object_position_beside_a_motion_must_be_its_first_pose(tmp_path):
    from coop_pin.errors import SceneFileError

    text = (SCENES / "xarm7_pair.toml").read_text()
    path = tmp_path / "moved.toml"
    path.write_text(text.replace("position = [0.0, 0.0, 0.4]", "position = [0.0, 0.0, 0.5]"))
    line = path.read_text().splitlines().index("position = [0.0, 0.0, 0.5]") + 1
    with pytest.raises(SceneFileError, match=rf"moved.toml:{line}: key 'object.position': .*first"):
        load_scene_toml(path)
    assert load_scene_toml(SCENES / "xarm7_pair.toml").object.position == (0.0, 0.0, 0.4)
