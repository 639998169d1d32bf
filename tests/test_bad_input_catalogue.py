"""Every bad input answered: one case per mistake, each with its typed error or its one line.

Library cases assert the error class and its message; command-line cases run `main([...])` in
this process and assert exit code 2 and exactly one line on stderr, `coop-pin: error: ...`.
Files are small synthetic URDF and TOML documents written into tmp_path.
"""

import math
import socket
import time
from dataclasses import replace
from pathlib import Path

import pytest

from coop_pin import load_robot
from coop_pin.app.cli import main
from coop_pin.app.sweep import run_sweep
from coop_pin.app.viewer.server import start_server
from coop_pin.control.gains import GainError, Gains
from coop_pin.desired.motion import NAMED_TRAJECTORIES
from coop_pin.errors import (
    CoopPinError,
    GraspFrameError,
    NonPhysicalInertia,
    ObjectNotRigid,
    RobotLoadError,
    SceneError,
    SceneFileError,
    SchedulerUnreachable,
    SweepError,
    UrdfParseError,
    ViewerError,
)
from coop_pin.experiments import ExperimentConfig
from coop_pin.plant.sensors import SensorConfig
from coop_pin.resources import shipped_urdf
from coop_pin.scene import build_scene, load_scene_toml, paper_scene, parse_scene_toml
from coop_pin.scene.spec import MAX_DURATION, MOTION_KINDS, MotionSpec
from coop_pin.scene.toml import scene_toml

PLANAR_3R = shipped_urdf("planar_3r").read_text()
BAR = shipped_urdf("bar").read_text()

SCENE = """\
name = "catalogue"
gravity = [0.0, -9.81, 0.0]

[object]
urdf = "OBJECT"
root_joint = "planar"
position = [1.25, 1.0, 0.0]

[[robots]]
name = "robot1"
urdf = "ROBOT"
grasp_frame = "tool"
posture = [1.823, -1.791, -0.032]

[[robots]]
name = "robot2"
urdf = "planar_3r"
grasp_frame = "tool"
base_position = [2.0, 0.0, 0.0]
posture = [0.786, 2.059, 0.296]

[[grasps]]
robot = "robot1"
object_frame = "grasp_1"

[[grasps]]
robot = "robot2"
object_frame = "grasp_2"

[motion]
times = [0.0, 1.0]
poses = [[1.25, 1.0, 0.0], [1.2, 1.05, 0.1]]
"""


def scene_file(tmp_path: Path, robot: str = "planar_3r", obj: str = "bar", **edits) -> Path:
    """A scene TOML in tmp_path: the catalogue scene with its robot, object and text edits."""
    text = SCENE.replace("ROBOT", robot).replace("OBJECT", obj)
    for old, new in edits.values():
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def without_link3_inertial(tmp_path: Path) -> Path:
    """The planar 3R robot with link 3's <inertial> removed: joint 3 moves nothing."""
    start = PLANAR_3R.index("<inertial>", PLANAR_3R.index('<link name="link3">'))
    end = PLANAR_3R.index("</inertial>", start) + len("</inertial>")
    path = tmp_path / "no_inertial.urdf"
    path.write_text(PLANAR_3R[:start] + PLANAR_3R[end:])
    return path


def hinged_bar(tmp_path: Path, joint_type: str = "revolute") -> Path:
    """The bar with its first grasp link on a moving joint: not one rigid body."""
    text = BAR.replace(
        'name="grasp_1_joint" type="fixed"', f'name="grasp_1_joint" type="{joint_type}"'
    )
    text = text.replace(
        '<origin xyz="-0.5 0 0" rpy="0 0 0"/>\n  </joint>',
        '<origin xyz="-0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/>\n  </joint>',
        1,
    )
    path = tmp_path / "hinged_bar.urdf"
    path.write_text(text)
    return path


def one_line_error(capsys, args: list[str]) -> str:
    """Run the command line in-process; assert exit 2 and one stderr line; return that line."""
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert code == 2, (code, captured.err)
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("coop-pin: error: "), lines[0]
    assert "Traceback" not in captured.err + captured.out
    return lines[0]


def with_robot(index: int = 0, **changes):
    spec = paper_scene()
    robots = list(spec.robots)
    robots[index] = replace(robots[index], **changes)
    return replace(spec, robots=tuple(robots))


def with_object(**changes):
    spec = paper_scene()
    return replace(spec, object=replace(spec.object, **changes))


def with_motion(**changes):
    spec = paper_scene()
    waypoints = MotionSpec(times=(0.0, 1.0), poses=((1.25, 1.0, 0.0), (1.2, 1.05, 0.1)))
    return replace(spec, motion=replace(waypoints, **changes))


# --- scene numbers, sizes and names (the library: build_scene raises SceneError)

SPEC_CASES = [
    (
        "base_position NaN",
        with_robot(base_position=(math.nan, 0.0, 0.0)),
        "robot 'robot1': base_position: must be a list of 3 finite numbers [m], "
        "got (nan, 0.0, 0.0)",
    ),
    (
        "base_position inf",
        with_robot(1, base_position=(2.0, math.inf, 0.0)),
        "robot 'robot2': base_position: must be a list of 3 finite numbers [m]",
    ),
    (
        "base_position of 2",
        with_robot(base_position=(0.0, 0.0)),
        "robot 'robot1': base_position: must be a list of 3 finite numbers [m], got 2: (0.0, 0.0)",
    ),
    (
        "base_position text",
        with_robot(base_position="origin"),
        "robot 'robot1': base_position: must be a list of 3 finite numbers [m], got 'origin'",
    ),
    (
        "base_rpy NaN",
        with_robot(base_rpy=(0.0, 0.0, math.nan)),
        "robot 'robot1': base_rpy: must be a list of 3 finite numbers [rad]",
    ),
    (
        "base_rpy in degrees",
        with_robot(base_rpy=(0.0, 0.0, 180.0)),
        "robot 'robot1': base_rpy: must be >= -6.28319 and <= 6.28319 [rad], got 180.0",
    ),
    (
        "object rpy in degrees",
        with_object(rpy=(90.0, 0.0, 0.0)),
        "object: rpy: must be >= -6.28319 and <= 6.28319 [rad], got 90.0",
    ),
    (
        "object position NaN",
        with_object(position=(math.nan, 1.0, 0.0)),
        "object: position: must be a list of 3 finite numbers [m]",
    ),
    (
        "object rpy -inf",
        with_object(rpy=(0.0, -math.inf, 0.0)),
        "object: rpy: must be a list of 3 finite numbers [rad]",
    ),
    ("object name with /", with_object(name="a/b"), "object: name: must contain no '/'"),
    (
        "gravity NaN",
        replace(paper_scene(), gravity=(0.0, math.nan, 0.0)),
        "scene 'paper': gravity: must be a list of 3 finite numbers [m/s^2]",
    ),
    (
        "posture NaN",
        with_robot(posture=(1.8, math.nan, 0.0)),
        "robot 'robot1': posture: must be a list of finite numbers [rad or m]",
    ),
    (
        "friction NaN",
        with_robot(friction=math.nan),
        "robot 'robot1': friction: must be a finite number >= 0 and <= 1e+06 [N m s/rad], got nan",
    ),
    (
        "friction negative",
        with_robot(friction=-0.1),
        "robot 'robot1': friction: must be >= 0 and <= 1e+06 [N m s/rad], got -0.1 (one value, or "
        "one per joint)",
    ),
    (
        "friction per joint inf",
        with_robot(friction=(0.1, math.inf, 0.1)),
        "robot 'robot1': friction: must be a list of finite numbers [N m s/rad]",
    ),
    (
        "locked joint twice",
        with_robot(locked_joints=("joint1", "joint1")),
        "robot 'robot1': locked_joints: lists 'joint1' twice; list each once",
    ),
    (
        "empty grasp frame",
        with_robot(grasp_frame=""),
        "robot 'robot1': grasp_frame: must be a non-empty string, got ''",
    ),
    (
        "times decreasing",
        with_motion(times=(0.0, 2.0, 1.0), poses=((1.25, 1.0, 0.0),) * 3),
        "motion: times: must be strictly increasing and >= 0 [s], got (0.0, 2.0, 1.0)",
    ),
    (
        "times negative",
        with_motion(times=(-1.0, 1.0)),
        "motion: times: must be strictly increasing and >= 0 [s]",
    ),
    (
        "times NaN",
        with_motion(times=(0.0, math.nan)),
        "motion: times: must be a list of finite numbers [s], got (0.0, nan)",
    ),
    (
        "pose NaN",
        with_motion(poses=((1.25, 1.0, 0.0), (1.2, math.nan, 0.1))),
        "motion: poses: pose 1 of a planar object must be 3 finite numbers (x, y, theta)",
    ),
    (
        "pose of 6 on a planar object",
        with_motion(poses=((1.25, 1.0, 0.0), (1.2, 1.05, 0.0, 0.0, 0.0, 0.1))),
        "motion: poses: pose 1 of a planar object must be 3 finite numbers",
    ),
    (
        "poses fewer than times",
        with_motion(times=(0.0, 1.0, 2.0)),
        "motion: poses: must be one pose per time (3 times, at least 2), got 2",
    ),
    (
        "one waypoint",
        with_motion(times=(0.0,), poses=((1.25, 1.0, 0.0),)),
        "motion: poses: must be one pose per time (1 times, at least 2), got 1",
    ),
    (
        "internal force inf",
        with_motion(internal_force=math.inf),
        "motion: internal_force: must be a finite number [N], got inf",
    ),
    (
        "align offsets NaN",
        with_motion(redundancy="align", align_offsets=(0.0, math.nan)),
        "motion: align_offsets: must be a list of finite numbers [rad]",
    ),
    (
        "align offsets count",
        with_motion(redundancy="align", align_offsets=(0.0,)),
        "motion: align_offsets: redundancy 'align' needs one offset per robot (2) [rad], got 1",
    ),
    (
        "unknown motion kind",
        with_motion(kind="circle"),
        "motion: kind: must be one of waypoints, spline, file, paper; got 'circle'",
    ),
    (
        "spline velocities fewer than poses",
        with_motion(kind="spline", velocities=((0.0, 0.0, 0.0),)),
        "motion: velocities: must be one per pose (2), got 1; or none",
    ),
    (
        "spline velocity NaN",
        with_motion(kind="spline", velocities=((0.0, 0.0, 0.0), (0.0, math.nan, 0.0))),
        "motion: velocities: velocity 1 of a planar object must be 3 finite numbers (xdot, "
        "ydot, thetadot) [m/s, rad/s], got (0.0, nan, 0.0)",
    ),
    (
        "velocities on minimum-jerk waypoints",
        with_motion(velocities=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))),
        "motion: velocities: are for kind 'spline' (kind 'waypoints' stops at each pose)",
    ),
    (
        "file beside waypoints",
        with_motion(file="poses.csv"),
        "motion: file: is for kind 'file', not 'waypoints'; remove it",
    ),
    (
        "kind file without a file",
        with_motion(kind="file", times=(), poses=()),
        "motion: file: must be a non-empty string, got ''",
    ),
    (
        "kind file with times",
        with_motion(kind="file", file="poses.csv"),
        "motion: times: must be left out with kind 'file' (the file holds the poses)",
    ),
    (
        "unknown redundancy",
        with_motion(redundancy="free"),
        "motion: redundancy: must be one of hold, align; got 'free'",
    ),
    (
        "posture too short",
        with_robot(posture=(1.8, -1.8)),
        "robot 'robot1': posture has 2 values but the robot has 3 joints (joint1, joint2, joint3); "
        "give one value per joint [rad or m], in that order",
    ),
    (
        "posture too long",
        with_robot(1, posture=(0.8, 2.0, 0.3, 0.0)),
        "robot 'robot2': posture has 4 values but the robot has 3 joints (joint1, joint2, joint3)",
    ),
    (
        "friction per joint of 2",
        with_robot(friction=(0.1, 0.2)),
        "robot 'robot1': friction has 2 values but the robot has 3 joints",
    ),
]


