"""Pinocchio's joint torque regressor and its reduction to base parameters."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import paper_model as pm
from coop_pin.control.regressor import find_base_parameters, inertial_parameters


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
