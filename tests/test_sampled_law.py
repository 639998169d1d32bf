"""The sampled step's matrix-vector form equals the law's projector form ((11)-(25), (47))."""

import os

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.control import adaptation
from coop_pin.control.decentralized import ControllerState
from coop_pin.control.projector import SingularConstraint
from coop_pin.control.sampled import SampledLaw
from coop_pin.desired.signals import RobotDesired
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.kernels import law_step

KERNEL_AVAILABLE = law_step() is not None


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
        wrench = rng.normal(size=6) * 5  # off the task axes: ignored by the law
        wrench[c.axes] = force
        tau = c.update(q, wrench, desired)
        scale = 1 + np.abs(expected_tau).max()
        assert np.abs(tau - expected_tau).max() < 1e-10 * scale
        for got, want in zip(c.state, expected_state, strict=True):
            assert np.abs(got - want).max() < 1e-10 * (1 + np.abs(want).max())
        theta_scale = 1 + np.abs(expected_state.theta_hat).max()
        theta_error = c.applied_state.theta_hat - expected_state.theta_hat
        assert np.abs(theta_error).max() < 1e-12 * theta_scale
        state = c.state


def test_the_kernels_are_built_and_used():
    """`make` installs with COOP_PIN_REQUIRE_KERNEL=1; the numpy forms run only when asked."""
    if os.environ.get("COOP_PIN_PURE_PYTHON") == "1":
        pytest.skip("COOP_PIN_PURE_PYTHON=1: the numpy forms are in use")
    from coop_pin import kernels

    assert KERNEL_AVAILABLE, "the law's step is not compiled: reinstall with a C++ compiler"
    assert kernels.built() == {"loop": True, "law": True}


def twin_laws(c):
    """The controller's sampled law, compiled and in numpy, from the same gains."""
    return [
        SampledLaw(c.model, c.frame, c.axes, c.gains, c.regressor, c.dt, f) for f in (True, False)
    ]


@pytest.mark.parametrize("name", ["paper", "panda"])
def test_the_compiled_law_equals_its_numpy_form(controllers, name, rng):
    if not KERNEL_AVAILABLE:
        pytest.skip("the law's step is not compiled")
    c = controllers[name]
    n, o, p = c.robot.nq, len(c.axes), c.regressor.size
    compiled, reference = twin_laws(c)
    assert compiled.compiled and not reference.compiled
    q0 = c.robot.reference_posture
    for k in range(6):  # the first sample has no previous one; sample 3 uses a true velocity
        state = (q0 + rng.normal(size=n) * 0.01, rng.normal(size=n), rng.normal(size=o),
                 c.theta_hat_0 * (1 + 0.3 * rng.normal(size=p)))  # fmt: skip
        q, force = q0 + rng.normal(size=n) * 0.1, rng.normal(size=o) * 5
        desired = random_desired(c, rng)
        velocity = rng.normal(size=n) if k == 3 else None
        got = compiled.step(q, force, desired, state, velocity)
        want = reference.step_numpy(q, force, desired, state, velocity)
        flat_got = [got[0], got[1], *got[2], *got[3]]
        flat_want = [want[0], want[1], *want[2], *want[3]]
        for a, b in zip(flat_got, flat_want, strict=True):
            # summation order differs from BLAS's; random targets make J J' ill-conditioned
            # (dq_r ~ 1e3, Y ~ 1e6 here), the bound of the projector-form test above
            assert a.shape == b.shape
            assert np.abs(a - b).max() <= 1e-10 * (1 + np.abs(b).max())
    # the results are new arrays each sample: the previous sample's are not overwritten
    assert compiled.previous is not None and compiled.previous.Y is got[3].Y


