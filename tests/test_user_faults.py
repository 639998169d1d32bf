"""Faults keep what was computed: a user's controller or plant that raises inside the loop ends
the run "failed" with every sample before it, in the result and in the run folder (the error
named, its traceback in error.txt); a plant without ground truth runs to a folder."""

import json
import warnings

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

import coop_pin as cp
import coop_pin.app.plots  # noqa: F401 (matplotlib imported before the warnings are watched)
from coop_pin.errors import InvalidValue
from coop_pin.metrics import compute_metrics
from coop_pin.simulate import simulate_sampled
from coop_pin.verdict import NOT_JUDGED

DURATION = 0.6  # [s] of the paper scene: 601 samples
SAMPLES = 601


class PlantedFault(Exception):
    """The fault a test plants in a controller or a plant."""


class FaultyController:
    """The paper's law of one robot, raising `error` on its `at`-th `update` (from 0)."""

    def __init__(self, law, at=None, error=PlantedFault):
        self.law, self.name, self.at, self.error, self.calls = law, law.name, at, error, 0

    def reset(self, q, t=0.0):
        self.law.reset(q, t)

    def update(self, q, wrench, desired, *, t):
        if self.calls == self.at:
            raise self.error(f"planted at update {self.calls}")
        self.calls += 1
        return self.law.update(q, wrench, desired, t=t)

    def log_layout(self):
        return self.law.log_layout()

    def log_values(self):
        return self.law.log_values()


class FaultyPlant:
    """coop-pin's plant, raising in its member `member` on that member's `at`-th call."""

    def __init__(self, plant, member=None, at=None):
        self.plant, self.member, self.at, self.calls = plant, member, at, 0

    t = property(lambda self: self.plant.t)
    dt = property(lambda self: self.plant.dt)

    def _call(self, member):
        if member == self.member:
            if self.calls == self.at:
                raise PlantedFault(f"{member} planted at call {self.calls}")
            self.calls += 1

    def measure(self):
        self._call("measure")
        return self.plant.measure()

    def ground_truth(self):
        self._call("ground_truth")
        return self.plant.ground_truth()

    def set_torques(self, torques):
        self._call("set_torques")
        self.plant.set_torques(torques)

    def applied_torques(self):
        return self.plant.applied_torques()

    def advance(self, steps=1):
        self._call("advance")
        self.plant.advance(steps)


def faulty_experiment(scene, robot=None, at=None, member=None, error=PlantedFault):
    """The paper run of DURATION with every law and the plant wrapped; one fault, or none.

    `robot` (an index) raises at its `at`-th update; or the plant's `member` at its `at`-th call.
    The wrappers are the same with or without the fault, so that the logs compare bit for bit.
    """
    e = cp.experiment(scene, duration=DURATION)
    e.controllers = [
        FaultyController(c, at if i == robot else None, error) for i, c in enumerate(e.controllers)
    ]
    e.plant = FaultyPlant(e.plant, member, at)
    return e


@pytest.fixture(scope="module")
def reference(paper):
    """The log of the run without a fault (the wrappers in place): every sample."""
    result = faulty_experiment(paper).run()
    assert result.status == "completed" and result.arrays["t"].size == SAMPLES
    return result.arrays


def assert_first_samples(arrays, reference, count):
    """`arrays` are exactly `count` samples, each equal bit for bit to the reference's."""
    assert sorted(arrays) == sorted(reference)
    for name, values in arrays.items():
        assert values.shape[0] == count, name
        assert np.array_equal(values, reference[name][:count]), name


