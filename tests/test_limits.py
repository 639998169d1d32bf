"""Actuator saturation at the URDF's effort limits, the payload check, and URDF joint coverage."""

import dataclasses
import json
import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_example

from coop_pin.app.checks import check_scene
from coop_pin.app.cli import main
from coop_pin.errors import LimitExceeded, MimicJoint, NonPhysicalInertia
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.geometry import consistent_state, object_configuration
from coop_pin.interfaces import RobotDesired
from coop_pin.limits import check_joint_limits, holding_torques
from coop_pin.plant.plant import Plant, PlantConfig
from coop_pin.resources import shipped_urdf
from coop_pin.robots import load_robot
from coop_pin.scene import build_scene, paper_scene
from coop_pin.scene.toml import scene_toml


def heavy_spec(tmp_path, factor):
    """The built-in Panda pair scene holding the box `factor` times heavier (the example's)."""
    return load_example("payload_limits").heavy_scene(factor, tmp_path)


def heavy_toml(tmp_path, factor):
    """The same scene as a TOML file (for the command line)."""
    path = tmp_path / f"heavy{factor:g}.toml"
    path.write_text(scene_toml(heavy_spec(tmp_path, factor)))
    return path


def test_the_builtin_scene_spec_as_toml_is_the_same_scene(tmp_path):
    from coop_pin.scene import load_scene_spec

    toml = load_scene_spec(str(heavy_toml(tmp_path, 1.0)))
    spec = heavy_spec(tmp_path, 1.0)
    assert toml.robots == spec.robots and toml.grasps == spec.grasps and toml.motion == spec.motion


# -- saturation in the plants ---------------------------------------------------------------------


def test_the_plant_clips_each_torque_exactly_at_its_limit(paper):
    plant = Plant(paper)  # the paper's robots: 500 N m on every joint
    commanded = [np.array([600.0, -700.0, 499.0]), np.array([-500.0, 1e9, -1e-3])]
    plant.set_torques(commanded)
    applied = plant.applied_torques()
    np.testing.assert_array_equal(applied[0], [500.0, -500.0, 499.0])
    np.testing.assert_array_equal(applied[1], [-500.0, 500.0, -1e-3])
    np.testing.assert_array_equal(plant.tau[:6], np.concatenate(applied))
    ideal = Plant(paper, PlantConfig(torque_limits=False))
    ideal.set_torques(commanded)
    held = np.concatenate(ideal.applied_torques())
    np.testing.assert_array_equal(held, np.concatenate(commanded))


def test_a_zero_or_absent_effort_means_unlimited(tmp_path):
    text = shipped_urdf("planar_3r").read_text()
    text = text.replace('effort="500"', 'effort="0"', 1)
    text = text.replace('<limit lower="-6.2832" upper="6.2832" effort="500" velocity="10"/>', "", 1)
    path = tmp_path / "arm.urdf"
    path.write_text(text.replace('type="revolute"', 'type="continuous"', 2))
    robot = load_robot(path, name="r", grasp_frame="tool")
    np.testing.assert_array_equal(robot.effort_limits, [np.inf, np.inf, 500.0])


def test_the_mujoco_plant_clips_too(panda_pair):
    pytest.importorskip("mujoco")
    from coop_pin.plant.mujoco import MujocoConfig, MujocoPlant

    plant = MujocoPlant(panda_pair)
    plant.set_torques([np.full(7, 100.0), np.full(7, -100.0)])
    limits = np.array([87.0] * 4 + [12.0] * 3)
    np.testing.assert_array_equal(plant.applied_torques()[0], limits)
    np.testing.assert_array_equal(plant.mj_data.qfrc_applied[plant._robot_dofs[1]], -limits)
    ideal = MujocoPlant(panda_pair, MujocoConfig(torque_limits=False))
    ideal.set_torques([np.full(7, 100.0), np.full(7, -100.0)])
    np.testing.assert_array_equal(ideal.applied_torques()[1], np.full(7, -100.0))


# -- runs -----------------------------------------------------------------------------------------


