"""The Pinocchio models of the paper scene equal the closed forms of theory §4.1-4.2."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import paper_model as pm

N_STATES = 100
TOL = 1e-10
LWA = pin.LOCAL_WORLD_ALIGNED


def random_states(rng, n=N_STATES):
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 2, 3)


@pytest.fixture(params=[0, 1], ids=["robot1", "robot2"])
def robot(request, paper):
    return paper.robots[request.param]


def test_mass_coriolis_gravity_equal_closed_forms(robot, rng):
    model, data = robot.model, robot.model.createData()
    for q, dq in random_states(rng):
        np.testing.assert_allclose(pin.crba(model, data, q), pm.mass_matrix(q), atol=TOL)
        C = pin.computeCoriolisMatrix(model, data, q, dq)
        np.testing.assert_allclose(C, pm.coriolis_matrix(q, dq), atol=TOL)
        G = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(G, pm.gravity_torque(q), atol=TOL)


def test_end_effector_position_jacobian_and_time_derivative(robot, rng):
    model, data = robot.model, robot.model.createData()
    base = robot.base_placement.translation
    f = robot.grasp_frame_id
    for q, dq in random_states(rng):
        pin.computeJointJacobians(model, data, q)
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        pin.updateFramePlacements(model, data)
        position = data.oMf[f].translation
        np.testing.assert_allclose(position[:2], pm.end_effector_position(q, base), atol=TOL)
        assert abs(position[2]) < TOL
        J = pin.getFrameJacobian(model, data, f, LWA)
        np.testing.assert_allclose(J[:2], pm.jacobian(q), atol=TOL)
        Jdot = pin.getFrameJacobianTimeVariation(model, data, f, LWA)
        np.testing.assert_allclose(Jdot[:2], pm.jacobian_time_derivative(q, dq), atol=TOL)


def test_jacobian_time_derivative_matches_finite_differences(robot, rng):
    model, data = robot.model, robot.model.createData()
    f, h = robot.grasp_frame_id, 1e-6
    for q, dq in random_states(rng, 20):

        def jac(qq):
            pin.computeJointJacobians(model, data, qq)
            pin.updateFramePlacements(model, data)
            return pin.getFrameJacobian(model, data, f, LWA).copy()

        fd = (jac(pin.integrate(model, q, h * dq)) - jac(pin.integrate(model, q, -h * dq))) / (
            2 * h
        )
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        Jdot = pin.getFrameJacobianTimeVariation(model, data, f, LWA)
        np.testing.assert_allclose(Jdot, fd, atol=1e-8)


def test_mdot_minus_two_c_is_skew_and_c_is_symmetric_in_its_arguments(robot, rng):
    model, data = robot.model, robot.model.createData()
    h = 1e-6
    for q, dq in random_states(rng, 30):
        Mp = pin.crba(model, data, pin.integrate(model, q, h * dq)).copy()
        Mm = pin.crba(model, data, pin.integrate(model, q, -h * dq)).copy()
        dM = (Mp - Mm) / (2 * h)
        C = pin.computeCoriolisMatrix(model, data, q, dq)
        N = dM - 2 * C
        np.testing.assert_allclose(N + N.T, 0, atol=1e-8)
        a, b = rng.normal(size=3), rng.normal(size=3)
        Ca_b = pin.computeCoriolisMatrix(model, data, q, a) @ b
        Cb_a = pin.computeCoriolisMatrix(model, data, q, b) @ a
        np.testing.assert_allclose(Ca_b, Cb_a, atol=TOL)


def planar_world_velocity_map(theta):
    """v (planar joint, body axes) = T xdot_o (world): T = blockdiag(R(theta)', 1)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("robot_number", [1, 2])
def test_object_grasp_maps_equal_closed_forms(paper, rng, robot_number):
    obj = paper.object
    model, data = obj.model, obj.model.createData()
    f = obj.frame_id(f"grasp_{robot_number}")
    for _ in range(N_STATES):
        x_o = np.array([rng.uniform(0, 2), rng.uniform(0, 2), rng.uniform(-np.pi, np.pi)])
        dx_o = rng.normal(0, 1, 3)
        q = np.array([x_o[0], x_o[1], np.cos(x_o[2]), np.sin(x_o[2])])
        T = planar_world_velocity_map(x_o[2])
        v = T @ dx_o
        # body-axes acceleration that corresponds to zero world acceleration: -w x v_body
        a = np.array([dx_o[2] * v[1], -dx_o[2] * v[0], 0.0])
        pin.forwardKinematics(model, data, q, v, a)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        psi = data.oMf[f].translation[:2]
        np.testing.assert_allclose(psi, pm.grasp_position(x_o, robot_number), atol=TOL)
        A = pin.getFrameJacobian(model, data, f, LWA)[:2] @ T
        np.testing.assert_allclose(A, pm.grasp_map(x_o, robot_number), atol=TOL)
        drift = pin.getFrameClassicalAcceleration(model, data, f, LWA).linear[:2]
        np.testing.assert_allclose(drift, pm.grasp_map_drift(x_o, dx_o, robot_number), atol=TOL)


def test_object_mass_matrix_and_gravity(paper):
    model, data = paper.object.model, paper.object.model.createData()
    q = np.array([1.0, 1.0, 1.0, 0.0])
    np.testing.assert_allclose(pin.crba(model, data, q), pm.object_mass_matrix(), atol=TOL)
    g = pin.computeGeneralizedGravity(model, data, q)
    np.testing.assert_allclose(g, pm.object_gravity(), atol=TOL)


def test_paper_regressor_reproduces_coriolis_friction_gravity(robot, rng):
    model, data = robot.model, robot.model.createData()
    for q, u in random_states(rng):
        C = pin.computeCoriolisMatrix(model, data, q, u)
        G = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(pm.regressor(q, u) @ pm.THETA_TRUE, C @ u + G, atol=1e-9)
    assert np.allclose(pm.THETA_NOMINAL[:3] / pm.THETA_TRUE[:3], 1 / 0.7)
