"""The plan from knots: the exact plan's signals within the stated tolerances, its error bound."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.desired import knots as knot_module
from coop_pin.desired.interpolation import exp3, hermite_maps, log3
from coop_pin.desired.knots import TOLERANCE, breakpoints, initial_knots, knot_plan
from coop_pin.desired.spline import hermite_data, hermite_derivative
from coop_pin.desired.table import tabulate
from coop_pin.desired.trajectory import paper_trajectory
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.metrics import compute_metrics
from coop_pin.scene import build_scene, panda_pair_scene, paper_scene
from coop_pin.scene.builtin import three_arms_scene

# a floor under the bound: the knots agree with the exact plan to the inverse kinematics'
# convergence only (1e-13 on the task error), their warm starts being different
ROUNDING = 1e-12
# the contract: each field's error within its tolerance (TOLERANCE [rad] on q, scaled per field)
LIMITS = {name: TOLERANCE * scale for name, scale in knot_module._SCALES.items()}


def spline_scene():
    """The paper's arms along a spline whose breakpoints fall between samples (0.6505 s...)."""
    spec = paper_scene()
    motion = replace(
        spec.motion,
        kind="spline",
        times=(0.0, 0.6505, 1.3, 2.0),
        poses=((1.25, 1.0, 0.0), (1.2, 1.25, 0.2), (1.05, 1.3, 0.3), (1.1, 1.1, 0.1)),
    )
    return build_scene(replace(spec, name="spline", motion=motion))


EXPERIMENTS = {
    "paper": lambda: paper_experiment(ExperimentConfig(duration=6.0)),
    "panda_pair": lambda: scene_experiment(
        build_scene(panda_pair_scene()), ExperimentConfig(duration=3.5)
    ),  # after its last waypoint (3 s) the box is held
    "three_arms": lambda: scene_experiment(
        build_scene(three_arms_scene()), ExperimentConfig(duration=4.5)
    ),
    "spline": lambda: scene_experiment(spline_scene(), ExperimentConfig(duration=2.2)),
}


SPACING = round(knot_module.KNOT_STEP / 1e-3)  # samples between knots at 1 ms


def plan_times(experiment):
    c = experiment.config
    samples = round(c.duration / c.control_period) + 1
    return experiment.plant.t + c.control_period * np.arange(samples)


@pytest.fixture(scope="module", params=sorted(EXPERIMENTS))
def plans(request):
    """(fast plan, exact plan) of each scene on the same instants, from fresh desired signals."""
    experiment = EXPERIMENTS[request.param]()
    times = plan_times(experiment)
    fast = knot_plan(experiment.desired.fresh(), times)
    return request.param, fast, tabulate(experiment.desired.fresh(), times)


def field_errors(table, exact):
    """Per field, per sample, the largest error over the robots (and the object's reference)."""
    errors = {}
    for name in ("q", "dq", "ddq", "translation", "rotation", "dp", "ddp", "force", "wrench"):
        errors[name] = np.max(
            [
                np.abs(a[name] - b[name]).reshape(len(exact), -1).max(axis=1)
                for a, b in zip(table.robots, exact.robots, strict=True)
            ],
            axis=0,
        )
    got, want = table.object_reference, exact.object_reference
    quaternion = np.minimum(np.abs(got[:, 3:7] - want[:, 3:7]), np.abs(got[:, 3:7] + want[:, 3:7]))
    pose = np.maximum(np.abs(got[:, :3] - want[:, :3]).max(axis=1), quaternion.max(axis=1))
    errors["pose"], errors["velocity"] = pose, np.abs(got[:, 7:] - want[:, 7:]).max(axis=1)
    return errors


def test_the_fast_plan_is_the_exact_plan_within_each_fields_tolerance(plans):
    name, fast, exact = plans
    for field, error in field_errors(fast.table, exact).items():
        assert error.max() <= LIMITS[field], (name, field, error.max())
    assert np.max(field_errors(fast.table, exact)["q"][fast.knots]) < 1e-12  # exact at knots