@pytest.mark.parametrize(
    ("spec", "message"), [c[1:] for c in SPEC_CASES], ids=[c[0] for c in SPEC_CASES]
)
def test_a_bad_spec_value_is_a_scene_error_naming_its_owner_and_field(spec, message):
    with pytest.raises(SceneError) as e:
        build_scene(spec)
    assert str(e.value).startswith(message), str(e.value)


def test_the_motion_kinds_are_the_pose_kinds_and_the_named_trajectories():
    assert set(MOTION_KINDS) == {"waypoints", "spline", "file", *NAMED_TRAJECTORIES}


# --- frames, locked joints, the object's joints, inertials, unreadable files

FRAME_CASES = [
    ("universe", "is the world frame, not a frame of the robot"),
    ("joint3", "is a joint's frame (type JOINT), not a link's"),
    ("tool_joint", "is a joint's frame (type FIXED_JOINT), not a link's"),
    ("base_link", "is fixed to the robot's base: no joint moves it"),
]


@pytest.mark.parametrize(("frame", "problem"), FRAME_CASES, ids=[c[0] for c in FRAME_CASES])
def test_a_grasp_frame_that_cannot_hold_is_refused_with_the_frames_that_can(frame, problem):
    with pytest.raises(GraspFrameError) as e:
        build_scene(with_robot(grasp_frame=frame))
    assert str(e.value) == (
        f"grasp_frame '{frame}' of {shipped_urdf('planar_3r')} {problem}; use a link or an "
        "operational frame that a joint moves: link1, link2, link3, tool"
    )


def test_a_grasp_frame_universe_in_a_file_is_one_line(tmp_path, capsys):
    path = scene_file(tmp_path, frame=('grasp_frame = "tool"', 'grasp_frame = "universe"'))
    line = one_line_error(capsys, ["check", path])
    assert "grasp_frame 'universe' of " in line and "is the world frame" in line


def test_a_joint_locked_twice_by_the_library_is_refused():
    with pytest.raises(RobotLoadError, match="joint 'joint1' is listed twice in locked_joints"):
        load_robot(
            shipped_urdf("planar_3r"), name="r", grasp_frame="tool",
            locked_joints=["joint1", "joint1"],
        )  # fmt: skip


@pytest.mark.parametrize("joint_type", ["revolute", "prismatic"])
def test_an_object_with_a_moving_joint_is_refused_naming_the_joint(tmp_path, joint_type):
    path = hinged_bar(tmp_path, joint_type)
    with pytest.raises(ObjectNotRigid) as e:
        build_scene(with_object(source=str(path)))
    assert str(e.value) == (
        f"joint 'grasp_1_joint' of the object {path} has type '{joint_type}': the held object "
        "must be one rigid body; make the joint 'fixed' (or merge its links)"
    )


def test_an_object_with_a_moving_joint_in_a_file_is_one_line(tmp_path, capsys):
    hinged_bar(tmp_path)
    line = one_line_error(capsys, ["describe", scene_file(tmp_path, obj="hinged_bar.urdf")])
    assert "joint 'grasp_1_joint' of the object" in line and "one rigid body" in line


def test_a_link_without_inertial_that_makes_m_singular_is_refused_at_load(tmp_path):
    path = without_link3_inertial(tmp_path)
    with pytest.raises(NonPhysicalInertia) as e:
        load_robot(path, name="r", grasp_frame="tool")
    assert str(e.value).startswith(
        f"link 'link3' of {path}: joint 'joint3' moves no mass or inertia (the mass matrix is "
        "singular at the reference posture"
    )
    assert "give link 'link3' or a link after it an <inertial>" in str(e.value)


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_singular_mass_matrix_is_one_line_not_a_linalg_error(tmp_path, capsys, command):
    without_link3_inertial(tmp_path)
    path = scene_file(tmp_path, robot="no_inertial.urdf")
    args = [command, path] + (
        ["--duration", "0.05", "--out", tmp_path / "r"] if command == "run" else []
    )
    line = one_line_error(capsys, args + (["--quiet", "--no-plots"] if command == "run" else []))
    assert "joint 'joint3' moves no mass or inertia" in line