def strict_load(path):
    def refuse(name):
        raise AssertionError(f"{path} holds {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_a_controller_raising_at_sample_500_fails_and_the_folder_keeps_the_500_before(
    paper, reference, tmp_path, monkeypatch, capsys
):
    """`coop-pin run` on a controller that raises at sample 500: one line, exit 1, a folder of
    the 500 samples before (bit for bit the run's without the fault), the error in
    metadata.json, the traceback in error.txt, the metrics of the kept samples."""
    import coop_pin.app.cli as cli

    monkeypatch.setattr(cli, "_experiment_for", lambda args: faulty_experiment(paper, 1, 500))
    out = tmp_path / "run"
    args = ["run", "paper", "--duration", str(DURATION), "--out", str(out), "--quiet"]
    assert cli.main([*args, "--no-plots"]) == 1
    captured = capsys.readouterr()
    first = captured.out.splitlines()[0]
    assert first.startswith("run failed: test_user_faults.PlantedFault raised by ")
    assert "FaultyController.update (test_user_faults.py:" in first
    assert "at sample 500 (t = 0.5000 s): planted at update 500" in first
    assert first.endswith(f"the 500 samples before it are kept (traceback: {out}/error.txt)")
    assert "Traceback" not in captured.out + captured.err

    arrays, metadata, metrics = cp.read_run(out)
    assert_first_samples(arrays, reference, 500)
    assert metadata["status"] == metrics["status"] == "failed" and metadata["samples"] == 500
    error = metadata["error"]
    assert error["type"] == "test_user_faults.PlantedFault"
    assert error["message"] == "planted at update 500" and error["sample"] == 500
    assert error["t"] == pytest.approx(0.5, abs=1e-9) and error["traceback"] == "error.txt"
    assert error["where"].startswith("FaultyController.update (test_user_faults.py:")
    text = (out / "error.txt").read_text()
    assert "Traceback (most recent call last)" in text and 'raise self.error(f"planted' in text
    assert "PlantedFault: planted at update 500" in text
    kept = compute_metrics({k: v[:500] for k, v in reference.items()}, ["robot1", "robot2"])
    assert metrics["duration"] == pytest.approx(0.499)
    for key in ("object_position_error_final", "object_position_error_max"):
        assert metrics[key] == kept[key]

    monkeypatch.undo()  # the next run replaces the failed one whole, its error.txt too
    assert cli.main(["run", "paper", "--duration", "0.05", "--out", str(out), "--quiet"]) == 0
    assert not (out / "error.txt").exists()
    assert strict_load(out / "metadata.json")["status"] == "completed"


@pytest.mark.parametrize(("member", "at", "kept"), [("advance", 300, 301), ("measure", 42, 42)])
def test_a_plant_raising_in_a_step_fails_and_the_folder_keeps_the_samples_before(
    paper, reference, tmp_path, member, at, kept
):
    """A step that raises after sample k keeps k + 1 samples; a reading that raises, k."""
    out = tmp_path / "run"
    summary = cp.run_experiment(faulty_experiment(paper, member=member, at=at), out, plots=False)
    assert summary.status == "failed" and summary.fault is not None
    assert summary.fault.where.startswith(f"FaultyPlant.{member} (test_user_faults.py:")
    assert summary.fault.sample == kept
    arrays, metadata, metrics = cp.read_run(out)
    assert_first_samples(arrays, reference, kept)
    assert metadata["error"]["message"] == f"{member} planted at call {at}"
    assert metadata["simulator"] == "own" and metrics["status"] == "failed"
    assert f"{member} planted at call {at}" in (out / "error.txt").read_text()


@seed(28)
@settings(max_examples=5, deadline=None, database=None)
@given(
    where=st.sampled_from(["robot1", "robot2", "measure", "ground_truth", "advance"]),
    at=st.integers(1, SAMPLES - 2),  # the last sample is not followed by a step
)
def test_a_fault_at_a_random_sample_keeps_every_sample_computed(paper, reference, where, at):
    """Wherever and whenever the loop meets a fault, the result holds exactly the samples
    recorded before it, bit for bit."""
    robot = {"robot1": 0, "robot2": 1}.get(where)
    member = None if robot is not None else where
    result = faulty_experiment(paper, robot, at, member).run()
    kept = at + 1 if where == "advance" else at
    assert result.status == "failed" and result.fault is not None
    assert result.fault.sample == kept and result.fault.type == "test_user_faults.PlantedFault"
    assert_first_samples(result.arrays, reference, kept)


