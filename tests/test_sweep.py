"""Sweeps: a grid on a Dask LocalCluster and on local processes; each run reproducible."""

import csv
import io
import json
import math
import re
import signal
import time

import pytest
from terminal import ctrl_c_as_in_a_terminal

from coop_pin.app.cli import main
from coop_pin.app.sweep import (
    ProgressPrinter,
    SweepProgress,
    grid,
    random_points,
    run_point,
    run_sweep,
    summarize,
    write_csv,
)
from coop_pin.errors import SweepError
from coop_pin.experiments import ExperimentConfig

SHORT = ExperimentConfig(duration=0.6)
# a plain progress line, as the sweep command writes it to a log
PROGRESS_LINE = re.compile(
    r"sweep: (\d+)/(\d+) runs done, (\d+) failed, (\d+\.\d) runs/min, "
    r"elapsed (\d+):(\d\d):(\d\d), eta (\d+):(\d\d):(\d\d)"
)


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
    from dask.distributed import Client

    points = grid(parameter_scale=[1.0, 1.4285714], **{"gains.ell": [30.0]}, seed=[7])
    with _cluster(2) as cluster:
        with Client(cluster) as client:
            on_dask = run_sweep("paper", points, SHORT, scheduler=client)
    local = run_sweep("paper", points, SHORT, workers=2)
    assert [r["parameter_scale"] for r in on_dask] == [1.0, 1.4285714]
    for a, b in zip(on_dask, local, strict=True):
        assert a["wall_time"] > 0 and b["wall_time"] > 0  # the one column that may differ
        same = {"wall_time": 0.0}
        assert a | same == b | same  # the same point, the same run, wherever it ran
    assert on_dask[0]["object_error_final"] != on_dask[1]["object_error_final"]  # the scale acts
    write_csv(on_dask, tmp_path / "sweep.csv")
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(rows) == 2 and "object_error_final" in rows[0]
    summary = summarize(on_dask)
    assert summary["runs"] == 2 and 0.0 <= summary["fraction_converged"] <= 1.0


def test_a_sweep_gives_the_rows_of_its_points_run_in_this_process():
    """On local processes (one code path with a Dask client's executor): each row is
    `run_point`'s for its point in this process, but for the wall time."""
    points = [
        {"parameter_scale": 1.0, "gains.ell": 30.0, "seed": 7},
        {"parameter_scale": 1.4285714, "gains.ell": 30.0, "seed": 7},
        {"parameter_scale": 1.0, "seed": 3, "sensors.force_noise": 0.05},
    ]
    local = run_sweep("paper", points, SHORT, workers=2)
    here = [{"point": i} | run_point("paper", p, SHORT) for i, p in enumerate(points)]
    for a, row in zip(local, here, strict=True):
        assert a.pop("wall_time") > 0  # the one column that differs
        assert a == row  # the same point, the same run, wherever it ran


def test_workers_is_checked_before_anything_runs():
    for workers in (0, -1, 1.5):
        with pytest.raises(SweepError, match="^workers: "):
            run_sweep("paper", [{"seed": 0}], SHORT, workers=workers)


def test_a_noisy_point_is_reproducible_from_its_seed():
    point = {"seed": 11, "sensors.encoder_noise": 1e-4, "sensors.force_noise": 0.05}
    assert run_point("paper", point, SHORT) == run_point("paper", point, SHORT)
    other = run_point("paper", point | {"seed": 12}, SHORT)
    assert other["object_error_final"] != run_point("paper", point, SHORT)["object_error_final"]


def test_unknown_sweep_parameter():
    with pytest.raises(SweepError, match="setting 'speed' unknown; did you mean 'seed'?"):
        run_point("paper", {"speed": 2.0}, SHORT)
    with pytest.raises(SweepError, match="'gains.elll' unknown; did you mean 'gains.ell'?"):
        run_point("paper", {"gains.elll": 60.0}, SHORT)
    with pytest.raises(
        SweepError, match="'gains.left.elll' unknown; did you mean 'gains.left.ell'?"
    ):
        run_point("paper", {"gains.left.elll": 60.0}, SHORT)
    with pytest.raises(SweepError, match="'zzzz' unknown; use gains.NAME"):  # nothing close
        run_point("paper", {"zzzz": 1.0}, SHORT)


