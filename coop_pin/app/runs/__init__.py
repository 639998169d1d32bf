"""The run folder: a run's log kept on disk, written whole and read back checked.

Files of a run folder (`contract`: the names; `folder`: written whole, read back checked;
`targets`: the output paths a command may replace, checked before it computes):

- `trajectory.npz`: arrays only (load with `allow_pickle=False`), one row per sample: `t`; per
  robot R: `R.q`, `R.dq` (ground truth), `R.q_d`, `R.tau` (commanded by the controller),
  `R.tau_applied` (held by the plant after saturation at the effort limits; from a plant that
  says, `applied_torques`), `R.wrench`, `R.wrench_d` (6 columns,
  world axes, on the robot by the object), `R.s`, `R.r`, `R.z`, `R.DF`, `R.theta_hat`, `R.V`;
  `object.pose`, `object.pose_d` (xyz + quaternion xyzw), `object.velocity`,
  `object.velocity_d` (linear, angular; world axes); `residual.position`, `residual.velocity`
  (one column per grasp). A plant without ground truth gives no `R.dq`, `object.pose`,
  `object.velocity` or residuals (nor the law's `R.s`, `R.r`, `R.V`: its `R.dq_r`, `R.dq_o` stay).
- `metadata.json`: the run id, the scene and settings as run (file paths absolute; per robot its
  grasp's `task_axes` and its joints' `effort_limit` [N m], which the figures draw), the run's
  status and sample count, `ground_truth` (whether the log has the plant's true state) and, for
  a run that failed on an exception inside its loop, `error` (type, message, sample, t, where).
- `metrics.json`: the run id and figures computed from the trajectory (null where undefined,
  e.g. the error after the settle time of a shorter run).
- `manifest.json`: the run id, the sample count, and the size and SHA-256 of the three files
  above; readers refuse a folder whose files disagree with it.
- `*.png`: the figures, drawn from the log (not in the manifest; `contract.figure_names`).
- `error.txt`: a failed run's traceback, for a developer (not in the manifest).

A run replaces only an empty folder or a run folder (its manifest and the run id its metadata and
metrics carry agree) that holds nothing but these files; an output file is never one of a
command's inputs nor in a run folder.

JSON files are strict (RFC 8259): no NaN or Infinity.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .contract import MANIFEST, file_labels
from .files import atomic_write, json_bytes, strict_json, write_error
from .folder import Run, RunFolder, RunWriter, read_run, remove_run_folder
from .targets import check_file_target, check_run_target

__all__ = [
    "MANIFEST", "Run", "RunFolder", "RunWriter", "atomic_write", "check_file_target",
    "check_run_target", "file_labels", "json_bytes", "read_run", "remove_run_folder",
    "strict_json", "write_error", "write_json", "write_npz",
]  # fmt: skip


def write_npz(path: Path | str, arrays: Mapping[str, np.ndarray]) -> None:
    """Write arrays to `path` whole (`atomic_write`; no pickled objects; uncompressed, as a run)."""
    atomic_write(path, lambda h: np.savez(h, **dict(arrays)))  # type: ignore[arg-type]


def write_json(path: Path | str, content: Mapping[str, Any]) -> None:
    """Write `content` to `path` whole as strict JSON (NaN and inf become null)."""
    atomic_write(path, lambda h: h.write(json_bytes(content)))
