"""Pinocchio's joint torque regressor and its reduction to base parameters."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import paper_model as pm
from coop_pin.control.regressor import TIE, find_base_parameters, inertial_parameters, pivoted_qr


@pytest.fixture(params=["paper", "panda"])
def robot(request, paper, panda_pair):
    return paper.robots[0] if request.param == "paper" else panda_pair.robots[0]


def random_state(model, rng):
    q = pin.randomConfiguration(model, -np.pi * np.ones(model.nq), np.pi * np.ones(model.nq))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def test_regressor_at_zero_acceleration_is_coriolis_plus_gravity(robot, rng):
    model, data = robot.model, robot.model.createData()
    theta = inertial_parameters(model)
    for _ in range(50):
        q, v, _ = random_state(model, rng)
        Y = pin.computeJointTorqueRegressor(model, data, q, v, np.zeros(model.nv))
        C = pin.computeCoriolisMatrix(model, data, q, v)
        G = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(Y @ theta, C @ v + G, atol=1e-9)


def test_base_parameters_reproduce_the_full_dynamics_with_fewer_columns(robot, rng):
    model, data = robot.model, robot.model.createData()
    theta = inertial_parameters(model)
    base = find_base_parameters(model)
    assert base.size < theta.size
    theta_base = base.base_parameters(theta)
    for _ in range(50):
        q, v, a = random_state(model, rng)
        Y = pin.computeJointTorqueRegressor(model, data, q, v, a)
        tau = pin.rnea(model, data, q, v, a)
        np.testing.assert_allclose(Y[:, base.independent] @ theta_base, tau, atol=1e-8)


def test_planar_3r_has_nine_base_inertial_parameters(paper):
    assert find_base_parameters(paper.robots[0].model).size == 9
    assert find_base_parameters(paper.robots[0].model, with_acceleration=False).size == 6


def test_base_regressor_spans_the_paper_closed_form_regressor(paper, rng):
    """The paper's C and G columns, tied as physics ties them (th_G2 = g th_C), lie in our span.

    The paper treats th_C and th_G2 as independent (Assumption 3); physically both are a2, so the
    physically consistent directions are Y_C + g Y_G2 and Y_G1.
    """
    model, data = paper.robots[0].model, paper.robots[0].model.createData()
    base = find_base_parameters(model, with_acceleration=False)
    ours, theirs = [], []
    for _ in range(40):
        q, u, _ = random_state(model, rng)
        Y = pin.computeJointTorqueRegressor(model, data, q, u, np.zeros(3))
        ours.append(Y[:, base.independent])
        Yp = pm.regressor(q, u)
        theirs.append(np.column_stack([Yp[:, 0] + pm.GRAVITY * Yp[:, 2], Yp[:, 1]]))
    ours, theirs = np.vstack(ours), np.vstack(theirs)
    coefficients = np.linalg.lstsq(ours, theirs, rcond=None)[0]
    np.testing.assert_allclose(ours @ coefficients, theirs, atol=1e-9)


def test_nominal_base_parameters_give_the_paper_nominal_torques(paper, rng):
    """theta-hat(0) = nominal (true / 0.7) means the same torques in both parametrizations."""
    model, data = paper.robots[0].model, paper.robots[0].model.createData()
    base = find_base_parameters(model, with_acceleration=False)
    theta_nominal = base.base_parameters(inertial_parameters(model) / pm.SCALE)
    for _ in range(40):
        q, u, _ = random_state(model, rng)
        Y = pin.computeJointTorqueRegressor(model, data, q, u, np.zeros(3))
        expected = pm.regressor(q, u) @ pm.THETA_NOMINAL
        np.testing.assert_allclose(Y[:, base.independent] @ theta_nominal, expected, atol=1e-9)


def test_pivoted_qr_is_lapacks_on_a_matrix_without_near_ties(rng):
    """Same pivots and |R_jj| as LAPACK's geqp3 (scipy) where no two column norms are close."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    A = rng.normal(size=(40, 12)) * np.geomspace(1.0, 1e-3, 12)  # well separated norms
    A[:, 7] = 2.0 * A[:, 1] - A[:, 4]  # a dependent column: rank 11
    perm, diag = pivoted_qr(A)
    _, r, lapack_perm = scipy_linalg.qr(A, mode="economic", pivoting=True)
    np.testing.assert_array_equal(perm[:11], lapack_perm[:11])
    np.testing.assert_allclose(diag[:11], np.abs(np.diag(r))[:11], rtol=1e-12)
    assert diag[11] < 1e-14 * diag[0]


def test_pivoted_qr_factors_a_and_breaks_ties_by_column_order(rng):
    """R_jj non-increasing, prod |R_jj| = |det| of the square case, and tied columns: the first."""
    A = rng.normal(size=(9, 9))
    perm, diag = pivoted_qr(A)
    assert np.all(np.diff(diag) <= 1e-12 * diag[0])
    np.testing.assert_allclose(np.prod(diag), abs(np.linalg.det(A)), rtol=1e-10)
    assert sorted(perm) == list(range(9))
    B = rng.normal(size=(20, 2))
    B[:, 1] *= 10 * np.linalg.norm(B[:, 0]) / np.linalg.norm(B[:, 1])  # column 1's norm largest
    tied = np.column_stack([B[:, 0], B[:, 1], B[:, 1] * (1 + 0.1 * TIE), -B[:, 1], 0 * B[:, 0]])
    perm, diag = pivoted_qr(tied)
    assert perm[0] == 1 and perm[1] == 0  # the lowest of three tied columns, then the rest
    assert diag[2] < 1e-13 * diag[0] and diag[-1] == 0.0


def test_the_base_is_the_regressors_rank_on_every_robot(robot):
    """The base has exactly the stacked regressor's rank (SVD), and its columns are independent."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(3)
    for with_acceleration in (False, True):
        base = find_base_parameters(model, with_acceleration=with_acceleration)
        rows = []
        for _ in range(60):  # seeded states (pin.randomConfiguration draws from C++'s generator)
            q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
            v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
            a = a if with_acceleration else np.zeros(model.nv)
            rows.append(pin.computeJointTorqueRegressor(model, data, q, v, a).copy())
        stacked = np.vstack(rows)
        singular = np.linalg.svd(stacked, compute_uv=False)
        assert base.size == int(np.sum(singular > 1e-9 * singular[0]))
        chosen = np.linalg.svd(stacked[:, base.independent], compute_uv=False)
        assert chosen[-1] > 1e-6 * chosen[0]
