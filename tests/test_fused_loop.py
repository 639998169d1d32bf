"""The fused sampled loop (`simulate._FusedLoop`) is the generic loop bit for bit.

Each case runs one experiment twice from the same build, through `simulate_sampled` with
`fused=False` (the generic loop over the plant and controller protocols) and with the default
(fused where it fits), and compares every log array, the controllers' states and the plant's
state exactly.
"""

import numpy as np
import pytest
from loops import both_loops as _both
from loops import experiment as _experiment

from coop_pin.plant.plant import PlantConfig
from coop_pin.plant.sensors import SensorConfig
from coop_pin.simulate import _FusedLoop


def _assert_same(generic, fused):
    (a, ea), (b, eb) = generic, fused
    assert (a.status, a.message) == (b.status, b.message)
    assert list(a.arrays) == list(b.arrays)
    for key in a.arrays:
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key], err_msg=key)
    for ca, cb in zip(ea.controllers, eb.controllers, strict=True):
        for x, y in zip(ca.state, cb.state, strict=True):
            np.testing.assert_array_equal(x, y)
        for x, y in zip(ca.log_values(), cb.log_values(), strict=True):
            np.testing.assert_array_equal(x, y)
        assert ca._t_last == cb._t_last
    np.testing.assert_array_equal(ea.plant.q, eb.plant.q)
    np.testing.assert_array_equal(ea.plant.v, eb.plant.v)
    np.testing.assert_array_equal(ea.plant.last_true_wrenches, eb.plant.last_true_wrenches)
    assert ea.plant.t == eb.plant.t


@pytest.mark.parametrize("scene", ["paper", "panda_pair", "three_arms"])
def test_the_fused_loop_logs_what_the_generic_loop_logs(scene):
    """Planar point grasps, welds in space (orientation error), three arms."""
    _assert_same(*_both(scene, duration=0.3))


def test_the_fused_loop_draws_the_same_sensor_noise():
    """Quantized, noisy encoders and a noisy force sensor: the generator is drawn in order."""
    sensors = SensorConfig(encoder_counts_per_revolution=4096, encoder_noise=1e-4, force_noise=0.1)
    _assert_same(*_both("paper", duration=0.3, plant=PlantConfig(sensors=sensors)))


def test_the_fused_loop_saturates_and_holds_as_the_plant_does():
    """Effort limits the commanded torques exceed: the applied ones are logged the same."""
    generic, fused = _both("panda_pair", duration=0.2, parameter_scale=25.0)
    assert np.any(generic[0].arrays["left.tau"] != generic[0].arrays["left.tau_applied"])
    _assert_same(generic, fused)


def test_the_fused_loop_takes_several_plant_steps_a_sample():
    _assert_same(*_both("paper", duration=0.3, control_period=2e-3))


def test_a_diverging_run_ends_alike_in_both_loops():
    """The divergence check, its message and the log up to it."""
    generic, fused = _both("panda_pair", duration=2.0, parameter_scale=60.0)
    assert generic[0].status == "diverged"
    _assert_same(generic, fused)


def test_a_loop_whose_calls_were_replaced_is_not_fused():
    """A timed `update` (benchmarks) or a wrapped `measure` must be called: the generic loop."""
    e = _experiment("paper", duration=0.01)
    assert _FusedLoop.fits(e.plant, e.controllers)
    update = e.controllers[0].update
    e.controllers[0].update = lambda *args, **kwargs: update(*args, **kwargs)
    assert not _FusedLoop.fits(e.plant, e.controllers)
    e = _experiment("paper", duration=0.01)
    e.plant.measure = e.plant.measure
    assert not _FusedLoop.fits(e.plant, e.controllers)
    numpy_law = _experiment("paper", duration=0.01)
    numpy_law.controllers[1]._sampled._kernel = None  # the numpy form: `step_numpy`
    assert not _FusedLoop.fits(numpy_law.plant, numpy_law.controllers)
