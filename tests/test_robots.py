"""Robot loading: placement, prefixes, locked joints, and every bad input's typed error."""

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import load_robot
from coop_pin.errors import (
    FrameNotFound,
    JointNotFound,
    MeshNotFound,
    NonPhysicalInertia,
    UnknownRobot,
    UnsupportedJoint,
    UrdfParseError,
)
from coop_pin.resources import shipped_urdf, shipped_urdfs

ROOT = Path(__file__).resolve().parents[1]

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <joint name="j1" type="{joint_type}">
    <parent link="{parent}"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.5 0 0"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    {visual}
  </link>
</robot>
"""


def write_arm(tmp_path, **kw):
    values = dict(joint_type="revolute", parent="base", mass=1.0, ixx=0.1, visual="")
    values.update(kw)
    path = tmp_path / "arm.urdf"
    path.write_text(ARM.format(**values))
    return path


def test_every_shipped_urdf_loads():
    files = shipped_urdfs()
    assert {f.stem for f in files} >= {"planar_3r", "bar", "box"}
    for path in files:
        model = pin.buildModelFromUrdf(str(path))
        assert sum(i.mass for i in model.inertias) > 0, path


def test_base_placement_and_prefix(tmp_path):
    base = pin.SE3(pin.rpy.rpyToMatrix(0, 0, 0.3), np.array([2.0, -1.0, 0.5]))
    robot = load_robot(
        shipped_urdf("planar_3r"), name="r7", grasp_frame="tool", base_placement=base
    )
    assert robot.joint_names == ["r7/joint1", "r7/joint2", "r7/joint3"]
    assert robot.grasp_frame == "r7/tool"
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.zeros(3))
    expected = base.act(np.array([2.0, 0.0, 0.0]))
    np.testing.assert_allclose(data.oMf[robot.grasp_frame_id].translation, expected, atol=1e-12)


def test_panda_from_example_robot_data_with_locked_fingers(panda_pair):
    robot = panda_pair.robots[0]
    assert robot.nq == 7
    assert robot.grasp_frame == "left/panda_hand_tcp"
    assert all("finger_joint" not in n for n in robot.joint_names)
    assert robot.reference_posture.shape == (7,)


def test_a_misspelt_frame_gets_the_closest_name():
    with pytest.raises(FrameNotFound) as e:
        load_robot("ur5", name="left", grasp_frame="tool")
    assert "did you mean 'tool0'? available frames: " in str(e.value)
    assert "/../" not in str(e.value) and e.value.name == "tool"


def test_unknown_frame_lists_the_frames():
    with pytest.raises(FrameNotFound) as e:
        load_robot(shipped_urdf("planar_3r"), name="r", grasp_frame="hand")
    assert str(e.value) == (
        f"frame 'hand' not found in {shipped_urdf('planar_3r')}; available frames: base_link, "
        "joint1, link1, joint2, link2, joint3, link3, tool_joint, tool"
    )


def test_unknown_locked_joint_lists_the_joints():
    with pytest.raises(
        JointNotFound, match=r"joint 'finger' not found in .*: joint1, joint2, joint3"
    ):
        load_robot(
            shipped_urdf("planar_3r"), name="r", grasp_frame="tool", locked_joints=["finger"]
        )


def test_urdf_that_does_not_parse_reports_urdfdoms_reason(tmp_path):
    path = write_arm(tmp_path, parent="nowhere")
    with pytest.raises(UrdfParseError) as e:
        load_robot(path, name="r", grasp_frame="l1")
    assert str(e.value).startswith(f"URDF file {path} does not parse: ")
    assert "parent link [nowhere] of joint [j1] not found" in e.value.reason


def test_xml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(UrdfParseError, match=r"XML syntax error: mismatched tag: line 3, column 2"):
        load_robot(path, name="r", grasp_frame="a")


def test_missing_file():
    with pytest.raises(UrdfParseError, match=r"/tmp/nope.urdf not found: check the path") as e:
        load_robot("/tmp/nope.urdf", name="r", grasp_frame="a")
    assert e.value.problem == "not found"


def test_missing_mesh_lists_the_paths_searched(tmp_path):
    visual = (
        '<visual><geometry><mesh filename="package://arm_pkg/meshes/l1.stl"/></geometry></visual>'
    )
    path = write_arm(tmp_path, visual=visual)
    with pytest.raises(MeshNotFound) as e:
        load_robot(path, name="r", grasp_frame="l1", package_dirs=[tmp_path / "pkgs"])
    assert e.value.mesh == "package://arm_pkg/meshes/l1.stl"
    assert e.value.searched[0] == str(tmp_path / "pkgs" / "arm_pkg/meshes/l1.stl")
    assert str(tmp_path / "arm_pkg/meshes/l1.stl") in e.value.searched
    assert "Pass package_dirs=[...]" in str(e.value)


def test_relative_mesh_path_resolves_against_the_urdf_folder(tmp_path):
    (tmp_path / "meshes").mkdir()
    stl = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
    (tmp_path / "meshes" / "l1.stl").write_text(stl + "endloop\nendfacet\nendsolid t\n")
    visual = '<visual><geometry><mesh filename="meshes/l1.stl"/></geometry></visual>'
    robot = load_robot(write_arm(tmp_path, visual=visual), name="r", grasp_frame="l1")
    assert len(robot.visual_model.geometryObjects) == 1


@pytest.mark.parametrize(
    ("kw", "problem"),
    [
        ({"mass": -1.0}, "mass -1.0 kg must be finite and >= 0"),
        ({"ixx": -0.5}, "rotational inertia is not positive semi-definite"),
    ],
)
def test_non_physical_inertia(tmp_path, kw, problem):
    path = write_arm(tmp_path, **kw)
    with pytest.raises(NonPhysicalInertia, match=re.escape(f"link 'l1' of {path}: {problem}")):
        load_robot(path, name="r", grasp_frame="l1")


def test_massless_robot_is_rejected(tmp_path):
    path = tmp_path / "arm.urdf"
    massless = ARM.replace('iyy="0.1"', 'iyy="0"').replace('izz="0.1"', 'izz="0"')
    path.write_text(massless.format(joint_type="revolute", parent="base", mass=0, ixx=0, visual=""))
    with pytest.raises(NonPhysicalInertia, match=r"total mass 0.0 kg must be positive"):
        load_robot(path, name="r", grasp_frame="l1")


@pytest.mark.parametrize("joint_type", ["floating", "planar"])
def test_unsupported_joint_type(tmp_path, joint_type):
    path = write_arm(tmp_path, joint_type=joint_type)
    with pytest.raises(UnsupportedJoint, match=rf"joint 'j1' of .* has type '{joint_type}'"):
        load_robot(path, name="r", grasp_frame="l1")


def test_unknown_robot_name_lists_the_example_robots():
    with pytest.raises(UnknownRobot, match=r"robot 'pandaa' is neither .* names: .*panda.*ur5"):
        load_robot("pandaa", name="r", grasp_frame="x")
    with pytest.raises(UnknownRobot, match=r"name; did you mean 'ur5'\? fixed-base names"):
        load_robot("ur55", name="r", grasp_frame="x")
    with pytest.raises(UnknownRobot, match=r"name; fixed-base names"):  # nothing close
        load_robot("qqqqqqq", name="r", grasp_frame="x")


@pytest.mark.plumbing
def test_wheel_ships_the_urdf_files_and_finds_them_installed(tmp_path):
    """A plain (non-editable) install finds the URDF files (they are package data)."""
    subprocess.run(  # pure Python (the compiled parts are not its subject), in this venv
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
         str(tmp_path), str(ROOT)],
        check=True, env=os.environ | {"COOP_PIN_SKIP_COMPILE": "1"},
    )  # fmt: skip
    wheel = next(tmp_path.glob("coop_pin-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "coop_pin/_urdf/planar_3r.urdf" in names and "coop_pin/_urdf/bar.urdf" in names
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
    )
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "from coop_pin.resources import shipped_urdf; print(shipped_urdf('bar'))",
        ],
        check=True,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
        cwd=tmp_path,
    ).stdout.strip()
    assert out == str(target / "coop_pin" / "_urdf" / "bar.urdf")


def test_a_run_loads_no_mesh_and_the_geometry_loaded_later_is_placed_as_the_urdf_says():
    """The geometry comes on first use; then every visual sits where the unlocked URDF puts it."""
    from coop_pin.experiments import ExperimentConfig, scene_experiment
    from coop_pin.scene import build_scene, builtin_scene

    scene = build_scene(builtin_scene("panda_pair"))
    scene_experiment(scene, ExperimentConfig(duration=0.01)).run()
    parts = (scene, scene.object, *scene.robots)
    assert not any({"visual_model", "collision_model"} & vars(part).keys() for part in parts)
    rng = np.random.default_rng(3)  # placements only: q need not close the chain
    q = pin.integrate(scene.model, pin.neutral(scene.model), rng.uniform(-1, 1, scene.model.nv))
    data, geometry = scene.model.createData(), scene.visual_model.createData()
    pin.updateGeometryPlacements(scene.model, data, scene.visual_model, geometry, q)
    placed = {o.name: geometry.oMg[i] for i, o in enumerate(scene.visual_model.geometryObjects)}
    import example_robot_data

    panda = example_robot_data.load("panda")  # loaded whole, fingers at its reference posture
    for robot, start in zip(scene.robots, scene.robot_q_index, strict=True):
        raw, visual, q_raw = panda.model, panda.visual_model, panda.q0.copy()
        for i, name in enumerate(robot.joint_names):
            q_raw[raw.idx_qs[raw.getJointId(name.split("/", 1)[1])]] = q[start + i]
        raw_data, raw_geometry = raw.createData(), visual.createData()
        pin.updateGeometryPlacements(raw, raw_data, visual, raw_geometry, q_raw)
        for i, o in enumerate(visual.geometryObjects):
            expected = robot.base_placement * raw_geometry.oMg[i]
            got = placed[f"{robot.name}/{o.name}"]
            np.testing.assert_allclose(got.homogeneous, expected.homogeneous, atol=1e-12)


def test_a_scene_pickles_before_and_after_its_geometry_is_loaded():
    """A scene goes to another process whole (a spawn pool, joblib): its geometry comes along."""
    import pickle

    from coop_pin.scene import build_scene, builtin_scene

    panda = build_scene(builtin_scene("panda_pair"))
    fresh = pickle.loads(pickle.dumps(panda))  # no mesh loaded yet: a small pickle
    box = [o.name for o in fresh.object.visual_model.geometryObjects]
    assert box == ["object/box_0", "object/grasp_1_0", "object/grasp_2_0"]
    paper = build_scene(builtin_scene("paper"))
    names = [o.name for o in paper.visual_model.geometryObjects]
    again = pickle.loads(pickle.dumps(paper))  # with its geometry loaded
    assert [o.name for o in again.visual_model.geometryObjects] == names