LINK3_INERTIAL = (
    '<origin xyz="0 0 0" rpy="0 0 0"/>\n      <mass value="0"/>\n'
    '      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.035"/>'
)
ZEROED = "Pinocchio would load the link with zero inertia"
INERTIAL_CASES = [
    (
        ('<mass value="0"/>', '<mass value="abc"/>'),
        f"<mass> has a malformed ('abc') value; write it as a finite decimal number such as 0.5 "
        f"or 2e-3 [kg] ({ZEROED})",
    ),
    (('<mass value="0"/>', '<mass value="1kg"/>'), "<mass> has a malformed ('1kg') value"),
    (('<mass value="0"/>', '<mass value="nan"/>'), "<mass> has a malformed ('nan') value"),
    (('<mass value="0"/>', '<mass value="1e400"/>'), "<mass> has a malformed ('1e400') value"),
    (('<mass value="0"/>', '<mass value="0 "/>'), "<mass> has a malformed ('0 ') value"),
    (('<mass value="0"/>', "<mass/>"), "<mass> has no value; write it as a finite decimal"),
    (
        ('izz="0.035"', 'izz="0,035"'),
        f"<inertia> has a malformed ('0,035') izz; write it as a finite decimal number such as "
        f"0.5 or 2e-3 [kg m^2] ({ZEROED})",
    ),
    (('ixx="0" ', ""), "<inertia> has no ixx; write it as a finite decimal number"),
    (
        ('<mass value="0"/>', ""),
        f'its <inertial> has no <mass>; add <mass value="..."/> [kg], or remove the <inertial> '
        f"({ZEROED})",
    ),
    (
        ('<origin xyz="0 0 0" rpy="0 0 0"/>', '<origin xyz="0 0" rpy="0 0 0"/>'),
        f"<origin xyz='0 0'> must be three finite decimal numbers separated by spaces, such as "
        f'"0 0.1 0" [m] ({ZEROED})',
    ),
]


@pytest.mark.parametrize(("edit", "problem"), INERTIAL_CASES, ids=[c[0][1] for c in INERTIAL_CASES])
def test_an_inertial_urdfdom_would_zero_is_refused_naming_link_and_attribute(
    tmp_path, edit, problem
):
    """urdfdom logs these and loads link3 with zero inertia: a model unlike the file."""
    assert PLANAR_3R.count(LINK3_INERTIAL) == 1 and edit[0] in LINK3_INERTIAL
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R.replace(LINK3_INERTIAL, LINK3_INERTIAL.replace(*edit)))
    with pytest.raises(UrdfParseError) as e:
        load_robot(path, name="r", grasp_frame="tool")
    assert str(e.value).startswith(f"URDF file {path} does not parse: link 'link3': {problem}")


def test_an_inertial_urdfdom_would_zero_is_refused_for_the_object_too(tmp_path, capsys):
    (tmp_path / "bar.urdf").write_text(BAR.replace('<mass value="', '<mass value="x', 1))
    line = one_line_error(capsys, ["describe", scene_file(tmp_path, obj="bar.urdf")])
    assert "bar.urdf does not parse: link '" in line and "<mass> has a malformed ('x" in line


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (('<link name="link3">', "<link>"), 'a <link> has no name; give it name="..."'),
        (
            ('<joint name="joint3" type="revolute">', '<joint name="joint3">'),
            "joint 'joint3' has no type",
        ),
        (('<child link="link3"/>', ""), "joint 'joint3' has no <child link=\"...\"/>"),
        (('<robot name="planar_3r">', "<robt>"), "its root element is <robt>"),
    ],
    ids=["link-name", "joint-type", "joint-child", "root"],
)
def test_a_urdf_element_without_what_it_needs_is_named(tmp_path, edit, problem):
    assert PLANAR_3R.count(edit[0]) == 1
    text = PLANAR_3R.replace(*edit)
    path = tmp_path / "arm.urdf"
    path.write_text(text.replace("</robot>", "</robt>") if edit[1] == "<robt>" else text)
    with pytest.raises(UrdfParseError) as e:
        load_robot(path, name="r", grasp_frame="tool")
    assert str(e.value).startswith(f"URDF file {path} does not parse: {problem}")


URDF_MAGNITUDE_CASES = [
    (
        ('<mass value="0"/>', '<mass value="1e308"/>'),
        "link 'link3': <mass value=...> holds 1e+308, beyond 1e+06 [kg] in size; write it in kg",
    ),
    (
        ('izz="0.035"', 'izz="-2e7"'),
        "link 'link3': <inertia izz=...> holds -2e+07, beyond 1e+06 [kg m^2] in size",
    ),
    (
        ('<origin xyz="0 0 0" rpy="0 0 0"/>', '<origin xyz="1e308 0 0" rpy="0 0 0"/>'),
        "link 'link3': <origin xyz=...> holds 1e+308, beyond 1000 [m] in size; write it in m "
        "(a larger value is a typo)",
    ),
]


@pytest.mark.parametrize(
    ("edit", "problem"), URDF_MAGNITUDE_CASES, ids=[c[0][1] for c in URDF_MAGNITUDE_CASES]
)
def test_a_urdf_number_beyond_its_size_is_refused_naming_link_and_attribute(
    tmp_path, capsys, edit, problem
):
    """1e308 in an inertial's origin was a LinAlgError; a mass of 1e308 "moved no mass"."""
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R.replace(LINK3_INERTIAL, LINK3_INERTIAL.replace(*edit)))
    with pytest.raises(UrdfParseError) as e:
        load_robot(path, name="r", grasp_frame="tool")
    assert str(e.value).startswith(f"URDF file {path} does not parse: {problem}")
    line = one_line_error(capsys, ["check", scene_file(tmp_path, robot="arm.urdf")])
    assert f"URDF file {path} does not parse: {problem}" in line
    assert line.endswith("(a larger value is a typo)")


def test_a_joint_origin_beyond_a_kilometre_is_refused_naming_the_joint(tmp_path, capsys):
    """A joint at 1e308 m from its parent link: a LinAlgError in the posture search."""
    origin = '<joint name="joint2" type="revolute">\n    <parent link="link1"/>'
    assert PLANAR_3R.count(origin) == 1
    start = PLANAR_3R.index("<origin", PLANAR_3R.index(origin))
    end = PLANAR_3R.index("/>", start) + 2
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R[:start] + '<origin xyz="1e308 0 0" rpy="0 0 0"/>' + PLANAR_3R[end:])
    line = one_line_error(capsys, ["check", scene_file(tmp_path, robot="arm.urdf")])
    assert line.endswith(
        f"URDF file {path} does not parse: joint 'joint2': <origin xyz=...> holds 1e+308, beyond "
        "1000 [m] in size; write it in m (a larger value is a typo)"
    )


@pytest.mark.parametrize(("axis", "length"), [("0 0 1e308", "1e+308"), ("0 0 0", "0")])
def test_a_joint_axis_that_is_no_direction_is_refused_naming_the_joint(
    tmp_path, capsys, axis, length
):
    """An axis of 1e308 overflowed its normalization ("moves no mass"); one of length 0 has none."""
    joint = '<joint name="joint2" type="revolute">'
    start = PLANAR_3R.index("<axis", PLANAR_3R.index(joint))
    end = PLANAR_3R.index("/>", start) + 2
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R[:start] + f'<axis xyz="{axis}"/>' + PLANAR_3R[end:])
    line = one_line_error(capsys, ["check", scene_file(tmp_path, robot="arm.urdf")])
    assert line.endswith(
        f"URDF file {path} does not parse: joint 'joint2': <axis xyz='{axis}'> must be a direction "
        f'of length between 1e-9 and 1000, such as "0 0 1" (it is normalized), got length {length}'
    )


def test_a_link_with_two_parent_joints_is_refused_naming_both(tmp_path):
    """urdfdom keeps one of the two joints; Pinocchio then fails on link2 ("no body named")."""
    extra = (
        '<joint name="extra" type="fixed"><parent link="base_link"/><child link="link3"/></joint>'
    )
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R.replace("</robot>", f"{extra}\n</robot>"))
    with pytest.raises(UrdfParseError) as e:
        load_robot(path, name="r", grasp_frame="tool")
    assert str(e.value) == (
        f"URDF file {path} does not parse: link 'link3' is the child of joints 'joint3' and "
        "'extra'; a link hangs from one joint: remove one of them (Pinocchio would drop one "
        "without a word, or fail on another link)"
    )


def test_a_urdf_that_is_a_folder_is_named(tmp_path):
    folder = tmp_path / "arm.urdf"
    folder.mkdir()
    with pytest.raises(UrdfParseError) as e:
        load_robot(folder, name="r", grasp_frame="tool")
    assert str(e.value) == (
        f"URDF file {folder} is a folder, not a file: name the .urdf file inside it"
    )


def test_a_urdf_folder_in_a_scene_file_is_one_line(tmp_path, capsys):
    (tmp_path / "arm.urdf").mkdir()
    line = one_line_error(capsys, ["check", scene_file(tmp_path, robot="arm.urdf")])
    assert line.endswith("arm.urdf is a folder, not a file: name the .urdf file inside it")


