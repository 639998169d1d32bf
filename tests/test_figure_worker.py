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


def started():
    """A worker (the module is skipped where none can be forked)."""
    worker = FigureWorker.start()
    assert worker is not None, "no worker: is another thread alive?"
    return worker


def open_fds():
    return set(os.listdir("/proc/self/fd"))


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
    worker = started()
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
    with started() as worker:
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
    with started() as worker:
        paths = worker.draw(folder, arrays, metadata)
    assert len(paths) == 10
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_hung_worker_is_ended_and_the_figures_drawn_here(run, tmp_path, monkeypatch):
    import coop_pin.figure_worker as figure_worker
    import coop_pin.plots  # noqa: F401  (imported already: the worker waits at once)

    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    marker = tmp_path / "hung"

    def hang(folder, report):
        marker.touch()
        time.sleep(60)

    monkeypatch.setattr(figure_worker, "HANG_TIMEOUT", 1.0)
    monkeypatch.setattr(figure_worker, "_outcome", hang)
    start = time.monotonic()
    with started() as worker:
        pid = worker.pid
        paths = worker.draw(folder, arrays, metadata)
    assert marker.exists()  # it hung where it draws
    assert time.monotonic() - start < 20
    assert len(paths) == 10 and reaped(pid)


def test_a_worker_killed_while_both_its_processes_draw_leaves_every_figure_whole(run, tmp_path):
    """SIGKILL to the worker mid-drawing: its child dies with it; all drawn here, none half."""
    import threading

    import coop_pin.plots  # noqa: F401

    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    with started() as worker:
        pid = worker.pid
        killer = threading.Timer(0.5, os.kill, (pid, signal.SIGKILL))
        killer.start()
        paths = worker.draw(folder, arrays, metadata)
        killer.join()
    assert len(paths) == 10 and all(p.stat().st_size > 1000 for p in paths)
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_figure_that_fails_in_the_worker_is_named(run, tmp_path, monkeypatch):
    from test_plots import _failing_second_figure

    import coop_pin.plots.write as write

    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    names = list(write.run_jobs(arrays, write.figure_setup(metadata)))
    monkeypatch.setattr(write, "run_jobs", _failing_second_figure(ValueError("a bad figure")))
    with started() as worker, pytest.raises(FiguresNotDrawn) as raised:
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
    with started() as worker, pytest.raises(OutputWriteError, match="disk full") as e:
        worker.draw(folder, arrays, metadata)
    assert e.value.errno == errno.ENOSPC
    assert isinstance(e.value.__cause__, OSError) and e.value.__cause__.errno == errno.ENOSPC


def test_a_worker_whose_parent_closes_the_pipe_ends_by_itself():
    worker = started()
    pid = worker.pid
    os.close(worker._command)  # as the parent's end does
    worker._command = -1
    deadline = time.monotonic() + 30
    while os.waitpid(pid, os.WNOHANG) == (0, 0):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    worker.pid = 0  # reaped here
    worker.close()
    worker.close()  # twice: nothing left to end


def test_a_worker_dies_with_its_parent(run, tmp_path):
    """The run's process killed (SIGKILL) while the worker draws: the worker is killed too."""
    folder = staged(run, tmp_path)
    code = (
        "import json, os, signal, sys, time\n"
        "from coop_pin.figure_worker import FigureWorker\n"
        "from coop_pin.forked import write_all\n"
        "w = FigureWorker.start()\n"
        "print(w.pid, flush=True)\n"
        f"write_all(w._command, json.dumps({{'folder': {str(folder)!r}}}).encode())\n"
        "os.close(w._command)\n"
        "time.sleep(0.2)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == -signal.SIGKILL
    pid = int(out.stdout.split()[0])
    deadline = time.monotonic() + 10
    while os.path.exists(f"/proc/{pid}") and _state(pid) != "Z":
        assert time.monotonic() < deadline, "the worker outlived its parent"
        time.sleep(0.05)
    drawn = figures(folder)
    time.sleep(1.0)
    assert figures(folder) == drawn  # nothing drawn after


def _state(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"


def test_a_fork_that_fails_gives_no_worker_and_leaves_signals_and_files_as_they_were(
    monkeypatch,
):
    def no_fork():
        raise OSError(errno.ENOMEM, "Cannot allocate memory")

    fds, mask = open_fds(), signal.pthread_sigmask(signal.SIG_BLOCK, [])
    monkeypatch.setattr(os, "fork", no_fork)
    assert FigureWorker.start() is None
    assert open_fds() == fds and signal.pthread_sigmask(signal.SIG_BLOCK, []) == mask


@pytest.mark.parametrize("taken_by", ["this thread", "another thread"])
def test_a_signal_during_the_fork_ends_the_worker_before_it_is_raised(monkeypatch, taken_by):
    """Ctrl-C while the worker is forked: raised once it exists, after it is ended and reaped.

    Blocked in this thread, the signal waits for the block's end. Taken by another thread of the
    process (a native library's), Python runs the handler in this thread wherever it is: here
    just after the fork returns, before the worker is known (simulated by calling it there).
    """
    real_fork, children = os.fork, []

    def fork():
        if taken_by == "this thread":
            os.kill(os.getpid(), signal.SIGINT)  # blocked in this thread: pending
        pid = real_fork()
        if pid:
            children.append(pid)
            if taken_by == "another thread":
                signal.getsignal(signal.SIGINT)(signal.SIGINT, None)
        return pid

    fds = open_fds()
    monkeypatch.setattr(os, "fork", fork)
    # Python's own handler, whatever the suite inherited (a background job ignores SIGINT)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            FigureWorker.start()
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.undo()
    (pid,) = children
    with pytest.raises(ChildProcessError):  # ended and reaped
        os.waitpid(pid, os.WNOHANG)
    assert open_fds() == fds


def test_a_worker_that_cannot_read_the_folder_leaves_the_figures_to_this_process(run, tmp_path):
    """Any error but an output error (here a damaged trajectory.npz): drawn here, not lost."""
    _, arrays, metadata = run
    folder = staged(run, tmp_path)
    (folder / "trajectory.npz").write_bytes(b"not an npz")
    with started() as worker:
        paths = worker.draw(folder, arrays, metadata)
    assert len(paths) == 10


def test_the_worker_ignores_the_signals_that_stop_the_run():
    """Ctrl-C reaches the whole foreground group: the run acts on it; the worker waits."""
    with started() as worker:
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
