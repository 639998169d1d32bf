"""The figure worker, forked before the run: the same figures, and every way it can fail ends in
every figure written (or the error that drawing them here would raise)."""

import errno
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from coop_pin.exceptions import FiguresNotDrawn, OutputWriteError
from coop_pin.experiment import ExperimentConfig, paper_experiment
from coop_pin.figure_worker import FigureWorker
from coop_pin.forked import can_fork
from coop_pin.log import RunWriter, read_run
from coop_pin.run import run_experiment

pytestmark = pytest.mark.skipif(not can_fork(), reason="no safe fork here (one core, or not Linux)")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 0.1 s paper run written without figures: its folder, arrays and metadata."""
    folder = tmp_path_factory.mktemp("worker") / "run"
    run_experiment(paper_experiment(ExperimentConfig(duration=0.1)), folder, plots=False)
    arrays, metadata, _ = read_run(folder)
    return folder, arrays, metadata


def staged(run, tmp_path):
    """A folder holding the run's data files, as the staging folder does when figures begin."""
    _, arrays, metadata = run
    folder = tmp_path / "staging"
    with RunWriter(folder, metadata["run_id"]) as writer:
        writer.add_npz("trajectory.npz", arrays)
        writer.add_json("metadata.json", metadata)
        writer.add_json("metrics.json", {})
        writer.commit(int(arrays["t"].size))
    return folder


def figures(folder):
    return {p.name: p.read_bytes() for p in folder.glob("*.png")}


