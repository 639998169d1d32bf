"""Parameter sweeps and Monte Carlo studies: many runs of one scene, one table of metrics.

A point is a dict of settings (`duration`, `uncertainty.parameter_scale`, `gains.ell`, `seed`,
...); `grid` and `random_points` make points, `run_sweep` runs them on local processes or a Dask
cluster (every run reproducible from its point), `summarize` and `write_csv` report the rows.
Every point is checked before any worker starts; a point that fails in its worker anyway is a
row with status "error" and the others are kept. docs/sweeps.md describes the table and progress.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import math
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
import urllib.parse
from collections.abc import Callable, Generator, Iterable, Mapping, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    BrokenExecutor,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from .. import validation
from ..errors import CoopPinError, InvalidValue, SchedulerUnreachable, SweepError
from .runs import Written, atomic_write, refuse_foreign_file
from .runs.files import open_folder, refuse_replacing, temporary_name
from .settings import MAX_POINTS, check_point, check_points

CONVERGED = 2e-3  # [m]: a run converged when its object error after the settle time stays below
CONNECT_TIMEOUT = 5.0  # [s]: a Dask scheduler that does not answer by then is reported
DASK_WINDOW = 1000  # points out on a Dask cluster at once (more than its threads: it stays busy)
METRIC_COLUMNS = (
    "object_error_final", "settle_time", "object_error_max_after_settle", "object_error_late",
    "object_orientation_error_late", "force_error_final_max", "torque_rms_max",
    "saturated_fraction_max",
)  # fmt: skip
# [s]: the time the run's log reached (the duration, unless it stopped), and the run's wall time
TIMING_COLUMNS = ("simulated_time", "wall_time")
RESULT_COLUMNS = ("status", "message", *METRIC_COLUMNS, "converged", *TIMING_COLUMNS)


def grid(**axes: Sequence[Any]) -> list[dict[str, Any]]:
    """Every combination of the given values (one keyword per axis, a list of values each)."""
    names = list(axes)
    for name, values in axes.items():
        if not validation.is_list(values) or not len(values):
            raise SweepError(
                f"sweep axis {name} needs a list of one or more values, got {values!r}"
            )
    count = math.prod(len(v) for v in axes.values())
    if count > MAX_POINTS:
        raise SweepError(
            f"the grid has {count} points, more than {MAX_POINTS}; sweep fewer values at a time"
        )
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*axes.values())]


def random_points(
    count: int, ranges: Mapping[str, tuple[float, float]], seed: int = 0
) -> list[dict[str, Any]]:
    """`count` points drawn uniformly in `ranges`, each with its own seed (reproducible)."""
    with validation.reported_as(SweepError, "random points: "):
        validation.integer(count, "count", at_least=1, at_most=MAX_POINTS)
        validation.integer(seed, "seed", at_least=0)
        for name, bounds in ranges.items():
            low, high = validation.vector(bounds, name, 2)
            if low > high:
                raise InvalidValue(name, f"the range LOW,HIGH has LOW > HIGH: {low:g} > {high:g}")
    rng = np.random.default_rng(seed)
    return [
        {name: float(rng.uniform(low, high)) for name, (low, high) in ranges.items()}
        | {"seed": int(seed * 100003 + k)}
        for k in range(count)
    ]


_PLANS: dict[tuple, Any] = {}  # per worker process: plans shared by the runs of a sweep


def _shared_plan(experiment: Any) -> Any:
    """The experiment's plan, made once per process for the runs with the same desired signals.

    Those depend on the scene, the motion's duration and sampling and the desired forces, not on
    gains, parameter errors, offsets or sensors (theory §4.3-4.5): a row does not depend on others.
    """
    c = experiment.config
    if c.loop != "sampled":
        return None
    # the scene as loaded (not its name): a worker that outlives an edited scene file re-plans
    key = (
        repr(experiment.scene.spec), c.duration, c.control_period, c.internal_force,
        c.literal_forces, c.object_belief(),
    )  # fmt: skip
    if key not in _PLANS:
        _PLANS.clear()  # one study at a time: keep memory bounded
        _PLANS[key] = experiment.plan()
    return _PLANS[key]


def run_point(scene: str, point: Mapping[str, Any], base: Any = None) -> dict[str, Any]:
    """Run one point of a sweep (in this process); returns a flat row of metrics.

    Its status is `coop-pin run`'s (`coop_pin.verdict.judge`); the late errors are over the last
    `[tracking] window`.
    """
    from ..experiments import ExperimentConfig, scene_experiment
    from ..metrics import compute_metrics
    from ..scene import build_scene, load_scene_spec
    from ..verdict import judge

    spec = load_scene_spec(scene)
    config = check_point(point, base or ExperimentConfig(), spec)
    experiment = scene_experiment(build_scene(spec), config)
    result = experiment.run(plan=_shared_plan(experiment))
    names = [r.name for r in experiment.scene.robots]
    tracking = experiment.scene.spec.tracking
    settle = min(4.0, 2.0 * config.duration / 3)
    metrics = compute_metrics(result.arrays, names, settle_time=settle, window=tracking.window)
    status, message = judge(result.status, result.message, metrics, tracking, short_note=False)
    robots = metrics["robots"].values()
    known = [m["saturated_fraction"] for m in robots if m.get("saturated_fraction") is not None]
    # (None: the plant does not say)
    after, times = metrics["object_position_error_max_after_settle"], result.arrays["t"]
    return dict(point) | {
        "status": status, "message": message,
        "object_error_final": metrics["object_position_error_final"],
        "settle_time": metrics["settle_time"],
        "object_error_max_after_settle": after,
        "object_error_late": metrics["object_position_error_late"],
        "object_orientation_error_late": metrics["object_orientation_error_late"],
        "force_error_final_max": max(m["force_error_final"] for m in robots),
        "torque_rms_max": max(m["torque_rms"] for m in robots),
        "saturated_fraction_max": max(known) if known else math.nan,
        "converged": bool(status == "completed" and math.isfinite(after) and after < CONVERGED),
        "simulated_time": float(times[-1]) if times.size else 0.0,
    }  # fmt: skip


def _run_row(index: int, scene: str, point: Mapping[str, Any], base: Any) -> dict[str, Any]:
    """The row of point `index` (in a worker), status "error" if it raised; its `wall_time` [s]."""
    start = time.perf_counter()
    try:
        row = {"point": index} | run_point(scene, point, base)
    except Exception as e:  # any failure of this point is its row; the sweep goes on
        row = failed_row(index, point, error_line(e))
    return row | {"wall_time": time.perf_counter() - start}


def failed_row(index: int, point: Mapping[str, Any], message: str) -> dict[str, Any]:
    """The row of a point that did not run: its values, status "error", the message, no metrics."""
    nan = dict.fromkeys([*METRIC_COLUMNS, "converged", *TIMING_COLUMNS], math.nan)
    row = {"point": index} | dict(point) | {"status": "error", "message": message}
    return row | nan | {"converged": False}


def error_line(error: BaseException) -> str:
    """An error's message on one line (a foreign error keeps its type's name)."""
    text = str(error) if isinstance(error, CoopPinError) else f"{type(error).__name__}: {error}"
    return validation.one_line(" ".join(text.split()))


def run_sweep(
    scene: str,
    points: Iterable[Mapping[str, Any]],
    base: Any = None,
    scheduler: Any = None,
    workers: int | None = None,
    out: Path | str | None = None,
    connect_timeout: float = CONNECT_TIMEOUT,
    progress: Callable[[SweepProgress], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every point; rows come back in the points' order.

    Args:
        scene: Built-in scene name or TOML path (every worker loads it).
        points: The settings of each run.
        base: The ExperimentConfig the points modify (default: the default config).
        scheduler: None (local processes), a Dask scheduler address, or a Dask Client.
        workers: Local worker processes (default: the machine's cores, at most one per point).
        out: A CSV file: each row appended as it finishes, the whole rewritten in order at the end.
        connect_timeout: How long a scheduler address may take to answer [s].
        progress: Called in this process as each row finishes (after it is written), with the
            counts so far (`SweepProgress`; e.g. a `ProgressPrinter`).

    Raises:
        SweepError: A bad point (named), `out` a folder, `workers` < 1, before anything runs.
        SchedulerUnreachable: No scheduler answers at the address within `connect_timeout`.
        SceneError, RobotLoadError: The scene does not load (once, in this process).
    """
    from ..experiments import ExperimentConfig
    from ..scene import build_scene, load_scene_spec
    from ..scene.build import input_files

    start = time.perf_counter()
    todo = [dict(p) for p in points]
    base = base or ExperimentConfig()
    spec = load_scene_spec(scene)
    path = check_output(out, input_files(spec, scene)) if out is not None else None
    if workers is not None:
        with validation.reported_as(SweepError, ""):
            validation.integer(workers, "workers", at_least=1)
    check_points(todo, base, spec)
    build_scene(spec)  # a scene that does not load is one error, not N rows
    with (
        _RowFile(path, _columns(todo)) as stream,
        _executor(
            scheduler, min(workers or os.cpu_count() or 1, len(todo)), connect_timeout
        ) as where,
    ):
        finished, rows, failed = _rows(scene, todo, base, where), list(todo), 0
        try:  # each row in the points' order, written and reported as it finishes
            for done, (index, row) in enumerate(finished, start=1):
                rows[index] = row
                stream.append(row)
                failed += row.get("status") == "error"
                if progress is not None:
                    elapsed = time.perf_counter() - start
                    progress(SweepProgress(done, len(todo), failed, elapsed, index))
        finally:  # stopped (Ctrl-C, the progress raising): the runs end now, not when collected
            finished.close()
    if path is not None:
        refuse_foreign_file(path, SWEEP_TABLE)  # (the table it put in place, unless replaced)
        write_csv(rows, path)
    return rows