def test_an_unreadable_urdf_is_named_with_the_fix(tmp_path, monkeypatch):
    """Permission denied (simulated: this suite may run as root, who reads every file)."""
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R)
    read = Path.read_bytes

    def denied(self):
        if self == path:
            raise PermissionError(13, "Permission denied", str(self))
        return read(self)

    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(UrdfParseError) as e:
        load_robot(path, name="r", grasp_frame="tool")
    assert str(e.value) == (
        f"URDF file {path} does not parse: it cannot be read (Permission denied); check its "
        "permissions"
    )


def test_a_scene_file_that_is_not_utf8_names_the_file_and_line(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(SceneFileError) as e:
        load_scene_toml(path)
    assert str(e.value) == (
        f"{path}:1: is not UTF-8 text (byte 0xe9 at column 12); save it as UTF-8, "
        "the encoding TOML files use"
    )
    assert one_line_error(capsys, ["describe", path]).endswith("the encoding TOML files use")


def test_a_scene_file_that_is_a_folder_is_one_line(tmp_path, capsys):
    folder = tmp_path / "scene.toml"
    folder.mkdir()
    line = one_line_error(capsys, ["check", folder])
    problem = "is a folder; give the path of a scene .toml file"
    assert line == f"coop-pin: error: {folder}: {problem}"


def test_a_scene_file_that_does_not_exist_is_one_line_that_says_so(tmp_path, capsys):
    missing = tmp_path / "nope.toml"
    line = one_line_error(capsys, ["run", missing, "--duration", "0.1", "--no-plots"])
    problem = "no such file (a relative path is from the current folder); check the path"
    assert line == f"coop-pin: error: {missing}: {problem}"


# --- sizes checked before the work: a URDF's, a scene's robots and joints


def chain_urdf(tmp_path: Path, links: int, joint: str = "revolute") -> Path:
    """A serial chain of `links` links after its base link, each on a joint of type `joint`."""
    inertial = (
        '<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" '
        'izz="0.01"/></inertial>'
    )
    parts = ['<robot name="chain">', '<link name="base_link"/>']
    for i in range(links):
        parent = "base_link" if i == 0 else f"l{i - 1}"
        parts.append(f'<link name="l{i}">{inertial}</link>')
        parts.append(
            f'<joint name="j{i}" type="{joint}"><parent link="{parent}"/><child link="l{i}"/>'
            '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>'
        )
    parts.append("</robot>")
    path = tmp_path / "chain.urdf"
    path.write_text("\n".join(parts))
    return path


FIXED_HINT = 'remove what the robot does not need (or make unused joints type="fixed")'


def test_a_urdf_of_more_moving_joints_than_coop_pin_reads_is_refused_before_parsing(
    tmp_path, capsys, monkeypatch
):
    """201 joints: Pinocchio's data alone would take 0.5 GB (it grows as nv^3), 1000 took 24 GB."""
    from coop_pin import urdf_checks
    from coop_pin.errors import UrdfTooLarge

    assert urdf_checks.MAX_DOF == 200
    path = chain_urdf(tmp_path, 201)
    parsed = []
    monkeypatch.setattr(urdf_checks, "read_description", lambda *a: parsed.append(a))
    with pytest.raises(UrdfTooLarge) as e:
        load_robot(path, name="r", grasp_frame="l200")
    assert str(e.value) == (
        f"URDF file {path} has 201 moving joints; coop-pin reads at most 200 (Pinocchio's memory "
        f"grows as the cube of their count; real arms have far fewer): {FIXED_HINT}, or give the "
        "URDF of one arm"
    )
    assert not parsed  # refused on the bytes, before the XML parser
    line = one_line_error(capsys, ["check", scene_file(tmp_path, robot="chain.urdf")])
    assert line.endswith(f"chain.urdf has 201 moving joints; coop-pin reads at most 200 "
                         f"(Pinocchio's memory grows as the cube of their count; real arms have "
                         f"far fewer): {FIXED_HINT}, or give the URDF of one arm")  # fmt: skip


def test_a_urdf_of_more_links_than_coop_pin_reads_is_refused_for_robot_and_object(tmp_path, capsys):
    from coop_pin.errors import UrdfTooLarge

    path = chain_urdf(tmp_path, 501, joint="fixed")
    with pytest.raises(UrdfTooLarge, match=r"has 502 links; coop-pin reads at most 500 \(real"):
        load_robot(path, name="r", grasp_frame="l500")
    line = one_line_error(capsys, ["describe", scene_file(tmp_path, obj="chain.urdf")])
    assert "chain.urdf has 502 links; coop-pin reads at most 500" in line and FIXED_HINT in line


def test_a_urdf_file_larger_than_coop_pin_reads_is_refused_by_its_size_unread(
    tmp_path, monkeypatch
):
    from coop_pin.errors import UrdfTooLarge

    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR_3R.replace("</robot>", "<!--" + "x" * 10_000_000 + "-->\n</robot>"))
    read = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda self: pytest.fail("read") if self == path
                        else read(self))  # fmt: skip
    with pytest.raises(UrdfTooLarge) as e:
        load_robot(path, name="r", grasp_frame="tool")
    size = path.stat().st_size
    assert str(e.value).startswith(
        f"URDF file {path} has {size} bytes; coop-pin reads at most 10000000 (real arms"
    )


def test_more_robots_than_a_scene_holds_are_refused_before_any_loads(tmp_path, capsys):
    """300 robots ended in Pinocchio's MemoryError; the most is MAX_ROBOTS (16)."""
    from coop_pin.scene.spec import MAX_ROBOTS

    assert MAX_ROBOTS == 16
    spec = paper_scene()
    robots = tuple(replace(spec.robots[i % 2], name=f"r{i}") for i in range(17))
    grasps = tuple(replace(spec.grasps[i % 2], robot=f"r{i}") for i in range(17))
    with pytest.raises(SceneError) as e:
        build_scene(replace(spec, robots=robots, grasps=grasps))
    assert str(e.value) == (
        "scene 'paper': robots: a scene holds at most 16 robots, got 17; remove robots (or run "
        "the arms in groups, each holding its own object)"
    )
    robot = SCENE[SCENE.index("[[robots]]") : SCENE.index("[[robots]]", SCENE.index("robot1"))]
    grasp = SCENE[SCENE.index("[[grasps]]") : SCENE.index("[[grasps]]", SCENE.index("grasp_1"))]
    text = SCENE[: SCENE.index("[[robots]]")].replace("ROBOT", "planar_3r").replace("OBJECT", "bar")
    text += "".join(robot.replace("robot1", f"r{i}") for i in range(300))
    text += "".join(grasp.replace("robot1", f"r{i}") for i in range(300))
    path = tmp_path / "crowd.toml"
    path.write_text(text)
    line = one_line_error(capsys, ["check", path])
    assert line == (
        f"coop-pin: error: {path}:9: key 'robots': a scene holds at most 16 robots, got 300; "
        "remove robots (or run the arms in groups, each holding its own object)"
    )


def test_a_scene_of_more_joints_than_coop_pin_builds_is_refused_before_combining(monkeypatch):
    """The paper's scene has 3 + 3 joints and the planar object's 3: refused under a limit of 8."""
    from coop_pin import urdf_checks
    from coop_pin.scene import build

    combined = []
    monkeypatch.setattr(urdf_checks, "MAX_DOF", 8)
    monkeypatch.setattr(build, "_combine", lambda *a: combined.append(a))
    with pytest.raises(SceneError) as e:
        build_scene(paper_scene())
    assert str(e.value) == (
        "scene 'paper' has 9 degrees of freedom (its robots' joints and the object's 3); coop-pin "
        "builds at most 8 (Pinocchio's memory grows as the cube of their count): remove robots, "
        "or lock joints the motion does not need (locked_joints)"
    )
    assert not combined