def test_sweep_command(tmp_path, capsys):
    out = tmp_path / "s.csv"
    args = ["sweep", "paper", "--grid", "parameter_scale=1.0,1.2", "--duration", "0.3"]
    assert main([*args, "--out", str(out), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out} (2 runs)" in text
    summary = json.loads(text[text.index("{") :])
    assert summary["runs"] == 2
    assert (
        f"2 runs (0 failed) in {summary['wall_time']:.1f} s: {summary['runs_per_minute']:.1f} "
        f"runs/min; simulated time per wall time {summary['real_time_factor_mean']:.2f} per run "
        f"(mean), {summary['real_time_factor_sweep']:.2f} for the whole sweep"
    ) in text.splitlines()
    assert main([*args, "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert capsys.readouterr().err == ""  # --quiet: no progress display


def test_a_bad_point_is_a_failed_row_and_the_sweep_goes_on(tmp_path, capsys):
    """gains.K = -1 is a number (checked before the workers start) that Gains.build refuses for
    the robot in its worker: that point's row says so, the others ran."""
    out = tmp_path / "s.csv"
    args = ["sweep", "paper", "--grid", "gains.K=20,-1", "--grid", "seed=0,1", "--duration", "0.05"]
    assert main([*args, "--out", str(out), "--workers", "2"]) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out[captured.out.index("{") :])["failed_points"] == [2, 3]
    message = "gain K must be positive definite (smallest eigenvalue -1)"
    progress = [line for line in captured.err.splitlines() if line.startswith("sweep: ")]
    assert PROGRESS_LINE.fullmatch(progress[-1]).group(1, 2, 3) == ("4", "4", "2")
    assert captured.err.splitlines()[len(progress) :] == [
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


# a terminal's Ctrl-C and a SIGTERM, to the command's process group, and the line each ends with
STOPS = [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "interrupted by SIGTERM")]


@pytest.mark.parametrize(("signum", "said"), STOPS)
def test_a_sweep_stopped_halfway_keeps_its_finished_rows(tmp_path, signum, said):
    """A terminal's Ctrl-C, or SIGTERM, to the whole process group (the workers too): the
    command ends the running points at once, exits 128 + N, and the table keeps the rows it
    reported."""
    import os

    out = tmp_path / "s.csv"
    process = _sweep_with_rows(out, 2, preexec_fn=ctrl_c_as_in_a_terminal)
    os.killpg(process.pid, signum)
    stopped = time.monotonic()
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signum
    assert time.monotonic() - stopped < 10.0  # the running points are stopped, not waited for
    _gone_within(process.pid, stopped, 10.0)  # and the workers are gone with the command
    rows = list(csv.DictReader(out.open()))
    assert 2 <= len(rows) < 40
    assert len({r["point"] for r in rows}) == len(rows)
    assert all(r["status"] == "completed" for r in rows)  # finished runs only, none cut short
    assert all(float(r["simulated_time"]) == pytest.approx(3.0) for r in rows)
    assert all(r["wall_time"] for r in rows)  # whole rows, not a cut line
    lines = stderr.splitlines()
    assert lines[-1] == f"coop-pin: {said}" and "Traceback" not in stderr
    assert lines[-2] == f"coop-pin: the sweep stopped; {out} holds the rows that finished"
    reported = [int(PROGRESS_LINE.fullmatch(line).group(1)) for line in lines[:-2]]
    assert reported and max(reported) <= len(rows)  # every row reported was on disk
    assert "wrote" not in stdout


def test_the_progress_callback_counts_each_finished_row_once(tmp_path):
    """Called in this process after each row is written: monotone counts, the failures counted."""
    out = tmp_path / "s.csv"
    points = grid(**{"gains.K": [20.0, -1.0, 20.0]}, seed=[0, 1])  # points 2 and 3 fail
    seen = []

    def progress(p: SweepProgress) -> None:
        written = len(list(csv.DictReader(out.open())))
        seen.append((p, written))

    start = time.perf_counter()
    rows = run_sweep("paper", points, ExperimentConfig(duration=0.05), workers=2, out=out,
                     progress=progress)  # fmt: skip
    wall = time.perf_counter() - start
    assert [p.done for p, _ in seen] == [1, 2, 3, 4, 5, 6]
    assert all(p.total == 6 for p, _ in seen)
    assert [written for _, written in seen] == [1, 2, 3, 4, 5, 6]  # each row on disk first
    assert sorted(p.point for p, _ in seen) == list(range(6))
    failing = {2, 3}
    for k, (p, _) in enumerate(seen):
        assert p.failed == sum(q.point in failing for q, _ in seen[: k + 1])
    assert seen[-1][0].failed == 2 == summarize(rows)["failed"]
    elapsed = [p.elapsed for p, _ in seen]
    assert elapsed == sorted(elapsed) and 0 < elapsed[-1] <= wall
    last = seen[-1][0]
    assert last.runs_per_minute == pytest.approx(60 * 6 / last.elapsed) and last.remaining == 0


def test_the_progress_in_a_log_is_plain_parseable_lines():
    """Not a terminal: a line at the first row, at each further tenth, after `every` s, the last."""
    stream = io.StringIO()
    printer = ProgressPrinter(stream, tty=False, every=10.0)
    for done in range(1, 101):  # 100 points, one every 2 s (a tenth: 20 s); rows 7 and 33 fail
        printer(SweepProgress(done, 100, (done >= 7) + (done >= 33), 2.0 * done, done - 1))
    printer.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    parsed = [PROGRESS_LINE.fullmatch(line) for line in lines]
    assert all(parsed), lines
    done = [int(m.group(1)) for m in parsed]
    assert done == [1, 6, *range(10, 101, 5)]  # the first, 10 s later, then tenths and 10 s
    for m in parsed:
        k = int(m.group(1))
        assert int(m.group(2)) == 100 and int(m.group(3)) == (k >= 7) + (k >= 33)
        assert float(m.group(4)) == pytest.approx(30.0, abs=0.05)  # one run per 2 s
        h, mins, s = (int(g) for g in m.group(5, 6, 7))
        assert 3600 * h + 60 * mins + s == 2 * k
        h, mins, s = (int(g) for g in m.group(8, 9, 10))
        assert 3600 * h + 60 * mins + s == 2 * (100 - k)  # the pace so far times what is left


def test_the_progress_on_a_terminal_is_one_redrawn_line():
    stream = io.StringIO()
    printer = ProgressPrinter(stream, tty=True, refresh=0.25)
    for done in range(1, 5):
        printer(SweepProgress(done, 4, 0, 0.15 * done, done - 1))  # row 2: 0.15 s after row 1
    assert "\n" not in stream.getvalue()
    printer.close()
    frames = stream.getvalue().removesuffix("\n").split("\r")[1:]
    assert [f.rstrip() for f in frames] == [
        "[#####...............] 1/4 runs, 0 failed, 400.0 runs/min, eta 0:00:00",
        "[###############.....] 3/4 runs, 0 failed, 400.0 runs/min, eta 0:00:00",
        "[####################] 4/4 runs, 0 failed, 400.0 runs/min, eta 0:00:00",
    ]
    assert stream.getvalue().endswith("\n") and stream.getvalue().count("\n") == 1


def test_the_summary_states_the_throughput():
    """Runs per minute are the runs over the sweep's wall time; each run's real-time factor is
    its simulated time over its own wall time; no run takes longer than the sweep."""
    config = ExperimentConfig(duration=0.2)
    points = [{"seed": 0}, {"seed": 1}, {"gains.K": -1.0}]
    start = time.perf_counter()
    rows = run_sweep("paper", points, config, workers=2)
    wall = time.perf_counter() - start
    summary = summarize(rows, wall_time=wall)
    ran = rows[:2]
    assert [r["simulated_time"] for r in ran] == [pytest.approx(0.2, abs=1e-12)] * 2
    assert math.isnan(rows[2]["simulated_time"]) and rows[2]["wall_time"] > 0
    assert 0 < max(r["wall_time"] for r in rows) <= wall
    assert sum(r["wall_time"] for r in rows) <= 2 * wall  # two workers at most
    assert summary["wall_time"] == wall and summary["failed"] == 1
    assert summary["runs_per_minute"] == pytest.approx(60 * 3 / wall, rel=1e-12)
    factors = [r["simulated_time"] / r["wall_time"] for r in ran]
    assert summary["real_time_factor_mean"] == pytest.approx(sum(factors) / 2, rel=1e-12)
    assert summary["real_time_factor_sweep"] == pytest.approx(0.4 / wall, rel=1e-12)
    unknown = summarize(rows)  # the sweep's wall time not given
    assert unknown["wall_time"] is None and unknown["runs_per_minute"] is None
    assert unknown["real_time_factor_mean"] == summary["real_time_factor_mean"]
    with pytest.raises(SweepError) as e:
        summarize(rows, wall_time=0.0)
    assert str(e.value) == "summarize: wall_time: must be > 0 [s], got 0.0"


def test_a_progress_callback_that_raises_stops_the_sweep_and_keeps_the_rows(tmp_path):
    class Enough(Exception):
        pass

    def progress(p: SweepProgress) -> None:
        if p.done == 2:
            raise Enough

    out = tmp_path / "s.csv"
    points = [{"seed": k} for k in range(8)]
    with pytest.raises(Enough):
        run_sweep("paper", points, ExperimentConfig(duration=0.05), workers=1, out=out,
                  progress=progress)  # fmt: skip
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 2 and all(r["status"] == "completed" for r in rows)


def test_a_table_is_replaced_only_once_the_new_one_has_a_row(tmp_path, monkeypatch, capsys):
    """A second sweep into the same table, stopped (Ctrl-C) before its first row, leaves the
    first one's table whole and nothing beside it; stopped after one row, the table is the new
    one with that row. The command says which."""
    import os

    import coop_pin.app.sweep as sweep
    from coop_pin.app.cli import main

    out = tmp_path / "s.csv"
    run_sweep("paper", [{"seed": 0}], ExperimentConfig(duration=0.02), workers=1, out=out)
    first = out.read_bytes()

    def stopped_before_a_row(scene, points, base, executor):
        raise KeyboardInterrupt
        yield  # a generator, as the workers' rows are

    def stopped_after_a_row(scene, points, base, executor):
        yield 0, sweep.failed_row(0, points[0], "the only row")
        raise KeyboardInterrupt

    command = ["sweep", "paper", "--grid", "seed=7", "--duration", "0.02", "--workers", "1"]
    said = {
        stopped_before_a_row: f"coop-pin: the sweep stopped; {out} is as it was: no row had "
        "finished",
        stopped_after_a_row: f"coop-pin: the sweep stopped; {out} holds the rows that finished",
    }
    for rows in (stopped_before_a_row, stopped_after_a_row):
        monkeypatch.setattr(sweep, "_rows", rows)
        assert main([*command, "--out", str(out), "--quiet"]) == 130
        assert capsys.readouterr().err.splitlines() == [said[rows], "coop-pin: interrupted"]
        assert os.listdir(tmp_path) == ["s.csv"]
        if rows is stopped_before_a_row:
            assert out.read_bytes() == first
    assert [(r["seed"], r["message"]) for r in csv.DictReader(out.open())] == [
        ("7", "the only row")
    ]
    monkeypatch.setattr(sweep, "_rows", stopped_before_a_row)
    new = tmp_path / "t.csv"  # no table there before
    assert main([*command, "--out", str(new), "--quiet"]) == 130
    err = capsys.readouterr().err.splitlines()[0]
    assert err == f"coop-pin: the sweep stopped; {new} was not written: no row had finished"
    assert not new.exists()


def test_random_draws_one_robots_gain(tmp_path, capsys):
    """`--random gains.ROBOT.NAME=LOW,HIGH` draws that robot's gain (it raised KeyError)."""
    out = tmp_path / "s.csv"
    args = ["sweep", "paper", "--random", "gains.robot1.ell=50,60", "--samples", "1"]
    assert main([*args, "--duration", "0.02", "--quiet", "--out", str(out)]) == 0
    (row,) = csv.DictReader(out.read_text().splitlines())
    assert 50 <= float(row["gains.robot1.ell"]) <= 60 and row["status"] != "error"
    capsys.readouterr()


def _sweep_with_rows(out, rows: int, **popen):
    """`coop-pin sweep` of 40 runs of 3 s on 2 workers in its own session, once `rows` are out."""
    import subprocess
    import sys

    seeds = ",".join(str(k) for k in range(40))
    command = [sys.executable, "-m", "coop_pin", "sweep", "paper", "--grid", f"seed={seeds}",
               "--duration", "3", "--workers", "2", "--out", str(out)]  # fmt: skip
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, text=True,
        **popen,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out.exists() and len(out.read_text().splitlines()) >= rows + 1):
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.05)
    return process