def test_a_fault_at_the_first_sample_raises_it_and_writes_nothing(paper, tmp_path):
    with pytest.raises(PlantedFault, match="planted at update 0"):
        cp.run_experiment(faulty_experiment(paper, 0, 0), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_system_exit_passes_and_a_check_before_the_loop_stays_a_typed_error(paper):
    with pytest.raises(SystemExit):
        faulty_experiment(paper, 0, 10, error=SystemExit).run()
    e = faulty_experiment(paper, 0, 10)
    with pytest.raises(InvalidValue, match="duration"):
        simulate_sampled(e.plant, e.controllers, e.desired, -1.0)


class Unprintable(Exception):
    def __str__(self):
        raise RuntimeError("a broken __str__")


def test_an_exception_that_cannot_be_printed_still_fails_the_run_with_its_log(paper, reference):
    result = faulty_experiment(paper, 0, 7, error=Unprintable).run()
    assert result.status == "failed" and result.fault.type == "test_user_faults.Unprintable"
    assert "its message could not be read" in result.message
    assert_first_samples(result.arrays, reference, 7)


def test_ctrl_c_in_a_controller_still_interrupts_and_keeps_the_log(paper, reference):
    result = faulty_experiment(paper, 1, 200, error=KeyboardInterrupt).run()
    assert result.status == "interrupted" and result.fault is None
    assert_first_samples(result.arrays, reference, 200)


# --- A plant without ground truth ------------------------------------------------------------


class NoTruth:
    """coop-pin's physics through the five members a plant needs: no `ground_truth`."""

    def __init__(self, scene):
        self.physics = cp.PinocchioPlant(scene)

    t = property(lambda self: self.physics.t)
    dt = property(lambda self: self.physics.dt)

    def reset(self, q, v):
        self.physics.reset(q, v)

    def measure(self):
        return self.physics.measure()

    def set_torques(self, torques):
        self.physics.set_torques(torques)

    def advance(self, steps=1):
        self.physics.advance(steps)


def test_a_plant_without_ground_truth_runs_to_a_folder_with_metrics_and_figures(
    paper, tmp_path, capsys
):
    """The log leaves the truth-only signals out, the metrics that need them are null, the
    figures that can be drawn are, nothing warns, and the folder says the truth was missing."""
    out = tmp_path / "run"
    experiment = cp.experiment(paper, duration=DURATION, plant=NoTruth(paper))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = cp.run_experiment(experiment, out)
    assert [str(w.message) for w in caught] == []
    assert summary.status == "completed" and summary.message == NOT_JUDGED
    assert summary.figures_not_drawn == {}
    arrays, metadata, metrics = cp.read_run(out)
    assert metadata["ground_truth"] is False and metrics["ground_truth"] is False
    truth_only = ["object.pose", "object.velocity", "residual.position", "robot1.dq", "robot1.s"]
    assert not set(truth_only) & set(arrays) and arrays["t"].size == SAMPLES
    assert {"object.pose_d", "robot1.q", "robot1.wrench", "robot1.theta_hat"} <= set(arrays)
    assert metrics["object_position_error_final"] is None
    assert metrics["constraint_residual_max"] is None
    robot = metrics["robots"]["robot1"]
    assert robot["force_error_final"] >= 0.0 and robot["torque_rms"] > 0.0
    figures = sorted(p.name for p in out.glob("*.png"))
    assert figures == [
        "fig2_force.png", "fig2_force_robot2.png", "fig4_torque.png", "fig4_torque_robot2.png",
        "parameters.png",
    ]  # fmt: skip

    from coop_pin.app.cli import main

    capsys.readouterr()
    assert main(["plot", str(out)]) == 0  # the figures again, from the checked log
    assert main(["play", str(out), "--html", str(tmp_path / "run.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has no object pose to play: its plant gave no ground" in err