def test_a_run_whose_log_would_not_fit_in_memory_is_refused_before_its_plan(
    tmp_path, capsys, monkeypatch
):
    """A 3600 s run peaked at 9.6 GB with no warning; here the memory available is 10 MB."""
    from coop_pin import experiment
    from coop_pin.app.run import run_experiment
    from coop_pin.errors import LogTooLarge
    from coop_pin.experiments import built
    from coop_pin.log import memory

    monkeypatch.setattr(memory, "available_memory", lambda: 10_000_000)
    planned = []
    monkeypatch.setattr(built, "kept_knot_plan", lambda *a: planned.append(a))
    out = tmp_path / "run"
    line = one_line_error(capsys, ["run", "paper", "--duration", "6", "--out", out, "--no-plots"])
    assert line == (
        "coop-pin: error: the run's log of 6001 samples would need about 23.5 MB of memory, and "
        "10 MB are available; shorten the run (at most 2.55 s fits now: --duration, [run] "
        "duration) or lengthen the control period (fewer samples: [control] period, --set "
        "control.period=...)"
    )
    e = experiment("paper", duration=6.0)
    for call in (e.plan, e.run, lambda: run_experiment(e, out, plots=False)):
        with pytest.raises(LogTooLarge) as error:
            call()
        assert (error.value.samples, error.value.available) == (6001, 10_000_000)
        assert isinstance(error.value, MemoryError)
    assert not planned and not out.exists()
    monkeypatch.setattr(memory, "available_memory", lambda: None)  # unknown: not refused
    e.check_memory()


def test_the_memory_available_is_memavailable_or_the_free_pages(tmp_path, monkeypatch):
    from coop_pin.log import memory

    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       32000000 kB\nMemAvailable:    1234567 kB\n")
    monkeypatch.setattr(memory, "MEMINFO", meminfo)
    assert memory.available_memory() == 1234567 * 1024
    monkeypatch.setattr(memory, "MEMINFO", tmp_path / "absent")
    free = memory.available_memory()
    assert isinstance(free, int) and free > 0


