"""The sampled step's matrix-vector form equals the law's projector form ((11)-(25), (47))."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.control import adaptation
from coop_pin.control.decentralized import ControllerState
from coop_pin.desired.signals import RobotDesired
from coop_pin.experiment import ExperimentConfig, paper_experiment, scene_experiment


def reference_update(c, q, force, desired, state, previous):
    """The law's affine form, (24)-(25), (15) and (47) composed the long way round."""
    terms = c.law(q, state, desired)
    theta_hat = state.theta_hat
    if previous is not None:
        q_prev, z_prev, dq_r_prev, Y_prev = previous
        d_sigma = adaptation.sigma_increment(
            q_prev, q, z_prev, terms.z, dq_r_prev, terms.dq_r, c.gains.Lambda, c.dt
        )
        theta_hat = adaptation.discrete_update(theta_hat, c.gains.Gamma, Y_prev, d_sigma)
    tau = terms.tau0 + terms.Y @ (theta_hat - state.theta_hat) + terms.force_gain @ force
    applied = state._replace(theta_hat=theta_hat)
    qh_dot, ph_dot, DF_dot = c.state_rates(terms, force, desired, applied)
    advanced = ControllerState(
        state.qh + c.dt * qh_dot, state.ph + c.dt * ph_dot, state.DF + c.dt * DF_dot, theta_hat
    )
    return tau, advanced, (q.copy(), terms.z, terms.dq_r, terms.Y.copy())


def random_desired(c, rng):
    n, o = c.robot.nq, len(c.axes)
    target = pin.SE3(pin.exp3(rng.normal(size=3) * 0.3), rng.normal(size=3) * 0.3)
    force = rng.normal(size=o) * 5
    wrench = np.zeros(6)
    wrench[c.axes] = force
    return RobotDesired(
        rng.normal(size=n) * 0.3, rng.normal(size=n), rng.normal(size=n), target,
        rng.normal(size=o), rng.normal(size=o), force, wrench,
    )  # fmt: skip


@pytest.fixture(scope="module")
def controllers(panda_pair):
    paper = paper_experiment(ExperimentConfig(duration=0.01)).controllers[0]
    panda = scene_experiment(panda_pair, ExperimentConfig(duration=0.01)).controllers[0]
    return {"paper": paper, "panda": panda}


@pytest.mark.parametrize("name", ["paper", "panda"])
def test_sampled_update_equals_the_projector_form(controllers, name, rng):
    c = controllers[name]
    n, o = c.robot.nq, len(c.axes)
    q0 = c.robot.reference_posture.copy()
    c.reset(q0 + rng.normal(size=n) * 0.01)
    c.state = c.state._replace(
        ph=rng.normal(size=n), DF=rng.normal(size=o), theta_hat=c.state.theta_hat * 1.3
    )
    state, previous = c.state, None
    for _ in range(5):
        q = q0 + rng.normal(size=n) * 0.1
        force, desired = rng.normal(size=o) * 5, random_desired(c, rng)
        expected_tau, expected_state, previous = reference_update(
            c, q, force, desired, state, previous
        )
        tau = c.update(q, force, desired)
        scale = 1 + np.abs(expected_tau).max()
        assert np.abs(tau - expected_tau).max() < 1e-10 * scale
        for got, want in zip(c.state, expected_state, strict=True):
            assert np.abs(got - want).max() < 1e-10 * (1 + np.abs(want).max())
        theta_scale = 1 + np.abs(expected_state.theta_hat).max()
        theta_error = c.applied_state.theta_hat - expected_state.theta_hat
        assert np.abs(theta_error).max() < 1e-12 * theta_scale
        state = c.state