def _gone_within(group: int, since: float, seconds: float) -> None:
    """Every process of the session `group` ends within `seconds` of `since`."""
    import os

    while time.monotonic() - since < seconds:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    pytest.fail("a worker of the stopped sweep still runs")


def test_the_workers_of_a_killed_sweep_end_with_it(tmp_path):
    """SIGKILL to the sweep's process alone (no handler runs): its workers, which ignore the
    stop signals, see their parent gone and end within a second or two."""
    process = _sweep_with_rows(tmp_path / "s.csv", 1)
    process.kill()
    process.communicate()
    _gone_within(process.pid, time.monotonic(), 5.0)  # the workers are in its session


def _row_or_a_dead_worker(index, scene, point, base):
    """`_run_row`, except that the points named in $DEATHS kill their worker process (SIGKILL):
    "1" only on its first run (a file under $DEATHS_DIR remembers it), "3" on every run."""
    import os
    from pathlib import Path

    from coop_pin.app import sweep

    marker = Path(os.environ["DEATHS_DIR"]) / f"{index}.died"
    always, once = os.environ["DEATHS"].split("/")
    if str(index) in always.split(",") or (str(index) in once.split(",") and not marker.exists()):
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return sweep.__dict__["_real_run_row"](index, scene, point, base)


def test_a_point_whose_worker_dies_runs_again_alone_and_fails_only_if_it_dies_again(
    tmp_path, monkeypatch
):
    """A killed local worker takes with it the points out on its pool (it and its neighbour):
    each runs once more, alone, so the one killed once completes, the one killed every time is
    the only failed row, and every other point completes with the row it gives in this process."""
    from coop_pin.app import sweep

    monkeypatch.setattr(sweep, "_real_run_row", sweep._run_row, raising=False)
    monkeypatch.setattr(sweep, "_run_row", _row_or_a_dead_worker)
    monkeypatch.setenv("DEATHS_DIR", str(tmp_path))
    monkeypatch.setenv("DEATHS", "3/1")  # point 3 always, point 1 once
    points = grid(parameter_scale=[1.0, 1.2, 1.4, 1.6, 1.8, 2.0])
    seen = []
    rows = run_sweep("paper", points, ExperimentConfig(duration=0.05), workers=2,
                     out=tmp_path / "s.csv", progress=seen.append)  # fmt: skip
    assert [r["status"] for r in rows] == ["completed"] * 3 + ["error"] + ["completed"] * 2
    assert rows[3]["message"].startswith("its worker died 2 times (BrokenProcessPool: ")
    assert sorted(p.point for p in seen) == list(range(6)) and seen[-1].failed == 1
    for i in (0, 1, 2, 4, 5):
        alone = {"point": i} | run_point("paper", points[i], ExperimentConfig(duration=0.05))
        assert rows[i] | {"wall_time": 0.0} == alone | {"wall_time": 0.0}
    assert [r["point"] for r in csv.DictReader((tmp_path / "s.csv").open())] == list("012345")