@dataclass(frozen=True)
class SweepProgress:
    """How far a sweep has come when a row finishes.

    Attributes:
        done: Rows finished so far (failed ones included).
        total: Points in the sweep.
        failed: Rows finished with status "error".
        elapsed: Wall time since `run_sweep` was called [s].
        point: The index of the point just finished.
    """

    done: int
    total: int
    failed: int
    elapsed: float
    point: int

    @property
    def runs_per_minute(self) -> float:
        """Rows finished per minute of wall time so far [1/min]."""
        return 60.0 * self.done / self.elapsed if self.elapsed > 0 else math.nan

    @property
    def remaining(self) -> float:
        """The wall time left at the pace so far [s]."""
        return (self.total - self.done) * self.elapsed / self.done if self.done else math.nan


def _clock(seconds: float) -> str:
    """A duration as H:MM:SS ('-:--:--' when not known)."""
    if not math.isfinite(seconds):
        return "-:--:--"
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{secs:02d}"


def progress_line(progress: SweepProgress) -> str:
    """`sweep: 12/40 runs done, 1 failed, 5.3 runs/min, elapsed 0:02:16, eta 0:05:16`."""
    p = progress
    return (
        f"sweep: {p.done}/{p.total} runs done, {p.failed} failed, {p.runs_per_minute:.1f} "
        f"runs/min, elapsed {_clock(p.elapsed)}, eta {_clock(p.remaining)}"
    )


