"""Whether a run's log fits in memory, asked before the run (a 3600 s run peaked at 11 GB).

A run holds, per sample, its log's row and its plan's row (`coop_pin.desired.table`), then the
arrays made from them (s, r, V, the desired object pose, the metrics' and the file's copies).
The peak is `PEAK_PER_NUMBER` times the bytes of those two rows: 2.0 to 2.4 measured (the
largest resident size of `coop-pin run` at 5 s and 60 s, pin 4.1) on the built-in scenes.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import LogTooLarge

PEAK_PER_NUMBER = 2.5  # bytes at the peak per byte of a log and plan row (measured <= 2.4)
BYTES_PER_NUMBER = 8  # float64
MEMINFO = Path("/proc/meminfo")


def available_memory() -> int | None:
    """The memory this machine can give a process now [bytes]: MemAvailable, or free pages.

    None when neither is known (the check is then skipped).
    """
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024  # (kB)
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


def log_bytes(samples: int, width: int) -> int:
    """The peak memory of a run of `samples` samples of `width` numbers (log and plan) [bytes]."""
    return int(samples * width * BYTES_PER_NUMBER * PEAK_PER_NUMBER)


def check_log_memory(samples: int, width: int, period: float) -> None:
    """Raise `LogTooLarge` when the run's log would not fit in the memory available now.

    Args:
        samples: Samples of the run (duration / period + 1).
        width: Numbers per sample of its log and plan.
        period: The control period [s] (one sample each).
    """
    available = available_memory()
    needed = log_bytes(samples, width)
    if available is None or needed <= available:
        return
    fits = max(0, int(available // log_bytes(1, width)) - 1) * period
    raise LogTooLarge(samples, needed, available, fits)
