"""Section V on the closed-chain plant (Mode A) and on prescribed paths (Mode B).

The claims of the paper, each from a run of the real plant (theory §6, items 6-15).
"""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import paper_model as pm
from coop_pin.control.conditions import check_conditions
from coop_pin.desired.signals import AlignLastLink, DesiredSignals
from coop_pin.desired.trajectory import paper_trajectory
from coop_pin.errors import SceneError
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.metrics import object_errors
from coop_pin.plant.plant import PlantConfig
from coop_pin.scene import build_scene
from coop_pin.scene.spec import GraspSpec, MotionSpec, ObjectSpec, RobotSpec, SceneSpec

ROBOTS = ("robot1", "robot2")


def force_error(arrays, name):
    return np.linalg.norm(arrays[f"{name}.wrench"] - arrays[f"{name}.wrench_d"], axis=1)


def worst_errors(arrays):
    """Max over the run of every error signal of both robots and the object."""
    position, orientation = object_errors(arrays)
    worst = {"object": max(position.max(), orientation.max())}
    for name in ROBOTS:
        for key in ("s", "r", "z", "DF", "Dp"):
            worst[f"{name}.{key}"] = np.abs(arrays[f"{name}.{key}"]).max()
        worst[f"{name}.Dlam"] = force_error(arrays, name).max()
    return worst


@pytest.fixture(scope="module")
def exact_continuous():
    """Started exactly on the desired motion, theta-hat = theta; continuous loop.

    Plant step 0.25 ms: joint 3 has K_33 / M_33 = 20 / 0.035 ~ 570 1/s, and RK4's error on that
    mode at 1 ms (h lambda = 0.57) alone is ~1e-9.
    """
    config = ExperimentConfig(
        duration=2.0, loop="continuous", exact_start=True, plant=PlantConfig(dt=2.5e-4)
    )
    experiment = paper_experiment(config)
    return experiment, experiment.run()


def test_exact_start_stays_exact_in_continuous_mode(exact_continuous):
    experiment, result = exact_continuous
    assert result.status == "completed"
    worst = worst_errors(result.arrays)
    assert max(worst.values()) < 1e-8, worst
    for i, name in enumerate(ROBOTS):
        drift = np.abs(result.arrays[f"{name}.theta_hat"] - experiment.theta_true[i]).max()
        assert drift < 1e-8


def test_sampled_errors_shrink_in_proportion_to_the_control_period():
    """Zero-order hold makes the sampled loop first order: halving the period halves the errors.

    Exact, fixed parameters (adaptation would move theta-hat by its own O(h) discretisation);
    measured over t in [1.5, 2] s.
    """
    finals = []
    for period in (1e-3, 5e-4):
        config = ExperimentConfig(
            duration=2.0, exact_start=True, baseline="no_adaptation", control_period=period,
            plant=PlantConfig(dt=period),
        )  # fmt: skip
        arrays = paper_experiment(config).run().arrays
        position, _ = object_errors(arrays)
        late = arrays["t"] >= 1.5
        s_norm = np.linalg.norm(arrays["robot1.s"], axis=1)
        finals.append(
            np.array(
                [
                    position[late].max(),
                    s_norm[late].max(),
                    force_error(arrays, "robot1")[late].max(),
                ]
            )
        )
    ratio = finals[0] / finals[1]
    assert np.all((ratio > 1.8) & (ratio < 2.2)), ratio
    assert finals[0][0] < 1e-4


@pytest.fixture(scope="module")
def offset_exact_parameters():
    """Mode A, exact parameters, the 4.7 initial offsets, continuous loop, 6 s."""
    config = ExperimentConfig(
        duration=6.0, loop="continuous", parameter_scale=1.0, baseline="no_adaptation"
    )
    experiment = paper_experiment(config)
    return experiment, experiment.run()


def test_exact_parameters_converge_from_an_offset(offset_exact_parameters):
    _, result = offset_exact_parameters
    a = result.arrays
    position, orientation = object_errors(a)
    assert position[0] > 0.04  # it did start off
    assert position[-1] < 1e-3 and orientation[-1] < 1e-3
    for name in ROBOTS:
        assert np.linalg.norm(a[f"{name}.s"][-1]) < 1e-3
        assert np.linalg.norm(a[f"{name}.r"][-1]) < 1e-3  # observer converged from ph(0) = 0
        assert np.linalg.norm(a[f"{name}.z"][-1]) < 1e-3
        assert force_error(a, name)[-1] < 1e-3


def test_momentum_invariant_holds_along_a_continuous_run(offset_exact_parameters):
    """sum_i DF_i + 0.7 m_o (xdot_o - xdot_d)_xy = const (theory §4.5)."""
    _, result = offset_exact_parameters
    a = result.arrays
    momentum = a["robot1.DF"] + a["robot2.DF"]
    momentum = (
        momentum + pm.SCALE * pm.BAR_MASS * (a["object.velocity"] - a["object.velocity_d"])[:, :2]
    )
    assert np.abs(momentum - momentum[0]).max() < 1e-6
    assert np.abs(a["robot1.DF"]).max() > 1e-3  # the integrals did move