class ProgressPrinter:
    """A sweep's progress on a stream (a `run_sweep` progress callback); `close` it at the end.

    On a terminal, one bar redrawn at most every `refresh` s; elsewhere a `progress_line` at each
    tenth of the points, every `every` s, and at the last row.
    """

    def __init__(
        self,
        stream: IO[str] | None = None,
        tty: bool | None = None,
        every: float = 10.0,
        refresh: float = 0.25,
    ) -> None:
        """Print to `stream` (default stderr); `tty` None: ask the stream whether it is one."""
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.every, self.refresh = every, refresh
        self.shown_at, self.tenths, self.width = -math.inf, 0, 0

    def __call__(self, progress: SweepProgress) -> None:
        """Show `progress` if it is time to (a terminal: `[#####.....] 12/40 runs, ...`)."""
        p = progress
        tenths = 10 * p.done // p.total
        waited = p.elapsed - self.shown_at
        due = waited >= self.refresh if self.tty else waited >= self.every or tenths > self.tenths
        if not (due or p.done == p.total):
            return
        self.shown_at, self.tenths, filled = p.elapsed, tenths, 20 * p.done // p.total
        if self.tty:
            text = (
                f"[{'#' * filled}{'.' * (20 - filled)}] {p.done}/{p.total} runs, {p.failed} "
                f"failed, {p.runs_per_minute:.1f} runs/min, eta {_clock(p.remaining)}"
            )
            self.stream.write("\r" + text.ljust(self.width))
            self.width = len(text)
        else:
            self.stream.write(progress_line(p) + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the terminal's line (nothing to do in a log)."""
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()
            self.width = 0


def _columns(points: Sequence[Mapping[str, Any]]) -> list[str]:
    """The CSV's columns: the point index, every point name (first seen first), the results."""
    return ["point", *dict.fromkeys(k for p in points for k in p), *RESULT_COLUMNS]


_Rows = Generator[tuple[int, dict[str, Any]], None, None]  # (index, row) as each finishes
RETRIES = 1  # a point whose local worker died runs once more, alone, before it is a failed row


@dataclass(frozen=True)
class _Workers:
    """Where the points run.

    `start()` gives an executor (again after a local pool broke), at most `window` points are
    out at once, and `alive(final)` raises when no worker can run them (`final`: the last
    call, after every row).
    """

    start: Callable[[], Executor]
    window: int
    alive: Callable[[bool], None] = lambda final: None


def _rows(scene: str, points: list[dict[str, Any]], base: Any, workers: _Workers) -> _Rows:
    """(index, row) of every point as the workers finish them; stopped, ends the runs.

    A local pool whose worker dies (killed, crashed, the OOM killer) fails every point out on
    it; with at most `window` out, those are the running ones. Each runs `RETRIES` more time,
    alone, so that only a point that kills its worker again is a failed row. A point whose
    result is lost otherwise (a Dask worker that left with it) runs `RETRIES` more time too.
    """
    waiting, died = list(range(len(points)))[::-1], [0] * len(points)
    suspects: list[int] = []  # points out on a pool that broke: each runs again, alone
    out: dict[Future, tuple[int, Executor]] = {}  # the points out, and the pool each is on
    executor, retried = workers.start(), False  # retried: a suspect is out, alone

    def submit(queue: list[int]) -> bool:
        """The last point of `queue` out on the pool; False if the pool broke since the last wait.

        (A worker died: the points out on it say so when waited for.)
        """
        try:
            future = executor.submit(_run_row, queue[-1], scene, points[queue[-1]], base)
        except BrokenExecutor:
            return False
        out[future] = queue.pop(), executor
        return True

    try:
        while waiting or suspects or out:
            broken = False
            if suspects and not out:
                retried = submit(suspects)
                broken = not retried
            while waiting and not suspects and not retried and len(out) < workers.window:
                if not submit(waiting):
                    broken = True
                    break
            if broken and not out:  # nothing out on the broken pool to say so: a new pool
                executor.shutdown(wait=False)
                executor = workers.start()
                continue
            done, _ = wait(out, timeout=1.0, return_when=FIRST_COMPLETED)
            workers.alive(False)  # (at most once a second)
            for future in done:
                if future not in out:  # of a broken pool: handled with the first of its points
                    continue
                index, pool = out.pop(future)
                retried = False
                try:
                    row = future.result()
                except BrokenExecutor as e:  # its pool is gone: a new one, and its points again
                    if pool is executor:
                        executor.shutdown(wait=False)
                        executor = workers.start()
                    for i in [index, *(out.pop(f)[0] for f in list(out) if out[f][1] is pool)]:
                        died[i] += 1
                        if died[i] <= RETRIES:
                            suspects.append(i)
                        else:
                            message = f"its worker died {died[i]} times ({error_line(e)})"
                            yield i, failed_row(i, points[i], message)
                    continue
                except Exception as e:  # the worker's, not the point's (`_run_row` returns those):
                    died[index] += 1  # a Dask worker lost with its result, a comm that broke
                    if died[index] <= RETRIES:
                        waiting.append(index)
                        continue
                    message = f"its worker failed {died[index]} times ({error_line(e)})"
                    row = failed_row(index, points[index], message)
                yield index, row
        workers.alive(True)
    except BaseException:
        executor.shutdown(wait=False)  # cancels what has not run, ends what runs
        raise


@contextlib.contextmanager
def _executor(scheduler: Any, workers: int, timeout: float) -> Generator[_Workers, None, None]:
    """Local worker processes (`scheduler` None), or a Dask client's (given, or on an address)."""
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            yield _Workers(lambda: stack.enter_context(_LocalWorkers(workers)), workers)
            return
        from dask.distributed import Client

        client = scheduler
        if not isinstance(scheduler, Client):
            client = stack.enter_context(connect(scheduler, timeout))
        executor = client.get_executor(pure=False)
        yield _Workers(lambda: executor, DASK_WINDOW, _DaskWatch(client, timeout))


class _DaskWatch:
    """Watches a Dask cluster's workers, asking its scheduler at most once a second.

    Says on stderr when the cluster loses workers (Dask reruns their points on the others; at
    the latest once every row is in), and raises `SweepError` once it has had no worker for
    `timeout` s: Dask would wait for one forever (its only worker died, or none ever joined).
    """

    def __init__(self, client: Any, timeout: float) -> None:
        self.client, self.timeout = client, timeout
        self.since: float | None = None  # since when it has had no worker
        self.workers: int | None = None  # how many it had when last asked
        self.asked = -math.inf

    def __call__(self, final: bool = False) -> None:
        if time.monotonic() - self.asked < 1.0 and not final:
            return
        self.asked = time.monotonic()
        workers = len(self.client.scheduler_info().get("workers", {}))
        if self.workers is not None and workers < self.workers:
            print(
                f"coop-pin: the Dask cluster lost {self.workers - workers} of its "
                f"{self.workers} workers; Dask runs their points on the others",
                file=sys.stderr, flush=True,
            )  # fmt: skip
        self.workers = workers
        if workers:
            self.since = None
            return
        self.since = self.since or time.monotonic()
        if time.monotonic() - self.since >= self.timeout:
            raise SweepError(
                f"the Dask cluster at {self.client.scheduler.address} has had no worker for "
                f"{self.timeout:g} s (its workers died or none joined); the points not run are "
                "not in the table: start workers (dask worker ADDRESS) and run the sweep again"
            )


class _LocalWorkers(ProcessPoolExecutor):
    """Worker processes that leave signals to this one and, on `shutdown(wait=False)`, end now.

    (`ProcessPoolExecutor.terminate_workers` is Python 3.14's; the workers are the children it
    started.)
    """

    def __init__(self, workers: int) -> None:
        super().__init__(max_workers=workers, initializer=_leave_signals_to_the_parent)
        self._before = set(multiprocessing.active_children())

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """`ProcessPoolExecutor.shutdown`; without `wait`, also cancel all and end the workers.

        Ended so, the pool's manager thread is waited for (it ends once its workers have): in
        Python 3.11 the interpreter's exit wakes it without a lock, and, if it is closing its
        wake-up pipe at that instant, prints an OSError traceback after the command's last
        line (seen in CI after a sweep's SIGTERM).
        """
        started = set(multiprocessing.active_children()) - self._before
        manager: threading.Thread | None = getattr(self, "_executor_manager_thread", None)
        super().shutdown(wait=wait, cancel_futures=cancel_futures or not wait)
        if not wait:
            for process in started:
                process.kill()  # (a worker writes nothing: its row is lost, no file)
            if manager is not None:
                manager.join(timeout=MANAGER_JOIN)


def _leave_signals_to_the_parent() -> None:
    """In a local worker: ignore SIGINT, SIGTERM, SIGHUP; the parent stops the sweep and them.

    A parent that cannot (SIGKILL, a crash) leaves its workers to the watch below, which ends
    each within `PARENT_POLL` seconds of the parent's end.
    """
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_IGN)
    parent = os.getppid()
    threading.Thread(target=_end_with, args=(parent,), daemon=True).start()


