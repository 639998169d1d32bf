"""The run log: arrays recorded sample by sample, and the file contract on disk.

Files in a run folder (written atomically: temporary file, then rename):
- `trajectory.npz`: arrays only (load with `allow_pickle=False`): `t`; per robot R: `R.q`, `R.dq`
  (ground truth), `R.q_d`, `R.tau`, `R.wrench`, `R.wrench_d` (6 columns, world axes, on the robot by
  the object), `R.s`, `R.r`, `R.z`, `R.DF`, `R.theta_hat`, `R.V`; `object.pose`, `object.pose_d`
  (xyz + quaternion xyzw), `object.velocity`, `object.velocity_d` (linear, angular; world axes);
  `residual.position`,
  `residual.velocity` (one column per grasp).
- `metadata.json`: the scene and settings as run (file paths absolute), and the run's status.
- `metrics.json`: figures computed from the trajectory (null where undefined, e.g. the error after
  the settle time of a shorter run).

JSON files are strict (RFC 8259): no NaN or Infinity.
"""

from __future__ import annotations

import json
import math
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
    """Write `content` to `path` atomically as strict JSON (NaN and inf become null)."""
    _atomic_write(path, lambda h: h.write(json_bytes(content)), ".json")


def json_bytes(content: Mapping[str, Any]) -> bytes:
    """Strict JSON text of `content` (RFC 8259: no NaN or Infinity; they become null)."""
    return json.dumps(strict_json(content), indent=2, sort_keys=True, allow_nan=False).encode()


def strict_json(value: Any) -> Any:
    """`value` with numpy values, paths and tuples made plain and non-finite floats None.

    Raises:
        TypeError: A value JSON cannot hold (names its type).
    """
    if isinstance(value, Mapping):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, np.ndarray | np.generic):
        return strict_json(value.tolist())
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str | int | bool):
        return value
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def read_run(folder: Path | str) -> tuple[dict[str, np.ndarray], dict[str, Any], dict[str, Any]]:
    """Read a run folder: (trajectory arrays, metadata, metrics)."""
    folder = Path(folder)
    with np.load(folder / "trajectory.npz", allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    metadata = json.loads((folder / "metadata.json").read_text(), parse_constant=_not_json)
    metrics_path = folder / "metrics.json"
    metrics = (
        json.loads(metrics_path.read_text(), parse_constant=_not_json)
        if metrics_path.exists()
        else {}
    )
    return arrays, metadata, metrics


def _not_json(name: str) -> None:
    """Reject the non-standard constants Python's json would otherwise accept."""
    raise ValueError(f"{name} is not JSON (RFC 8259); coop-pin writes undefined numbers as null")
