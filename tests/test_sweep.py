"""Sweeps: a grid on a Dask LocalCluster and on local processes; each run reproducible."""

import csv
import json

import pytest

from coop_pin.cli import main
from coop_pin.exceptions import SweepError
from coop_pin.experiment import ExperimentConfig
from coop_pin.sweep import grid, random_points, run_point, run_sweep, summarize, write_csv

SHORT = ExperimentConfig(duration=0.6)


def test_grid_and_random_points():
    assert grid(a=[1, 2], b=["x", "y"]) == [
        {"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 2, "b": "x"}, {"a": 2, "b": "y"},
    ]  # fmt: skip
    first, again = (
        random_points(5, {"parameter_scale": (1.0, 1.5)}, 3),
        random_points(5, {"parameter_scale": (1.0, 1.5)}, 3),
    )
    assert first == again and all(1.0 <= p["parameter_scale"] <= 1.5 for p in first)
    assert len({p["seed"] for p in first}) == 5


def test_sweep_on_a_dask_local_cluster_matches_local_runs(tmp_path):
    from dask.distributed import Client, LocalCluster

    points = grid(parameter_scale=[1.0, 1.4285714], **{"gains.ell": [30.0]}, seed=[7])
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with Client(cluster) as client:
            on_dask = run_sweep("paper", points, SHORT, scheduler=client)
    local = run_sweep("paper", points, SHORT, workers=2)
    assert [r["parameter_scale"] for r in on_dask] == [1.0, 1.4285714]
    for a, b in zip(on_dask, local, strict=True):
        assert a == b  # the same point, the same run, wherever it ran
    assert on_dask[0]["object_error_final"] != on_dask[1]["object_error_final"]  # the scale acts
    write_csv(on_dask, tmp_path / "sweep.csv")
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(rows) == 2 and "object_error_final" in rows[0]
    summary = summarize(on_dask)
    assert summary["runs"] == 2 and 0.0 <= summary["fraction_converged"] <= 1.0


def test_a_noisy_point_is_reproducible_from_its_seed():
    point = {"seed": 11, "sensors.encoder_noise": 1e-4, "sensors.force_noise": 0.05}
    assert run_point("paper", point, SHORT) == run_point("paper", point, SHORT)
    other = run_point("paper", point | {"seed": 12}, SHORT)
    assert other["object_error_final"] != run_point("paper", point, SHORT)["object_error_final"]


def test_unknown_sweep_parameter():
    with pytest.raises(SweepError, match="sweep parameter 'speed' unknown; use gains.NAME"):
        run_point("paper", {"speed": 2.0}, SHORT)


def test_sweep_command(tmp_path, capsys):
    out = tmp_path / "s.csv"
    args = ["sweep", "paper", "--grid", "parameter_scale=1.0,1.2", "--duration", "0.3"]
    assert main([*args, "--out", str(out), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out} (2 runs)" in text
    assert json.loads(text[text.index("{") :])["runs"] == 2


def test_a_bad_point_is_a_failed_row_and_the_sweep_goes_on(tmp_path, capsys):
    """gains.K = -1 is a number (checked before the workers start) that Gains.build refuses for
    the robot in its worker: that point's row says so, the others ran."""
    out = tmp_path / "s.csv"
    args = ["sweep", "paper", "--grid", "gains.K=20,-1", "--grid", "seed=0,1", "--duration", "0.05"]
    assert main([*args, "--out", str(out), "--workers", "2"]) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out[captured.out.index("{") :])["failed_points"] == [2, 3]
    message = "gain K must be positive definite (smallest eigenvalue -1)"
    assert captured.err.splitlines() == [
        f"coop-pin: point 2 (gains.K=-1.0, seed=0) failed: {message}",
        f"coop-pin: point 3 (gains.K=-1.0, seed=1) failed: {message}",
    ]
    rows = list(csv.DictReader(out.open()))
    assert [r["point"] for r in rows] == ["0", "1", "2", "3"]  # rewritten in the points' order
    assert [r["status"] for r in rows] == ["completed", "completed", "error", "error"]
    assert rows[2]["message"] == message and rows[2]["gains.K"] == "-1.0"
    assert rows[2]["object_error_final"] == "nan" and float(rows[0]["object_error_final"]) > 0


def test_a_point_that_fails_in_its_worker_keeps_the_other_rows(tmp_path):
    points = [{"gains.K": [20.0, 20.0]}, {"gains.K": 20.0}]  # two values for a 3-joint robot
    rows = run_sweep("paper", points, ExperimentConfig(duration=0.05), workers=2)
    assert rows[0]["status"] == "error" and rows[1]["status"] == "completed"
    assert rows[0]["message"] == "gain K must be 3 x 3, got shape (2, 2)"
    assert summarize(rows)["failed_points"] == [0]


def test_a_sweep_stopped_halfway_keeps_its_finished_rows(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "s.csv"
    seeds = ",".join(str(k) for k in range(40))
    command = [sys.executable, "-m", "coop_pin", "sweep", "paper", "--grid", f"seed={seeds}",
               "--duration", "3", "--workers", "1", "--out", str(out)]  # fmt: skip
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    deadline = time.monotonic() + 120
    while not (out.exists() and len(out.read_text().splitlines()) >= 3):
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)  # Ctrl-C
    stopped = time.monotonic()
    process.communicate(timeout=60)
    assert process.returncode == 130
    assert time.monotonic() - stopped < 10.0  # the running points are stopped, not waited for
    rows = list(csv.DictReader(out.open()))
    assert 2 <= len(rows) < 40
    assert all(r["status"] in ("completed", "interrupted") for r in rows)
    assert all(r["object_error_final"] for r in rows)  # whole rows, not a cut line
