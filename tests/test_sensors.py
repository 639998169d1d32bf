"""Sensors (quantized, noisy, seeded) and the plant's friction settings."""

from dataclasses import replace

import numpy as np
import pytest

from coop_pin.errors import SceneError
from coop_pin.plant.plant import Plant, friction_vector
from coop_pin.plant.sensors import SensorConfig, Sensors
from coop_pin.scene import build_scene, paper_scene


def test_ideal_sensors_return_the_truth():
    sensors = Sensors()
    q, w = np.array([0.1, -0.2, 0.3]), np.arange(6.0)
    np.testing.assert_array_equal(sensors.encoders(q), q)
    np.testing.assert_array_equal(sensors.force(w), w)


def test_quantized_encoders_are_multiples_of_the_resolution():
    sensors = Sensors(SensorConfig(encoder_counts_per_revolution=4096))
    q = np.random.default_rng(1).uniform(-3, 3, 100)
    reading = sensors.encoders(q)
    counts = reading / (2 * np.pi / 4096)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.abs(reading - q).max() <= np.pi / 4096 + 1e-15


def test_noise_is_reproducible_from_the_seed_and_has_its_deviation():
    config = SensorConfig(encoder_noise=1e-3, force_noise=0.5, seed=7)
    a, b = Sensors(config), Sensors(config)
    q, w = np.zeros(20000), np.zeros(6)
    first = a.encoders(q)
    np.testing.assert_array_equal(first, b.encoders(q))
    assert np.std(first) == pytest.approx(1e-3, rel=0.03)
    forces = np.array([a.force(w) for _ in range(3000)])
    assert np.std(forces) == pytest.approx(0.5, rel=0.03)
    assert not np.array_equal(Sensors(replace(config, seed=8)).encoders(q), first)


@pytest.mark.parametrize(
    "kw",
    [{"encoder_counts_per_revolution": 0}, {"encoder_noise": -1.0}, {"force_noise": -0.1}],
)
def test_bad_sensor_settings(kw):
    with pytest.raises(SceneError):
        SensorConfig(**kw)


def test_friction_per_robot_reaches_the_plant():
    spec = paper_scene()
    robots = (
        replace(spec.robots[0], friction=(0.1, 0.2, 0.3)),
        replace(spec.robots[1], friction=0.5),
    )
    scene = build_scene(replace(spec, robots=robots))
    np.testing.assert_allclose(friction_vector(scene), [0.1, 0.2, 0.3, 0.5, 0.5, 0.5, 0, 0, 0])
    assert Plant(scene).dynamics._has_friction


@pytest.mark.parametrize(
    ("friction", "message"),
    [
        ((0.1, 0.2), "robot 'robot1': friction has 2 values but the robot has 3 joints"),
        (-0.1, r"robot 'robot1': friction: must be >= 0 and <= 1e\+06 \[N m s/rad\]"),
    ],
)
def test_bad_friction_is_rejected_when_the_scene_is_built(friction, message):
    spec = paper_scene()
    with pytest.raises(SceneError, match=message):
        build_scene(
            replace(spec, robots=(replace(spec.robots[0], friction=friction), spec.robots[1]))
        )