def _row_or_a_lost_result(index, scene, point, base):
    """`_run_row`, except that the points named in $LOSSES raise as a lost result does (a Dask
    worker that left with it: `future.result()` raises): "1" only the first time, "3" always."""
    import os
    from pathlib import Path

    from coop_pin.app import sweep

    marker = Path(os.environ["DEATHS_DIR"]) / f"{index}.lost"
    always, once = os.environ["LOSSES"].split("/")
    if str(index) in always.split(",") or (str(index) in once.split(",") and not marker.exists()):
        marker.touch()
        raise ValueError("too many values to unpack (expected 3)")  # as Dask raised it, once
    return sweep.__dict__["_real_run_row"](index, scene, point, base)


def test_a_point_whose_result_is_lost_runs_again_and_fails_only_if_it_is_lost_again(
    tmp_path, monkeypatch
):
    """A point whose future raises (its row never raises: the worker's, not the point's, fault)
    runs once more: the one lost once completes, the one lost every time is the failed row."""
    from coop_pin.app import sweep

    monkeypatch.setattr(sweep, "_real_run_row", sweep._run_row, raising=False)
    monkeypatch.setattr(sweep, "_run_row", _row_or_a_lost_result)
    monkeypatch.setenv("DEATHS_DIR", str(tmp_path))
    monkeypatch.setenv("LOSSES", "3/1")
    points = grid(parameter_scale=[1.0, 1.2, 1.4, 1.6, 1.8, 2.0])
    rows = run_sweep("paper", points, ExperimentConfig(duration=0.05), workers=2,
                     out=tmp_path / "s.csv")  # fmt: skip
    assert [r["status"] for r in rows] == ["completed"] * 3 + ["error"] + ["completed"] * 2
    assert rows[3]["message"] == (
        "its worker failed 2 times (ValueError: too many values to unpack (expected 3))"
    )
    assert (tmp_path / "1.lost").exists()  # it was lost once, and ran again


