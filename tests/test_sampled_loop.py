"""The sampled loop (`simulate.simulate_sampled`): the protocol's calls, and what it leaves.

Each case runs a built-in scene's experiment on its plan and checks the log against the plant
and the controllers the loop drove: they end at the last logged sample, the applied torques are
the commanded ones saturated, the samples are one control period apart.
"""

import numpy as np
import pytest
from loops import experiment, sampled_run

from coop_pin.plant.plant import PlantConfig
from coop_pin.plant.sensors import SensorConfig
from coop_pin.simulate import simulate_sampled
from coop_pin.verdict import CHECK_EVERY


def _assert_ends_at_the_last_sample(result, e):
    """The plant's and the controllers' state after the loop are those of the last log row."""
    arrays = result.arrays
    assert e.plant.t == arrays["t"][-1]
    for i, (c, joints) in enumerate(zip(e.controllers, e.plant.robot_slices, strict=True)):
        np.testing.assert_array_equal(e.plant.q[joints], arrays[f"{c.name}.q"][-1])
        np.testing.assert_array_equal(e.plant.v[joints], arrays[f"{c.name}.dq"][-1])
        np.testing.assert_array_equal(e.plant.last_true_wrenches[i], arrays[f"{c.name}.wrench"][-1])
        for key, value in zip(c.log_layout(), c.log_values(), strict=True):
            np.testing.assert_array_equal(value, arrays[f"{c.name}.{key}"][-1], err_msg=key)


@pytest.mark.parametrize("scene", ["paper", "panda_pair", "three_arms"])
def test_a_run_logs_every_sample_and_ends_at_the_last(scene):
    """Planar point grasps, welds in space (orientation error), three arms."""
    result, e = sampled_run(scene, duration=0.3)
    assert (result.status, result.message) == ("completed", "")
    t = result.arrays["t"]
    np.testing.assert_allclose(t, e.config.control_period * np.arange(t.size), atol=1e-12)
    assert t.size == 301
    assert all(np.all(np.isfinite(array)) for array in result.arrays.values())
    _assert_ends_at_the_last_sample(result, e)


def test_the_loop_makes_the_protocols_calls_in_order():
    """Per sample: measure, ground truth, each update, set_torques, the log's reads, advance."""
    e = experiment("paper", duration=0.003, control_period=2e-3)
    plant, calls = e.plant, []

    def wrapped(name, method):
        def call(*args, **kwargs):
            calls.append(name)
            return method(*args, **kwargs)

        return call

    for name in ("measure", "ground_truth", "set_torques", "applied_torques", "advance"):
        setattr(plant, name, wrapped(name, getattr(plant, name)))
    for c in e.controllers:
        c.update = wrapped(f"{c.name}.update", c.update)
        c.log_values = wrapped(f"{c.name}.log_values", c.log_values)
    result = simulate_sampled(plant, e.controllers, e.desired, 0.004, 2e-3, plan=e.plan())
    assert result.status == "completed"
    names = [c.name for c in e.controllers]
    sample = ["measure", "ground_truth", *(f"{n}.update" for n in names), "set_torques"]
    sample += ["applied_torques", *(f"{n}.log_values" for n in names)]
    assert calls == [*sample, "advance", *sample, "advance", *sample]  # three samples


def test_noisy_sensors_give_the_same_run_from_the_same_seed():
    """Quantized, noisy encoders and a noisy force sensor: the generator is drawn in order."""
    sensors = SensorConfig(encoder_counts_per_revolution=4096, encoder_noise=1e-4, force_noise=0.1)
    noisy = [sampled_run("paper", duration=0.3, plant=PlantConfig(sensors=sensors)) for _ in "ab"]
    ideal, _ = sampled_run("paper", duration=0.3)
    (a, ea), (b, _) = noisy
    assert a.status == b.status == "completed"
    for key, array in a.arrays.items():
        np.testing.assert_array_equal(array, b.arrays[key], err_msg=key)
    assert not np.array_equal(a.arrays["robot1.tau"], ideal.arrays["robot1.tau"])
    _assert_ends_at_the_last_sample(a, ea)


def test_the_applied_torques_are_the_commanded_ones_saturated():
    """Effort limits the commanded torques exceed: the log keeps both."""
    result, e = sampled_run("panda_pair", duration=0.2, parameter_scale=25.0)
    arrays, bounds = result.arrays, e.plant.torque_bounds
    assert np.any(arrays["left.tau"] != arrays["left.tau_applied"])
    for c, joints in zip(e.controllers, e.plant.robot_slices, strict=True):
        tau, limit = arrays[f"{c.name}.tau"], bounds[joints]
        np.testing.assert_array_equal(arrays[f"{c.name}.tau_applied"], np.clip(tau, -limit, limit))
    _assert_ends_at_the_last_sample(result, e)


def test_the_loop_takes_several_plant_steps_a_sample():
    result, e = sampled_run("paper", duration=0.3, control_period=2e-3)
    t = result.arrays["t"]
    assert result.status == "completed" and t.size == 151
    np.testing.assert_allclose(np.diff(t), 2e-3, atol=1e-12)
    _assert_ends_at_the_last_sample(result, e)


def test_a_diverging_run_stops_at_the_sample_it_names_and_keeps_its_log():
    """The range check, its message and the log up to the end of the block it checked."""
    result, e = sampled_run("panda_pair", duration=2.0, parameter_scale=60.0)
    assert result.status == "diverged" and "beyond the physical range" in result.message
    t = result.arrays["t"]
    stated = float(result.message.split("at t = ")[1].split(" s")[0])
    assert 0 <= t.size - 1 - round(stated / 1e-3) < CHECK_EVERY  # stopped within a block
    assert {array.shape[0] for array in result.arrays.values()} == {t.size}
    _assert_ends_at_the_last_sample(result, e)
