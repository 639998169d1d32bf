"""SIGINT (Ctrl-C), SIGTERM and SIGHUP stop a run alike, and never while its folder is written.

`stop_on_signals()` (`coop_pin.app.run.run_experiment` holds it for a run, in the main thread)
installs one handler for the three signals (those ignored stay ignored: `nohup` keeps SIGHUP
ignored) and puts the previous handlers back when the block ends. A signal does what the run's
phase allows (`RunSignals.phase`):

- "before" the loop (the plan, the checks): it raises `SignalInterrupt` at once; nothing has
  been computed and nothing is written;
- in the "loop": the loop asks `RunSignals.stop` after every sample and ends "interrupted" with
  every sample so far; a second signal (a step that hangs) raises `SignalInterrupt`, which the
  loop ends the same way (`coop_pin.simulate`);
- "after" the loop (the log's analysis, the folder, its figures): it waits; once the previous
  handlers are back it is raised again, so that it does what it would have done (Python's
  SIGINT handler: `KeyboardInterrupt`, made a `SignalInterrupt` naming the written folder;
  SIGTERM and SIGHUP by default: the process ends).

`signals_as_ctrl_c()` (the command line holds it) makes SIGTERM and SIGHUP raise
`SignalInterrupt` as SIGINT raises `KeyboardInterrupt`, so that `coop-pin` exits 128 + N;
`signals_wait()` holds the three back over code that would swallow them.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from ..errors import SignalInterrupt

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

Handler = Callable[[int, FrameType | None], Any]


@contextlib.contextmanager
def _handling(handler: Handler, signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """`handler` for each of `signals` not ignored, in the main thread only; restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in signals}
    handled = [s for s, h in previous.items() if h is not None and h != signal.SIG_IGN]
    try:  # (installed inside: a signal among the installs still finds every handler restored)
        for s in handled:
            signal.signal(s, handler)
        yield
    finally:
        for s in handled:
            signal.signal(s, previous[s])


class RunSignals:
    """What `stop_on_signals` yields; the run sets `phase`, then `written` and `summary`."""

    def __init__(self) -> None:
        self.phase = "before"  # "before", "loop" or "after" the loop
        self.asked: int | None = None  # the signal that asked the loop to stop
        self.deferred: int | None = None  # the first signal after the loop
        self.written: Path | None = None  # the run folder, once whole
        self.summary: object = None  # the written run's `RunSummary`

    def stop(self) -> int | None:
        """The loop's question after every sample: the signal that asks it to stop, or None."""
        return self.asked

    def loop_ended(self, interrupted: bool) -> None:
        """From now on signals wait; one that asked a loop that ended otherwise waits too."""
        if self.phase == "loop" and self.asked is not None and not interrupted:
            self.deferred = self.asked
        self.phase = "after"

    def handle(self, signum: int, frame: FrameType | None) -> None:
        """The three signals' handler during the run (the module's docstring)."""
        if self.phase == "after":
            self.deferred = signum if self.deferred is None else self.deferred
            return
        if self.phase == "loop" and self.asked is None:
            self.asked = signum
            return
        raise SignalInterrupt(signum)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[RunSignals]:
    """For the duration of a run: SIGINT, SIGTERM and SIGHUP stop it, and wait for its folder."""
    run = RunSignals()
    try:
        with _handling(run.handle):
            yield run
    finally:
        if run.deferred is not None:  # the previous handlers are back: it does what it would
            try:
                signal.raise_signal(run.deferred)
            except KeyboardInterrupt:
                raise SignalInterrupt(run.deferred, run.written, run.summary) from None


def _raise(signum: int, frame: FrameType | None) -> None:
    raise SignalInterrupt(signum)


def signals_as_ctrl_c() -> contextlib.AbstractContextManager[None]:
    """SIGTERM and SIGHUP raise `SignalInterrupt` (a `KeyboardInterrupt`), as Ctrl-C does."""
    return _handling(_raise, (signal.SIGTERM, signal.SIGHUP))


@contextlib.contextmanager
def signals_wait() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP wait for the block's end, then reach their own handlers.

    For code that would lose them: an import that catches `BaseException` swallows the
    `KeyboardInterrupt` of a Ctrl-C.
    """
    came: list[int] = []
    with _handling(lambda signum, frame: came.append(signum)):
        yield
    if came:
        signal.raise_signal(came[0])