def reaped(pid):
    """Whether `pid` is gone (ended and reaped: not even a zombie is left)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_the_worker_draws_the_same_bytes_as_this_process(run, tmp_path):
    from coop_pin.plots import write_figures

    _, arrays, metadata = run
    here = tmp_path / "here"
    here.mkdir()
    expected = {p.name for p in write_figures(arrays, metadata, here, processes=1)}
    folder = staged(run, tmp_path)
    worker = FigureWorker.start()
    assert worker is not None
    pid = worker.pid
    with worker:
        paths = worker.draw(folder, arrays, metadata)
    assert {p.name for p in paths} == expected and len(expected) == 10
    assert figures(folder) == figures(here)
    assert reaped(pid)
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_run_draws_its_figures_without_importing_matplotlib(tmp_path):
    """The worker imports matplotlib, not the run's process (which only waits for it)."""
    code = (
        "import sys; from coop_pin.experiment import ExperimentConfig, paper_experiment; "
        "from coop_pin.run import run_experiment; "
        f"run_experiment(paper_experiment(ExperimentConfig(duration=0.05)), {str(tmp_path)!r}); "
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
    assert len(list(tmp_path.glob("*.png"))) == 10
    read_run(tmp_path)  # whole: the manifest checks every file


def test_a_worker_killed_before_it_draws_leaves_every_figure_to_this_process(run, tmp_path):
    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    with FigureWorker.start() as worker:
        os.kill(worker.pid, signal.SIGKILL)  # the OOM killer, while the run's loop runs
        time.sleep(0.2)
        paths = worker.draw(folder, arrays, metadata)
    assert len(paths) == 10 and all(p.exists() for p in paths)


def test_a_worker_killed_mid_figure_leaves_no_temporary_file(run, tmp_path, monkeypatch):
    """Killed while writing a figure (its temporary file begun): every figure, none half."""
    import coop_pin.figure_worker as figure_worker
    from coop_pin.log.files import _temporary_name

    _, arrays, metadata = run
    folder = staged(run, tmp_path)

    def killed_mid_write(folder, report):
        (folder / _temporary_name("fig1_object.png")).write_bytes(b"half")
        os.kill(os.getpid(), signal.SIGKILL)

    monkeypatch.setattr(figure_worker, "_outcome", killed_mid_write)  # the fork inherits it
    with FigureWorker.start() as worker:
        paths = worker.draw(folder, arrays, metadata)
    assert len(paths) == 10
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_hung_worker_is_ended_and_the_figures_drawn_here(run, tmp_path, monkeypatch):
    import coop_pin.figure_worker as figure_worker

    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    monkeypatch.setattr(figure_worker, "HANG_TIMEOUT", 0.5)
    monkeypatch.setattr(figure_worker, "_outcome", lambda folder, report: time.sleep(60))
    start = time.monotonic()
    with FigureWorker.start() as worker:
        pid = worker.pid
        paths = worker.draw(folder, arrays, metadata)
    assert time.monotonic() - start < 20
    assert len(paths) == 10 and reaped(pid)


def test_a_figure_that_fails_in_the_worker_is_named(run, tmp_path, monkeypatch):
    from test_plots import _failing_second_figure

    import coop_pin.plots.write as write

    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    names = list(write.run_jobs(arrays, write.figure_setup(metadata)))
    monkeypatch.setattr(write, "run_jobs", _failing_second_figure(ValueError("a bad figure")))
    with FigureWorker.start() as worker, pytest.raises(FiguresNotDrawn) as raised:
        worker.draw(folder, arrays, metadata)
    assert raised.value.failed == {names[1]: "ValueError: a bad figure"}
    assert sorted(p.name for p in raised.value.paths) == sorted(set(names) - {names[1]})
    assert sorted(p.name for p in folder.glob("*.png")) == sorted(set(names) - {names[1]})


def test_a_full_disk_in_the_worker_is_raised_with_its_errno_and_cause(run, tmp_path, monkeypatch):
    from test_plots import _failing_second_figure

    import coop_pin.plots.write as write

    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    full = OutputWriteError("disk full", folder / "x.png", errno.ENOSPC)
    full.__cause__ = OSError(errno.ENOSPC, "No space left on device", str(folder / "x.png"))
    monkeypatch.setattr(write, "run_jobs", _failing_second_figure(full))
    with FigureWorker.start() as worker, pytest.raises(OutputWriteError, match="disk full") as e:
        worker.draw(folder, arrays, metadata)
    assert e.value.errno == errno.ENOSPC
    assert isinstance(e.value.__cause__, OSError) and e.value.__cause__.errno == errno.ENOSPC


def test_a_worker_closed_without_a_folder_ends_and_writes_nothing(tmp_path):
    worker = FigureWorker.start()
    pid = worker.pid
    worker.close()
    worker.close()  # twice: nothing left to end
    assert reaped(pid)
    assert list(tmp_path.iterdir()) == []


def test_the_worker_ignores_the_signals_that_stop_the_run():
    """Ctrl-C reaches the whole foreground group: the run acts on it; the worker waits."""
    with FigureWorker.start() as worker:
        time.sleep(0.5)  # past the fork's signal mask, into its wait
        for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            os.kill(worker.pid, number)
        time.sleep(0.2)
        assert os.waitpid(worker.pid, os.WNOHANG) == (0, 0)  # still running
        assert os.getpgid(worker.pid) == worker.pid  # its own group: close() ends what it forks


def test_a_stopped_run_with_a_worker_keeps_its_folder_and_figures(tmp_path):
    """SIGTERM during the loop: the run ends "interrupted" and is written with every figure."""
    code = (
        "import os, signal, threading, time\n"
        "from coop_pin.experiment import ExperimentConfig, paper_experiment\n"
        "from coop_pin.run import run_experiment\n"
        "def stop(t):\n"
        "    if t > 0.3 and not getattr(stop, 'sent', False):\n"
        "        stop.sent = True; os.kill(os.getpid(), signal.SIGTERM)\n"
        f"s = run_experiment(paper_experiment(ExperimentConfig(duration=3.0)), {str(tmp_path)!r},"
        " progress=stop)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr  # the loop's signal: it stopped the run, and only that
    arrays, metadata, _ = read_run(tmp_path)
    assert metadata["status"] == "interrupted" and 0.3 < arrays["t"][-1] < 3.0
    assert len(list(tmp_path.glob("*.png"))) == 10
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "interrupted"
    assert np.all(np.isfinite(arrays["t"]))
