"""The sampled loop's stability margin (coop_pin.margin): its map, and its verdict against runs."""

import numpy as np
import pytest

from coop_pin.app.cli import main
from coop_pin.desired.motion import desired_signals, initial_state
from coop_pin.errors import UnstableGains
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.experiments.design import check_margin, experiment_margin
from coop_pin.margin import RATE_LIMIT, _OneSampleMap, _robots
from coop_pin.plant.plant import Plant

LATE = 1.0  # [s]: the errors of a run are judged over its last second


def _one_sample_map(scene, t, gains=None):
    experiment = scene_experiment(scene, ExperimentConfig(duration=0.1, gains=gains or {}))
    desired = desired_signals(scene)
    for s in np.arange(0.0, t, 0.05):
        desired(s)
    q0, v0 = initial_state(scene, desired, matched=True, t0=t)
    one = _OneSampleMap(Plant(scene), _robots(scene, experiment.laws()), 1)
    A = one.linearize_at(q0, v0, t, desired(t))
    return one, A


def test_the_linearized_map_predicts_a_perturbed_sample(paper, rng):
    """F(x0 + d) - F(x0) = A d + O(|d|^2): the factored columns against one whole sample."""
    one, A = _one_sample_map(paper, 1.3)
    fast = one.fast_size
    d = 1e-5 * rng.standard_normal(fast)
    change, predicted = one.whole_sample(d), A[:, :fast] @ d
    assert np.linalg.norm(change - predicted) <= 1e-3 * np.linalg.norm(predicted)
    # an estimate error d_theta acts as eta = Y d_theta through the eta columns
    robot = 0
    d_theta = 1e-4 * rng.standard_normal(one.robots[robot].theta.size)
    nominal = one.states0[robot]
    one.states0[robot] = nominal[:3] + (nominal[3] + d_theta,) + nominal[4:]
    change = one.whole_sample(np.zeros(fast))
    one.states0[robot] = nominal
    eta = one.Y[robot] @ d_theta
    predicted = A[:, fast : fast + eta.size] @ eta
    assert np.linalg.norm(change - predicted) <= 1e-6 * np.linalg.norm(predicted)


def test_the_plant_part_stays_on_the_constraint_manifold(paper, rng):
    """Velocities along the basis keep every grasp closed (the plant's own residuals)."""
    one, _ = _one_sample_map(paper, 0.7)
    assert np.allclose(one.basis.T @ one.basis, np.eye(one.basis.shape[1]))
    plant = one.plant
    plant.set_state(one.q0, one.v0, 0.7)
    base = plant.constraint_residuals()[1].max()
    plant.set_state(one.q0, one.v0 + one.basis @ rng.standard_normal(one.basis.shape[1]), 0.7)
    assert plant.constraint_residuals()[1].max() < base + 1e-9
    # and a velocity off the manifold opens them
    plant.set_state(one.q0, one.v0 + rng.standard_normal(one.v0.size), 0.7)
    assert plant.constraint_residuals()[1].max() > 1e-3


def _late_error(result) -> float:
    arrays = result.arrays
    error = np.linalg.norm(arrays["object.pose"][:, :3] - arrays["object.pose_d"][:, :3], axis=1)
    late = arrays["t"] >= arrays["t"][-1] - LATE
    return float(np.max(error[late])) if np.all(np.isfinite(error[late])) else np.inf


def _held(result) -> bool:
    """The run converged: within 2 mm over its last second."""
    return result.status == "completed" and _late_error(result) < 2e-3


def _lost(result) -> bool:
    """The run diverged, or ended more than 5 mm off (the torque limits kept it bounded)."""
    return result.status != "completed" or _late_error(result) > 5e-3


def _separates(scene, duration, grid):
    verdicts = []
    for gains in grid:
        experiment = scene_experiment(scene, ExperimentConfig(duration=duration, gains=gains))
        margin = experiment_margin(experiment)
        result = experiment.run()
        verdicts.append((gains, margin.stable, _late_error(result)))
        expected = _held if margin.stable else _lost
        assert expected(result), (gains, margin.lines(), result.status, _late_error(result))
    return verdicts


def test_the_margin_separates_the_paper_runs_that_converge_from_those_that_do_not(paper):
    grid = [{}, {"ell": 3.0}, {"ell": 10.0}, {"ell": 300.0}, {"K_scale": 5.0}, {"alpha": 50.0}]
    verdicts = _separates(paper, 6.0, grid)
    assert [stable for _, stable, _ in verdicts] == [True, False, False, True, False, True]


def test_the_margin_separates_the_panda_pair_runs_that_converge_from_those_that_do_not(
    panda_pair,
):
    grid = [{}, {"ell": 10.0}, {"K_scale": 5.0}, {"Gamma_scale": 10.0}]
    verdicts = _separates(panda_pair, 4.0, grid)
    assert [stable for _, stable, _ in verdicts] == [True, False, False, True]


def test_an_unstable_mode_names_its_robot_part_and_a_gain_that_holds(paper):
    experiment = scene_experiment(paper, ExperimentConfig(duration=0.1, gains={"ell": 3.0}))
    margin = experiment_margin(experiment)
    assert not margin.stable
    assert margin.worst.mode.rate(margin.control_period) > RATE_LIMIT
    assert margin.worst.mode.part == "observer"
    with pytest.raises(UnstableGains, match=r"robot 'robot\d'.*observer.*--set gains.ell=30 "):
        check_margin(experiment)


def test_check_refuses_gains_the_loop_cannot_hold_and_passes_the_paper(capsys):
    assert main(["check", "paper", "--set", "gains.ell=3"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "cannot hold these gains" in error[0], error
    assert main(["check", "paper"]) == 0
    out = capsys.readouterr().out
    assert "sampled-loop margin" in out and "UNSTABLE" not in out
    assert "sufficient conditions (35)-(37)" in out and "not a verdict" in out


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["check", "paper", "--set", "plant.dt=1e-9"], "plant.dt: must be >= 1e-06"),
        (["check", "paper", "--set", "control.period=0.2"], "<= 0.1 [s], got 0.2"),
        (
            ["check", "paper", "--set", "plant.dt=1e-6", "--set", "control.period=0.01"],
            "10000 plant steps of 1e-06 s (plant.dt); at most 1000",
        ),
        (["check", "paper", "--set", "uncertainty.object_com_offset=1e9,0,0"], "<= 10 [m]"),
        (["tune", "paper", "--duration", "0"], "argument --duration: must be > 0"),
        (["tune", "paper", "--duration", "1e9"], "<= 3600 [s]"),
        (["tune", "paper", "--rounds", "0"], "argument --rounds: must be an integer from 1"),
    ],
)
def test_settings_out_of_range_are_refused_in_one_line_before_any_work(args, expected, capsys):
    assert main(args) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and expected in error[0], error


def test_a_gain_far_too_high_is_sent_back_to_the_policys_value(capsys):
    """ell = 1e12: no multiple of it holds; the paper policy's ell = 30 does."""
    assert main(["check", "paper", "--set", "gains.ell=1e12"]) == 2
    assert "set --set gains.ell=30 " in capsys.readouterr().err
