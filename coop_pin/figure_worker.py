"""A process forked before the run that imports matplotlib while the loop runs, then draws.

Importing matplotlib takes as long as the paper run's loop (about a second, on one core), and
the figures could only start after both. `FigureWorker.start()`, called before the plan, forks a
process (when a fork is safe: `coop_pin.forked`) that imports `coop_pin.plots` on the second
core and waits. Once the run's data files are in the staging folder, `draw(folder)` sends it
the folder; it reads the log from the folder's `trajectory.npz` and `metadata.json` (the bytes
the run wrote: the figures show what the files hold) and draws every figure with
`coop_pin.plots.write_figures`, which forks once more to draw half of them on each core.

What can go wrong, and what happens:

- The run fails or is stopped before `draw`: `close()` ends the worker. The parent killed by
  SIGKILL: the worker reads the end of its command pipe and ends.
- Signals: the worker ignores SIGINT, SIGTERM and SIGHUP, and has its own process group, so
  that `close()` ends it with the process it forked.
- The worker reports each figure it has drawn (a byte) and then the figures it could not draw,
  or the error that stopped it (raised here as drawing here would have: an output error keeps
  its type, errno and cause).
- The worker dies without a report, or sends nothing for `HANG_TIMEOUT` seconds: it is ended,
  its temporary files are removed, and every figure is drawn here.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from .exceptions import FiguresNotDrawn
from .forked import (
    SIGNALS,
    become_child,
    can_fork,
    child_error,
    end,
    error_fields,
    flush_standard_streams,
    write_all,
)

if TYPE_CHECKING:
    import numpy as np

HANG_TIMEOUT = 60.0  # [s] without a figure drawn: the worker is taken as hung
_DRAWN = b"."  # one per figure the worker's own process has drawn


class FigureWorker:
    """A forked process with matplotlib imported, waiting for a run folder to draw.

    Use `start()` (None where a fork is not safe or would not help) as a context manager.
    """

    def __init__(self, pid: int, command: int, report: int) -> None:
        self.pid, self._command, self._report = pid, command, report

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork the worker; None without a safe fork (`coop_pin.forked.can_fork`)."""
        if not can_fork():
            return None
        flush_standard_streams()
        command_read, command_write = os.pipe()
        report_read, report_write = os.pipe()
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        pid = os.fork()
        if pid == 0:
            os.close(command_write)
            os.close(report_read)
            _serve(command_read, report_write)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        os.close(command_read)
        os.close(report_write)
        with contextlib.suppress(OSError):  # the worker does it too: whichever runs first
            os.setpgid(pid, pid)
        return cls(pid, command_write, report_read)

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """End the worker and the process it forked (they may have ended already)."""
        if self.pid:
            end(self.pid, group=True)
            self.pid = 0
        for fd in (self._command, self._report):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._command = self._report = -1

    def draw(
        self, folder: Path, arrays: Mapping[str, np.ndarray], metadata: Mapping[str, Any]
    ) -> list[Path]:
        """Every figure of the run in `folder` (its data files written), each written whole.

        Returns their paths; raises as `coop_pin.plots.write_figures` does (`FiguresNotDrawn`
        for figures that failed, an output error that stopped the drawing). A worker that died
        or hung is ended, and the figures are drawn here from `arrays` and `metadata` (the log
        that the folder's files hold).
        """
        outcome = _parse(self._ask(folder))
        self.close()
        if outcome is None:  # died or hung: what it left half-written goes, all is drawn here
            from .log.files import remove_temporaries
            from .plots import figure_setup, run_jobs, write_figures

            remove_temporaries(folder, list(run_jobs(arrays, figure_setup(metadata))), set())
            return write_figures(arrays, metadata, folder)
        if "error" in outcome:
            raise child_error(outcome["error"], "drawing a figure")
        paths = [folder / name for name in outcome["drawn"]]
        if outcome["failed"]:
            raise FiguresNotDrawn(outcome["failed"], paths)
        return paths

    def _ask(self, folder: Path) -> bytes:
        """Send `folder`; what the worker wrote back until it closed the pipe (b"": it hung)."""
        try:
            write_all(self._command, json.dumps({"folder": str(folder)}).encode())
        except OSError:  # it has ended: the pipe is closed
            return b""
        finally:
            os.close(self._command)
            self._command = -1
        received = bytearray()
        while select.select([self._report], [], [], HANG_TIMEOUT)[0]:
            chunk = os.read(self._report, 65536)
            if not chunk:
                return bytes(received)
            received += chunk
        return b""


def _parse(report: bytes) -> dict[str, Any] | None:
    """The worker's final report after its bytes of progress; None if it died before it."""
    try:
        outcome = json.loads(report.lstrip(_DRAWN))
    except ValueError:
        return None
    return outcome if isinstance(outcome, dict) else None


def _read_log(folder: Path, np: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The run's arrays and metadata as its data files in `folder` hold them."""
    with np.load(folder / "trajectory.npz", allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    return arrays, json.loads((folder / "metadata.json").read_text(encoding="utf-8"))


def _serve(command: int, report: int) -> None:
    """The worker: import the figures' code, wait for a folder, draw it, report, end here."""
    status = 1
    try:
        become_child()
        with contextlib.suppress(OSError):
            os.setpgid(0, 0)
        import coop_pin.plots  # noqa: F401  (the second that `draw` no longer waits for)

        request = _read_all(command)
        if not request:  # the parent closed the pipe without a folder: nothing to draw
            status = 0
            return
        outcome = _outcome(Path(json.loads(request)["folder"]), report)
        write_all(report, json.dumps(outcome).encode())
        status = 0
    finally:
        os._exit(status)


def _outcome(folder: Path, report: int) -> dict[str, Any]:
    """Draw the run in `folder`, a byte sent to `report` after each figure; what to report."""
    import numpy as np

    from .plots import write_figures

    try:
        arrays, metadata = _read_log(folder, np)
        paths = write_figures(arrays, metadata, folder, drawn=lambda _: write_all(report, _DRAWN))
    except FiguresNotDrawn as e:
        return {"drawn": [p.name for p in e.paths], "failed": e.failed}
    except BaseException as e:
        return {"error": error_fields(e)}
    return {"drawn": [p.name for p in paths], "failed": {}}


def _read_all(fd: int) -> bytes:
    """Everything written to the pipe `fd` until it is closed (blocking)."""
    chunks = []
    while chunk := os.read(fd, 65536):
        chunks.append(chunk)
    return b"".join(chunks)
