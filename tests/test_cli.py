"""The command line and the run folder's file contract."""

import json

import numpy as np

from coop_pin.cli import main
from coop_pin.compare import compare_baselines, markdown_table
from coop_pin.experiment import ExperimentConfig

REQUIRED = [
    "t", "object.pose", "object.pose_d", "object.velocity", "residual.position",
    *[
        f"robot1.{k}"
        for k in ("q", "dq", "q_d", "tau", "wrench", "wrench_d", "s", "r", "theta_hat", "V")
    ],
]  # fmt: skip


def test_run_writes_the_file_contract(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "paper", "--duration", "0.3", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "run completed" in text and f"wrote {out}/" in text
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        for key in REQUIRED:
            assert key in data.files, key
        assert data["t"].shape == (301,)
        assert data["robot1.wrench"].shape == (301, 6)
        np.testing.assert_allclose(data["robot1.wrench"][:, 2:], 0.0)  # point grasp: no moment
        assert data["object.pose"].shape == (301, 7)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "completed" and meta["mode"] == "A" and meta["loop"] == "sampled"
    assert meta["gravity"] == [0.0, -9.81, 0.0]
    assert [r["grasp_type"] for r in meta["robots"]] == ["point", "point"]
    assert meta["robots"][0]["true_friction"] == [0.0, 0.0, 0.0]
    assert set(meta["robots"][0]["gains"]) == {
        "alpha",
        "beta",
        "gamma",
        "Lambda",
        "ell",
        "K",
        "k_f",
        "Gamma",
    }
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and "object_position_error_final" in metrics
    for figure in ("fig1_object", "fig2_force", "fig3_residual_s", "fig4_torque", "lyapunov"):
        assert (out / f"{figure}.png").stat().st_size > 10_000


def test_run_options_and_errors(tmp_path, capsys):
    out = tmp_path / "b"
    args = ["run", "paper", "--duration", "0.1", "--mode", "B", "--baseline", "no_adaptation"]
    assert main([*args, "--out", str(out), "--no-plots", "--quiet"]) == 0
    assert not list(out.glob("*.png"))
    assert json.loads((out / "metadata.json").read_text())["baseline"] == "no_adaptation"
    assert main(["run", "panda_pair", "--duration", "0.1", "--quiet"]) == 2
    assert "has no desired motion to run yet" in capsys.readouterr().err


def test_adaptation_beats_the_non_adaptive_baseline():
    rows = compare_baselines(ExperimentConfig(duration=2.0), ["none", "no_adaptation"])
    adaptive, fixed = rows
    assert adaptive["object_error_final"] < 0.1 * fixed["object_error_final"]
    table = markdown_table(rows)
    assert table.count("\n") == 3 and "non-adaptive (Gamma = 0)" in table


def test_ctrl_c_stops_the_run_and_keeps_the_log(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "interrupted"
    command = [
        sys.executable,
        "-m",
        "coop_pin",
        "run",
        "paper",
        "--duration",
        "60",
        "--out",
        str(out),
    ]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)  # imports, model loading, then about a second of simulation
    process.send_signal(signal.SIGINT)
    stdout, _ = process.communicate(timeout=120)
    assert process.returncode == 1
    assert "run interrupted: interrupted by the user at t = " in stdout
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "interrupted" and meta["samples"] > 10
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        assert data["t"].size == meta["samples"] and np.all(np.isfinite(data["robot1.q"]))
