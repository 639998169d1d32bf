"""How a run ends: diverged beyond the physical range, completed, or completed but not converged."""

import dataclasses

import numpy as np
import pytest
from loops import sampled_run

from coop_pin import read_run
from coop_pin.app.cli import main
from coop_pin.app.sweep import run_point
from coop_pin.errors import SceneFileError
from coop_pin.experiments import ExperimentConfig, paper_experiment
from coop_pin.scene import TrackingSpec, build_scene, builtin_scene
from coop_pin.scene.toml import parse_scene_toml, scene_toml
from coop_pin.simulate import simulate_continuous
from coop_pin.verdict import CHECK_EVERY, TORQUE_RANGE, PhysicalRange, exit_code, short_message

UNSTABLE = ["--set", "gains.ell=3"]  # the case: the bar 1.6 m off, torques of 1e11 N m


def test_the_paper_with_ell_3_diverges_though_the_saturated_plant_stays_finite(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "paper", *UNSTABLE, "--duration", "2", "--out", str(out), "--no-plots"]
    assert main([*args, "--quiet"]) == 2  # refused, as check refuses it: the margin names ell
    assert "the sampled loop cannot hold these gains" in capsys.readouterr().err
    assert not out.exists()
    assert main([*args, "--quiet", "--force"]) == 1  # forced: it diverges, and says so
    printed = capsys.readouterr().out
    arrays, metadata, metrics = read_run(out)
    assert metadata["status"] == metrics["status"] == "diverged"
    assert printed.startswith(f"run diverged: {metadata['message']}")
    message = metadata["message"]
    assert "commanded torque" in message and "coop-pin check paper" in message
    robot = message.split("'")[1]
    stated = float(message.split("at t = ")[1].split(" s")[0])
    tau, applied, t = arrays[f"{robot}.tau"], arrays[f"{robot}.tau_applied"], arrays["t"]
    limits = np.array(metadata["robots"][int(robot[-1]) - 1]["effort_limits"])
    first = int(np.argmax((np.abs(tau) > TORQUE_RANGE * limits).any(axis=1)))
    assert t[first] == pytest.approx(stated, abs=5e-5)  # the first sample beyond the range
    assert t[first] < 1.5 and t.size - 1 - first < CHECK_EVERY  # stopped within a block
    assert np.all(np.isfinite(arrays["object.pose"]))  # finite: saturation alone hid it
    assert np.all(np.abs(applied) <= limits)
    assert f"robot '{robot}' joint '{robot}/joint" in message


def test_a_run_on_its_plan_and_without_it_give_the_same_verdict():
    """The range check reads the plan's object path, or evaluates it: the same verdict.

    (The evaluated desired signals differ from the plan's in the last digits, which the
    diverging run amplifies: the message, which states the first sample beyond the range, and the
    samples logged are the same.)
    """
    planned, _ = sampled_run("paper", duration=2.0, gains={"ell": 3.0})
    evaluated, _ = sampled_run("paper", planned=False, duration=2.0, gains={"ell": 3.0})
    assert planned.status == evaluated.status == "diverged"
    assert planned.message == evaluated.message
    assert planned.arrays.keys() == evaluated.arrays.keys()
    np.testing.assert_array_equal(planned.arrays["t"], evaluated.arrays["t"])


def test_the_continuous_loop_applies_the_range_too():
    """A range of 1 mN m around the paper's arms: their gravity torques leave it at once."""
    e = paper_experiment(ExperimentConfig(duration=0.05, loop="continuous"))
    physical = PhysicalRange.of(e.scene)
    tiny = dataclasses.replace(
        physical, torque=tuple(np.full_like(t, 1e-3) for t in physical.torque)
    )
    result = simulate_continuous(e.plant, e.laws(), e.desired, 0.05, physical=tiny)
    assert result.status == "diverged" and "beyond the physical range" in result.message
    assert "at t = 0.0000 s" in result.message and result.arrays["t"].size == CHECK_EVERY


def _scene_file(tmp_path, **tracking) -> str:
    spec = builtin_scene("paper")
    spec = dataclasses.replace(spec, tracking=dataclasses.replace(spec.tracking, **tracking))
    path = tmp_path / "strict_paper.toml"
    path.write_text(scene_toml(spec))
    return str(path)