@pytest.fixture(scope="module")
def adaptive():
    experiment = paper_experiment(ExperimentConfig(duration=6.0))
    return experiment, experiment.run()


def gravity_error(controller, theta, path):
    """RMS over `path` of |G_hat(q) - G(q)|: Y(q, 0) theta is the gravity torque theta predicts."""
    reg, model, data = controller.regressor, controller.model, controller.data
    return np.sqrt(
        np.mean(
            [
                np.sum(
                    (
                        reg(q, np.zeros(model.nv)) @ theta
                        - pin.computeGeneralizedGravity(model, data, q)
                    )
                    ** 2
                )
                for q in path
            ]
        )
    )


def test_adaptive_run_tracks_and_learns(adaptive):
    experiment, result = adaptive
    a = result.arrays
    assert result.status == "completed"
    position, _ = object_errors(a)
    assert position[a["t"] > 4.0].max() < 2e-3
    assert a["residual.position"].max() < 1e-6
    for i, name in enumerate(ROBOTS):
        assert np.abs(a[f"{name}.tau"]).max() < 200  # bounded
        path = [experiment.desired(t)[i].q for t in np.linspace(0, 4, 21)]
        c = experiment.controllers[i]
        before = gravity_error(c, a[f"{name}.theta_hat"][0], path)
        after = gravity_error(c, a[f"{name}.theta_hat"][-1], path)
        assert before > 5.0  # the 43 % error of the nominal start [N m]
        assert after < 0.5 * before, (before, after)


def test_paper_gains_do_not_satisfy_the_sufficient_condition(adaptive):
    """theory §4.7: the suggested gains work but (37) asks for a far larger l."""
    experiment, _ = adaptive
    c = experiment.controllers[0]
    path = [experiment.desired(t)[0].q for t in np.linspace(0, 4, 9)]
    report = check_conditions(
        c.model, c.frame, c.axes, c.gains, path, x_max=0.1, v_r=3, a_max=3, b_max=3
    )
    assert report.holds_36 and not report.holds_37
    assert report.lambda_m == pytest.approx(0.034, abs=0.002)
    assert report.ell_required > 100 * c.gains.ell


def test_mode_b_with_the_papers_literal_forces():
    experiment = paper_experiment(ExperimentConfig(duration=6.0, mode="B", literal_forces=True))
    a = experiment.run().arrays
    theta_d = 2 * np.arctan2(a["object.pose_d"][:, 5], a["object.pose_d"][:, 6])
    literal = 40 * np.column_stack([np.cos(theta_d), np.sin(theta_d)])
    error = np.linalg.norm(a["robot1.wrench"][:, :2] - literal, axis=1)
    assert error[a["t"] > 3.0].max() < 0.1
    assert a["robot1.Dp"][a["t"] > 0.5].max() < 1e-6  # Mode B: the grasp follows its path


def test_desired_signals_are_consistent_with_the_object(paper):
    desired = DesiredSignals(paper, paper_trajectory, 40.0, AlignLastLink((0.0, np.pi)))
    literal = DesiredSignals(paper, paper_trajectory, literal_paper_forces=True)
    forces, smallest_sine = [], 1.0
    for t in np.linspace(0, 4, 81):
        assert desired.object_residual(t) < 1e-10
        assert literal.object_residual(t) > 75  # the literal pair pushes the object with ~80 N
        d = desired(t)
        x_d = paper_trajectory(t).pose
        for i in (0, 1):
            np.testing.assert_allclose(
                pm.end_effector_position(d[i].q, paper.robots[i].base_placement.translation),
                pm.grasp_position(x_d, i + 1),
                atol=1e-12,
            )
            np.testing.assert_allclose(pm.jacobian(d[i].q) @ d[i].dq, d[i].dp, atol=1e-12)
            smallest_sine = min(smallest_sine, abs(np.sin(d[i].q[1])))
        forces.append(d[0].force)
    forces = np.array(forces)
    assert smallest_sine > 0.5
    np.testing.assert_allclose([forces[:, 0].min(), forces[:, 0].max()], [34.75, 40.22], atol=0.01)
    np.testing.assert_allclose([forces[:, 1].min(), forces[:, 1].max()], [-23.67, 16.80], atol=0.01)
    np.testing.assert_allclose(desired(0.0)[0].q, [1.823, -1.791, -0.032], atol=1e-3)
    np.testing.assert_allclose(desired(0.0)[1].q, [0.786, 2.059, 0.296], atol=1e-3)


