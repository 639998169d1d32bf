"""The run log: arrays recorded sample by sample, and the file contract on disk.

Files in a run folder (written atomically: temporary file, then rename):
- `trajectory.npz`: arrays only (load with `allow_pickle=False`): `t`; per robot R: `R.q`, `R.dq`
  (ground truth), `R.q_d`, `R.tau`, `R.wrench`, `R.wrench_d` (6 columns, world axes, on the robot by
  the object), `R.s`, `R.r`, `R.z`, `R.DF`, `R.theta_hat`, `R.V`; `object.pose`, `object.pose_d`
  (xyz + quaternion xyzw), `object.velocity`, `object.velocity_d` (linear, angular; world axes);
  `residual.position`,
  `residual.velocity` (one column per grasp).
- `metadata.json`: the scene and settings as run, and the run's status.
- `metrics.json`: figures computed from the trajectory.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


class LogBuffer:
    """A preallocated table, one row per sample, written in one call per sample.

    Args:
        samples: Number of rows.
        columns: Array name -> shape of one sample, in the order a row lists them.
    """

    def __init__(self, samples: int, columns: Mapping[str, tuple[int, ...]]) -> None:
        self._columns: list[tuple[str, slice, tuple[int, ...]]] = []
        start = 0
        for name, shape in columns.items():
            width = int(np.prod(shape, dtype=int))
            self._columns.append((name, slice(start, start + width), shape))
            start += width
        self._rows = np.full((samples, start), np.nan)
        self.count = 0

    def write(self, parts: list[np.ndarray]) -> float:
        """Append one row: the 1-D `parts` in the columns' order.

        Returns the row's sum of squares: finite exactly when every entry is (NaN and inf
        propagate), so that one number tells whether the sample is finite.
        """
        row = self._rows[self.count]
        np.concatenate(parts, out=row)
        self.count += 1
        return float(row.dot(row))

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows written so far, split into the named arrays."""
        n = self.count
        return {
            name: self._rows[:n, part].reshape(n, *shape) for name, part, shape in self._columns
        }


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: Path, write: Any, suffix: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Write arrays to `path` atomically (no pickled objects)."""
    _atomic_write(path, lambda h: np.savez_compressed(h, **dict(arrays)), ".npz")  # type: ignore[arg-type]


def write_json(path: Path, content: Mapping[str, Any]) -> None:
    """Write JSON to `path` atomically."""
    text = json.dumps(content, indent=2, sort_keys=True, default=_jsonable).encode()
    _atomic_write(path, lambda h: h.write(text), ".json")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def read_run(folder: Path | str) -> tuple[dict[str, np.ndarray], dict[str, Any], dict[str, Any]]:
    """Read a run folder: (trajectory arrays, metadata, metrics)."""
    folder = Path(folder)
    with np.load(folder / "trajectory.npz", allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    metadata = json.loads((folder / "metadata.json").read_text())
    metrics_path = folder / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.exists() else {}
    return arrays, metadata, metrics