MANAGER_JOIN = 5.0  # [s]: the longest a stopped pool's manager thread is waited for
PARENT_POLL = 0.5  # [s]: how often a local worker checks that the sweep's process still runs


def _end_with(parent: int) -> None:
    """End this worker process once `parent` has ended (it is then another's child)."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os._exit(1)  # nothing to keep: a worker writes no file, its row is the parent's


def connect(address: str, timeout: float = CONNECT_TIMEOUT) -> Any:
    """A Dask `Client` on the scheduler at `address`, or a typed error within `timeout` s.

    A TCP or TLS address is first tried with a plain socket: a failing `Client` would leave its
    event-loop thread running, and one on a service that waits for the client to speak first
    (HTTP) would wait forever. A Dask scheduler on TCP speaks first: its handshake.
    """
    endpoint = _tcp_endpoint(str(address))
    if endpoint is not None:
        try:
            with socket.create_connection(endpoint, timeout=timeout) as probe:
                if not str(address).startswith("tls://") and not probe.recv(1):
                    raise ConnectionResetError("closed without a word")
        except TimeoutError:  # (socket.timeout)
            raise SchedulerUnreachable(
                str(address),
                timeout,
                "what answers there is not a Dask scheduler: it sent no handshake",
            ) from None
        except OSError as e:
            raise SchedulerUnreachable(str(address), timeout, error_line(e)) from None
    from dask.distributed import Client

    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError) as e:
        raise SchedulerUnreachable(str(address), timeout, error_line(e)) from None
    except ValueError as e:
        raise SweepError(
            f"--scheduler {address!r} is not a Dask scheduler address ({error_line(e)}); write it "
            "as tcp://HOST:PORT"
        ) from None
    except Exception as e:  # another service at the address: Dask's handshake reads garbage
        raise SchedulerUnreachable(
            str(address), timeout, f"what answers there is not a Dask scheduler ({error_line(e)})"
        ) from None


def _tcp_endpoint(address: str) -> tuple[str, int] | None:
    """(host, port) of a TCP or TLS scheduler address; None for Dask's other kinds (ucx://, ...).

    Raises:
        SweepError: A TCP address without a host and a port.
    """
    scheme, separator, rest = address.partition("://")
    if not separator:
        scheme, rest = "tcp", address  # HOST:PORT, which Dask reads as TCP
    if scheme not in ("tcp", "tls"):
        return None
    try:
        parts = urllib.parse.urlsplit(f"tcp://{rest}")
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or port is None or parts.path:
        raise SweepError(
            f"--scheduler {address!r} is not a Dask scheduler address (no HOST:PORT in it); "
            "write it as tcp://HOST:PORT"
        )
    return host, port


def _is_sweep_table(head: bytes) -> bool:
    """Whether a file starts with a sweep table's header (`_columns`: point, ..., status, ...)."""
    header = head.split(b"\n", 1)[0].decode("utf-8", errors="replace")
    fields = next(csv.reader([header]), [])
    return bool(fields) and fields[0] == "point" and "status" in fields


