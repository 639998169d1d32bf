"""The pieces of the paper's law, equation by equation (theory §6, items 3-4, 13)."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import paper_model as pm
from coop_pin.control import adaptation
from coop_pin.control.gains import GainError, Gains
from coop_pin.control.observer import observer_momentum_rate, observer_output
from coop_pin.control.projector import SingularConstraint, projector
from coop_pin.control.reference import reference

LWA = pin.LOCAL_WORLD_ALIGNED


@pytest.fixture()
def robot(paper):
    return paper.robots[0]


def jacobians(robot, q, v):
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, robot.grasp_frame_id, LWA)[:2]
    Jdot = pin.getFrameJacobianTimeVariation(model, data, robot.grasp_frame_id, LWA)[:2]
    return J, Jdot, data.oMf[robot.grasp_frame_id].translation[:2].copy()


def random_q(rng):
    q = rng.uniform(-np.pi, np.pi, 3)
    q[1] = rng.choice([-1, 1]) * rng.uniform(0.4, 2.7)  # away from the elbow singularity
    return q


def test_projector_facts_and_the_paper_closed_form(robot, rng):
    for _ in range(50):
        q, v = random_q(rng), rng.normal(size=3)
        J, Jdot, _ = jacobians(robot, q, v)
        P = projector(J, Jdot)
        np.testing.assert_allclose(J @ P.null, 0, atol=1e-12)
        np.testing.assert_allclose(P.null, P.null.T, atol=1e-12)
        np.testing.assert_allclose(P.null @ P.null, P.null, atol=1e-12)
        np.testing.assert_allclose(J @ P.pinv, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(P.null, np.diag([0, 0, 1.0]), atol=1e-12)  # 4.2: Q constant
        np.testing.assert_allclose(P.null_dot, 0, atol=1e-12)
        J2, J2dot = pm.jacobian(q)[:, :2], pm.jacobian_time_derivative(q, v)[:, :2]
        J2inv = np.linalg.inv(J2)
        np.testing.assert_allclose(P.pinv_dot[:2], -J2inv @ J2dot @ J2inv, atol=1e-10)
        np.testing.assert_allclose(P.pinv_dot[2], 0, atol=1e-12)


def test_pinv_dot_matches_finite_differences(rng):
    for _ in range(20):
        J, Jdot, h = rng.normal(size=(3, 6)), rng.normal(size=(3, 6)), 1e-6
        P = projector(J, Jdot)
        plus, minus = projector(J + h * Jdot, Jdot), projector(J - h * Jdot, Jdot)
        np.testing.assert_allclose(P.pinv_dot, (plus.pinv - minus.pinv) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(P.null_dot, (plus.null - minus.null) / (2 * h), atol=1e-7)


def test_singular_jacobian_is_reported():
    with pytest.raises(SingularConstraint, match="J J' is not positive definite"):
        projector(np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]), np.zeros((2, 3)))


def law_signals(robot, rng, gains):
    """Random states and desired signals, plus the time derivatives a trajectory would have."""
    q, dq, qh, ph = random_q(rng), rng.normal(size=3), None, rng.normal(size=3)
    qh = q + 0.1 * rng.normal(size=3)
    signals = {
        "q": q, "dq": dq, "qh": qh, "ph": ph, "q_d": q + 0.1 * rng.normal(size=3),
        "dq_d": rng.normal(size=3), "ddq_d": rng.normal(size=3), "p_d": None,
        "dp_d": rng.normal(size=2), "ddp_d": rng.normal(size=2), "DF": rng.normal(size=2),
        "Dlam": rng.normal(size=2),
    }  # fmt: skip
    _, _, p = jacobians(robot, q, dq)
    signals["p_d"] = p + 0.05 * rng.normal(size=2)
    return signals


def evaluate(robot, gains, x, velocity_for_rates):
    """dq_r (11) and the reference acceleration (17) with Jdot etc. at `velocity_for_rates`."""
    J, Jdot, p = jacobians(robot, x["q"], velocity_for_rates)
    obs = observer_output(x["q"], x["qh"], x["ph"], gains.Lambda, gains.ell)
    P = projector(J, Jdot)
    ref = reference(
        P, J, x["qh"], obs.qh_dot, velocity_for_rates, x["q_d"], x["dq_d"], x["ddq_d"],
        p - x["p_d"], x["dp_d"], x["ddp_d"], x["DF"], x["Dlam"],
        gains.alpha, gains.beta, gains.gamma,
    )  # fmt: skip
    return ref, obs, P, J, p


@pytest.fixture()
def gains():
    return Gains.build(
        3, 2, 9, alpha=[5, 4, 3], beta=[10, 7], gamma=[0.02, 0.05], Lambda=[30, 20, 25],
        Gamma=1.0,
    )  # fmt: skip


def test_identity_12_s_in_terms_of_the_errors(robot, rng, gains):
    for _ in range(50):
        x = law_signals(robot, rng, gains)
        obs = observer_output(x["q"], x["qh"], x["ph"], gains.Lambda, gains.ell)
        ref, _, P, J, p = evaluate(robot, gains, x, obs.dq_o)
        s = x["dq"] - ref.dq_r
        qt, z, Dp = x["q"] - x["q_d"], x["q"] - x["qh"], p - x["p_d"]
        dDp = J @ x["dq"] - x["dp_d"]
        expected = P.null @ (x["dq"] - x["dq_d"] + gains.alpha @ (qt - z)) + P.pinv @ (
            dDp + gains.beta @ Dp - gains.gamma @ x["DF"]
        )
        np.testing.assert_allclose(s, expected, atol=1e-12)


def test_identity_14_r_is_zdot_plus_lambda_z(robot, rng, gains):
    for _ in range(50):
        x = law_signals(robot, rng, gains)
        obs = observer_output(x["q"], x["qh"], x["ph"], gains.Lambda, gains.ell)
        zdot = x["dq"] - obs.qh_dot
        np.testing.assert_allclose(x["dq"] - obs.dq_o, zdot + gains.Lambda @ obs.z, atol=1e-12)


def test_identities_19_20_the_computable_acceleration_differs_by_e_of_r(robot, rng, gains):
    for _ in range(50):
        x = law_signals(robot, rng, gains)
        obs = observer_output(x["q"], x["qh"], x["ph"], gains.Lambda, gains.ell)
        hat, _, _, J, p = evaluate(robot, gains, x, obs.dq_o)
        true, _, _, _, _ = evaluate(robot, gains, x, x["dq"])
        r = x["dq"] - obs.dq_o
        _, Jdot_r, _ = jacobians(robot, x["q"], r)
        Pr = projector(J, Jdot_r)
        a = x["dq_d"] - gains.alpha @ (x["qh"] - x["q_d"])
        b = x["dp_d"] - gains.beta @ (p - x["p_d"]) + gains.gamma @ x["DF"]
        e = -Pr.null_dot @ a - Pr.pinv_dot @ b + Pr.pinv @ gains.beta @ J @ r
        np.testing.assert_allclose(hat.ddq_r_hat - true.ddq_r_hat, e, atol=1e-11)


def test_equation_16_is_the_time_derivative_of_the_reference_velocity(robot, rng, gains):
    """Move every signal along its derivative; a central difference of dq_r gives (16)."""
    for _ in range(20):
        x = law_signals(robot, rng, gains)
        obs = observer_output(x["q"], x["qh"], x["ph"], gains.Lambda, gains.ell)
        true, _, _, _, _ = evaluate(robot, gains, x, x["dq"])

        def at(h, x=x, obs=obs):
            y = dict(x)
            y["q"] = x["q"] + h * x["dq"]
            y["qh"] = x["qh"] + h * obs.qh_dot
            y["q_d"], y["dq_d"] = x["q_d"] + h * x["dq_d"], x["dq_d"] + h * x["ddq_d"]
            y["p_d"], y["dp_d"] = x["p_d"] + h * x["dp_d"], x["dp_d"] + h * x["ddp_d"]
            y["DF"] = x["DF"] + h * x["Dlam"]
            return evaluate(robot, gains, y, y["dq"])[0].dq_r

        h = 1e-6
        np.testing.assert_allclose((at(h) - at(-h)) / (2 * h), true.ddq_r_hat, atol=1e-6)


def test_identity_26_sdot_in_terms_of_rdot(robot, rng, gains):
    model, data = robot.model, robot.model.createData()
    for _ in range(50):
        x = law_signals(robot, rng, gains)
        obs = observer_output(x["q"], x["qh"], x["ph"], gains.Lambda, gains.ell)
        hat, _, _, J, _ = evaluate(robot, gains, x, obs.dq_o)
        true, _, _, _, _ = evaluate(robot, gains, x, x["dq"])
        Minv_Jt = np.linalg.solve(pin.crba(model, data, x["q"]), J.T)
        ph_dot = observer_momentum_rate(
            hat.ddq_r_hat, obs.z, Minv_Jt, x["Dlam"], x["DF"], gains.Lambda, gains.ell, gains.k_f
        )
        ddq = rng.normal(size=3)  # any acceleration: (26) is kinematic
        sdot = ddq - true.ddq_r_hat
        rdot = ddq - (ph_dot + gains.ell * (x["dq"] - obs.qh_dot))
        r = x["dq"] - obs.dq_o
        e = hat.ddq_r_hat - true.ddq_r_hat
        expected = rdot + gains.ell * r + e + Minv_Jt @ (x["Dlam"] + gains.k_f * x["DF"])
        np.testing.assert_allclose(sdot, expected, atol=1e-10)


def test_discrete_adaptation_equals_its_abel_form(rng):
    p, n, N = 6, 3, 400
    Gamma = np.diag(rng.uniform(1, 10, p))
    Y = [rng.normal(size=(n, p)) for _ in range(N)]
    d_sigma = [rng.normal(size=n) * 1e-3 for _ in range(N)]
    theta = theta0 = rng.normal(size=p)
    sigma = [np.zeros(n)]
    for k in range(N):
        theta = adaptation.discrete_update(theta, Gamma, Y[k], d_sigma[k])
        sigma.append(sigma[-1] + d_sigma[k])
    np.testing.assert_allclose(theta, adaptation.abel_form(theta0, Gamma, Y, sigma), atol=1e-12)


def test_discrete_adaptation_tends_to_the_continuous_law():
    """With smooth Y(t) and s + r = f(t), the discrete law converges at O(h) to (41)."""
    Gamma = np.diag([2.0, 5.0])

    def Y(t):
        return np.array([[np.sin(t), t], [np.cos(2 * t), 1.0]])

    def f(t):
        return np.array([np.cos(t), np.sin(3 * t)])

    fine = np.linspace(0, 2, 200001)
    integrand = np.array([Gamma @ Y(t).T @ f(t) for t in fine])
    exact = -np.trapezoid(integrand, fine, axis=0)
    errors = []
    for steps in (200, 400, 800):
        t, theta = np.linspace(0, 2, steps + 1), np.zeros(2)
        for k in range(steps):
            q_prev = np.array([np.sin(t[k]), -np.cos(3 * t[k]) / 3])
            q_next = np.array([np.sin(t[k + 1]), -np.cos(3 * t[k + 1]) / 3])  # sigma = int f
            theta = adaptation.discrete_update(theta, Gamma, Y(t[k]), q_next - q_prev)
        errors.append(np.linalg.norm(theta - exact))
    assert errors[0] / errors[1] == pytest.approx(2, rel=0.05)
    assert errors[1] / errors[2] == pytest.approx(2, rel=0.05)


def test_sigma_increment_is_the_integral_of_s_plus_r():
    """Along linear q(t), qh(t), dq_r(t): sigma_{k+1} - sigma_k = int (s + r), exactly."""
    Lambda, h = np.diag([3.0, 4.0]), 0.01
    q0, dq, qh0, dqh = (
        np.array([0.1, 0.2]),
        np.array([1.0, -2.0]),
        np.array([0.0, 0.3]),
        np.array([0.5, 0.5]),
    )
    dq_r0, dq_r1 = np.array([0.2, 0.1]), np.array([0.4, -0.1])
    z0, z1 = q0 - qh0, (q0 + h * dq) - (qh0 + h * dqh)
    d_sigma = adaptation.sigma_increment(q0, q0 + h * dq, z0, z1, dq_r0, dq_r1, Lambda, h)
    # s + r = (dq - dq_r) + (zdot + Lambda z), integrated exactly (everything linear in t)
    expected = h * dq - 0.5 * h * (dq_r0 + dq_r1) + h * (dq - dqh) + Lambda @ (0.5 * h * (z0 + z1))
    np.testing.assert_allclose(d_sigma, expected, atol=1e-15)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"alpha": [1.0, 2.0]}, "gain alpha must be 3 x 3, got shape (2, 2)"),
        ({"beta": -1.0}, "gain beta must be positive definite (smallest eigenvalue -1)"),
        ({"K": [[1.0, 2.0, 0], [0, 1, 0], [0, 0, 1]]}, "gain K must be symmetric"),
        ({"ell": 0.0}, "gain ell must be a positive scalar, got 0.0"),
        (
            {"Gamma": -1.0},
            "gain Gamma must be positive definite (smallest eigenvalue -1); use Gamma = 0",
        ),
    ],
)
def test_bad_gains_are_rejected(kw, message):
    with pytest.raises(GainError) as e:
        Gains.build(3, 2, 9, **({"Gamma": 1.0} | kw))
    assert str(e.value).startswith(message)


def test_zero_adaptation_gain_is_the_non_adaptive_baseline():
    gains = Gains.build(3, 2, 9, Gamma=0.0)
    assert not gains.Gamma.any()
    assert not Gains.build(3, 2, 9, Gamma=1.0).without_adaptation().Gamma.any()


def test_lyapunov_series_is_the_lyapunov_function_at_each_sample(rng):
    from coop_pin.control.lyapunov import lyapunov, lyapunov_series

    n, o, p, N = 3, 2, 9, 6
    A = rng.normal(size=(N, n, n))
    M = A @ A.transpose(0, 2, 1) + np.eye(n)
    s, r, DF, tht = (
        rng.normal(size=(N, n)),
        rng.normal(size=(N, n)),
        rng.normal(size=(N, o)),
        rng.normal(size=(N, p)),
    )
    gamma, Gamma = np.diag(rng.uniform(0.1, 1, o)), np.diag(rng.uniform(0.1, 1, p))
    for G in (Gamma, np.zeros_like(Gamma)):
        series = lyapunov_series(M, s, r, DF, gamma, tht, G)
        expected = [lyapunov(M[k], s[k], r[k], DF[k], gamma, tht[k], G) for k in range(N)]
        np.testing.assert_allclose(series, expected, rtol=1e-12)
