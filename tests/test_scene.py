"""Scenes: the built-in paper scene, the TOML format (strict), and the combined model."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.app.cli import main
from coop_pin.errors import FrameNotFound, SceneError, SceneFileError
from coop_pin.scene import build_scene, paper_scene, parse_scene_toml
from coop_pin.scene.spec import GraspSpec, ObjectSpec, SceneSpec

PAPER_TOML = """\
name = "paper"
gravity = [0.0, -9.81, 0.0]

[object]
urdf = "bar"
root_joint = "planar"
position = [1.25, 1.0, 0.0]

[[robots]]
name = "robot1"
urdf = "planar_3r"
grasp_frame = "tool"
base_position = [0.0, 0.0, 0.0]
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
type = "point"

[[grasps]]
robot = "robot2"
object_frame = "grasp_2"
type = "point"
"""


def test_paper_scene_layout(paper):
    assert [r.name for r in paper.robots] == ["robot1", "robot2"]
    assert paper.model.nq == 3 + 3 + 4 and paper.model.nv == 3 + 3 + 3
    assert paper.robot_q_index == (0, 3) and paper.object_q_index == 6
    np.testing.assert_allclose(paper.model.gravity.linear, [0, -9.81, 0])
    for robot in paper.robots:
        np.testing.assert_allclose(robot.model.gravity.linear, [0, -9.81, 0])
    np.testing.assert_allclose(paper.robots[1].base_placement.translation, [2, 0, 0])
    assert [g.type for g in paper.grasps] == ["point", "point"]
    assert all(g.task_axes == (0, 1) for g in paper.grasps)
    names = [paper.model.frames[g.object_frame_id].name for g in paper.grasps]
    assert names == ["object/grasp_1", "object/grasp_2"]


def test_combined_model_dynamics_are_the_parts_dynamics(paper, rng):
    """The combined mass matrix is block diagonal with each part's own mass matrix."""
    data = paper.model.createData()
    q = pin.randomConfiguration(paper.model, -3 * np.ones(10), 3 * np.ones(10))
    M = pin.crba(paper.model, data, q)
    for robot, start in zip(paper.robots, paper.robot_q_index, strict=True):
        Mi = pin.crba(robot.model, robot.model.createData(), q[start : start + 3])
        np.testing.assert_allclose(M[start : start + 3, start : start + 3], Mi, atol=1e-12)
    Mo = pin.crba(paper.object.model, paper.object.model.createData(), q[6:])
    np.testing.assert_allclose(M[6:, 6:], Mo, atol=1e-12)
    np.testing.assert_allclose(M[:6, 6:], 0, atol=1e-12)


def test_toml_document_equals_the_builtin_paper_scene():
    spec = parse_scene_toml(PAPER_TOML, "paper.toml")
    builtin = paper_scene()
    assert all(r.source.endswith("urdf/planar_3r.urdf") for r in spec.robots)
    assert spec.robots == tuple(
        replace(r, source=ours.source) for r, ours in zip(builtin.robots, spec.robots, strict=True)
    )
    assert spec.grasps == builtin.grasps
    assert spec.gravity == builtin.gravity
    assert spec.object.root_joint == "planar" and spec.object.position == (1.25, 1.0, 0.0)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            'grasp_frame = "tool"\nbase_position = [2.0',
            'grasp_frame = "tool"\nbase_positon = [2.0',
            "paper.toml:20: key 'robots[1].base_positon': unknown key; known keys: base_position,",
        ),
        (
            'root_joint = "planar"',
            "root_joint = 3",
            "paper.toml:6: key 'object.root_joint': must be one of planar, free; got 3",
        ),
        (
            "position = [1.25, 1.0, 0.0]",
            "position = [1.25, 1.0]",
            "paper.toml:7: key 'object.position': must be a list of 3 finite numbers [m], got 2: "
            "(1.25, 1.0)",
        ),
        (
            'name = "robot1"\n',
            "",
            "paper.toml:9: key 'robots[0].name': missing (required)",
        ),
        (
            "gravity = [0.0, -9.81, 0.0]",
            'gravity = [0.0, -9.81, 0.0]\ncolour = "red"',
            "paper.toml:3: key 'colour': unknown key; known keys: control, description, "
            "gain_policy, gains, grasps, gravity, motion, name, object, plant, robots, run, "
            "sensors, tracking, uncertainty",
        ),
        (
            'type = "point"\n\n[[grasps]]',
            'type = "point"\n\n[[grasp]]',
            "paper.toml:28: key 'grasp': unknown key",
        ),
        (
            'name = "paper"',
            "name = paper",
            "paper.toml:1: not valid TOML: Invalid value (at line 1, column 8)",
        ),
    ],
)
def test_toml_errors_name_the_key_and_line(old, new, message):
    assert old in PAPER_TOML
    with pytest.raises(SceneFileError) as e:
        parse_scene_toml(PAPER_TOML.replace(old, new, 1), "paper.toml")
    assert str(e.value).startswith(message), str(e.value)