def test_limits_that_never_bind_change_nothing(panda_pair):
    runs = [
        scene_experiment(
            panda_pair, ExperimentConfig(duration=0.2, plant=PlantConfig(torque_limits=on))
        ).run()
        for on in (True, False)
    ]
    for key, value in runs[0].arrays.items():
        np.testing.assert_array_equal(value, runs[1].arrays[key], err_msg=key)
    np.testing.assert_array_equal(runs[0].arrays["left.tau"], runs[0].arrays["left.tau_applied"])


def test_a_heavy_box_runs_saturated_and_the_summary_says_so(tmp_path, capsys):
    """22 x the box: the arms saturate (the law asks for more than 87 N m on joint 2).

    They cannot carry it: `check` (and so `run`) refuses the scene, naming the joint; forced,
    the commanded torque leaves the physical range (100 x a wrist's 12 N m) before 3 s, so the
    run ends diverged, exit 1, the saturation named.
    """
    scene = heavy_toml(tmp_path, 22.0)
    out = tmp_path / "run"
    args = ["run", str(scene), "--duration", "3", "--out", str(out), "--no-plots", "--quiet"]
    assert main(args) == 2
    assert "joint 'left/panda_joint2'" in capsys.readouterr().err and not out.exists()
    code = main([*args, "--force"])
    printed = capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["saturated"] is True
    left = metrics["robots"]["left"]
    assert left["saturated_fraction"] > 0.1 and left["saturated_time"] > 0.3
    assert left["torque_limit"] == [87.0] * 4 + [12.0] * 3
    assert left["torque_peak"][1] > 87.0
    assert code == 1 and "run diverged: robot 'left' joint 'left/panda_joint" in printed
    assert "the torques were saturated at the effort limits before: 'left' " in printed
    saturated = r"left: SATURATED \d+\.\d% of the samples .*left/panda_joint2 peak .* > limit 87 "
    assert re.search(saturated, printed)
    arrays = np.load(out / "trajectory.npz")
    applied, commanded = arrays["left.tau_applied"], arrays["left.tau"]
    assert np.all(np.abs(applied) <= np.array(left["torque_limit"]))
    clipped = np.abs(commanded) > 87.0
    np.testing.assert_array_equal(np.abs(applied[:, :4][clipped[:, :4]]), 87.0)


def test_no_limits_reproduces_the_ideal_run(tmp_path, capsys):
    scene = heavy_toml(tmp_path, 22.0)
    out = tmp_path / "ideal"
    args = ["run", str(scene), "--duration", "1", "--out", str(out), "--no-plots", "--quiet"]
    assert main([*args, "--no-limits"]) == 0
    assert "applied unsaturated: left/panda_joint2 peak" in capsys.readouterr().out
    logged = np.load(out / "trajectory.npz")
    config = ExperimentConfig(duration=1.0, plant=PlantConfig(torque_limits=False))
    ideal = scene_experiment(build_scene(heavy_spec(tmp_path, 22.0)), config).run().arrays
    for key in ("left.tau", "right.q", "object.pose"):
        np.testing.assert_array_equal(logged[key], ideal[key], err_msg=key)
    np.testing.assert_array_equal(logged["left.tau"], logged["left.tau_applied"])
    assert json.loads((out / "metrics.json").read_text())["saturated"] is False


# -- the payload check ----------------------------------------------------------------------------


def test_holding_torques_hold_the_closed_chain_still(panda_pair):
    """At rest on the desired pose, the torques of the check give the plant zero acceleration."""
    experiment = scene_experiment(panda_pair, ExperimentConfig(duration=0.1))
    desired = [d._replace(dq=0 * d.dq, ddq=0 * d.ddq) for d in experiment.desired(0.0)]
    spec = panda_pair.spec
    q_object = object_configuration(panda_pair, spec.object.position, spec.object.rpy)
    q, v = consistent_state(panda_pair, q_object, np.zeros(panda_pair.object.model.nv))
    plant = Plant(panda_pair, PlantConfig(torque_limits=False))
    plant.reset(q, v)
    for i, d in enumerate(desired):
        np.testing.assert_allclose(plant.robot_position(i), d.q, atol=1e-6)
    plant.set_torques([holding_torques(panda_pair, i, d) for i, d in enumerate(desired)])
    np.testing.assert_allclose(plant.acceleration(), 0.0, atol=1e-5)


