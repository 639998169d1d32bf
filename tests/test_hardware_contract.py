"""The controller's hardware contract: its sample clock, late samples, refusals, sensor mounting.

A late sample (or one after skipped samples) is integrated over its true interval h by the
law's own discretization: forward Euler of the observer (24)-(25) and of DF (15) from the last
sample's rates, and the trapezoid of (47) over h. The checks compute that from the projector
form of the law (`law`, `state_rates`) and `adaptation`, not from `SampledLaw`.
"""

import pickle

import numpy as np
import pinocchio as pin
import pytest

import coop_pin as cp
from coop_pin.control import adaptation
from coop_pin.control.decentralized import ControllerState
from coop_pin.control.factory import ControllerConfig
from coop_pin.control.projector import SingularConstraint
from coop_pin.desired.motion import desired_signals, initial_state
from coop_pin.kernels import law_step

FORMS = [False, True] if law_step() is not None else [False]
T = 1e-3  # the scenes' control period [s]


def scene_start(scene):
    """The desired signals, q0 and the plant's first reading of robot 0."""
    desired = desired_signals(scene)
    planar = scene.spec.object.root_joint == "planar"
    q0, v0 = initial_state(scene, desired, (0.03, -0.03, 0.05) if planar else (), 0.05)
    plant = cp.PinocchioPlant(scene)
    plant.reset(q0, v0)
    return desired, q0, plant.measure()[0]


@pytest.fixture(scope="module")
def paper_start(paper):
    return scene_start(paper)


@pytest.fixture(scope="module")
def panda_start(panda_pair):
    return scene_start(panda_pair)


def controller(scene, q0, **settings):
    """Robot 0's controller from the factory (adaptation on), reset at t = 0."""
    return cp.make_controllers(scene, ControllerConfig.for_scene(scene, **settings), q0)[0]


def readings(rng, m, desired, times):
    """(t, q, wrench, desired) near the plant's reading at `times`; the desired made once each."""
    return [
        (t, m.q + rng.normal(size=m.q.size) * 0.01, m.wrench_in_world + rng.normal(size=6) * 2,
         desired(t)[0])
        for t in times
    ]  # fmt: skip


def feed(c, samples):
    """The torques of `update` on each sample, its time given."""
    return [c.update(q, w, d, t=t) for t, q, w, d in samples]


def close(got, want, rtol=1e-10):
    """Within rtol of the larger of 1 and want's size (the bound of tests/test_sampled_law.py)."""
    return np.abs(got - want).max() <= rtol * (1 + np.abs(want).max())


def euler_over(c, sample, h):
    """The states after sample k over h, and the adaptation and torque of the sample at h.

    (24), (25), (15) by forward Euler from sample k's rates (the projector form `law` +
    `state_rates`), then (47) with the trapezoid over h (`adaptation`) and (22).
    """
    _, q_k, w_k, d_k = sample
    x_k = c.applied_state
    terms_k = c.law(q_k, x_k, d_k)
    qh_dot, ph_dot, DF_dot = c.state_rates(terms_k, w_k[c.axes], d_k, x_k)
    x = ControllerState(
        x_k.qh + h * qh_dot, x_k.ph + h * ph_dot, x_k.DF + h * DF_dot, x_k.theta_hat
    )

    def at(q, w, d):
        terms = c.law(q, x, d)
        d_sigma = adaptation.sigma_increment(
            q_k, q, terms_k.z, terms.z, terms_k.dq_r, terms.dq_r, c.gains.Lambda, h
        )
        theta = adaptation.discrete_update(x_k.theta_hat, c.gains.Gamma, terms_k.Y, d_sigma)
        tau = terms.tau0 + terms.Y @ (theta - x_k.theta_hat) + terms.force_gain @ w[c.axes]
        return x._replace(theta_hat=theta), tau

    return at


@pytest.mark.parametrize("compiled", FORMS)
@pytest.mark.parametrize("periods", [1.5, 2.0], ids=["late by half a period", "one skipped"])
def test_a_late_sample_integrates_the_true_interval(paper, paper_start, rng, periods, compiled):
    desired, q0, m = paper_start
    c = controller(paper, q0, compiled=compiled)
    history = readings(rng, m, desired, [k * T for k in range(4)])
    feed(c, history)
    h = periods * T
    (t, q, w, d), *_ = readings(rng, m, desired, [history[-1][0] + h])
    want_state, want_tau = euler_over(c, history[-1], h)(q, w, d)
    per_period, _ = euler_over(c, history[-1], T)(q, w, d)  # what integrating T would give

    tau = c.update(q, w, d, t=t)

    got = c.applied_state  # the states this sample's torque was computed with
    for name in ("qh", "ph", "DF", "theta_hat"):
        assert close(getattr(got, name), getattr(want_state, name)), name
        assert not close(getattr(got, name), getattr(per_period, name)), name  # h matters
    assert close(tau, want_tau)
    # and the clock runs on from this sample: the next one is on time one period later
    (t_next, q, w, d), *_ = readings(rng, m, desired, [t + T])
    c.update(q, w, d, t=t_next)
    assert c._t_last == t_next


