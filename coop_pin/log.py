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
    """Preallocated arrays, one row per sample; `arrays()` returns the rows recorded so far."""

    def __init__(self, samples: int, shapes: Mapping[str, tuple[int, ...]]) -> None:
        self._data = {name: np.full((samples, *shape), np.nan) for name, shape in shapes.items()}
        self.count = 0

    def record(self, values: Mapping[str, Any]) -> None:
        """Store one sample (every name given at construction)."""
        k = self.count
        for name, value in values.items():
            self._data[name][k] = value
        self.count += 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded samples."""
        return {name: array[: self.count].copy() for name, array in self._data.items()}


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
