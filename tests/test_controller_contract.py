"""The controller without a plant: the factory, the measurement contract of `update`, the loop."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_example

import coop_pin as cp
from coop_pin.control.belief import Belief
from coop_pin.control.factory import ControllerConfig
from coop_pin.control.policies import PaperGains
from coop_pin.desired.motion import desired_signals, initial_state
from coop_pin.kernels import law_step
from coop_pin.simulate import simulate_sampled

KERNEL_AVAILABLE = law_step() is not None
FORMS = [False, True] if KERNEL_AVAILABLE else [False]


def start(scene):
    desired = desired_signals(scene)
    planar = scene.spec.object.root_joint == "planar"
    q0, v0 = initial_state(scene, desired, (0.03, -0.03, 0.05) if planar else (), 0.05)
    return desired, q0, v0


def controllers_of(scene, q0, compiled=None):
    config = ControllerConfig.for_scene(scene, compiled=compiled)
    return cp.make_controllers(scene, config, q0)


def readings(scene, q0, v0):
    plant = cp.PinocchioPlant(scene)
    plant.reset(q0, v0)
    return plant.measure()


@pytest.fixture(scope="module")
def paper_start(paper):
    return start(paper)


@pytest.fixture(scope="module")
def panda_start(panda_pair):
    return start(panda_pair)


@pytest.mark.parametrize("name", ["paper", "panda_pair"])
def test_a_sensor_frame_wrench_equals_the_same_wrench_in_world_axes(name, request, rng):
    scene = request.getfixturevalue(name)
    desired, q0, v0 = start(scene)
    m = readings(scene, q0, v0)[0]
    wrench = m.wrench_in_world + rng.normal(size=6)  # moments too, for the weld
    robot = scene.robots[0]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, m.q)
    rotation = data.oMf[robot.grasp_frame_id].rotation  # the sensor (grasp) frame's, in world
    in_sensor = wrench.reshape(2, 3).dot(rotation).ravel()  # (R' f, R' m)
    world, sensor = controllers_of(scene, q0), controllers_of(scene, q0)
    d = desired(0.0)[0]
    tau_world = world[0].update(m.q, wrench, d)
    tau_sensor = sensor[0].update(m.q, in_sensor, d, frame="sensor")
    np.testing.assert_allclose(tau_sensor, tau_world, rtol=0, atol=1e-10 * np.abs(tau_world).max())
    assert not np.allclose(in_sensor, wrench)  # the two frames do differ here


def test_update_before_reset_is_refused(paper):
    robot = paper.robots[0]
    regressor = cp.control.regressor.PinocchioRegressor(robot.model)
    gains = PaperGains().gains(robot, (0, 1), regressor, np.zeros(3))
    controller = cp.DecentralizedController(
        robot, (0, 1), gains, regressor, regressor.parameters(robot.model)
    )
    with pytest.raises(cp.errors.ControllerNotReset) as e:
        controller.update(np.zeros(3), np.zeros(6), None)
    assert str(e.value) == (
        "controller of robot 'robot1': update() before reset(); call reset(q0, t0) with the "
        "first encoder reading"
    )


def test_a_controller_needs_its_initial_estimate(paper):
    robot = paper.robots[0]
    regressor = cp.control.regressor.PinocchioRegressor(robot.model)
    gains = PaperGains().gains(robot, (0, 1), regressor, np.zeros(3))
    with pytest.raises(TypeError, match="theta_hat_0"):
        cp.DecentralizedController(robot, (0, 1), gains, regressor)  # type: ignore[call-arg]
    with pytest.raises(cp.errors.ControllerError, match="theta_hat_0 has shape"):
        cp.DecentralizedController(robot, (0, 1), gains, regressor, np.zeros(4))


def test_the_default_belief_is_the_nominal_model_and_exact_says_so(paper, paper_start):
    _, q0, _ = paper_start
    nominal = controllers_of(paper, q0)[0]
    exact = cp.make_controllers(
        paper, ControllerConfig.for_scene(paper, belief=Belief.exact()), q0
    )[0]
    theta = cp.control.belief.true_parameters(paper, 0, nominal.regressor)
    np.testing.assert_allclose(exact.theta_hat_0, theta, rtol=1e-12)
    inertial = slice(0, nominal.regressor.base.size)
    np.testing.assert_allclose(nominal.theta_hat_0[inertial], theta[inertial] / 0.7, rtol=1e-12)


@pytest.mark.parametrize(
    ("times", "problem"),
    [
        ((0.0, 0.0), "repeats the last sample"),
        ((0.0, 0.0115), "comes 11.5 control periods after the last"),  # late ones: hardware
        ((0.0, 0.0005), "is early"),
        ((0.0, -0.001), "goes back in time"),
        ((0.0, float("nan")), "is not a finite time"),
    ],
)
def test_an_off_time_sample_is_refused(paper, paper_start, times, problem):
    desired, q0, v0 = paper_start
    m = readings(paper, q0, v0)[0]
    c = controllers_of(paper, q0)[0]
    c.update(m.q, m.wrench_in_world, desired(0.0)[0], t=times[0])
    with pytest.raises(cp.errors.SampleTimingError) as e:
        c.update(m.q, m.wrench_in_world, desired(0.0)[0], t=times[1])
    assert problem in str(e.value) and "expected t = 0.001000 s" in str(e.value)


@pytest.mark.parametrize(
    ("q", "wrench", "message"),
    [
        ([0.1, np.nan, 0.2], np.zeros(6), "the reading is not finite"),
        ([0.1, 0.2, 0.3], [0, np.inf, 0, 0, 0, 0], "the reading is not finite"),
        ([0.1, 0.2, 0.3], [3e188, 0, 0, 0, 0, 0], "the reading is so large that its squares"),
        ([0.1, 0.2], np.zeros(6), "q must have 3 entries, got shape (2,)"),
        ([0.1, 0.2, 0.3], np.zeros(2), "wrench must have 6 entries, got shape (2,)"),
        (["a", 0.2, 0.3], np.zeros(6), "q must be 3 numbers"),
    ],
)
# numpy says the squares of 3e188 overflow: the check is one sum of squares a sample, on purpose
@pytest.mark.filterwarnings("ignore:overflow encountered in dot:RuntimeWarning")
def test_a_bad_reading_is_refused(paper, paper_start, q, wrench, message):
    desired, q0, _ = paper_start
    c = controllers_of(paper, q0)[0]
    with pytest.raises(cp.errors.MeasurementError) as e:
        c.update(q, wrench, desired(0.0)[0])
    assert message in str(e.value) and "robot 'robot1'" in str(e.value)


@pytest.mark.parametrize("compiled", FORMS)
def test_lists_float32_and_views_give_the_same_torques_in_every_form(paper, paper_start, compiled):
    desired, q0, v0 = paper_start
    m = readings(paper, q0, v0)[0]
    # values float32 holds exactly, so that every input form carries the same numbers
    q = m.q.astype(np.float32).astype(float)
    wrench = m.wrench_in_world.astype(np.float32).astype(float)
    strided = np.zeros((2, 6))
    strided[0, :3], strided[1, :] = q, wrench
    inputs = {
        "float64": (q, wrench),
        "list": (q.tolist(), wrench.tolist()),
        "float32": (q.astype(np.float32), wrench.astype(np.float32)),
        "view": (np.repeat(q, 2)[::2], strided[1]),
    }
    wanted = [desired(k * 1e-3)[0] for k in range(3)]  # once: the IK warm-starts
    torques = {}
    for form, (q_in, wrench_in) in inputs.items():
        c = controllers_of(paper, q0, compiled)[0]
        taus = [c.update(q_in, wrench_in, d) for d in wanted]
        torques[form] = np.array(taus)
    for form, taus in torques.items():
        assert np.array_equal(taus, torques["float64"]), form


@pytest.mark.skipif(not KERNEL_AVAILABLE, reason="the compiled kernel is not built")
def test_the_compiled_and_the_numpy_form_agree_through_update(paper, paper_start):
    desired, q0, v0 = paper_start
    m = readings(paper, q0, v0)[0]
    forms = [controllers_of(paper, q0, compiled)[0] for compiled in (False, True)]
    for k in range(3):
        d = desired(k * 1e-3)[0]
        taus = [c.update(m.q, m.wrench_in_world, d) for c in forms]
        np.testing.assert_allclose(taus[1], taus[0], rtol=0, atol=1e-10 * np.abs(taus[0]).max())


def test_the_plants_implement_the_protocol(paper):
    assert isinstance(cp.PinocchioPlant(paper), cp.Plant)
    c = controllers_of(paper, start(paper)[1])[0]
    assert isinstance(c, cp.Controller)


class _ReadingsOnly:
    """A plant that exposes no ground truth: the log keeps what the sensors read."""

    def __init__(self, plant):
        self.plant = plant

    t = property(lambda self: self.plant.t)
    dt = property(lambda self: self.plant.dt)

    def measure(self):
        return self.plant.measure()

    def ground_truth(self):
        return None

    def set_torques(self, torques):
        self.plant.set_torques(torques)

    def advance(self, steps=1):
        self.plant.advance(steps)


def test_a_plant_without_ground_truth_runs_and_logs_the_readings(paper, paper_start):
    desired, q0, v0 = paper_start
    inner = cp.PinocchioPlant(paper)
    inner.reset(q0, v0)
    plant = _ReadingsOnly(inner)
    assert isinstance(plant, cp.Plant)
    result = simulate_sampled(plant, controllers_of(paper, q0), desired, 0.05)
    a = result.arrays
    assert result.status == "completed" and a["t"].size == 51
    assert "robot1.dq" not in a and "object.pose" not in a
    np.testing.assert_array_equal(a["robot1.q"][0], q0[:3])
    assert a["robot1.wrench"].shape == (51, 6) and np.all(np.isfinite(a["robot1.tau"]))


def test_the_factory_on_the_plant_is_coop_pin_run_paper_bit_for_bit(tmp_path):
    from coop_pin.app.cli import main

    closed_loop = load_example("closed_loop").closed_loop

    assert main(["run", "paper", "--duration", "1", "--out", str(tmp_path), "--no-plots",
                 "--quiet"]) == 0  # fmt: skip
    with np.load(tmp_path / "trajectory.npz") as run:
        tau = np.hstack([run["robot1.tau"], run["robot2.tau"]])
        pose = run["object.pose"][:, :2]
    loop = closed_loop(1.0)
    assert np.array_equal(loop["tau"], tau)
    assert np.array_equal(loop["pose"], pose)


class _Logging:
    """The law, with a signal of its own the log must keep (its encoder difference)."""

    def __init__(self, law):
        self.law, self.name, self.last = law, law.name, None

    def reset(self, q, t=0.0):
        self.law.reset(q, t)
        self.q_last, self.difference = q.copy(), np.zeros_like(q)

    def update(self, q, wrench, desired, *, t):
        self.difference, self.q_last = q - self.q_last, q.copy()
        return self.law.update(q, wrench, desired, t=t)

    def log_layout(self):
        return {"dq_step": self.difference.shape}

    def log_values(self):
        return [self.difference]


def test_a_controllers_own_signals_are_logged_and_a_controller_without_them_runs(paper):
    """log_layout and log_values are optional: with them, the log keeps their columns."""
    import coop_pin as cp

    laws = cp.experiment(paper, duration=0.05).controllers
    e = cp.experiment(paper, duration=0.05, controllers=[_Logging(c) for c in laws])
    a = e.run().arrays
    q = a["robot1.q"]  # the plant's true joints: the encoders read them exactly here
    np.testing.assert_allclose(a["robot1.dq_step"][1:], np.diff(q, axis=0), rtol=0, atol=1e-12)
    plain = cp.experiment(paper, duration=0.05, controllers=[c.law for c in e.controllers])
    assert "robot1.dq_step" not in plain.run().arrays