def test_the_compiled_step_reads_a_target_rotation_of_any_layout(controllers, rng):
    """The target's rotation as a column-major view of a pin.SE3, C- or Fortran-ordered."""
    if not KERNEL_AVAILABLE:
        pytest.skip("the law's step is not compiled")
    c = controllers["panda"]
    law = SampledLaw(c.model, c.frame, c.axes, c.gains, c.regressor, c.dt, True)
    n, o, p = c.robot.nq, len(c.axes), c.regressor.size
    q0 = c.robot.reference_posture
    state = (q0, np.zeros(n), np.zeros(o), c.theta_hat_0)
    desired = random_desired(c, rng)
    R = desired.target.rotation.copy()
    results = []
    for layout in (np.ascontiguousarray(R), np.asfortranarray(R)):
        target = type("Target", (), {"rotation": layout, "translation": desired.target.translation})
        law.reset()
        results.append(law.step(q0, np.ones(o), desired._replace(target=target), state))
    law.reset()
    results.append(law.step(q0, np.ones(o), desired, state))  # pin.SE3's own view
    for got in results[1:]:
        for a, b in zip(
            got[:2] + got[2] + tuple(got[3]),
            results[0][:2] + results[0][2] + tuple(results[0][3]),
            strict=True,
        ):
            assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="the target's rotation: expected a 3 x 3 float64 array"):
        target = type("Target", (), {"rotation": np.eye(2), "translation": np.zeros(3)})
        law.step(q0, np.ones(o), desired._replace(target=target), state)
    assert p == c.theta_hat_0.size


def test_the_compiled_law_reports_a_singular_grasp_jacobian(controllers):
    if not KERNEL_AVAILABLE:
        pytest.skip("the law's step is not compiled")
    c = controllers["paper"]
    law = SampledLaw(c.model, c.frame, c.axes, c.gains, c.regressor, c.dt, True)
    n, o = c.robot.nq, len(c.axes)
    desired = RobotDesired(np.zeros(n), np.zeros(n), np.zeros(n), pin.SE3.Identity(),
                           np.zeros(o), np.zeros(o), np.zeros(o), np.zeros(6))  # fmt: skip
    # the task rows made the same row twice (the angular z of the planar arm): J J' has rank 1
    law._kernel = type(law._kernel)(
        c.model, c.regressor.model, c.frame, [5, 5], [int(j) for j in c.regressor.base.independent],
        c.regressor.full_columns, law.observer_map, law.sigma_map, c.gains.beta, c.gains.gamma,
        c.gains.K, c.gains.Gamma, float(c.gains.k_f), c.dt,
    )  # fmt: skip
    state = (np.zeros(n), np.zeros(n), np.zeros(o), c.theta_hat_0)
    with pytest.raises(SingularConstraint, match="J J' is not positive definite"):
        law.step(np.zeros(n), np.zeros(o), desired, state)


def test_the_compiled_law_names_a_wrong_array():
    if not KERNEL_AVAILABLE:
        pytest.skip("the law's step is not compiled")
    c = paper_experiment(ExperimentConfig(duration=0.01)).controllers[0]
    n, o = c.robot.nq, len(c.axes)
    desired = RobotDesired(np.zeros(n), np.zeros(n), np.zeros(n), pin.SE3.Identity(),
                           np.zeros(o), np.zeros(o), np.zeros(o), np.zeros(6))  # fmt: skip
    state = (np.zeros(n), np.zeros(n), np.zeros(o), c.theta_hat_0)
    with pytest.raises(ValueError, match="q: expected a C-contiguous float64 array of 3 entries"):
        c._sampled.step(np.zeros(n, dtype=np.float32), np.zeros(o), desired, state)


def test_asking_for_the_compiled_law_without_it_names_the_fix(controllers, monkeypatch):
    from coop_pin.control import sampled
    from coop_pin.errors import KernelNotBuilt

    c = controllers["paper"]
    monkeypatch.setattr(sampled, "law_step", lambda: None)
    with pytest.raises(KernelNotBuilt, match="compiled law step is not available"):
        SampledLaw(c.model, c.frame, c.axes, c.gains, c.regressor, c.dt, True)
    assert not SampledLaw(c.model, c.frame, c.axes, c.gains, c.regressor, c.dt).compiled