def check_output(out: Path | str, inputs: Iterable[Path | str] = ()) -> Path:
    """The CSV path, refused unless new or a sweep's table, not one of `inputs` nor a run's."""
    from .runs import check_file_target

    path = Path(out)
    if not str(out):
        raise SweepError("--out '' is empty; give a file name for the table, e.g. sweep.csv")
    if path.is_dir() or str(out).endswith(("/", os.sep)):
        raise SweepError(
            f"--out {out} is a folder; give a file name for the table, e.g. {path / 'sweep.csv'}"
        )
    return check_file_target(path, inputs, SWEEP_TABLE)


SWEEP_TABLE = Written("sweep table (a CSV from --out)", _is_sweep_table)


class _RowFile:
    """The CSV as rows finish: a file beside the table, put in its place at the first row."""

    def __init__(self, path: Path | None, columns: Sequence[str]) -> None:
        self.path, self.columns = path, list(columns)
        self.handle: IO[str] | None = None
        self.temporary: Path | None = None  # until the first row

    def __enter__(self) -> _RowFile:
        """Open the temporary file (the table's folder made) and write the header."""
        if self.path is not None:
            temporary = self.path.parent / temporary_name(self.path.name)
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
                self.handle = os.fdopen(os.open(temporary, flags, 0o666), "w", newline="")
            except OSError as e:
                raise self._error(e) from None
            self.temporary = temporary
            self.writer = csv.DictWriter(self.handle, fieldnames=self.columns)
            self.writer.writeheader()
            self.handle.flush()
        return self

    def _error(self, error: OSError) -> SweepError:
        return SweepError(
            f"--out {self.path} cannot be written ({error.strerror}); choose another file"
        )

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one finished row now (the first puts the new table in place)."""
        if self.handle is not None:
            self.writer.writerow({k: _cell(row.get(k, "")) for k in self.columns})
            self.handle.flush()
            if self.temporary is not None:
                self._put_in_place()

    def _put_in_place(self) -> None:
        """Rename the new table, header and first row on disk, over the table's path."""
        assert self.handle is not None and self.temporary is not None and self.path is not None
        try:
            os.fsync(self.handle.fileno())
            with open_folder(self.path.parent) as fd:
                refuse_replacing(self.path.name, fd, self.path)  # only ever a regular file
                refuse_foreign_file(self.path.name, SWEEP_TABLE, fd, self.path)  # a table
                os.replace(self.temporary.name, self.path.name, src_dir_fd=fd, dst_dir_fd=fd)
        except OSError as e:
            raise self._error(e) from None
        self.temporary = None

    def __exit__(self, *_: object) -> None:
        """Close the file (the rows written so far stay); remove it if it has none."""
        if self.handle is not None:
            self.handle.close()
        if self.temporary is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.temporary)