def single_robot_experiment():
    """One paper robot pinning a fixed point (Mode B, static path): the proof's setting."""
    spec = SceneSpec(
        name="fixed",
        robots=(RobotSpec("robot1", "planar_3r", "tool", posture=(1.8, -1.8, 0.0)),),
        object=ObjectSpec("bar", "planar", position=(1.25, 1.0, 0.0)),
        grasps=(GraspSpec("robot1", "grasp_1"),),
        gravity=(0.0, -9.81, 0.0),
        motion=MotionSpec((0.0, 1.0), ((1.25, 1.0, 0.0), (1.25, 1.0, 0.0))),  # still
    )
    scene = build_scene(spec)
    gains = {"beta": 1.0, "gamma": 0.1, "K": 20.0, "ell": 1300.0, "Gamma": 1.0}
    config = ExperimentConfig(
        duration=0.5, mode="B", loop="continuous", gains=gains, internal_force=0.0,
        object_offset=(0, 0, 0), redundant_offset=0.01, parameter_scale=1.05,
        plant=PlantConfig(dt=1e-4),
    )  # fmt: skip
    return scene_experiment(scene, config)


def test_lyapunov_function_does_not_increase_when_the_conditions_hold():
    """(36)-(37) checked with the bounds the run itself reached; then dV/dt <= 0 (42)."""
    experiment = single_robot_experiment()
    c, g = experiment.controllers[0], experiment.controllers[0].gains
    a = experiment.run().arrays
    x = np.concatenate([a["robot1.s"], a["robot1.r"], a["robot1.DF"]], axis=1)
    dq_r = a["robot1.dq"] - a["robot1.s"]
    qh = a["robot1.q"] - a["robot1.z"]
    a_max = np.linalg.norm((qh - a["robot1.q_d"]) @ g.alpha.T, axis=1).max()  # dq_d = 0
    b_max = (
        np.linalg.norm(a["robot1.Dp"] @ g.beta.T, axis=1)
        + np.linalg.norm(a["robot1.DF"] @ g.gamma.T, axis=1)
    ).max()
    report = check_conditions(
        c.model, c.frame, c.axes, g, list(a["robot1.q"][::50]),
        x_max=np.linalg.norm(x, axis=1).max(), v_r=np.linalg.norm(dq_r, axis=1).max(),
        a_max=a_max, b_max=b_max,
    )  # fmt: skip
    assert report.holds, str(report)
    V = a["robot1.V"]
    assert V[0] > 1e-4
    assert np.max(np.diff(V)) < 1e-9 * V[0]
    assert V[-1] < 0.9 * V[0]


def test_sampled_loop_converges_to_the_continuous_loop():
    """The sampled controller's run approaches the continuous one at order 1 in the period."""
    base = ExperimentConfig(duration=1.0, parameter_scale=1.0, baseline="no_adaptation")
    reference = paper_experiment(replace(base, loop="continuous")).run().arrays
    gaps = []
    for period in (1e-3, 5e-4):
        config = replace(base, control_period=period, plant=PlantConfig(dt=period))
        arrays = paper_experiment(config).run().arrays
        step = int(round(1e-3 / period))
        gap = arrays["object.pose"][::step, :2] - reference["object.pose"][:, :2]
        gaps.append(np.abs(gap).max())
    assert gaps[0] < 5e-3
    assert 1.8 < gaps[0] / gaps[1] < 2.2, gaps


def test_a_second_urdf_can_be_the_controllers_belief(tmp_path):
    """A nominal (unscaled) URDF as belief gives the same theta_hat(0) as the 1/0.7 scale."""
    from coop_pin.resources import shipped_urdf

    text = shipped_urdf("planar_3r").read_text()
    nominal = text.replace('value="1.4"', 'value="2.0"').replace('value="2.1"', 'value="3.0"')
    nominal = nominal.replace('izz="0.035"', 'izz="0.05"')
    path = tmp_path / "nominal_3r.urdf"
    path.write_text(nominal)
    by_file = paper_experiment(ExperimentConfig(duration=0.1, belief_sources=(str(path),) * 2))
    by_scale = paper_experiment(ExperimentConfig(duration=0.1))
    for a, b in zip(by_file.controllers, by_scale.controllers, strict=True):
        np.testing.assert_allclose(a.theta_hat_0, b.theta_hat_0, atol=1e-12)
    assert not np.allclose(by_file.controllers[0].theta_hat_0, by_file.theta_true[0])


def test_adaptation_gain_scale_zero_is_the_non_adaptive_baseline():
    config = ExperimentConfig(duration=0.2)
    scaled = paper_experiment(replace(config, adaptation_gain_scale=0.0)).run().arrays
    baseline = paper_experiment(replace(config, baseline="no_adaptation")).run().arrays
    adaptive = paper_experiment(config).run().arrays
    assert np.array_equal(scaled["robot1.tau"], baseline["robot1.tau"])
    assert not np.array_equal(adaptive["robot1.theta_hat"][-1], adaptive["robot1.theta_hat"][0])
    assert np.array_equal(scaled["robot1.theta_hat"][-1], scaled["robot1.theta_hat"][0])
    with pytest.raises(SceneError, match="adaptation_gain_scale: must be >= 0"):
        ExperimentConfig(adaptation_gain_scale=-1.0)
