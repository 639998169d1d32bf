"""The run folder: a run's log kept on disk, written whole and read back checked.

Its files and their contract are docs/run-folder.md (`trajectory.npz`: arrays only, one row per
sample; `metadata.json`, `metrics.json`: strict JSON, RFC 8259, no NaN or Infinity;
`manifest.json`: the run id, sample count, and size and SHA-256 of those three; the figures;
a failed run's `error.txt`). `contract`: the names a run owns; `folder`: written whole, read
back checked; `targets`: the output paths a command may replace, checked before it computes;
`files`: single files written whole, and the write errors.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .contract import MANIFEST, file_labels
from .files import atomic_write, json_bytes, strict_json, write_error
from .folder import Run, RunFolder, RunWriter, read_run, remove_run_folder
from .targets import Written, check_file_target, check_run_target, refuse_foreign_file

__all__ = [
    "MANIFEST", "Run", "RunFolder", "RunWriter", "Written", "atomic_write", "check_file_target",
    "check_run_target", "file_labels", "json_bytes", "read_run", "refuse_foreign_file",
    "remove_run_folder",
    "strict_json", "write_error", "write_json", "write_npz",
]  # fmt: skip


def write_npz(path: Path | str, arrays: Mapping[str, np.ndarray]) -> None:
    """Write arrays to `path` whole (`atomic_write`; no pickled objects; uncompressed, as a run)."""
    atomic_write(path, lambda h: np.savez(h, **dict(arrays)))  # type: ignore[arg-type]


def write_json(path: Path | str, content: Mapping[str, Any]) -> None:
    """Write `content` to `path` whole as strict JSON (NaN and inf become null)."""
    atomic_write(path, lambda h: h.write(json_bytes(content)))