def test_the_interpolated_rotations_are_rotations(plans):
    _, fast, _ = plans
    for robot in fast.table.robots:
        R = robot["rotation"]
        np.testing.assert_allclose(
            np.matmul(R.transpose(0, 2, 1), R), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
        )
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    quaternions = fast.table.object_reference[:, 3:7]
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-14)


def test_the_error_estimate_bounds_the_error_on_every_interval(plans):
    name, fast, exact = plans
    errors = field_errors(fast.table, exact)
    interval = np.searchsorted(fast.knots, np.arange(len(exact)), side="right") - 1
    interval = np.minimum(interval, fast.knots.size - 2)
    for field, error in errors.items():
        bound = fast.error_estimate[field][interval]
        inside = ~np.isin(np.arange(len(exact)), fast.knots)
        worst = np.max(error[inside] - bound[inside])
        assert worst <= ROUNDING, (name, field, worst)


def test_knots_sit_on_the_breakpoints_and_at_most_the_spacing_apart(plans):
    name, fast, exact = plans
    assert np.diff(fast.knots).max() <= SPACING
    assert fast.knots[0] == 0 and fast.knots[-1] == len(exact) - 1
    if name == "spline":  # 0.6505 s lies between samples 650 and 651: both are knots
        assert {650, 651, 1300, 2000} <= set(fast.knots.tolist())
    if name == "panda_pair":
        assert {1500, 3000} <= set(fast.knots.tolist())


def test_a_breakpoint_bounds_pieces_on_its_sample_or_on_both_neighbours():
    times = 1e-3 * np.arange(101)
    knots, bounds = initial_knots(times, (0.05, 0.0705, 0.2), spacing=20)
    assert bounds.tolist() == [0, 50, 70, 71, 100]
    # each piece gets >= 7 knots, or all its samples when it has fewer
    assert set(range(70, 72)) <= set(knots.tolist())
    assert np.count_nonzero((knots >= 50) & (knots <= 70)) == 7
    assert np.count_nonzero((knots >= 71) & (knots <= 100)) == 7
    assert breakpoints(paper_trajectory) == ()


def test_a_tight_tolerance_refines_the_knots_and_the_error_follows():
    experiment = EXPERIMENTS["spline"]()
    times = plan_times(experiment)
    exact = tabulate(experiment.desired.fresh(), times)
    loose = knot_plan(experiment.desired.fresh(), times)
    tight = knot_plan(experiment.desired.fresh(), times, tolerance=1e-13)
    assert tight.knots.size > 1.3 * loose.knots.size
    assert set(loose.knots.tolist()) <= set(tight.knots.tolist())
    assert np.diff(tight.knots).min() < SPACING // 2  # halved where needed
    loose_q = field_errors(loose.table, exact)["q"].max()
    tight_q = field_errors(tight.table, exact)["q"].max()
    assert tight_q < loose_q / 10
    inner = np.diff(tight.knots) > 1
    for field, estimate in tight.error_estimate.items():  # what is left is within tolerance
        assert np.all(estimate[inner] <= 1e-13 * knot_module._SCALES[field]), field


def test_the_fast_plan_finds_a_path_error_within_one_knot_step_of_the_exact_plan():
    from coop_pin.desired.signals import DesiredPathError
    from coop_pin.scene.spec import MotionSpec

    spec = replace(
        paper_scene(),
        motion=MotionSpec(times=(0.0, 2.0), poses=((1.25, 1.0, 0.0), (4.0, 1.0, 0.0))),
    )
    experiment = scene_experiment(build_scene(spec), ExperimentConfig(duration=2.0))
    times = plan_times(experiment)
    found = []
    for plan in (tabulate, knot_plan):
        with pytest.raises(DesiredPathError) as error:
            plan(experiment.desired.fresh(), times)
        found.append(float(str(error.value).split("t = ")[1].split(" s")[0]))
    assert found[0] <= found[1] <= found[0] + 1e-3 * SPACING


