"""Figures of merit of a run, computed from its log arrays only."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin


def object_errors(arrays: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: object position error [m] and orientation error [rad] against the desired."""
    pose, pose_d = arrays["object.pose"], arrays["object.pose_d"]
    position = np.linalg.norm(pose[:, :3] - pose_d[:, :3], axis=1)
    orientation = np.array(
        [
            np.linalg.norm(
                pin.log3(
                    pin.Quaternion(a[6], *a[3:6]).matrix()
                    @ pin.Quaternion(b[6], *b[3:6]).matrix().T
                )
            )
            for a, b in zip(pose, pose_d, strict=True)
        ]
    )
    return position, orientation


def _after(t: np.ndarray, values: np.ndarray, start: float) -> float:
    mask = t >= start
    return float(np.max(values[mask])) if mask.any() else float("nan")


def compute_metrics(
    arrays: Mapping[str, np.ndarray], robots: Sequence[str], settle_time: float = 4.0
) -> dict[str, Any]:
    """Final and after-`settle_time` errors of the object and of each robot; torque RMS."""
    t = arrays["t"]
    position, orientation = object_errors(arrays)
    metrics: dict[str, Any] = {
        "duration": float(t[-1]) if t.size else 0.0,
        "settle_time": settle_time,
        "object_position_error_final": float(position[-1]),
        "object_orientation_error_final": float(orientation[-1]),
        "object_position_error_max_after_settle": _after(t, position, settle_time),
        "object_orientation_error_max_after_settle": _after(t, orientation, settle_time),
        "constraint_residual_max": float(np.max(arrays["residual.position"])),
        "robots": {},
    }
    for name in robots:
        force_error = np.linalg.norm(arrays[f"{name}.wrench"] - arrays[f"{name}.wrench_d"], axis=1)
        tau = arrays[f"{name}.tau"]
        metrics["robots"][name] = {
            "s_final": float(np.linalg.norm(arrays[f"{name}.s"][-1])),
            "r_final": float(np.linalg.norm(arrays[f"{name}.r"][-1])),
            "force_error_final": float(force_error[-1]),
            "force_error_max_after_settle": _after(t, force_error, settle_time),
            "torque_rms": float(np.sqrt(np.mean(np.sum(tau**2, axis=1)))),
            "torque_chatter_rms": float(np.sqrt(np.mean(np.sum(np.diff(tau, axis=0) ** 2, axis=1))))
            if len(tau) > 1
            else 0.0,
            "V_initial": float(arrays[f"{name}.V"][0]),
            "V_final": float(arrays[f"{name}.V"][-1]),
            "theta_hat_final": arrays[f"{name}.theta_hat"][-1].tolist(),
        }
    return metrics