def test_missing_table():
    text = PAPER_TOML[: PAPER_TOML.index("[[grasps]]")]
    with pytest.raises(SceneFileError, match=r"paper.toml: key 'grasps': missing \(required\)"):
        parse_scene_toml(text, "paper.toml")


def spec_with(**changes):
    base = paper_scene()
    return SceneSpec(**{**base.__dict__, **changes})


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"grasps": (GraspSpec("robot1", "grasp_1"), GraspSpec("robot3", "grasp_2"))},
            "grasp names robot 'robot3', which is not in ['robot1', 'robot2']",
        ),
        (
            {"grasps": (GraspSpec("robot1", "grasp_1"),)},
            "robot 'robot2' has 0 grasps; each robot holds the object once",
        ),
        (
            {"grasps": (GraspSpec("robot1", "grasp_1", "glue"), GraspSpec("robot2", "grasp_2"))},
            "grasp type 'glue' unknown; use one of ('point', 'weld')",
        ),
        (
            {"object": ObjectSpec(source="bar", root_joint="hinge")},
            "object root_joint 'hinge' unknown; use one of ('planar', 'free')",
        ),
    ],
)
def test_inconsistent_specs_are_rejected_before_loading(changes, message):
    with pytest.raises(SceneError) as e:
        build_scene(spec_with(**changes))
    assert str(e.value) == message


def test_unknown_object_frame_lists_the_object_frames():
    grasps = (GraspSpec("robot1", "grasp_1"), GraspSpec("robot2", "end"))
    with pytest.raises(
        FrameNotFound,
        match=r"frame .end. not found in .*bar.urdf; available frames: root_joint, bar, grasp_1_j",
    ):
        build_scene(spec_with(grasps=grasps))


def test_cli_describe_and_scenes(capsys, tmp_path):
    assert main(["describe", "paper"]) == 0
    out = capsys.readouterr().out
    assert "combined plant model: nq = 10, nv = 9, 7 joints, 2 grasp constraints" in out
    assert main(["scenes"]) == 0
    assert "panda_pair" in capsys.readouterr().out
    path = tmp_path / "s.toml"
    path.write_text(PAPER_TOML.replace('root_joint = "planar"', "root_joint = 3"))
    assert main(["describe", str(path)]) == 2
    assert "key 'object.root_joint': must be one of planar, free" in capsys.readouterr().err


def test_package_dirs_are_relative_to_the_scene_file_wherever_it_is_run(tmp_path, monkeypatch):
    """As `urdf` is: a scene that names its mesh folder loads from any working directory."""
    from coop_pin.scene import load_scene_spec

    folder = tmp_path / "project"
    folder.mkdir()
    text = PAPER_TOML.replace(
        'grasp_frame = "tool"\n', 'grasp_frame = "tool"\npackage_dirs = ["my_meshes", "/abs"]\n', 1
    )
    (folder / "scene.toml").write_text(text)
    monkeypatch.chdir(tmp_path)  # elsewhere than the file
    spec = load_scene_spec(str(folder / "scene.toml"))
    assert spec.robots[0].package_dirs == (str(folder / "my_meshes"), "/abs")
    assert spec.robots[1].package_dirs == ()