def failed_points(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows whose point did not run (status "error")."""
    return [r for r in rows if r.get("status") == "error"]


def summarize(rows: Sequence[Mapping[str, Any]], wall_time: float | None = None) -> dict[str, Any]:
    """Fraction converged, percentiles (5, 50, 95) of the final errors, failures, `throughput`."""

    def percentiles(key: str) -> list[float]:
        values = np.array([r[key] for r in rows], dtype=float)
        values = values[np.isfinite(values)]
        return np.percentile(values, [5, 50, 95]).tolist() if values.size else [math.nan] * 3

    return {
        "runs": len(rows),
        "fraction_converged": float(np.mean([r["converged"] for r in rows])) if rows else math.nan,
        "object_error_final_p5_p50_p95": percentiles("object_error_final"),
        "force_error_final_p5_p50_p95": percentiles("force_error_final_max"),
        "failed": len(failed_points(rows)),
        "failed_points": [r.get("point") for r in failed_points(rows)],
    } | throughput(rows, wall_time)


def throughput(rows: Sequence[Mapping[str, Any]], wall_time: float | None) -> dict[str, Any]:
    """The sweep's pace: wall time [s], runs per minute, simulated time per wall time.

    `real_time_factor_mean` is the runs' mean, `real_time_factor_sweep` all simulated time over
    the sweep's `wall_time` (None without it, as are the other sweep figures).

    Raises:
        SweepError: `wall_time` not a number > 0.
    """
    ran = [r for r in rows if r.get("status") != "error" and r.get("wall_time", 0.0) > 0.0]
    factors = [r["simulated_time"] / r["wall_time"] for r in ran]
    figures: dict[str, Any] = {
        "wall_time": None,
        "runs_per_minute": None,
        "real_time_factor_mean": float(np.mean(factors)) if factors else math.nan,
        "real_time_factor_sweep": None,
    }
    if wall_time is not None:
        with validation.reported_as(SweepError, "summarize: "):
            seconds = validation.bounded(wall_time, "wall_time", above=0.0, unit="s")
        simulated = sum(r["simulated_time"] for r in ran)
        figures["wall_time"] = seconds
        figures["runs_per_minute"] = 60.0 * len(rows) / seconds
        figures["real_time_factor_sweep"] = simulated / seconds
    return figures


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path | str) -> None:
    """All rows as one CSV table, written atomically over whatever file is at `path`.

    (`coop-pin sweep --out` checks first that it is a table of its own: `check_output`.)
    """
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(v) for k, v in row.items()})
    atomic_write(Path(path), lambda h: h.write(buffer.getvalue().encode()))


def _cell(value: Any) -> Any:
    return value.tolist() if isinstance(value, np.ndarray) else value