def test_the_log_memory_estimate_bounds_a_runs_measured_peak(tmp_path):
    """Python's allocations (numpy's included) at their peak over a 2 s run and its folder."""
    import tracemalloc

    from coop_pin import experiment
    from coop_pin.app.run import run_experiment
    from coop_pin.log import memory

    run_experiment(experiment("paper", duration=0.05), tmp_path / "warm", plots=False)
    e = experiment("paper", duration=2.0)
    estimate = memory.log_bytes(*e.log_size())
    tracemalloc.start()
    try:
        run_experiment(e, tmp_path / "run", plots=False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= estimate <= 1.3 * peak, (peak, estimate)


@pytest.mark.parametrize("scene", ["paper", "panda_pair", "three_arms"])
def test_the_log_size_counts_the_numbers_a_run_holds_per_sample(scene):
    import numpy as np

    from coop_pin import experiment

    e = experiment(scene, duration=0.02)
    samples, width = e.log_size()
    plan = e.plan()
    planned = (
        1
        + plan.object_reference.shape[1]
        + sum(int(np.prod(a.shape[1:])) for r in plan.robots for a in r.values())
    )
    logged = e.run(plan=plan).arrays
    derived = {"object.pose_d", "object.velocity_d"} | {
        f"{r.name}.{k}" for r in e.scene.robots for k in ("s", "r", "V")
    }
    kept = sum(int(np.prod(a.shape[1:])) for k, a in logged.items() if k not in derived)
    replaced = 2 * sum(r.nq for r in e.scene.robots)  # dq_r and dq_o, replaced by s and r
    assert (samples, width) == (21, kept + replaced + planned)


# --- names that two frames share


def test_a_grasp_frame_named_by_a_link_and_a_joint_is_the_links(tmp_path, capsys):
    """example-robot-data's z1 names a link and a joint gripperStator ("Several frames match")."""
    import pinocchio as pin

    robot = load_robot("z1", name="z", grasp_frame="gripperStator")
    frame = robot.model.frames[robot.grasp_frame_id]
    assert (frame.name, frame.type) == ("z/gripperStator", pin.FrameType.BODY)
    tool = pin.SE3(pin.SE3.Identity().rotation, pin.utils.np.array([0.0, 0.0, 0.1]))
    robot = load_robot("z1", name="z", grasp_frame="gripperStator", tool=tool)
    frame = robot.model.frames[robot.grasp_frame_id]
    assert frame.name == "z/gripperStator+tool"
    assert robot.model.frames[frame.parentFrame].type == pin.FrameType.BODY


def test_a_grasp_offset_frame_named_like_an_object_link_gets_its_own_name(tmp_path, capsys):
    """A robot "1" holding at an offset from the bar's link grasp_1: its added frame grasp_1 was a
    second frame of that name, and Pinocchio's lookup raised "Several frames match"."""
    spec = paper_scene()
    robots = (replace(spec.robots[0], name="1"), replace(spec.robots[1], name="2"))
    grasps = (
        replace(spec.grasps[0], robot="1", object_point=(0.01, 0.0, 0.0)),
        replace(spec.grasps[1], robot="2", object_point=(-0.01, 0.0, 0.0)),
    )
    scene = build_scene(replace(spec, robots=robots, grasps=grasps))
    names = [f.name for f in scene.object.model.frames]
    assert len(names) == len(set(names))
    assert {"object/grasp_1", "object/grasp_1_", "object/grasp_2_"} <= set(names)
    named = ('name = "robot1"', 'name = "1"')
    held = (
        'robot = "robot1"\nobject_frame = "grasp_1"',
        'robot = "1"\nobject_frame = "grasp_1"\nobject_point = [0.01, 0.0, 0.0]',
    )
    path = scene_file(tmp_path, name=named, grasp=held)
    assert main(["describe", str(path)]) == 0
    assert "Traceback" not in capsys.readouterr().err


# --- diverged runs: no warning reaches the user, the metrics are finite or null

DIVERGING = [
    ("continuous loop, alpha 1e12", ["--set", "gains.alpha=1e12", "--set", "run.loop=continuous"],
     "robot 'robot1': torque is not finite at t = "),
    ("continuous loop, Gamma 1e12", ["--set", "gains.Gamma=1e12", "--set", "run.loop=continuous",
     "--no-limits"], "grasp residual"),
    ("MuJoCo, K 1e12", ["--set", "gains.K=1e12", "--no-limits", "--set", "run.simulator=mujoco"],
     "MuJoCo found a NaN, inf or huge position, velocity or acceleration between t = 0.0000 s "
     "and 0.0010 s and reset its state (the simulation is unstable: check the gains with coop-pin "
     "check, or shorten the plant step)"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("args", "message"), [c[1:] for c in DIVERGING], ids=[c[0] for c in DIVERGING]
)
def test_a_diverged_run_warns_nothing_and_its_metrics_are_finite_or_null(
    tmp_path, capfd, monkeypatch, args, message
):
    """numpy's RuntimeWarnings (overflow in the law and in the metrics' squares) and MuJoCo's
    "WARNING: Nan, Inf or huge value in QACC" (on stdout, and a MUJOCO_LOG.TXT in the current
    folder) reached the user; under warnings-as-errors the metrics raised."""
    import json
    import warnings

    if "run.simulator=mujoco" in args:
        pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(["run", "paper", "--duration", "0.2", *args, "--out", str(out), "--force",
                     "--quiet"])  # fmt: skip
    captured = capfd.readouterr()
    assert code == 1, captured.err
    assert captured.out.startswith("run diverged: ") and message in captured.out
    assert "Warning" not in captured.err + captured.out and "WARNING" not in captured.out
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()

    def no_constant(name):
        raise AssertionError(f"metrics.json holds {name}")

    metrics = json.loads((out / "metrics.json").read_text(), parse_constant=no_constant)
    assert metrics["status"] == "diverged"

    def numbers(value):
        if isinstance(value, dict):
            return [n for v in value.values() for n in numbers(v)]
        if isinstance(value, list):
            return [n for v in value for n in numbers(v)]
        return [value] if isinstance(value, float) else []

    assert all(math.isfinite(n) for n in numbers(metrics))


# --- scene files: the value checks with their lines

TOML_CASES = [
    (
        "base_position NaN",
        {"x": ("base_position = [2.0, 0.0, 0.0]", "base_position = [2.0, nan, 0.0]")},
        "scene.toml:19: key 'robots[1].base_position': must be a list of 3 finite numbers [m]",
    ),
    (
        "posture inf",
        {"x": ("posture = [1.823, -1.791, -0.032]", "posture = [1.823, inf, -0.032]")},
        "scene.toml:13: key 'robots[0].posture': must be a list of finite numbers [rad or m]",
    ),
    (
        "object position -inf",
        {"x": ("position = [1.25, 1.0, 0.0]", "position = [-inf, 1.0, 0.0]")},
        "scene.toml:7: key 'object.position': must be a list of 3 finite numbers [m]",
    ),
    (
        "gravity NaN",
        {"x": ("gravity = [0.0, -9.81, 0.0]", "gravity = [0.0, nan, 0.0]")},
        "scene.toml:2: key 'gravity': must be a list of 3 finite numbers [m/s^2]",
    ),
    (
        "friction negative",
        {"x": ('grasp_frame = "tool"\nposture', 'grasp_frame = "tool"\nfriction = -1.0\nposture')},
        "scene.toml:13: key 'robots[0].friction': must be >= 0 and <= 1e+06 [N m s/rad], got -1.0",
    ),
    (
        "locked joint twice",
        {
            "x": (
                'grasp_frame = "tool"\nposture',
                'grasp_frame = "tool"\nlocked_joints = ["joint1", "joint1"]\nposture',
            )
        },
        "scene.toml:13: key 'robots[0].locked_joints': lists 'joint1' twice; list each once",
    ),
    (
        "times not increasing",
        {"x": ("times = [0.0, 1.0]", "times = [1.0, 1.0]")},
        "scene.toml:31: key 'motion.times': must be strictly increasing and >= 0 [s], "
        "got (1.0, 1.0)",
    ),
    (
        "pose NaN",
        {"x": ("[1.2, 1.05, 0.1]", "[1.2, nan, 0.1]")},
        "scene.toml:32: key 'motion.poses': pose 1 of a planar object must be 3 finite numbers",
    ),
    (
        "internal force NaN",
        {"x": ("times = [0.0, 1.0]", "internal_force = nan\ntimes = [0.0, 1.0]")},
        "scene.toml:31: key 'motion.internal_force': must be a finite number [N], got nan",
    ),
    (
        "spline velocities of 2 numbers",
        {"x": ("times", 'kind = "spline"\nvelocities = [[0.0, 0.0], [0.0, 0.0]]\ntimes')},
        "scene.toml:32: key 'motion.velocities': velocity 0 of a planar object must be 3 finite "
        "numbers (xdot, ydot, thetadot)",
    ),
    (
        "spline velocity inf",
        {"x": ("times", 'kind = "spline"\nvelocities = [[0.0, 0.0, 0.0], [0.0, inf, 0.0]]\ntimes')},
        "scene.toml:32: key 'motion.velocities': velocity 1 of a planar object must be 3 finite",
    ),
    (
        "missing motion file",
        {"x": ("times = [0.0, 1.0]\nposes", 'kind = "file"\nfile = "nowhere.csv"\n#')},
        "scene.toml:32: key 'motion.file': motion file ",
    ),
    (
        "unknown grasp type",
        {"x": ('object_frame = "grasp_2"', 'object_frame = "grasp_2"\ntype = "glue"')},
        "scene.toml:29: key 'grasps[1].type': must be one of point, weld; got 'glue'",
    ),
    # magnitudes that overflowed (LinAlgError, IndexError, OverflowError, "Maximum allowed size")
    (
        "base_position 1e308",
        {"x": ("base_position = [2.0, 0.0, 0.0]", "base_position = [1e308, 0.0, 0.0]")},
        "scene.toml:19: key 'robots[1].base_position': must be >= -1000 and <= 1000 [m], got "
        "1e+308 (each of [1e+308, 0.0, 0.0])",
    ),
    (
        "gravity 1e308",
        {"x": ("gravity = [0.0, -9.81, 0.0]", "gravity = [0.0, -1e308, 0.0]")},
        "scene.toml:2: key 'gravity': must be >= -1000 and <= 1000 [m/s^2], got -1e+308",
    ),
    (
        "time 1e308",
        {"x": ("times = [0.0, 1.0]", "times = [0.0, 1e308]")},
        "scene.toml:31: key 'motion.times': must be <= 3600 [s], got 1e+308",
    ),
    (
        "time a big integer",
        {"x": ("times = [0.0, 1.0]", "times = [0, 99999999999999999999999999999]")},
        "scene.toml:31: key 'motion.times': must be <= 3600 [s], got 1e+29",
    ),
    (
        "object_point 1e308",
        {
            "x": (
                'object_frame = "grasp_2"',
                'object_frame = "grasp_2"\nobject_point = [1e308, 0, 0]',
            )
        },
        "scene.toml:29: key 'grasps[1].object_point': must be >= -1000 and <= 1000 [m]",
    ),
    (
        "tool_xyz 1e308",
        {
            "x": (
                'grasp_frame = "tool"\nposture',
                'grasp_frame = "tool"\ntool_xyz = [1e308, 0, 0]\nposture',
            )
        },
        "scene.toml:13: key 'robots[0].tool_xyz': must be >= -1000 and <= 1000 [m]",
    ),
    (
        "friction 1e308",
        {"x": ('grasp_frame = "tool"\nposture', 'grasp_frame = "tool"\nfriction = 1e308\nposture')},
        "scene.toml:13: key 'robots[0].friction': must be >= 0 and <= 1e+06 [N m s/rad], "
        "got 1e+308",
    ),
    (
        "gain 1e308",
        {
            "x": (
                "gravity = [0.0, -9.81, 0.0]\n",
                "gravity = [0.0, -9.81, 0.0]\n[gains]\nK = 1e308\n",
            )
        },
        "scene.toml:4: key 'gains.K': must be at most 1e+12 in size (each number), got 1e+308",
    ),
    (
        "align offset 1e308",  # (the controller's "reset() needs a finite first reading" before)
        {
            "x": (
                "times = [0.0, 1.0]",
                'redundancy = "align"\nalign_offsets = [1e308, 0.0]\ntimes = [0.0, 1.0]',
            )
        },
        "scene.toml:32: key 'motion.align_offsets': must be >= -100 and <= 100 [rad], got 1e+308",
    ),
    (
        "one encoder count a turn",  # (the law's "J J' is not positive definite" before)
        {
            "x": (
                "gravity = [0.0, -9.81, 0.0]\n",
                "gravity = [0.0, -9.81, 0.0]\n[sensors]\nencoder_counts_per_revolution = 1\n",
            )
        },
        "scene.toml:4: key 'sensors.encoder_counts_per_revolution': must be an integer >= 100, "
        "got 1",
    ),
    (
        "arrays nested 2000 deep",
        {"x": ("posture = [1.823, -1.791, -0.032]", "posture = " + "[" * 2000 + "]" * 2000)},
        "scene.toml: has arrays (or inline tables) nested deeper than Python's TOML reader goes; "
        "a scene's values are numbers, lists of numbers and lists of those",
    ),
]


@pytest.mark.parametrize(
    ("edits", "message"), [c[1:] for c in TOML_CASES], ids=[c[0] for c in TOML_CASES]
)
def test_a_bad_value_in_a_scene_file_names_its_key_and_line(tmp_path, capsys, edits, message):
    path = scene_file(tmp_path, **edits)
    with pytest.raises(SceneFileError) as e:
        load_scene_toml(path)
    assert str(e.value).startswith(f"{path.parent}/{message}"), str(e.value)
    assert one_line_error(capsys, ["check", path]).startswith(
        f"coop-pin: error: {path.parent}/{message}"
    )


# --- command-line arguments

ARGUMENT_CASES = [
    (
        "duration NaN",
        ["run", "paper", "--duration", "nan"],
        "argument --duration: must be a finite number > 0 and <= 3600 [s], got nan",
    ),
    (
        "duration inf",
        ["run", "paper", "--duration", "inf"],
        "argument --duration: must be a finite number > 0 and <= 3600 [s], got inf",
    ),
    (
        "duration negative",
        ["run", "paper", "--duration", "-1"],
        "argument --duration: must be > 0 and <= 3600 [s], got -1.0 (see 'coop-pin run --help')",
    ),
    (
        "duration zero",
        ["demo", "--duration", "0"],
        "argument --duration: must be > 0 and <= 3600 [s]",
    ),
    (
        "duration over the maximum",
        ["run", "--duration", "1e9"],
        "argument --duration: must be > 0 and <= 3600 [s], got 1000000000.0",
    ),
    (
        "duration text",
        ["compare", "--duration", "long"],
        "argument --duration: must be a finite number > 0 and <= 3600 [s], got 'long'",
    ),
    (
        "sweep duration",
        ["sweep", "paper", "--duration", "-0.1"],
        "argument --duration: must be > 0",
    ),
    (
        "seed negative",
        ["run", "paper", "--seed", "-1"],
        "argument --seed: must be an integer >= 0, got -1 (see 'coop-pin run --help')",
    ),
    (
        "seed fractional",
        ["run", "paper", "--seed", "1.5"],
        "argument --seed: must be an integer >= 0, got '1.5'",
    ),
    (
        "sweep seed text",
        ["sweep", "paper", "--seed", "x"],
        "argument --seed: must be an integer >= 0, got 'x'",
    ),
    (
        "workers zero",
        ["sweep", "paper", "--workers", "0"],
        "argument --workers: must be an integer from 1 to 256, got 0 (see 'coop-pin sweep --help')",
    ),
    (
        "workers negative",
        ["sweep", "paper", "--workers", "-3"],
        "argument --workers: must be an integer from 1 to 256",
    ),
    (
        "workers too many",
        ["sweep", "paper", "--workers", "100000"],
        "argument --workers: must be an integer from 1 to 256",
    ),
    (
        "samples zero",
        ["sweep", "paper", "--random", "gains.ell=30,60", "--samples", "0"],
        "argument --samples: must be an integer from 1 to 100000, got 0",
    ),
    (
        "samples text",
        ["sweep", "paper", "--samples", "many"],
        "argument --samples: must be an integer from 1 to 100000",
    ),
    (
        "seconds negative",
        ["play", "somewhere", "--seconds", "-2"],
        "argument --seconds: must be >= 0 [s], got -2.0 (see 'coop-pin play --help')",
    ),
    (
        "mode unknown",
        ["run", "paper", "--mode", "C"],
        "argument --mode: invalid choice: 'C' (choose from 'A', 'B') (see 'coop-pin run --help')",
    ),
    (
        "option unknown",
        ["run", "paper", "--frobnicate"],
        "unrecognized arguments: --frobnicate (see 'coop-pin --help')",
    ),
    ("no command", [], "the following arguments are required: command (see 'coop-pin --help')"),
    ("command unknown", ["fly"], "argument command: invalid choice: 'fly' (choose from"),
]


@pytest.mark.parametrize(
    ("args", "message"), [c[1:] for c in ARGUMENT_CASES], ids=[c[0] for c in ARGUMENT_CASES]
)
def test_a_bad_argument_is_one_line_that_names_the_fix(capsys, args, message):
    line = one_line_error(capsys, args)
    assert line.startswith(f"coop-pin: error: {message}"), line
    assert line.endswith("--help')"), line


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["describe", "two\nlines"], r"no built-in scene 'two\nlines'; built-in scenes: "),
        (["scenes", "--a\x1eb"], r"unrecognized arguments: --a\x1eb (see 'coop-pin --help')"),
    ],
)
def test_a_line_break_in_an_argument_stays_on_the_one_line(capsys, args, message):
    assert one_line_error(capsys, args).startswith(f"coop-pin: error: {message}")