def test_hermite_maps_are_the_splines_quintic(rng):
    t_knots = np.array([0.0, 0.3, 0.35, 1.0])
    values = rng.normal(size=(3 * 4, 2))  # stacked p, v, a at the 4 knots
    left, t = np.array([0, 1, 2, 2]), np.array([0.1, 0.31, 0.5, 0.99])
    maps = hermite_maps(t_knots, left, left + 1, t)
    for n, (k, instant) in enumerate(zip(left, t, strict=True)):
        h = t_knots[k + 1] - t_knots[k]
        data = hermite_data(h, values[[k, 4 + k, 8 + k]], values[[k + 1, 5 + k, 9 + k]])
        for order, matrix in enumerate(maps):
            want = hermite_derivative(data, h, order, instant - t_knots[k])
            np.testing.assert_allclose((matrix @ values)[n], want, rtol=1e-12, atol=1e-12)


def test_the_rotation_maps_are_pinocchios(rng):
    phi = np.vstack([rng.normal(size=(20, 3)), 1e-6 * rng.normal(size=(5, 3)), [[0, 0, 3.1]]])
    rotations = exp3(phi)
    for p, R in zip(phi, rotations, strict=True):
        np.testing.assert_allclose(R, pin.exp3(p), atol=1e-14)
    np.testing.assert_allclose(log3(rotations), [pin.log3(R) for R in rotations], atol=1e-12)


def flat(metrics, prefix=""):
    """The metrics as one level of names (robots.robot1.torque_rms, ...)."""
    out = {}
    for key, value in metrics.items():
        out |= flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {prefix + key: value}
    return out


def test_the_paper_runs_metrics_on_the_fast_plan_are_the_exact_plans():
    """Object errors to 1e-10 m or rad, every other figure to 1e-7 + 1e-6 of its size.

    Measured: object errors move by < 1e-12, the force errors (about 0.03 N) by < 1e-8 N.
    """
    results = []
    for exact in (False, True):
        experiment = paper_experiment(ExperimentConfig(duration=6.0))
        result = experiment.run(plan=experiment.plan(exact=exact))
        assert result.status == "completed"
        names = [r.name for r in experiment.scene.robots]
        results.append((flat(compute_metrics(result.arrays, names)), result.arrays))
    (fast, fast_arrays), (exact, exact_arrays) = results
    assert fast.keys() == exact.keys()
    for key, value in exact.items():
        if isinstance(value, bool) or value is None:
            assert fast[key] == value, key
        elif key.startswith("object_"):
            assert abs(fast[key] - value) <= 1e-10, key
        else:
            np.testing.assert_allclose(fast[key], value, rtol=1e-6, atol=1e-7, err_msg=key)
    for robot in ("robot1", "robot2"):  # the closed loop's joints move by less than 1e-10 rad
        difference = np.abs(fast_arrays[f"{robot}.q"] - exact_arrays[f"{robot}.q"]).max()
        assert difference < 1e-10, difference


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"spacing": 0}, "spacing: must be an integer >= 1, got 0"),
        ({"tolerance": 0.0}, "tolerance: must be > 0 [rad], got 0.0"),
        ({"times": [0.0, 0.002, 0.001]}, "times: must increase strictly [s]"),
        ({"times": []}, "times: must be one or more finite instants [s]"),
    ],
)
def test_bad_plan_settings_are_named_before_any_evaluation(arguments, message):
    from coop_pin.errors import InvalidValue

    experiment = paper_experiment(ExperimentConfig(duration=0.01))
    settings = {"times": np.arange(11) * 1e-3} | arguments
    times = settings.pop("times")
    with pytest.raises(InvalidValue) as error:
        knot_plan(experiment.desired, times, **settings)
    assert str(error.value) == message


def test_the_median_without_numpy_ma_is_numpys_bit_for_bit():
    from coop_pin.numerics import median

    rng = np.random.default_rng(7)
    for n in range(1, 40):  # odd and even sizes
        values = rng.random(n) * 10.0
        assert median(values) == float(np.median(values)), n