def test_a_service_that_is_not_a_dask_scheduler_is_reported_within_seconds():
    """An HTTP-like service (it waits for the client to speak) at the address: a Dask `Client`
    would wait forever; the sweep says what answers there is not a scheduler."""
    import socket
    import threading

    from coop_pin.errors import SchedulerUnreachable

    server = socket.create_server(("127.0.0.1", 0))
    accepted = []
    threading.Thread(target=lambda: accepted.append(server.accept()), daemon=True).start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    start = time.monotonic()
    with pytest.raises(SchedulerUnreachable, match="it sent no handshake"):
        run_sweep("paper", [{"seed": 0}], SHORT, scheduler=address, connect_timeout=1.0)
    assert time.monotonic() - start < 5.0 and accepted  # it was reached, and it said nothing
    server.close()


def _cluster(workers: int):
    """A Dask cluster of `workers` single-thread processes, on loopback (its dashboard too)."""
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    )  # fmt: skip


def test_a_dask_cluster_that_loses_its_only_worker_is_reported_and_keeps_the_rows(tmp_path):
    """The cluster's worker leaves after the first row (Dask would wait for another forever):
    the sweep ends with a SweepError once the cluster has had no worker for the timeout, and the
    table keeps the first row. A scheduler address is probed for Dask's handshake, and passes."""

    out = tmp_path / "s.csv"
    points = grid(parameter_scale=[1.0, 1.2, 1.4, 1.6])
    with _cluster(1) as cluster:
        leave = lambda progress: progress.done == 1 and cluster.scale(0)  # noqa: E731
        with pytest.raises(SweepError, match="has had no worker for 2 s"):
            run_sweep("paper", points, ExperimentConfig(duration=1.0), cluster.scheduler_address,
                      out=out, connect_timeout=2.0, progress=leave)  # fmt: skip
    rows = list(csv.DictReader(out.open()))
    assert 1 <= len(rows) < 4 and all(r["status"] == "completed" for r in rows)


