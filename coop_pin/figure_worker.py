"""A process forked before the run that imports matplotlib while the loop runs, then draws.

Importing matplotlib takes as long as the paper run's loop (about a second, on one core), and
the figures could only start after both. `FigureWorker.start()`, called before the plan, forks a
process (when a fork is safe: `coop_pin.forked`) that imports `coop_pin.plots` on the second
core and waits. Once the run's data files are in the staging folder, `draw` sends it the
folder; it reads the log from the folder's `trajectory.npz` and `metadata.json` (the bytes the
run wrote: the figures show what the files hold) and draws every figure with
`coop_pin.plots.write_figures`, which forks once more to draw half of them on each core.

What can go wrong, and what happens:

- The run fails or is stopped, before `draw` or during it: leaving the `with` block ends the
  worker and the process it forked (the worker has its own process group), before the staging
  folder is removed. A signal during `start` itself ends the worker before it is raised.
- The parent ends without that (SIGKILL): the worker and its child are killed with it (Linux's
  parent-death signal: `coop_pin.forked.become_child`).
- Signals: the worker ignores SIGINT, SIGTERM and SIGHUP (the run's process acts on them), and
  SIGTTOU: in its own process group, a warning it prints to a terminal set to `tostop` must not
  stop it.
- The worker's processes send a byte after each figure and each second they wait for each
  other; then the figures they could not draw, or an output error that stopped them (raised
  here as drawing here would raise it: its type, errno and cause).
- The worker dies without a report, sends nothing for `HANG_TIMEOUT` seconds, or meets any
  other error (the folder's files unreadable, no memory): it is ended, its temporary files are
  removed, and every figure is drawn here, from the arrays the run holds.
- A fork that fails (no memory, no process left): no worker; the figures are drawn here.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import forked
from .exceptions import FiguresNotDrawn

if TYPE_CHECKING:
    import numpy as np

HANG_TIMEOUT = 60.0  # [s] without a sign of life: the worker is taken as hung
_ALIVE = b"."  # sent after each figure and each second of waiting
_OUTPUT_ERRORS = ("OutputWriteError", "OutputPathError")  # raised; any other: drawn here


class FigureWorker:
    """A forked process with matplotlib imported, waiting for a run folder to draw.

    Use `start()` (None where a fork is not safe or fails) as a context manager.
    """

    def __init__(self, pid: int, command: int, report: int) -> None:
        self.pid, self._command, self._report = pid, command, report

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork the worker; None without a safe fork (`coop_pin.forked.can_fork`) or if it fails."""
        if not forked.can_fork():
            return None
        pipes = _pipes()
        if pipes is None:
            return None
        command_read, command_write, report_read, report_write = pipes
        try:
            pid = forked.fork(lambda: _serve(*pipes), group=True)
        except BaseException:  # a signal during the fork: the worker is ended already
            _close(*pipes)
            raise
        _close(command_read, report_write)
        if pid is None:  # no memory or no process left: the figures are drawn here
            _close(command_write, report_read)
            return None
        return cls(pid, command_write, report_read)

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *raised: object) -> None:
        self.close()

    def close(self) -> None:
        """End the worker and the process it forked (they may have ended already)."""
        try:
            if self.pid:
                forked.end(self.pid, group=True)
                self.pid = 0
                if self._report >= 0:  # every process of the group holds the report pipe:
                    with contextlib.suppress(OSError):  # its end means that all are gone
                        forked.read_until_closed(self._report, 5.0)
        finally:
            _close(self._command, self._report)
            self._command = self._report = -1

    def draw(
        self, folder: Path, arrays: Mapping[str, np.ndarray], metadata: Mapping[str, Any]
    ) -> list[Path]:
        """Every figure of the run in `folder` (its data files written), each written whole.

        Returns their paths; raises as `coop_pin.plots.write_figures` does (`FiguresNotDrawn`
        for figures that failed, an output error that stopped the drawing). A worker that died,
        hung or failed otherwise is ended, and the figures are drawn here from `arrays` and
        `metadata` (the log that the folder's files hold).
        """
        try:
            outcome = _parse(self._ask(folder))
        finally:
            self.close()  # also when interrupted: before the staging folder is removed
        if outcome is None or (
            "error" in outcome and outcome["error"]["type"] not in _OUTPUT_ERRORS
        ):
            from .log.files import remove_temporaries
            from .plots import figure_setup, run_jobs, write_figures

            remove_temporaries(folder, list(run_jobs(arrays, figure_setup(metadata))), set())
            return write_figures(arrays, metadata, folder)
        if "error" in outcome:
            raise forked.child_error(outcome["error"], "drawing a figure")
        paths = [folder / name for name in outcome["drawn"]]
        if outcome["failed"]:
            raise FiguresNotDrawn(outcome["failed"], paths)
        return paths

    def _ask(self, folder: Path) -> bytes:
        """Send `folder`; what the worker wrote back until it ended (b"": it died or hung)."""
        try:
            forked.write_all(self._command, json.dumps({"folder": str(folder)}).encode())
        except OSError:  # it has ended: the pipe is closed
            return b""
        finally:
            _close(self._command)
            self._command = -1
        received = bytearray()
        while forked.readable(self._report, HANG_TIMEOUT):
            chunk = os.read(self._report, 65536)
            if not chunk:
                return bytes(received)
            received += chunk
        return b""


def _parse(report: bytes) -> dict[str, Any] | None:
    """The worker's final report after its signs of life; None if it died before it."""
    try:
        outcome = json.loads(report.lstrip(_ALIVE))
    except ValueError:
        return None
    return outcome if isinstance(outcome, dict) else None


def _pipes() -> tuple[int, int, int, int] | None:
    """A command pipe and a report pipe (read and write ends); None if none is left."""
    try:
        command_read, command_write = os.pipe()
    except OSError:
        return None
    try:
        return (command_read, command_write, *os.pipe())
    except OSError:
        _close(command_read, command_write)
        return None


def _close(*fds: int) -> None:
    for fd in fds:
        if fd >= 0:
            with contextlib.suppress(OSError):
                os.close(fd)


def _serve(command: int, command_write: int, report_read: int, report: int) -> int:
    """The worker (`coop_pin.forked.fork`): import, wait for a folder, draw it; exit status."""
    _close(command_write, report_read)  # the parent's ends
    signal.signal(signal.SIGTTOU, signal.SIG_IGN)
    import coop_pin.plots  # noqa: F401  (the second that `draw` no longer waits for)

    request = forked.read_until_closed(command, math.inf)  # blocks until the parent writes
    if request:  # else the parent closed the pipe without a folder: nothing to draw
        outcome = _outcome(Path(json.loads(request)["folder"]), report)
        forked.write_all(report, json.dumps(outcome).encode())
    return 0


def _outcome(folder: Path, report: int) -> dict[str, Any]:
    """Draw the run in `folder`, signs of life sent to `report`; what to report."""
    import numpy as np

    from .plots import write_figures

    try:
        with np.load(folder / "trajectory.npz", allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
        metadata = json.loads((folder / "metadata.json").read_text(encoding="utf-8"))
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        try:  # written into the folder read, which is never made again if it is removed
            paths = write_figures(
                arrays, metadata, folder, dir_fd=fd, alive=lambda: forked.write_all(report, _ALIVE)
            )
        finally:
            os.close(fd)
    except FiguresNotDrawn as e:
        return {"drawn": [p.name for p in e.paths], "failed": e.failed}
    except BaseException as e:
        return {"error": forked.error_fields(e)}
    return {"drawn": [p.name for p in paths], "failed": {}}


__all__ = ["HANG_TIMEOUT", "FigureWorker"]
