"""Every script in examples/ runs as a user would run it, and does what it says."""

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


def test_an_own_controller_runs_through_the_loop_log_metrics_and_figures(tmp_path):
    summary = load_example("own_controller").main(str(tmp_path))
    assert summary.status == "completed"
    with np.load(tmp_path / "trajectory.npz") as log:
        assert log["robot1.dq_estimate"].shape == log["robot1.q"].shape
        # the estimate follows the true joint velocity (a filtered difference of the encoders)
        late = log["t"] > 1.0
        error = np.abs(log["robot1.dq_estimate"][late] - log["robot1.dq"][late]).max()
        assert error < 0.1 * np.abs(log["robot1.dq"][late]).max()
    assert summary.metrics["object_position_error_final"] < 2e-2
    assert (tmp_path / "fig1_object.png").is_file() and not (tmp_path / "lyapunov.png").exists()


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
