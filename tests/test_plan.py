"""The desired signals tabulated before a run: the same signals, the same run, errors up front."""

import copy
import pickle
import re
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.app.run import run_experiment
from coop_pin.desired import signals
from coop_pin.desired.signals import DesiredPathError
from coop_pin.desired.table import tabulate
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.scene import build_scene, panda_pair_scene, paper_scene
from coop_pin.scene.spec import MotionSpec
from coop_pin.simulate import simulate_sampled


def test_plan_rows_are_the_desired_signals_of_their_instants():
    experiment = paper_experiment(ExperimentConfig(duration=0.5))
    times = np.arange(0.0, 0.5, 0.05)
    plan = tabulate(experiment.desired.fresh(), times)
    probe = experiment.desired.fresh()
    for k, t in enumerate(times):
        for got, want in zip(plan.row(k), probe(t), strict=True):
            np.testing.assert_allclose(got.q, want.q, atol=1e-12)
            np.testing.assert_allclose(got.ddq, want.ddq, atol=1e-9)
            np.testing.assert_allclose(got.force, want.force, atol=1e-12)
            np.testing.assert_allclose(got.target.rotation, want.target.rotation, atol=1e-15)
            np.testing.assert_allclose(got.target.translation, want.target.translation, atol=1e-15)
        for robot, got in zip(experiment.scene.robots, plan.row(k), strict=True):
            # the desired joint motion follows the grasp path: J(q_d) dq_d = dp_d (3)
            data = robot.model.createData()
            pin.computeJointJacobians(robot.model, data, got.q)
            J = pin.getFrameJacobian(
                robot.model, data, robot.grasp_frame_id, pin.LOCAL_WORLD_ALIGNED
            )
            np.testing.assert_allclose(J[:2] @ got.dq, got.dp, atol=1e-12)
        pose = probe.object_motion(t).q
        np.testing.assert_allclose(plan.object_reference[k, :2], pose[:2], atol=1e-15)


def test_a_run_on_the_plan_is_the_run_without_it():
    config = ExperimentConfig(duration=0.2)
    with_plan = paper_experiment(config)
    result = with_plan.run(plan=with_plan.plan())
    without = paper_experiment(config).run()
    assert result.status == without.status == "completed"
    for name, array in without.arrays.items():
        assert np.array_equal(result.arrays[name], array), name


def out_of_reach_experiment():
    spec = replace(
        paper_scene(),
        name="reach",
        motion=MotionSpec(times=(0.0, 2.0), poses=((1.25, 1.0, 0.0), (4.0, 1.0, 0.0))),
    )
    return scene_experiment(build_scene(spec), ExperimentConfig(duration=2.0))


def test_a_path_out_of_reach_is_reported_before_the_run(tmp_path):
    experiment = out_of_reach_experiment()
    with pytest.raises(DesiredPathError) as error:
        run_experiment(experiment, tmp_path / "run", plots=False)
    message = str(error.value)
    pattern = r"robot 'robot1': the desired path (leaves its workspace|is singular) at t = "
    assert re.match(pattern, message), message
    t = float(re.search(r"t = ([0-9.]+) s", message).group(1))
    assert 0.2 < t < 2.0
    assert experiment.plant.t == 0.0 and not (tmp_path / "run").exists()  # nothing simulated
    with pytest.raises(DesiredPathError) as in_plan:
        experiment.plan(exact=True)  # every 1 ms: the same place, to the knots' 20 ms step
    exact = float(re.search(r"t = ([0-9.]+) s", str(in_plan.value)).group(1))
    assert exact <= t <= exact + 0.02


def test_a_run_without_a_plan_reports_a_path_out_of_reach_before_simulating():
    experiment = out_of_reach_experiment()
    with pytest.raises(DesiredPathError, match="robot 'robot1': the desired path"):
        experiment.run()  # it plans first
    assert experiment.plant.t == 0.0


def test_a_path_error_during_a_run_keeps_the_log():
    e = out_of_reach_experiment()  # no plan: the sampled loop meets the error itself
    c = e.config
    result = simulate_sampled(e.plant, e.controllers, e.desired, c.duration, c.control_period)
    assert result.status == "failed" and "robot 'robot1'" in result.message
    assert 100 < result.arrays["t"].size < 2001 and np.all(np.isfinite(result.arrays["robot1.q"]))


# The knots' small dense solves (`desired.signals`): LAPACK through numpy, NaN refused


def spd(rng, n, shift=0.1):
    """A random symmetric positive definite n x n matrix."""
    A = rng.normal(size=(n, n))
    return A @ A.T + shift * np.eye(n)


@pytest.mark.parametrize("n", [1, 2, 4, 7, 12])
def test_the_cholesky_solve_and_test_refuse_what_is_not_positive_definite(rng, n):
    for _ in range(20):
        A, b = spd(rng, n), rng.normal(size=n)
        assert signals._positive_definite(A)
        np.testing.assert_allclose(
            signals._spd_solve(A, b), np.linalg.solve(A, b),
            rtol=0, atol=1e-14 * np.linalg.cond(A) * np.abs(np.linalg.solve(A, b)).max() * n,
        )  # fmt: skip
    indefinite = spd(rng, n) - (np.linalg.eigvalsh(spd(rng, n)).max() + 50.0) * np.eye(n)
    semidefinite = np.ones((n, n)) if n > 1 else np.zeros((1, 1))
    for A in (indefinite, semidefinite, np.full((n, n), np.nan)):
        assert not signals._positive_definite(A)
        assert signals._spd_solve(A, np.ones(n)) is None


def test_a_singular_or_nan_matrix_is_refused_by_the_solves():
    """Not finite: no positive definite matrix, no SPD solve; a NaN pivot is a singular one."""
    bad = [
        np.array([[np.nan]]), np.array([[np.inf]]), np.diag([1.0, np.inf]),
        np.array([[np.nan, 1.0], [1.0, 1.0]]), np.array([[2.0, 1.0], [1.0, np.nan]]),
    ]  # fmt: skip
    for A in bad:
        b = np.ones(len(A))
        assert not signals._positive_definite(A) and signals._spd_solve(A, b) is None
    rank_two = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]])  # exact zero pivot
    for A in (bad[0], bad[3], bad[4], np.zeros((3, 3)), rank_two):
        with pytest.raises(np.linalg.LinAlgError, match="Singular"):
            signals._square_solve(A, np.ones(len(A)))


@pytest.fixture(params=["paper", "panda_pair"])
def experiment(request):
    if request.param == "paper":
        return paper_experiment(ExperimentConfig(duration=1.0))
    return scene_experiment(build_scene(panda_pair_scene()), ExperimentConfig(duration=1.0))


def test_a_singular_joint_system_is_a_path_error_naming_the_robot_and_time(experiment):
    desired = experiment.desired.fresh()
    robot = experiment.scene.robots[0]
    singular = np.zeros((robot.nq, robot.nq))
    with pytest.raises(DesiredPathError, match=rf"robot '{robot.name}'.*singular at t = 0.250 s"):
        desired._solve(0, 0.25, singular, np.ones(robot.nq))


def test_a_copy_of_the_desired_signals_solves_as_the_original(experiment):
    """A deep copy or a pickled copy has Pinocchio data of its own, and solves with it."""
    original = experiment.desired.fresh()
    original(0.1)
    copies = [copy.deepcopy(original), pickle.loads(pickle.dumps(original))]
    want = original(0.5)
    for duplicate in copies:
        for got, expected in zip(duplicate(0.5), want, strict=True):
            np.testing.assert_array_equal(got.q, expected.q)
            np.testing.assert_array_equal(got.ddq, expected.ddq)