def test_the_duration_maximum_holds_wherever_the_duration_is_given(tmp_path, capsys):
    """The option, --set, a sweep point, the scene file and Python: one declared bound."""
    assert MAX_DURATION == 3600.0
    for args in (["run", "--duration", "1e7"], ["run", "--set", "duration=1e7"],
                 ["run", "--set", "run.duration=3601"], ["sweep", "paper", "--grid",
                 "duration=1,1e7"]):  # fmt: skip
        assert main(args) == 2, args
        assert "<= 3600 [s]" in capsys.readouterr().err, args
    with pytest.raises(SceneError, match=r"ExperimentConfig.duration: must be > 0 and <= 3600"):
        ExperimentConfig(duration=1e7)
    text = scene_toml(paper_scene()).replace("duration = 6.0", "duration = 1e7")
    with pytest.raises(SceneFileError, match=r"key 'run.duration': must be > 0 and <= 3600"):
        parse_scene_toml(text, tmp_path / "s.toml")


SET_CASES = [
    (
        "adaptation gain scale 1e308",
        "run.adaptation_gain_scale=1e308",
        "--set run.adaptation_gain_scale=1e308: run.adaptation_gain_scale: must be >= 0 and <= "
        "1e+12, got 1e+308",
    ),
    (
        "encoder noise 1e300",
        "sensors.encoder_noise=1e300",
        "--set sensors.encoder_noise=1e300: sensors.encoder_noise: must be >= 0 and <= 10 [rad], "
        "got 1e+300",
    ),
    (
        "force noise 1e300",
        "sensors.force_noise=1e300",
        "--set sensors.force_noise=1e300: sensors.force_noise: must be >= 0 and <= 1e+06 [N], "
        "got 1e+300",
    ),
    (
        "object offset 1e308",
        "uncertainty.object_offset=1e308,0,0",
        "--set uncertainty.object_offset=1e308,0,0: uncertainty.object_offset: must be >= -1000 "
        "and <= 1000 [m, rad], got 1e+308 (each of [1e+308, 0.0, 0.0])",
    ),
    (
        "K scaled past the largest gain",
        "gains.K_scale=1e12",
        "gain K must be at most 1e+12 in size (each number), got [[2.e+13 0.e+00 0.e+00] "
        "[0.e+00 2.e+13 0.e+00] [0.e+00 0.e+00 2.e+13]]",
    ),
]


@pytest.mark.parametrize(
    ("setting", "message"), [c[1:] for c in SET_CASES], ids=[c[0] for c in SET_CASES]
)
def test_a_set_value_that_overflowed_the_run_is_refused_in_one_line(tmp_path, capsys, setting,
                                                                    message):  # fmt: skip
    """Gamma x 1e308 was inf (refused with an array's repr), noise of 1e300 made the readings
    overflow (the controller's "reading is not finite", no fix)."""
    out = tmp_path / "run"
    args = ["run", "paper", "--duration", "0.05", "--set", setting, "--out", out, "--quiet"]
    assert one_line_error(capsys, args) == f"coop-pin: error: {message}"
    assert not out.exists()


# --- sweep grids

GRID_CASES = [
    (
        "unknown name",
        ["--grid", "speed=1,2"],
        "--grid speed=1,2: setting 'speed' unknown; did you mean 'seed'? use gains.NAME "
        "(gains.alpha, ",
    ),
    (
        "unknown gain",
        ["--grid", "gains.KK=1"],
        "--grid gains.KK=1: setting 'gains.KK' unknown",
    ),
    (
        "unknown sensor",
        ["--grid", "sensors.noise=0.1"],
        "--grid sensors.noise=0.1: setting 'sensors.noise' unknown",
    ),
    (
        "empty item",
        ["--grid", "gains.K=1,,2"],
        "--grid gains.K=1,,2: gains.K: an empty value; remove the extra comma",
    ),
    (
        "trailing comma",
        ["--grid", "parameter_scale=1.0,"],
        "--grid parameter_scale=1.0,: parameter_scale: an empty value",
    ),
    (
        "text for a gain",
        ["--grid", "gains.K=stiff"],
        "--grid gains.K=stiff: gains.K: must be a number, a list of numbers (a diagonal) or a "
        "matrix, got 'stiff'",
    ),
    (
        "text for a number",
        ["--grid", "parameter_scale=1.0,big"],
        "--grid parameter_scale=1.0,big: parameter_scale: must be a finite number > 0, got 'big'",
    ),
    (
        "NaN for a number",
        ["--grid", "friction_estimate=nan"],
        "--grid friction_estimate=nan: friction_estimate: must be a finite number >= 0 "
        "[N m s/rad], got nan",
    ),
    (
        "text for a flag",
        ["--grid", "literal_forces=maybe"],
        "--grid literal_forces=maybe: literal_forces: must be true or false, got 'maybe'",
    ),
    (
        "fraction for a seed",
        ["--grid", "seed=1.5"],
        "--grid seed=1.5: seed: must be an integer >= 0, got '1.5'",
    ),
    (
        "negative seed",
        ["--grid", "sensors.seed=-1"],
        "--grid sensors.seed=-1: sensors.seed: must be an integer >= 0, got -1",
    ),
    (
        "a list setting",
        ["--grid", "object_offset=0.1"],
        "--grid object_offset=0.1: object_offset takes a list of values, which the command line "
        "does not sweep",
    ),
    (
        "a nested setting",
        ["--grid", "plant=rk4"],
        "--grid plant=rk4: setting 'plant' is a table; set its keys: plant.dt, ",
    ),
    (
        "duplicate names",
        ["--grid", "gains.ell=30", "--grid", "gains.ell=60"],
        "--grid names gains.ell twice; give all its values once: --grid gains.ell=V1,V2",
    ),
    (
        "seed and sensors.seed",
        ["--grid", "seed=1", "--grid", "sensors.seed=2"],
        "sweep point 0 (seed=1, sensors.seed=2): seed and sensors.seed set the same thing",
    ),
    ("no equals sign", ["--grid", "gains.ell"], "--grid takes NAME=V1,V2,... (got 'gains.ell')"),
    ("no name", ["--grid", "=1,2"], "--grid takes NAME=V1,V2,... (got '=1,2')"),
    (
        "an unknown mode",
        ["--grid", "mode=A,C"],
        "--grid mode=A,C: mode: must be one of A, B; got 'C'",
    ),
    (
        "a duration over the maximum",
        ["--grid", "duration=1,7200"],
        "--grid duration=1,7200: duration: must be > 0 and <= 3600 [s], got 7200.0",
    ),
    (
        "grid and random",
        ["--grid", "seed=1", "--random", "gains.ell=1,2"],
        "--grid and --random are alternatives",
    ),
    (
        "random of an integer",
        ["--random", "seed=1,5"],
        "--random seed: seed takes integer values; --random draws numbers",
    ),
    (
        "random low above high",
        ["--random", "gains.ell=60,30"],
        "random points: gains.ell: the range LOW,HIGH has LOW > HIGH: 60 > 30",
    ),
    (
        "random of one value",
        ["--random", "gains.ell=60"],
        "--random gains.ell: give two numbers, LOW,HIGH (got 1)",
    ),
    ("an unknown scene", ["--grid", "seed=1"], None),
]