@pytest.mark.parametrize(
    ("tolerance", "named"),
    [({"position": 1e-6}, "position"), ({"orientation": 1e-6}, "orientation")],
)
def test_a_run_that_ends_off_its_tolerance_is_completed_not_converged(
    tmp_path, capsys, tolerance, named
):
    """The paper run tracks to a few tenths of a mm and mrad: a micro tolerance it cannot meet."""
    scene = _scene_file(tmp_path, settle_time=0.5, **tolerance)
    out = tmp_path / "run"
    assert main(["run", scene, "--duration", "1", "--out", str(out), "--no-plots", "--quiet"]) == 3
    assert exit_code("not_converged") == 3
    printed = capsys.readouterr().out
    _, metadata, metrics = read_run(out)
    assert metadata["status"] == metrics["status"] == "not_converged"
    assert printed.startswith("run completed, not converged: the run ended but did not track")
    assert f"object's {named} error over the last 1 s" in metadata["message"]
    late = metrics[f"object_{named}_error_late"]
    assert 1e-6 < late <= metrics[f"object_{named}_error_max"]
    row = run_point(scene, {"seed": 0}, ExperimentConfig(duration=1.0))
    assert row["status"] == "not_converged" and row["converged"] is False
    assert row["message"] == metadata["message"]


def test_a_paper_run_past_its_settle_time_stays_completed(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(["run", "paper", "--duration", "5", "--out", str(out), "--no-plots", "--quiet"]) == 0
    )
    printed = capsys.readouterr().out.splitlines()
    _, metadata, metrics = read_run(out)
    assert metadata["status"] == metrics["status"] == "completed" and printed[0] == "run completed"
    tracking = TrackingSpec()
    assert metrics["object_position_error_late"] < tracking.position
    assert metrics["object_orientation_error_late"] < tracking.orientation
    for quantity in ("position", "orientation"):
        late, whole = (
            metrics[f"object_{quantity}_error_late"],
            metrics[f"object_{quantity}_error_max"],
        )
        assert whole > 10 * late  # the start offset (3 cm, 0.05 rad) is long gone
        line = next(p for p in printed if p.startswith(f"object {quantity} error:"))
        assert (
            f"max over the last 1 s {late:.3g}" in line and f"max over the run {whole:.3g}" in line
        )


def test_the_paper_range_comes_from_its_limits_and_reach():
    physical = PhysicalRange.of(build_scene(builtin_scene("paper")))
    for torque in physical.torque:
        np.testing.assert_array_equal(torque, TORQUE_RANGE * 500.0)  # the URDF's 500 N m
    assert physical.object_position == pytest.approx(2.0)  # two 1 m links to the grasp


def test_the_tracking_table_reads_back_and_names_a_bad_value(tmp_path):
    text = scene_toml(builtin_scene("paper"))
    assert parse_scene_toml(text).tracking == TrackingSpec()
    strict = text.replace("position = 0.002", "position = 0.0005")
    assert parse_scene_toml(strict).tracking.position == 0.0005
    bad = text.replace("window = 1.0", "window = -1.0")
    with pytest.raises(SceneFileError, match=r"key 'tracking.window': must be > 0 and <= 60 \[s\]"):
        parse_scene_toml(bad, "paper.toml")
    with pytest.raises(SceneFileError, match="key 'tracking.tolerance': unknown key"):
        parse_scene_toml(text.replace("window = 1.0", "tolerance = 1.0"), "paper.toml")


def test_a_run_shorter_than_its_settle_time_says_it_is_not_judged(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(["run", "paper", "--duration", "0.05", "--out", str(out), "--no-plots", "--quiet"])
        == 0
    )
    printed = capsys.readouterr().out.splitlines()
    _, metadata, _ = read_run(out)
    settle = TrackingSpec().settle_time
    assert printed[0] == f"run completed: {short_message(0.05, settle)}"
    assert metadata["status"] == "completed" and metadata["message"] == short_message(0.05, settle)
    assert "not judged" in printed[0] and "run it longer" in printed[0]
    row = run_point("paper", {"seed": 0}, ExperimentConfig(duration=0.05))
    assert row["status"] == "completed" and row["message"] == ""  # the sweep's own `converged`
