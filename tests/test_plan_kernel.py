"""The plan's compiled solves (`desired/_plan_kernel.pyx`) against numpy, and the plan on each."""

import copy
import pickle

import numpy as np
import pytest

from coop_pin.desired import signals
from coop_pin.desired.signals import DesiredPathError
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.kernels import plan_kernel
from coop_pin.scene import build_scene, panda_pair_scene

KERNEL = plan_kernel()
needs_kernel = pytest.mark.skipif(
    KERNEL is None, reason="the plan kernel is not built (COOP_PIN_PURE_PYTHON or no compiler)"
)


def spd(rng, n, shift=0.1):
    """A random symmetric positive definite n x n matrix."""
    A = rng.normal(size=(n, n))
    return A @ A.T + shift * np.eye(n)


@needs_kernel
@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 14])
def test_the_compiled_solve_is_numpys_to_rounding(rng, n):
    """LU with partial pivoting: A x = b to the rounding of A's condition, as LAPACK's."""
    for _ in range(20):
        A, b = rng.normal(size=(n, n)), rng.normal(size=n)
        x, want = KERNEL.solve(A, b), np.linalg.solve(A, b)
        bound = 1e-15 * np.linalg.cond(A) * np.abs(want).max() * 10 * n
        np.testing.assert_allclose(x, want, rtol=0, atol=bound)
        np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-13 * np.abs(A).sum(axis=1).max())
    swapped = np.array([[0.0, 2.0], [3.0, 1.0]])  # needs the row swap: a zero first pivot
    np.testing.assert_allclose(KERNEL.solve(swapped, np.array([4.0, 5.0])), [1.0, 2.0])


@needs_kernel
def test_the_compiled_solve_refuses_a_singular_matrix_as_numpy_does():
    rank_two = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]])  # exact zero pivot
    for singular in (np.zeros((3, 3)), rank_two):
        with pytest.raises(np.linalg.LinAlgError, match="Singular"):
            KERNEL.solve(singular, np.ones(3))
        with pytest.raises(np.linalg.LinAlgError, match="Singular"):
            np.linalg.solve(singular, np.ones(3))


@needs_kernel
@pytest.mark.parametrize("n", [1, 2, 4, 7, 12])
def test_the_compiled_cholesky_solve_and_test_are_numpys(rng, n):
    for _ in range(20):
        A, b = spd(rng, n), rng.normal(size=n)
        assert KERNEL.positive_definite(A)
        np.testing.assert_allclose(
            KERNEL.spd_solve(A, b), np.linalg.solve(A, b),
            rtol=0, atol=1e-14 * np.linalg.cond(A) * np.abs(np.linalg.solve(A, b)).max() * n,
        )  # fmt: skip
    indefinite = spd(rng, n) - (np.linalg.eigvalsh(spd(rng, n)).max() + 50.0) * np.eye(n)
    semidefinite = np.ones((n, n)) if n > 1 else np.zeros((1, 1))
    for A in (indefinite, semidefinite, np.full((n, n), np.nan)):
        assert not KERNEL.positive_definite(A)
        assert KERNEL.spd_solve(A, np.ones(n)) is None
        assert not signals._positive_definite_numpy(A)
        assert signals._spd_solve_numpy(A, np.ones(n)) is None


@needs_kernel
def test_a_nan_or_infinite_matrix_is_refused_alike_by_both_forms():
    """Not finite: no positive definite matrix, no SPD solve; a NaN pivot is a singular one."""
    bad = [
        np.array([[np.nan]]), np.array([[np.inf]]), np.diag([1.0, np.inf]),
        np.array([[np.nan, 1.0], [1.0, 1.0]]), np.array([[2.0, 1.0], [1.0, np.nan]]),
    ]  # fmt: skip
    for A in bad:
        b = np.ones(len(A))
        assert not KERNEL.positive_definite(A) and not signals._positive_definite_numpy(A)
        assert KERNEL.spd_solve(A, b) is None and signals._spd_solve_numpy(A, b) is None
    for A in (bad[0], bad[3], bad[4]):
        for solve in (KERNEL.solve, signals._square_solve_numpy):
            with pytest.raises(np.linalg.LinAlgError, match="Singular"):
                solve(A, np.ones(len(A)))


@needs_kernel
def test_the_compiled_solves_refuse_what_they_cannot_read():
    A, b = np.eye(3), np.ones(3)
    with pytest.raises(TypeError, match="numpy array"):
        KERNEL.solve(A.tolist(), b)
    with pytest.raises(ValueError, match="3 x 3"):
        KERNEL.solve(np.eye(4), b)
    with pytest.raises(ValueError, match="C-contiguous"):
        KERNEL.solve(np.asfortranarray(np.arange(9.0).reshape(3, 3)), b)
    with pytest.raises(ValueError, match="float64"):
        KERNEL.spd_solve(A, np.ones(3, dtype=np.int64))
    with pytest.raises(ValueError, match="square"):
        KERNEL.positive_definite(np.ones(3))
    with pytest.raises(TypeError, match="numpy array"):
        KERNEL.positive_definite(A.tolist())


@pytest.fixture(params=["paper", "panda_pair"])
def experiment(request):
    if request.param == "paper":
        return paper_experiment(ExperimentConfig(duration=1.0))
    return scene_experiment(build_scene(panda_pair_scene()), ExperimentConfig(duration=1.0))


@needs_kernel
def test_the_desired_signals_are_the_same_with_numpys_solves(experiment, monkeypatch):
    """Every field of the signals at 50 instants, compiled solves against numpy's."""
    times = np.linspace(0.0, 1.0, 51)
    compiled_desired = experiment.desired.fresh()
    compiled = [compiled_desired(t) for t in times]
    monkeypatch.setattr(signals, "_square_solve", signals._square_solve_numpy)
    monkeypatch.setattr(signals, "_positive_definite", signals._positive_definite_numpy)
    monkeypatch.setattr(signals, "_spd_solve", signals._spd_solve_numpy)
    numpy_desired = experiment.desired.fresh()
    for t, row in zip(times, compiled, strict=True):
        for got, want in zip(row, numpy_desired(t), strict=True):
            np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-13)
            np.testing.assert_allclose(got.dq, want.dq, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.ddq, want.ddq, rtol=0, atol=1e-10)
            np.testing.assert_allclose(got.force, want.force, rtol=0, atol=1e-10)
            np.testing.assert_array_equal(got.target.translation, want.target.translation)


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