def test_a_dask_worker_lost_is_said_and_the_others_run_its_points(capsys):
    """One of two workers leaves after the first row: the sweep says so on stderr (within about
    a second, or once every row is in), and every point still completes (Dask reruns the lost
    worker's on the other)."""

    points = grid(parameter_scale=[1.0, 1.2, 1.4, 1.6, 1.8, 2.0])
    with _cluster(2) as cluster:

        def leave(progress):  # one worker leaves, gone before the next row is taken
            if progress.done == 1:
                cluster.scale(1)
                deadline = time.monotonic() + 60
                while len(cluster.scheduler_info["workers"]) > 1 and time.monotonic() < deadline:
                    time.sleep(0.05)

        rows = run_sweep("paper", points, ExperimentConfig(duration=1.0),
                         cluster.scheduler_address, progress=leave)  # fmt: skip
    assert [r["status"] for r in rows] == ["completed"] * 6
    assert "coop-pin: the Dask cluster lost 1 of its 2 workers; Dask runs their points on the " \
        "others\n" in capsys.readouterr().err  # fmt: skip


def test_a_file_put_where_the_table_goes_while_the_sweep_runs_is_not_replaced(
    tmp_path, monkeypatch
):
    """The table's path is checked before the sweep and again at the rename of its first row."""
    import os

    import coop_pin.app.sweep as sweep
    from coop_pin.errors import OutputPathError

    out = tmp_path / "s.csv"

    def rows(scene, points, base, executor):
        out.write_text("mine\n")  # the user's, written while the first point runs
        yield 0, sweep.failed_row(0, points[0], "a row")

    monkeypatch.setattr(sweep, "_rows", rows)
    with pytest.raises(OutputPathError, match="is not recognized as a sweep table"):
        run_sweep("paper", [{"seed": 1}], ExperimentConfig(duration=0.02), workers=1, out=out)
    assert out.read_text() == "mine\n" and os.listdir(tmp_path) == ["s.csv"]