@pytest.mark.parametrize(
    ("options", "message"), [c[1:] for c in GRID_CASES], ids=[c[0] for c in GRID_CASES]
)
def test_a_bad_sweep_is_refused_before_any_run(tmp_path, capsys, options, message):
    out = tmp_path / "sweep.csv"
    scene = "nowhere" if message is None else "paper"
    line = one_line_error(capsys, ["sweep", scene, *options, "--duration", "0.05", "--out", out])
    expected = "no built-in scene 'nowhere'; built-in scenes: " if message is None else message
    assert line.startswith(f"coop-pin: error: {expected}"), line
    assert not out.exists()  # refused before the table was opened, let alone a run


def test_a_bad_point_given_to_the_library_is_named_before_any_worker(tmp_path):
    points = [{"gains.ell": 30.0}, {"gains.ell": "fast"}]
    with pytest.raises(SweepError) as e:
        run_sweep("paper", points, ExperimentConfig(duration=0.05), out=tmp_path / "s.csv")
    assert str(e.value) == (
        "sweep point 1 (gains.ell='fast'): gains.ell: must be a number, a list of numbers "
        "(a diagonal) or a matrix, got 'fast'"
    )
    assert not (tmp_path / "s.csv").exists()


def test_sweep_out_at_a_folder_is_refused_before_any_run(tmp_path, capsys):
    line = one_line_error(capsys, ["sweep", "paper", "--grid", "seed=0", "--out", tmp_path])
    assert line == (
        f"coop-pin: error: --out {tmp_path} is a folder; give a file name for the table, e.g. "
        f"{tmp_path / 'sweep.csv'}"
    )
    with pytest.raises(SweepError, match="is a folder; give a file name"):
        run_sweep("paper", [{"seed": 0}], out=tmp_path)


def test_an_unreachable_scheduler_is_reported_within_seconds(tmp_path, capsys):
    start = time.monotonic()
    line = one_line_error(
        capsys,
        ["sweep", "paper", "--grid", "seed=0", "--duration", "0.05", "--scheduler",
         "tcp://127.0.0.1:1", "--out", tmp_path / "s.csv"],
    )  # fmt: skip
    assert time.monotonic() - start < 10.0
    assert line.startswith(
        "coop-pin: error: no Dask scheduler answers at tcp://127.0.0.1:1 within 5 s"
    )
    assert "leave out --scheduler to run on local processes" in line
    with pytest.raises(SchedulerUnreachable):
        run_sweep("paper", [{"seed": 0}], scheduler="tcp://127.0.0.1:1", connect_timeout=1.0)


def test_a_scheduler_that_is_not_there_leaves_no_thread_behind():
    """Refused before Dask starts its event loop, whose thread a failed Client leaves running."""
    import threading

    from coop_pin.app.sweep import connect

    before = threading.active_count()
    with pytest.raises(SchedulerUnreachable, match="Connection refused"):
        connect("tcp://127.0.0.1:1", timeout=1.0)
    with pytest.raises(SweepError, match="no HOST:PORT in it"):
        connect("tcp:/host")
    assert threading.active_count() == before


def test_a_scheduler_address_that_is_not_one_is_named(capsys):
    line = one_line_error(
        capsys, ["sweep", "paper", "--scheduler", "tcp:/host", "--out", "/tmp/x.csv"]
    )
    assert line.startswith(
        "coop-pin: error: --scheduler 'tcp:/host' is not a Dask scheduler address"
    )
    assert line.endswith("write it as tcp://HOST:PORT")


# --- the viewer's host

HOST_CASES = [
    ("unresolvable", "no-such-host.invalid", "does not resolve to an IPv4 address"),
    (
        "not this machine",
        "192.0.2.1",
        "(192.0.2.1) is not an address of this machine (no socket binds to it)",
    ),
    ("IPv6", "::1", "does not resolve to an IPv4 address"),
    ("empty", "", "give an address of this machine, e.g. 127.0.0.1"),
]


@pytest.mark.parametrize(
    ("host", "problem"), [c[1:] for c in HOST_CASES], ids=[c[0] for c in HOST_CASES]
)
def test_play_refuses_a_host_that_is_not_this_machines_at_once(tmp_path, capsys, host, problem):
    start = time.monotonic()
    line = one_line_error(capsys, ["play", tmp_path, "--host", host])
    assert time.monotonic() - start < 5.0
    assert line.startswith(f"coop-pin: error: argument --host: --host {host}"), line
    assert problem in line


def test_the_library_refuses_the_host_before_starting_a_server():
    with pytest.raises(ViewerError, match=r"192.0.2.1 .* is not an address of this machine"):
        start_server("192.0.2.1")


def test_a_host_of_this_machine_by_name_is_its_address():
    from coop_pin.app.viewer.server import check_host

    assert check_host("localhost") == socket.gethostbyname("localhost")


# --- the library's settings

SETTINGS_CASES = [
    (
        "duration inf",
        lambda: ExperimentConfig(duration=math.inf),
        SceneError,
        "ExperimentConfig.duration: must be a finite number > 0 and <= 3600 [s], got inf",
    ),
    (
        "control period NaN",
        lambda: ExperimentConfig(control_period=math.nan),
        SceneError,
        "ExperimentConfig.control_period: must be a finite number > 0 and <= 0.1 [s], got nan",
    ),
    (
        "object offset text",
        lambda: ExperimentConfig(object_offset="far"),
        SceneError,
        "ExperimentConfig.object_offset: must be a list of finite numbers [m, rad], got 'far'",
    ),
    (
        "unknown gain",
        lambda: ExperimentConfig(gains={"KK": 1.0}),
        GainError,
        "gain KK is unknown; gains are alpha, beta, gamma, Lambda, ell, K, k_f, Gamma, K_scale, "
        "Gamma_scale",
    ),
    (
        "gain text",
        lambda: ExperimentConfig(gains={"K": "stiff"}),
        GainError,
        "gain K must be a number, a list of numbers (a diagonal) or a matrix, got 'stiff'",
    ),
    (
        "gain NaN",
        lambda: Gains.build(3, 2, 9, Gamma=1.0, K=math.nan),
        GainError,
        "gain K must be finite (no NaN or inf), got nan",
    ),
    (
        "negative seed",
        lambda: SensorConfig(seed=-1),
        SceneError,
        "SensorConfig.seed: must be an integer >= 0, got -1",
    ),
    (
        "noise NaN",
        lambda: SensorConfig(force_noise=math.nan),
        SceneError,
        "SensorConfig.force_noise: must be a finite number >= 0 and <= 1e+06 [N], got nan",
    ),
]


@pytest.mark.parametrize(
    ("make", "error", "message"),
    [c[1:] for c in SETTINGS_CASES],
    ids=[c[0] for c in SETTINGS_CASES],
)
def test_a_bad_setting_is_refused_where_it_is_made(make, error, message):
    with pytest.raises(error) as e:
        make()
    assert str(e.value) == message
    assert isinstance(e.value, CoopPinError)