@pytest.mark.parametrize("compiled", FORMS)
def test_a_late_step_is_the_on_time_step_stretched(paper, paper_start, rng, compiled):
    """Forward Euler over h: x(h) - x_k = (h / T) (x(T) - x_k), x(T) the on-time sample's."""
    desired, q0, m = paper_start
    history = readings(rng, m, desired, [k * T for k in range(3)])
    (_, q, w, _), *_ = readings(rng, m, desired, [0.0])
    d = desired(3 * T)[0]
    states, last = {}, None
    for periods in (1.0, 1.25, 2.0, 3.0, 10.0):
        c = controller(paper, q0, compiled=compiled)
        feed(c, history)
        last = c.applied_state  # sample k's (the same history each time)
        c.update(q, w, d, t=history[-1][0] + periods * T)
        states[periods] = c.applied_state
    for periods, state in states.items():
        for name in ("qh", "ph", "DF"):
            step, on_time = getattr(state, name) - getattr(last, name), getattr(states[1.0], name)
            want = periods * (on_time - getattr(last, name))
            assert close(step, want, 1e-12), (periods, name)
            if periods != 1.0:
                assert not close(step, on_time - getattr(last, name), 1e-6)


def snapshot(c):
    """Every attribute of the controller and of its sampled law, pickled (bit for bit).

    The compiled step's work buffers are left out (they cannot be read): each call writes
    them before it reads them; the retry below checks they carry nothing.
    """
    parts = {f"c.{k}": v for k, v in vars(c).items() if k != "_sampled"}
    parts |= {f"law.{k}": v for k, v in vars(c._sampled).items() if k != "_kernel"}
    return {k: pickle.dumps(v) for k, v in parts.items()}


def _call(c, sample, **change):
    t, q, w, d = sample
    args = {"q": q, "wrench": w, "desired": d, "t": t} | change
    return c.update(args.pop("q"), args.pop("wrench"), args.pop("desired"), **args)


REFUSALS = {  # name: (the call's change, the error, a piece of its message)
    "unknown frame": (
        lambda t, q, w: {"frame": "tool"},
        cp.errors.MeasurementError,
        "'tool' unknown",
    ),
    "bad shape": (
        lambda t, q, w: {"q": q[:2]},
        cp.errors.MeasurementError,
        "q must have 3 entries",
    ),
    "NaN": (lambda t, q, w: {"wrench": w * np.nan}, cp.errors.MeasurementError, "not finite"),
    "bad velocity": (
        lambda t, q, w: {"velocity": [0.0]},
        cp.errors.MeasurementError,
        "velocity must",
    ),
    "repeat": (
        lambda t, q, w: {"t": t - T},
        cp.errors.SampleTimingError,
        "repeats the last sample",
    ),
    "early": (lambda t, q, w: {"t": t - 0.5 * T}, cp.errors.SampleTimingError, "is early"),
    "back in time": (lambda t, q, w: {"t": t - 3 * T}, cp.errors.SampleTimingError, "back in time"),
    "not finite t": (
        lambda t, q, w: {"t": np.inf},
        cp.errors.SampleTimingError,
        "not a finite time",
    ),
    "too long an interval": (
        lambda t, q, w: {"t": t + 10 * T},
        cp.errors.SampleTimingError,
        "comes 11 control periods after the last, more than max_sample_interval = 10",
    ),
}


@pytest.mark.parametrize("compiled", FORMS)
@pytest.mark.parametrize("kind", list(REFUSALS))
def test_a_refused_call_changes_nothing(paper, paper_start, rng, kind, compiled):
    desired, q0, m = paper_start
    samples = readings(rng, m, desired, [k * T for k in range(5)])
    history, retry, after = samples[:3], samples[3], samples[4]
    change, error, message = REFUSALS[kind]
    c, twin = controller(paper, q0, compiled=compiled), controller(paper, q0, compiled=compiled)
    feed(c, history)
    feed(twin, history)
    before = snapshot(c)

    with pytest.raises(error) as e:
        _call(c, retry, **change(*retry[:3]))

    assert message in str(e.value) and "robot 'robot1'" in str(e.value)
    after_refusal = snapshot(c)
    assert [k for k in before if before[k] != after_refusal[k]] == []
    for sample in (retry, after):  # the retry, and the sample after it, as if never refused
        assert np.array_equal(_call(c, sample), _call(twin, sample))
        for got, want in zip(c.state, twin.state, strict=True):
            assert np.array_equal(got, want)