def test_a_table_of_many_columns_is_recognized_as_a_sweep_table(tmp_path):
    from coop_pin.app.sweep import _columns, _RowFile, check_output

    table = tmp_path / "wide.csv"
    points = [{f"axis{k:03d}.value": 1.0 for k in range(400)}]  # a header of some 6 KB
    with _RowFile(table, _columns(points)) as rows:
        rows.append({"point": 0, "status": "completed"})
    assert len(table.read_text().splitlines()[0]) > 4096
    assert check_output(table) == table


def test_a_pool_found_broken_at_a_submit_is_replaced_and_its_point_runs():
    """A worker can die between a wait and the next submit: the pool refuses the point; with
    nothing out on it to report the death, a new pool takes the point (it raised, once)."""
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from coop_pin.app import sweep

    started = []

    class Pool:
        def __init__(self, broken):
            self.broken = broken

        def submit(self, fn, *args):
            if self.broken:
                raise BrokenProcessPool("a child process terminated abruptly")
            future = Future()
            future.set_result({"point": args[0], "status": "completed"})
            return future

        def shutdown(self, wait=True, cancel_futures=False):
            pass

    def start():
        started.append(Pool(broken=not started))  # the first pool is broken
        return started[-1]

    rows = dict(sweep._rows("paper", [{"seed": 0}, {"seed": 1}], None, sweep._Workers(start, 2)))
    assert len(started) == 2 and sorted(rows) == [0, 1]
    assert all(row["status"] == "completed" for row in rows.values())


def test_a_stopped_local_pool_has_ended_its_manager_thread_when_shutdown_returns():
    """Python 3.11's exit wakes a pool's manager thread without a lock: one still closing its
    pipes then printed an OSError traceback after a stopped sweep's last line (seen in CI)."""
    import threading

    from coop_pin.app.sweep import _LocalWorkers

    pool = _LocalWorkers(2)
    running = [pool.submit(time.sleep, 30.0) for _ in range(2)]
    time.sleep(0.5)  # the workers have started and are running the points
    manager = pool._executor_manager_thread
    assert isinstance(manager, threading.Thread) and manager.is_alive()
    pool.shutdown(wait=False)
    assert not manager.is_alive()
    assert all(f.cancelled() or f.done() for f in running)