def test_a_box_no_pair_can_carry_is_refused_by_check(tmp_path, capsys):
    with pytest.raises(LimitExceeded) as caught:
        check_scene(heavy_spec(tmp_path, 100.0))
    error = caught.value
    assert (error.robot, error.joint, error.quantity, error.limit) == (
        "left", "left/panda_joint2", "torque", 87.0,
    )  # fmt: skip
    assert error.value > 87.0 and error.t == 0.0
    assert main(["check", str(heavy_toml(tmp_path, 100.0))]) == 2
    message = capsys.readouterr().err
    assert re.search(
        r"robot 'left': joint 'left/panda_joint2' at t = 0.000 s needs a torque of 2\d\d\.?\d* N m"
        r" .* beyond its effort limit 87 N m",
        message,
    )


def test_check_reports_the_share_of_the_limits(panda_pair):
    report = check_scene(panda_pair.spec)
    assert re.search(r"left: torques along the motion within the effort limits \(left/panda_joint2 "
                     r"needs up to 3\d\.?\d* of 87 N m, \d+%\)", report)  # fmt: skip


def test_a_desired_path_out_of_a_joint_range_is_refused(panda_pair):
    robot = panda_pair.robots[1]
    upper = robot.model.upperPositionLimit
    q = robot.reference_posture.copy()
    q[3] = upper[3] + 0.01
    zero = np.zeros(7)
    far = RobotDesired(q, zero, zero, pin.SE3.Identity(), zero, zero, zero, np.zeros(6))
    near = far._replace(q=robot.reference_posture)
    with pytest.raises(LimitExceeded, match=r"robot 'right': joint 'right/panda_joint4' at t = "
                       r"0.500 s would reach .* beyond its position limit"):  # fmt: skip
        check_joint_limits(panda_pair, [0.0, 0.5], [(near, near), (near, far)])


# -- URDF coverage --------------------------------------------------------------------------------


def planar_arm(tmp_path, old, new, name="arm"):
    path = tmp_path / f"{name}.urdf"
    path.write_text(shipped_urdf("planar_3r").read_text().replace(old, new, 1))
    return path