WORK_DATA = ("law.data",)  # Pinocchio's scratch


@pytest.mark.parametrize("compiled", FORMS)
def test_a_reading_at_a_singular_grasp_raises_and_changes_no_state(
    paper, paper_start, rng, compiled
):
    """The law itself refuses (J J' singular, the arm stretched): only its work data moved."""
    desired, q0, m = paper_start
    samples = readings(rng, m, desired, [k * T for k in range(5)])
    c, twin = controller(paper, q0, compiled=compiled), controller(paper, q0, compiled=compiled)
    feed(c, samples[:3])
    feed(twin, samples[:3])
    before = snapshot(c)
    with pytest.raises(SingularConstraint, match="J J' is not positive definite"):
        _call(c, samples[3], q=np.zeros(3))
    after = snapshot(c)
    assert [k for k in before if before[k] != after[k] and k not in WORK_DATA] == []
    # the law did run: the numpy form's Pinocchio data moved (the compiled step's is its own)
    assert compiled or any(before[k] != after[k] for k in WORK_DATA)
    for sample in samples[3:]:
        assert np.array_equal(_call(c, sample), _call(twin, sample))


def test_a_late_first_sample_after_reset_is_refused_and_changes_nothing(paper, paper_start, rng):
    desired, q0, m = paper_start
    first = readings(rng, m, desired, [0.0])[0]
    c, twin = controller(paper, q0), controller(paper, q0)
    before = snapshot(c)
    with pytest.raises(cp.errors.SampleTimingError, match="late for the first sample after reset"):
        _call(c, first, t=1.5 * T)
    assert snapshot(c) == before
    assert np.array_equal(_call(c, first), _call(twin, first))


def sensor_reading(wrench_in_world, rotation_world_grasp, rotation_grasp_sensor):
    """What a sensor mounted at R_gs in the grasp frame reads: (R' f, R' m), R = R_wg R_gs."""
    R = rotation_world_grasp @ rotation_grasp_sensor
    return np.concatenate([R.T @ wrench_in_world[:3], R.T @ wrench_in_world[3:]])


@pytest.mark.parametrize("name", ["paper", "panda_pair"])  # a point grasp and a weld (moments)
def test_a_rotated_sensor_reads_the_same_wrench(name, request, rng):
    scene = request.getfixturevalue(name)
    desired, q0, m = request.getfixturevalue(f"{name.split('_')[0]}_start")
    R_gs = pin.exp3(rng.normal(size=3))  # a general mounting: no axis shared with the grasp
    robot = scene.robots[0]
    world = controller(scene, q0)
    mounted = controller(scene, q0, sensor_rotations={robot.name: R_gs})
    mounted_wrong = controller(scene, q0, sensor_rotations={robot.name: R_gs.T})
    kinematics = robot.model.createData()
    for t, q, wrench, d in readings(rng, m, desired, [k * T for k in range(4)]):
        pin.framesForwardKinematics(robot.model, kinematics, q)
        R_wg = kinematics.oMf[robot.grasp_frame_id].rotation  # the grasp frame's, at q
        read = sensor_reading(wrench, R_wg, R_gs)
        tau_world = world.update(q, wrench, d, t=t)
        tau_mounted = mounted.update(q, read, d, frame="sensor", t=t)
        tau_wrong = mounted_wrong.update(q, read, d, frame="sensor", t=t)
        assert np.abs(tau_mounted - tau_world).max() <= 1e-12 * np.abs(tau_world).max()
        assert not np.allclose(tau_wrong, tau_world, rtol=1e-3)  # the mounting matters here


def test_the_identity_mounting_is_the_grasp_frame_bit_for_bit(paper, paper_start, rng):
    desired, q0, m = paper_start
    plain, identity = controller(paper, q0), controller(paper, q0)
    identity.sensor_rotation = np.eye(3)  # as if kept when given: the product, exact
    samples = readings(rng, m, desired, [k * T for k in range(3)])
    for t, q, w, d in samples:
        assert np.array_equal(
            plain.update(q, w, d, frame="sensor", t=t),
            identity.update(q, w, d, frame="sensor", t=t),
        )
    default = controller(paper, q0, sensor_rotations={"robot1": np.eye(3)})
    assert default.sensor_rotation is None  # an identity given is not even multiplied


