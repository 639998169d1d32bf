"""Every other figure drawn by a forked process: the second core's share of a run's figures.

Drawing takes a fifth of a second a figure, on one core. On Linux, with a second core and no
other Python thread (a fork copies only the calling thread: a lock another thread holds would
stay held in the child), `draw_forked` forks once; the child draws the odd-numbered figures and
the parent the even-numbered ones. Each figure is written whole by `atomic_write`, so the files
are those that drawing them all here writes (the same bytes).

What can go wrong, and what happens:

- Signals: SIGINT, SIGTERM and SIGHUP are blocked across the fork. The child ignores them (they
  are the parent's, which lets a run's folder be written before it acts on them:
  `coop_pin.interrupts`); the parent, interrupted or failing, kills the child (SIGKILL), removes
  the temporary files it left and raises.
- The child reports through a pipe, as JSON: the figures it could not draw and why, or the
  exception that stopped it, which the parent raises as drawing here would have (an output
  error keeps its type, errno and cause).
- The child dies without a report (killed from outside), or hangs past `HANG_TIMEOUT` beyond
  the parent's own drawing: its temporary files are removed and its figures drawn here.
- The child always ends with `os._exit`: it never returns into the caller's code, runs no exit
  handler and flushes no buffer of the parent's.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..exceptions import OutputPathError, OutputWriteError
from ..log.files import remove_temporaries, temporaries

HANG_TIMEOUT = 60.0  # [s]: a child this much slower than the parent's half is taken as hung
_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_REPORT_LIMIT = 4000  # characters of a failure's message sent back


def can_fork() -> bool:
    """Whether a forked figure process helps and is safe: Linux, two cores, one Python thread."""
    if sys.platform != "linux" or not hasattr(os, "fork"):
        return False
    return len(os.sched_getaffinity(0)) > 1 and threading.active_count() == 1


Draw = Callable[[str], str | None]  # draws one figure; why it was not drawn, or None


def draw_forked(
    names: Sequence[str], draw: Draw, folder: Path, dir_fd: int | None
) -> dict[str, str]:
    """Call `draw(name)` for every name, the odd-numbered ones in a forked process.

    Returns the figures not drawn and why (what `draw` returned). `folder` (or `dir_fd`, a
    descriptor of it) is where `draw` writes: a killed child's temporary files are removed.
    """
    theirs = list(names[1::2])
    for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
        if stream is not None:
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
    before = temporaries(folder, theirs, dir_fd)
    read_end, write_end = os.pipe()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    pid = os.fork()
    if pid == 0:
        _child(theirs, draw, read_end, write_end)
    os.close(write_end)
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending signal is acted on here
        start = time.monotonic()
        failed = _draw_all(names[0::2], draw)
        report = _read_report(read_end, HANG_TIMEOUT + 2.0 * (time.monotonic() - start))
        if report is None:  # hung: end it, and draw its figures here
            os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except BaseException:  # a figure failed, or a signal: the child ends with this call
        _end(pid)
        remove_temporaries(folder, theirs, before, dir_fd)
        raise
    finally:
        os.close(read_end)
    if report:
        child = json.loads(report)
        if "error" in child:
            raise _child_error(child["error"])
        return failed | child["failed"]
    remove_temporaries(folder, theirs, before, dir_fd)  # killed (or hung) before it reported
    return failed | _draw_all(theirs, draw)


def _draw_all(names: Sequence[str], draw: Draw) -> dict[str, str]:
    """Draw `names` in turn; the ones not drawn and why."""
    return {name: why for name in names if (why := draw(name)) is not None}


def _child(names: Sequence[str], draw: Draw, read_end: int, report: int) -> None:
    """The forked process: draw `names`, report, and end here whatever happens."""
    status = 1
    try:
        for number in _SIGNALS:
            signal.signal(number, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_SETMASK, set())
        os.close(read_end)
        try:
            message, status = json.dumps({"failed": _draw_all(names, draw)}).encode(), 0
        except BaseException as e:
            message = json.dumps({"error": _fields(e)}).encode()
        _write_all(report, message)
    finally:
        os._exit(status)


def _fields(error: BaseException) -> dict[str, Any]:
    """What the parent needs to raise `error` again: its type, message, errno and OS cause."""
    cause = error.__cause__
    return {
        "type": type(error).__name__,
        "message": str(error)[:_REPORT_LIMIT],
        "errno": getattr(error, "errno", None),
        "path": str(getattr(error, "path", "") or ""),
        "cause": [cause.errno, cause.strerror, cause.filename]
        if isinstance(cause, OSError)
        else None,
    }


def _write_all(fd: int, data: bytes) -> None:
    """Write every byte of `data` to the pipe `fd` (a write may take only part)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _read_report(fd: int, timeout: float) -> bytes | None:
    """Everything the child writes until it closes the pipe; None after `timeout` seconds."""
    chunks: list[bytes] = []
    deadline = time.monotonic() + timeout
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
            return None
        chunk = os.read(fd, 65536)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def _end(pid: int) -> None:
    """Kill and reap the child (it may have ended already)."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(ChildProcessError):
        os.waitpid(pid, 0)


def _child_error(fields: dict[str, Any]) -> Exception:
    """The exception the forked process reported, as drawing here would have raised it."""
    message = fields["message"]
    if fields["type"] == "OutputWriteError":
        error: Exception = OutputWriteError(message, fields["path"], fields["errno"])
        if fields["cause"] is not None:
            error.__cause__ = OSError(*fields["cause"])
        return error
    if fields["type"] == "OutputPathError":
        return OutputPathError(message)
    return RuntimeError(f"drawing a figure failed: {fields['type']}: {message}")
