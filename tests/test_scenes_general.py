"""Beyond the paper: three robots, welds (n = O), 6-DOF arms in 3D, and n < O rejected."""

from dataclasses import replace

import numpy as np
import pytest

from coop_pin.desired.motion import motion_trajectory
from coop_pin.desired.signals import DesiredSignals
from coop_pin.errors import SceneError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.metrics import object_errors
from coop_pin.scene import (
    GraspSpec,
    MotionSpec,
    ObjectSpec,
    RobotSpec,
    SceneSpec,
    build_scene,
    builtin_scene,
    paper_scene,
)


def force_errors(arrays, names):
    return [np.linalg.norm(arrays[f"{n}.wrench"][-1] - arrays[f"{n}.wrench_d"][-1]) for n in names]


@pytest.fixture(scope="module")
def three_arms():
    return build_scene(builtin_scene("three_arms"))


def test_three_arms_desired_wrenches_carry_the_plate_and_squeeze_in_null_w(three_arms):
    desired = DesiredSignals(three_arms, motion_trajectory(three_arms), internal_force=10.0)
    for t in np.linspace(0.0, 4.5, 19):
        motion = desired.object_motion(t)
        W, inertial = desired.grasp_matrix(motion)
        stacked = np.concatenate(desired.forces(motion))
        np.testing.assert_allclose(W @ stacked, -inertial, atol=1e-10)  # Newton on the plate
        internal = stacked + np.linalg.pinv(W) @ inertial
        np.testing.assert_allclose(W @ internal, 0.0, atol=1e-10)  # in the null space of W
        assert np.linalg.norm(internal) == pytest.approx(10.0 * np.sqrt(3), rel=1e-9)


def test_three_arms_run_converges(three_arms):
    experiment = scene_experiment(three_arms, ExperimentConfig(duration=6.0))
    result = experiment.run()
    assert result.status == "completed"
    a = result.arrays
    position, orientation = object_errors(a)
    assert position[0] > 0.03
    assert position[a["t"] > 4.0].max() < 1e-3 and orientation[-1] < 1e-3
    assert max(force_errors(a, ["arm1", "arm2", "arm3"])) < 0.05
    assert a["residual.position"].max() < 1e-6


def test_weld_grasps_with_n_equal_o_run(paper):
    """Planar welds: O = 3 = n, the null space is empty and the law still tracks."""
    spec = replace(
        paper_scene(),
        name="paper_weld",
        gain_policy="inertia_scaled",
        grasps=(GraspSpec("robot1", "grasp_1", "weld"), GraspSpec("robot2", "grasp_2", "weld")),
        motion=MotionSpec(
            (0.0, 2.0, 4.0), ((1.25, 1.0, 0.0), (1.0, 1.3, 0.3), (1.25, 1.0, 0.0)), 20.0
        ),
    )
    scene = build_scene(spec)
    assert [g.task_axes for g in scene.grasps] == [(0, 1, 5), (0, 1, 5)]
    a = scene_experiment(scene, ExperimentConfig(duration=5.0)).run().arrays
    position, orientation = object_errors(a)
    assert position[-1] < 1e-3 and orientation[-1] < 2e-3
    assert max(force_errors(a, ["robot1", "robot2"])) < 0.1


UR5_POSTURE = (0.0, -1.2, 1.6, -1.97, -1.5708, 0.0)


def ur5_pair(locked=()):
    return SceneSpec(
        name="ur5_pair",
        robots=(
            RobotSpec(
                "left", "ur5", "tool0", (-0.55, 0, 0), posture=UR5_POSTURE, locked_joints=locked
            ),
            RobotSpec(
                "right",
                "ur5",
                "tool0",
                (0.55, 0, 0),
                (0, 0, np.pi),
                posture=UR5_POSTURE,
                locked_joints=locked,
            ),
        ),
        object=ObjectSpec("box", "free", position=(0.0, 0.0, 0.3)),
        grasps=(GraspSpec("left", "grasp_1", "weld"), GraspSpec("right", "grasp_2", "weld")),
        gravity=(0.0, 0.0, -9.81),
        motion=MotionSpec(
            (0.0, 1.5, 3.0),
            ((0, 0, 0.3, 0, 0, 0), (0.03, 0.03, 0.33, 0, 0, 0.1), (0, 0, 0.3, 0, 0, 0)),
            10.0,
        ),
    )


def test_two_6_dof_arms_with_welds_carry_a_box_in_3d_and_adapt():
    scene = build_scene(ur5_pair())
    assert [r.nq for r in scene.robots] == [6, 6]
    adaptive = scene_experiment(scene, ExperimentConfig(duration=4.0)).run().arrays
    fixed = (
        scene_experiment(scene, ExperimentConfig(duration=4.0, baseline="no_adaptation"))
        .run()
        .arrays
    )
    position, orientation = object_errors(adaptive)
    assert position[-1] < 2e-4 and orientation[-1] < 1e-3
    assert object_errors(fixed)[0][-1] > 100 * position[-1]  # the 43 % gravity error sags the box
    assert adaptive["residual.position"].max() < 1e-6


def test_a_5_dof_arm_with_a_weld_is_rejected():
    with pytest.raises(SceneError) as e:
        build_scene(ur5_pair(locked=("wrist_3_joint",)))
    assert str(e.value) == (
        "robot 'left' has 5 joints but its weld grasp constrains 6 directions (the law needs "
        "n_i >= O_i); use a point grasp or an arm with at least 6 joints"
    )


def test_panda_pair_carries_the_box_and_its_errors_decay():
    """Two 7-DOF Pandas (fingers locked), welds, a 3D pose trajectory, 10 N squeeze, 43 % error."""
    scene = build_scene(builtin_scene("panda_pair"))
    a = scene_experiment(scene, ExperimentConfig(duration=8.0)).run().arrays
    position, orientation = object_errors(a)
    t = a["t"]
    assert position[(t > 1) & (t < 2)].max() > 7e-4  # the 43 % gravity error shows first ...
    assert position[-1] < 4e-4 and orientation[-1] < 2e-4  # ... and is learnt away
    assert position[t > 6].max() < 0.8 * position[(t > 3) & (t < 5)].max()  # still decaying
    assert max(force_errors(a, ["left", "right"])) < 5e-3
    assert a["residual.position"].max() < 1e-6
    fixed = scene_experiment(scene, ExperimentConfig(duration=4.0, baseline="no_adaptation"))
    sag, _ = object_errors(fixed.run().arrays)
    assert sag[-1] > 3e-2  # without adaptation the wrong gravity model leaves the box 4 cm off


def test_panda_adaptation_needs_a_large_observer_gain():
    """(37) asks for a large l: with l = 100 the Panda pair's V falls from an exact start
    (continuous loop, adaptation on); with the paper's l = 30 it grows (the estimates drift)."""
    scene = build_scene(builtin_scene("panda_pair"))
    totals = {}
    for ell in (100.0, 30.0):
        config = ExperimentConfig(
            duration=2.0, parameter_scale=1.0, loop="continuous", gains={"ell": ell}
        )
        a = scene_experiment(scene, config).run().arrays
        totals[ell] = (a["left.V"] + a["right.V"])[a["t"] >= 0.25]
    assert np.all(np.diff(totals[100.0]) <= 1e-12 * totals[100.0][0])
    assert totals[100.0][-1] < 0.9 * totals[100.0][0]
    assert totals[30.0][-1] > 10 * totals[30.0][0]
