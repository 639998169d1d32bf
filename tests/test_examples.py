"""Every script in examples/ runs as a user would run it, and does what it says."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import EXAMPLES, load_example


def run_script(name, *args):
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), *args],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_closed_loop_converges_as_the_paper_run_does():
    out = run_script("closed_loop", "6")
    start, end = map(float, re.search(r"start (\S+) m, end (\S+) m", out).groups())
    assert start > 0.04 and end < 3e-4  # `coop-pin run paper`: 2.71e-4 m at 6 s


def test_an_own_controller_runs_through_the_experiment_with_metrics_and_figures(tmp_path):
    """examples/own_controller.py: reset and update only, through `cp.experiment`."""
    metrics = load_example("own_controller").main(str(tmp_path))
    assert metrics["status"] == "completed"
    assert metrics["object_position_error_final"] < 1e-2  # 4.0 mm at 3 s (the law: 0.2 mm)
    assert metrics["robots"]["robot1"]["force_error_final"] < 1.0
    assert (tmp_path / "fig1_object.png").is_file() and not (tmp_path / "lyapunov.png").exists()


def test_an_own_plant_runs_through_the_experiment_and_its_folder_names_it(tmp_path):
    """examples/own_plant.py: the controllers see 16-bit encoders and a filtered wrist sensor;
    the log keeps the plant's true state, and metadata.json the plant that ran."""
    example = load_example("own_plant")
    summary = example.main(str(tmp_path))
    assert summary.status == "completed"
    assert summary.metrics["object_position_error_final"] < 1e-3
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    assert metadata["simulator"] == "own"
    assert metadata["plant"]["type"].endswith(".FilteredSensors")
    with np.load(tmp_path / "trajectory.npz") as log:
        q = log["robot1.q"]  # the truth, not the counts the controllers read
        count = 2 * np.pi / 2**16
        assert np.abs(q / count - np.round(q / count)).max() > 0.1
    assert (tmp_path / "fig1_object.png").is_file()


def test_the_filter_of_the_own_plant_is_its_first_order_step(paper):
    """Its wrist reading after one sample is w + alpha (w_true - w), alpha = 1 - exp(-2 pi f T)."""
    import coop_pin as cp

    plant = load_example("own_plant").FilteredSensors(paper, cutoff=100.0, period=1e-3)
    e = cp.experiment(paper, duration=0.01, plant=plant)
    before = [w.copy() for w in plant.filtered]
    e.plant.set_torques([np.zeros(3), np.zeros(3)])  # the torques change the true wrench
    e.plant.advance(1)
    true = [m.wrench_in_world for m in plant.physics.measure()]
    read = plant.measure()
    alpha = 1 - np.exp(-2 * np.pi * 100.0 * 1e-3)
    for w0, w, m in zip(before, true, read, strict=True):
        np.testing.assert_allclose(m.wrench_in_world, w0 + alpha * (w - w0), rtol=0, atol=1e-12)


def test_the_mujoco_example_converges():
    pytest.importorskip("mujoco")
    out = run_script("mujoco_plant", "6")
    end = float(re.search(r"end (\S+) m", out).group(1))
    residual = float(re.search(r"at most (\S+) m", out).group(1))
    assert end < 3e-4 and 1e-10 < residual < 1e-7  # coop-pin's plant: 2.71e-4 m at 6 s


def test_the_payload_example_checks_and_saturates():
    out = run_script("payload_limits", "0.5", "1", "30")
    light, heavy = out.split("box x30")
    assert re.search(r"check: +ok: left/panda_joint2 needs up to 34\.7 of 87 N m, 40%", light)
    assert re.search(r"limits: +completed, saturated 0%", light)
    refused = r"check: +refused: left/panda_joint2 needs 98\.8 > 87 N m at t = 0\.00 s"
    assert re.search(refused, heavy)
    saturated = int(re.search(r"limits: +\w+, saturated (\d+)%", heavy).group(1))
    assert saturated > 50
    assert re.search(r"--no-limits: completed, saturated 0%", heavy)
