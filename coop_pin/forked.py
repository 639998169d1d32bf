"""A forked child that reports through a pipe: when a fork is safe, the report, its error.

Both forked figure processes use this (`coop_pin.plots.fork`, which draws every other figure,
and `coop_pin.figure_worker`, forked before the run so that matplotlib is imported while the
loop runs). The rules they share:

- a fork copies only the calling thread, so it is made only when no other Python thread runs
  (a lock another thread holds would stay held in the child), on Linux, with a second core;
- SIGINT, SIGTERM and SIGHUP are blocked across the fork and ignored by the child: they are the
  parent's, which acts on them (`coop_pin.interrupts`) and ends the child;
- standard streams are flushed before the fork, so that nothing buffered is written twice;
- the child reports as JSON and always ends with `os._exit`: it never returns into the caller's
  code, runs no exit handler and flushes no buffer of the parent's;
- an error the child met is raised by the parent as it would have been raised there (an output
  error keeps its type, errno and cause).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from .exceptions import OutputPathError, OutputWriteError

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
REPORT_LIMIT = 4000  # characters of a failure's message sent back


def can_fork() -> bool:
    """Whether a forked process helps and is safe: Linux, two cores, one Python thread."""
    if sys.platform != "linux" or not hasattr(os, "fork"):
        return False
    return len(os.sched_getaffinity(0)) > 1 and threading.active_count() == 1


def flush_standard_streams() -> None:
    """Flush stdout and stderr (either may be None, under cron or a daemon)."""
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            with contextlib.suppress(OSError, ValueError):
                stream.flush()


_PR_SET_PDEATHSIG = 1  # prctl(2): the signal this process gets when its parent ends


def become_child(parent: int) -> None:
    """In a child just forked (by `parent`) with `SIGNALS` blocked: ignore them, then unblock.

    The child is also killed when its parent ends (Linux's parent-death signal), so that it
    never goes on writing into a folder whose run is gone; a parent that ended already ends it
    at once.
    """
    for number in SIGNALS:
        signal.signal(number, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)
    signal.pthread_sigmask(signal.SIG_SETMASK, set())


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """`SIGNALS` held back for the block, then acted on (in the order they came).

    They are blocked in this thread. A signal for the process can still be taken by another
    thread of it (one of a native library's), and Python would then run its handler in the
    main thread at any point of the block: in the main thread, the handlers are also replaced
    by one that only records the signal, which is raised again once the block is over.
    """
    received: list[int] = []
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for number in SIGNALS:
            handler = signal.getsignal(number)
            if handler not in (signal.SIG_IGN, None):  # an ignored signal stays ignored
                previous[number] = signal.signal(number, lambda n, _: received.append(n))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        for held, handler in previous.items():
            signal.signal(held, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # one still pending is acted on here
        for came in received:
            signal.raise_signal(came)


def fork(child: Callable[[], int], group: bool = False) -> int | None:
    """Fork; the child's pid here, None if the fork failed (no memory, no process left).

    The child becomes one (`become_child`), runs `child()` and ends with `os._exit` of what it
    returns (1 if it raises); `group`: in a process group of its own, which `end` kills whole.
    `SIGNALS` are held back across the fork (`signals_blocked`): one that came meanwhile is
    raised once the child is known, after it is ended here.
    """
    flush_standard_streams()  # nothing buffered is written twice
    parent, pid = os.getpid(), 0
    try:
        with signals_blocked():
            pid = os.fork()
            if pid == 0:
                _run_child(child, parent, group)
            if group:
                with contextlib.suppress(OSError):  # the child does it too: whichever is first
                    os.setpgid(pid, pid)
    except OSError:
        if pid:  # (not the fork's: a signal handler's)
            end(pid, group)
            raise
        return None
    except BaseException:
        if pid:
            end(pid, group)
        raise
    return pid


def _run_child(child: Callable[[], int], parent: int, group: bool) -> None:
    status = 1
    try:
        become_child(parent)
        if group:
            with contextlib.suppress(OSError):
                os.setpgid(0, 0)
        status = child()
    finally:
        os._exit(status)


def write_all(fd: int, data: bytes) -> None:
    """Write every byte of `data` to the pipe `fd` (a write may take only part)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def readable(fd: int, timeout: float) -> bool:
    """Whether the pipe `fd` has data or is closed within `timeout` seconds (any fd number)."""
    poller = select.poll()
    poller.register(fd, select.POLLIN | select.POLLHUP | select.POLLERR)
    return bool(poller.poll(max(0.0, timeout) * 1000.0))


def read_until_closed(
    fd: int, timeout: float, waiting: Callable[[], None] | None = None
) -> bytes | None:
    """Everything written to the pipe `fd` until it is closed; None after `timeout` seconds.

    `waiting` is called about every second while nothing comes (a sign of life to pass on).
    """
    chunks: list[bytes] = []
    deadline = time.monotonic() + timeout
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return None
        if not readable(fd, min(remaining, 1.0)):
            if waiting is not None:
                waiting()
            continue
        chunk = os.read(fd, 65536)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def end(pid: int, group: bool = False) -> None:
    """Kill and reap the child `pid` (it may have ended already); `group`: its process group.

    `SIGNALS` wait meanwhile: a Ctrl-C cannot leave the child unreaped (a zombie).
    """
    with signals_blocked():
        with contextlib.suppress(ProcessLookupError, PermissionError):
            if group:
                os.killpg(pid, signal.SIGKILL)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, 0)


def error_fields(error: BaseException) -> dict[str, Any]:
    """What the parent needs to raise `error` again: its type, message, errno and OS cause."""
    cause = error.__cause__
    return {
        "type": type(error).__name__,
        "message": str(error)[:REPORT_LIMIT],
        "errno": getattr(error, "errno", None),
        "path": str(getattr(error, "path", "") or ""),
        "cause": [cause.errno, cause.strerror, cause.filename]
        if isinstance(cause, OSError)
        else None,
    }


def child_error(fields: dict[str, Any], doing: str) -> Exception:
    """The exception a child reported (`error_fields`), as raising it here would have been.

    `doing` says what the child was doing, for an error of another type than an output error.
    """
    message = fields["message"]
    if fields["type"] == "OutputWriteError":
        error: Exception = OutputWriteError(message, fields["path"], fields["errno"])
        if fields["cause"] is not None:
            error.__cause__ = OSError(*fields["cause"])
        return error
    if fields["type"] == "OutputPathError":
        return OutputPathError(message)
    return RuntimeError(f"{doing} failed: {fields['type']}: {message}")