@pytest.mark.parametrize(
    ("offset", "on_time"),
    [(0.049, True), (0.051, False), (-0.049, True), (-0.051, None)],
    ids=["late inside", "late outside", "early inside", "early outside"],
)
def test_the_timing_tolerance_is_the_users(paper, paper_start, rng, offset, on_time):
    """With timing_tolerance = 0.05: inside it the sample is on time (the states advance by T,
    bit for bit as without t); just outside, late (integrated over h) or early (refused)."""
    desired, q0, m = paper_start
    history = readings(rng, m, desired, [k * T for k in range(3)])
    (_, q, w, d), *_ = readings(rng, m, desired, [3 * T])
    t = history[-1][0] + (1 + offset) * T
    c, clock = controller(paper, q0, timing_tolerance=0.05), controller(paper, q0)
    feed(c, history)
    feed(clock, history)
    last = c.applied_state
    if on_time is None:
        with pytest.raises(cp.errors.SampleTimingError, match="is early"):
            c.update(q, w, d, t=t)
        return
    tau = c.update(q, w, d, t=t)
    tau_clock = clock.update(q, w, d)  # no t: one period
    if on_time:
        assert np.array_equal(tau, tau_clock) and c._t_last == t
        for got, want in zip(c.applied_state, clock.applied_state, strict=True):
            assert np.array_equal(got, want)
    else:  # integrated over h = 1.051 T: x_k + (h / T) (x(T) - x_k)
        step, on_time_step = c.applied_state.qh - last.qh, clock.applied_state.qh - last.qh
        assert close(step, (1 + offset) * on_time_step, 1e-12)
        assert not close(step, on_time_step, 1e-6)


def test_the_default_tolerance_and_a_settable_longest_interval(paper, paper_start, rng):
    desired, q0, m = paper_start
    history = readings(rng, m, desired, [k * T for k in range(3)])
    (_, q, w, d), *_ = readings(rng, m, desired, [3 * T])
    t_k = history[-1][0]
    strict, clock = controller(paper, q0), controller(paper, q0)
    feed(strict, history)
    feed(clock, history)
    strict.update(q, w, d, t=t_k + 1.0009 * T)  # within 1e-3 of a period: on time
    clock.update(q, w, d)
    assert np.array_equal(strict.applied_state.qh, clock.applied_state.qh)
    three = controller(paper, q0, max_sample_interval=3)
    feed(three, history)
    with pytest.raises(cp.errors.SampleTimingError, match="more than max_sample_interval = 3"):
        three.update(q, w, d, t=t_k + 3.5 * T)
    three.update(q, w, d, t=t_k + 3 * T)  # (3 periods: accepted)
    once = controller(paper, q0, max_sample_interval=1)
    feed(once, history)
    with pytest.raises(cp.errors.SampleTimingError, match="more than max_sample_interval = 1"):
        once.update(q, w, d, t=t_k + 2 * T)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"timing_tolerance": 0.0}, "timing_tolerance must be a fraction of the control period"),
        ({"timing_tolerance": 0.5}, "in (0, 0.5), got 0.5; use e.g. 1e-3"),
        ({"timing_tolerance": float("nan")}, "timing_tolerance must be"),
        ({"max_sample_interval": 0.5}, "max_sample_interval must be >= 1 control period"),
        ({"max_sample_interval": float("nan")}, "or 1 to refuse every late sample"),
        ({"sensor_rotations": {"robot1": np.eye(2)}}, "must be a finite 3 x 3 rotation"),
        ({"sensor_rotations": {"robot1": np.diag([1.0, 1, -1])}}, "det R = -1"),
        ({"sensor_rotations": {"robot1": 1.01 * np.eye(3)}}, "is not a rotation"),
    ],
)
def test_a_bad_hardware_setting_is_refused_with_its_fix(settings, message):
    with pytest.raises(cp.errors.ControllerError) as e:
        ControllerConfig(**settings)
    assert message in str(e.value)


def test_a_sensor_rotation_for_a_robot_the_scene_lacks_is_refused(paper, paper_start):
    _, q0, _ = paper_start
    config = ControllerConfig.for_scene(paper, sensor_rotations={"robot3": np.eye(3)})
    with pytest.raises(cp.errors.SceneError, match=r"\['robot3'\] the scene does not have"):
        cp.make_controllers(paper, config, q0)
