"""SIGINT (Ctrl-C), SIGTERM and SIGHUP stop a run alike, and never while its folder is written.

`stop_on_signals()` (`coop_pin.run.run_experiment` holds it for the duration of a run, in the
main thread) installs one handler for the three signals, except those ignored (`nohup` keeps
SIGHUP ignored), and puts the previous handlers back when the block ends. A signal then does
what the phase of the run allows:

- before the loop (checking the path, preparing the log): it raises `SignalInterrupt` at once;
  nothing has been computed and nothing is written;
- in the loop (`enter_loop`, `leave_loop` in `coop_pin.simulate`): the loop stops at the next
  sample and the run ends "interrupted" with every sample so far; a second signal before that
  sample (a step that hangs) raises `SignalInterrupt` inside the loop, which ends the same way;
- after the loop (the log's analysis, writing the run folder, drawing its figures): it waits.
  When the block ends and the previous handlers are back, it is raised again, so that it does
  what it would have done (Python's SIGINT handler: `KeyboardInterrupt`, made a
  `SignalInterrupt` naming the written folder; SIGTERM and SIGHUP by default: the process
  ends), once the folder and its figures are complete.

`signals_as_ctrl_c()` (the command line holds it) makes SIGTERM and SIGHUP raise
`SignalInterrupt` as SIGINT raises `KeyboardInterrupt`, so that `coop-pin` exits 128 + N.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

from .exceptions import SignalInterrupt

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@dataclass
class LoopGuard:
    """The state the handler and the loop share (one per run; a loop outside a run gets its own).

    Attributes:
        phase: "off" (no run), "before", "loop" or "after" the loop.
        stop: The signal that asked the loop to stop, or None; the loop reads it every sample.
        deferred: The first signal that came after the loop, raised again when the run ends.
    """

    phase: str = "off"
    stop: int | None = None
    deferred: int | None = None


_RUN = LoopGuard()


def _handle(signum: int, frame: FrameType | None) -> None:
    """The handler of the three signals during a run (see the module's docstring)."""
    run = _RUN
    if run.phase == "after":
        if run.deferred is None:
            run.deferred = signum
        return
    if run.phase == "loop":
        if run.stop is None:
            run.stop = signum
            return
        run.phase = "after"  # the second signal stops the loop now; a further one waits
    raise SignalInterrupt(signum)


def enter_loop() -> LoopGuard:
    """Mark the start of a run's loop; returns what the loop reads (`stop`) every sample.

    Outside `stop_on_signals` (or in another thread) the guard is the loop's own and never asks
    it to stop; Ctrl-C then raises `KeyboardInterrupt` as Python's handler does.
    """
    if _RUN.phase == "before" and threading.current_thread() is threading.main_thread():
        _RUN.phase = "loop"
        return _RUN
    return LoopGuard()


def leave_loop(guard: LoopGuard, stopped: bool) -> None:
    """Mark the end of the loop: from now on signals wait until the run's folder is written.

    Args:
        guard: What `enter_loop` returned.
        stopped: Whether the loop ended because of a signal (else a signal that came too late
            to stop it waits, like one that comes after the loop).
    """
    if guard.phase == "loop":
        guard.phase = "after"
        if guard.stop is not None and not stopped and guard.deferred is None:
            guard.deferred = guard.stop


def _stopped_by(signum: int) -> str:
    return "the user" if signum == signal.SIGINT else signal.Signals(signum).name


def stop_message(signum: int, t: float) -> str:
    """The status message of a run a signal stopped at time `t` [s]."""
    return f"interrupted by {_stopped_by(signum)} at t = {t:.4f} s"


class RunSignals:
    """What `stop_on_signals` yields: set `written` and `summary` once the run folder is whole."""

    def __init__(self) -> None:
        self.written: Path | None = None
        self.summary: object = None  # the written run's `RunSummary`, for a signal that waited

    def defer(self) -> None:
        """From now on signals wait (also when the run's loop never started)."""
        if _RUN.phase in ("before", "loop"):
            leave_loop(_RUN, stopped=False)


def _installable() -> bool:
    return threading.current_thread() is threading.main_thread() and _RUN.phase == "off"


@contextlib.contextmanager
def stop_on_signals() -> Iterator[RunSignals]:
    """For the duration of a run: SIGINT, SIGTERM and SIGHUP stop it, and wait for its folder.

    In another thread than the main one (where handlers cannot be installed), or inside another
    run, this does nothing.
    """
    handle = RunSignals()
    if not _installable():
        yield handle
        return
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    handled = [s for s, h in previous.items() if h is not None and h != signal.SIG_IGN]
    try:  # (installed inside: a signal among the installs still finds every handler restored)
        _RUN.phase, _RUN.stop, _RUN.deferred = "before", None, None
        for s in handled:
            signal.signal(s, _handle)
        yield handle
    finally:
        for s in handled:
            signal.signal(s, previous[s])
        deferred = _RUN.deferred
        _RUN.phase, _RUN.stop, _RUN.deferred = "off", None, None
        if deferred is not None:
            _deliver(deferred, handle.written, handle.summary)


def _deliver(signum: int, written: Path | None, summary: object = None) -> None:
    """Raise a deferred signal again, now that the previous handler is back."""
    try:
        signal.raise_signal(signum)
    except KeyboardInterrupt:
        raise SignalInterrupt(signum, written, summary) from None


@contextlib.contextmanager
def signals_wait() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP wait for the block's end, then reach their own handlers.

    For code that would lose them: an import that catches `BaseException` swallows the
    `KeyboardInterrupt` of a Ctrl-C. Nothing is changed outside the main thread or during a run
    (whose handler already decides).
    """
    if not _installable():
        yield
        return
    came: list[int] = []
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    handled = [s for s, h in previous.items() if h is not None and h != signal.SIG_IGN]
    try:
        for s in handled:
            signal.signal(s, lambda signum, frame: came.append(signum))
        yield
    finally:
        for s in handled:
            signal.signal(s, previous[s])
        if came:
            signal.raise_signal(came[0])


def _raise(signum: int, frame: FrameType | None) -> None:
    raise SignalInterrupt(signum)


@contextlib.contextmanager
def signals_as_ctrl_c() -> Iterator[None]:
    """SIGTERM and SIGHUP raise `SignalInterrupt` (a `KeyboardInterrupt`), as Ctrl-C does.

    Ignored signals stay ignored; the previous handlers come back when the block ends. Nothing
    is changed outside the main thread.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    handled = [s for s, h in previous.items() if h is not None and h != signal.SIG_IGN]
    try:
        for s in handled:
            signal.signal(s, _raise)
        yield
    finally:
        for s in handled:
            signal.signal(s, previous[s])
