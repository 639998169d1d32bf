"""Every other figure drawn by a forked process: the second core's share of a run's figures.

Drawing takes a fifth of a second a figure, on one core. When a fork is safe (`coop_pin.forked`:
Linux, a second core, no other Python thread), `draw_forked` forks once; the child draws the
odd-numbered figures and the parent the even-numbered ones. Each figure is written whole by
`atomic_write`, so the files are those that drawing them all here writes (the same bytes).

What can go wrong, and what happens (the signals and the report: `coop_pin.forked`):

- The parent, interrupted or failing, kills the child (SIGKILL), removes the temporary files it
  left and raises.
- The child's report says which figures it could not draw and why, or the exception that
  stopped it, which the parent raises as drawing here would have.
- The child dies without a report (killed from outside), or hangs past `HANG_TIMEOUT` beyond
  the parent's own drawing: its temporary files are removed and its figures drawn here.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ..forked import can_fork, child_error, end, error_fields, fork, read_until_closed, write_all
from ..log.files import remove_temporaries, temporaries

HANG_TIMEOUT = 60.0  # [s]: a child this much slower than the parent's half is taken as hung

__all__ = ["HANG_TIMEOUT", "can_fork", "draw_forked"]

Draw = Callable[[str], str | None]  # draws one figure; why it was not drawn, or None


def draw_forked(
    names: Sequence[str],
    draw: Draw,
    folder: Path,
    dir_fd: int | None,
    waiting: Callable[[], None] | None = None,
) -> dict[str, str]:
    """Call `draw(name)` for every name, the odd-numbered ones in a forked process.

    Returns the figures not drawn and why (what `draw` returned). `folder` (or `dir_fd`, a
    descriptor of it) is where `draw` writes: a killed child's temporary files are removed.
    `waiting` is called about every second while this process waits for the child. A fork
    that fails (no memory, no process left) draws every figure here.
    """
    theirs = list(names[1::2])
    before = temporaries(folder, theirs, dir_fd)
    read_end, write_end = os.pipe()
    try:
        pid = fork(lambda: _child(theirs, draw, read_end, write_end))
    except BaseException:  # a signal during the fork: the child is ended already
        os.close(read_end)
        os.close(write_end)
        remove_temporaries(folder, theirs, before, dir_fd)
        raise
    os.close(write_end)
    if pid is None:  # no fork: every figure here
        os.close(read_end)
        return _draw_all(names, draw)
    try:
        start = time.monotonic()
        failed = _draw_all(names[0::2], draw)
        patience = HANG_TIMEOUT + 2.0 * (time.monotonic() - start)
        report = read_until_closed(read_end, patience, waiting)
        if report is None:  # hung: end it, and draw its figures here
            os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except BaseException:  # a figure failed, or a signal: the child ends with this call
        end(pid)
        remove_temporaries(folder, theirs, before, dir_fd)
        raise
    finally:
        os.close(read_end)
    if report:
        child = json.loads(report)
        if "error" in child:
            raise child_error(child["error"], "drawing a figure")
        return failed | child["failed"]
    remove_temporaries(folder, theirs, before, dir_fd)  # killed (or hung) before it reported
    return failed | _draw_all(theirs, draw)


def _draw_all(names: Sequence[str], draw: Draw) -> dict[str, str]:
    """Draw `names` in turn; the ones not drawn and why."""
    return {name: why for name in names if (why := draw(name)) is not None}


def _child(names: Sequence[str], draw: Draw, read_end: int, report: int) -> int:
    """The forked process (`coop_pin.forked.fork`): draw `names` and report; its exit status."""
    os.close(read_end)
    try:
        message, status = json.dumps({"failed": _draw_all(names, draw)}).encode(), 0
    except BaseException as e:
        message, status = json.dumps({"error": error_fields(e)}).encode(), 1
    write_all(report, message)
    return status