def test_a_continuous_joint_loads_with_the_revolute_joints_dynamics(tmp_path, rng):
    revolute = load_robot(shipped_urdf("planar_3r"), name="r", grasp_frame="tool")
    path = planar_arm(
        tmp_path,
        '<axis xyz="0 0 1"/>\n    <limit lower="-6.2832" upper="6.2832" effort="500" '
        'velocity="10"/>\n  </joint>\n  <link name="link2">',
        '<axis xyz="0 0 1"/>\n  </joint>\n  <link name="link2">',
    )
    text = path.read_text()
    path.write_text(text.replace('<joint name="joint2" type="revolute">', '<joint name="joint2" '
                                 'type="continuous">'))  # fmt: skip
    continuous = load_robot(path, name="r", grasp_frame="tool")
    assert continuous.model.nq == continuous.model.nv == 3
    assert continuous.model.upperPositionLimit[1] == np.inf
    assert continuous.effort_limits[1] == np.inf
    a, b = revolute.model, continuous.model
    da, db = a.createData(), b.createData()
    for _ in range(5):
        q = rng.uniform(-4, 4, 3)
        np.testing.assert_allclose(pin.crba(b, db, q), pin.crba(a, da, q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(b, db, q), pin.computeGeneralizedGravity(a, da, q),
            rtol=0, atol=1e-12,
        )  # fmt: skip


def test_a_massless_link_welded_to_a_massive_one_is_fine(tmp_path):
    """The planar arm's `tool` link has no <inertial>; it is fixed to link3 (which has inertia)."""
    robot = load_robot(shipped_urdf("planar_3r"), name="r", grasp_frame="tool")
    M = pin.crba(robot.model, robot.model.createData(), robot.reference_posture)
    assert np.linalg.eigvalsh(M)[0] > 1e-3


def test_a_missing_inertial_that_makes_M_singular_names_the_link(tmp_path):
    text = shipped_urdf("planar_3r").read_text()
    link3 = re.search(r'(<link name="link3">\s*)<inertial>.*?</inertial>', text, re.S)
    path = tmp_path / "arm.urdf"
    path.write_text(text.replace(link3.group(0), link3.group(1)))
    with pytest.raises(NonPhysicalInertia, match=r"link 'link3'.*joint 'joint3' moves no mass"):
        load_robot(path, name="r", grasp_frame="tool")


def test_a_mimic_joint_is_refused_with_the_fix(tmp_path):
    path = planar_arm(
        tmp_path,
        '<joint name="joint3" type="revolute">',
        '<joint name="joint3" type="revolute">\n    <mimic joint="joint2" multiplier="1"/>',
    )
    with pytest.raises(MimicJoint, match=r"joint 'joint3' of .* mimics joint 'joint2'.*"
                       r"locked_joints=\['joint3'\].*or remove its <mimic> element"):  # fmt: skip
        load_robot(path, name="r", grasp_frame="tool")
    locked = load_robot(path, name="r", grasp_frame="tool", locked_joints=["joint3"])
    assert locked.nq == 2


def test_the_continuous_loop_holds_a_saturated_joint_at_its_limit(tmp_path):
    """The paper's robots with 60 N m actuators (the law asks for up to 96 N m in 0.5 s)."""
    from coop_pin.scene import paper_scene

    arm = tmp_path / "weak_3r.urdf"
    arm.write_text(shipped_urdf("planar_3r").read_text().replace('effort="500"', 'effort="60"'))
    spec = paper_scene()
    spec = dataclasses.replace(
        spec, robots=tuple(dataclasses.replace(r, source=str(arm)) for r in spec.robots)
    )
    config = ExperimentConfig(duration=0.5, loop="continuous")
    result = scene_experiment(build_scene(spec), config).run()
    assert result.status == "completed"
    saturated = 0
    for name in ("robot1", "robot2"):
        applied, commanded = result.arrays[f"{name}.tau_applied"], result.arrays[f"{name}.tau"]
        assert np.all(np.abs(applied) <= 60.0)
        at_limit = np.abs(applied) == 60.0
        saturated += np.count_nonzero(at_limit)
        # off the limit, the torque applied is the law's at the same force (one solve)
        np.testing.assert_allclose(applied[~at_limit], commanded[~at_limit], rtol=0, atol=1e-9)
    assert saturated > 10


def test_a_run_that_diverges_while_saturated_says_so(tmp_path):
    """40 x the box: the saturated law winds up and blows up (t = 0.82 s); the message says why."""
    from coop_pin.app.run import run_experiment

    config = ExperimentConfig(duration=1.2)
    experiment = scene_experiment(build_scene(heavy_spec(tmp_path, 40.0)), config)
    summary = run_experiment(experiment, tmp_path / "run", plots=False)
    assert summary.status == "diverged"
    assert re.search(
        r"\(the torques were saturated at the effort limits before: 'left' \d+% of the samples"
        r".*coop-pin check compares the torques the motion needs with the limits\)",
        summary.message,
    )
    assert summary.metrics["saturated"] is True
    meta = json.loads((tmp_path / "run" / "metadata.json").read_text())
    assert meta["message"] == summary.message


def test_a_sweep_sets_the_torque_limits(tmp_path):
    from coop_pin.app.settings import check_point, parse_value
    from coop_pin.app.sweep import run_point

    assert parse_value("torque_limits", "false") is False
    assert (
        check_point({"torque_limits": False}, ExperimentConfig(), paper_scene()).plant.torque_limits
        is False
    )
    assert check_point({"seed": 3}, ExperimentConfig(), paper_scene()).plant.torque_limits is True
    row = run_point("paper", {"torque_limits": True}, ExperimentConfig(duration=0.05))
    assert row["saturated_fraction_max"] == 0.0
