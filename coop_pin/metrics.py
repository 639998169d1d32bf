"""Figures of merit of a run, computed from its log arrays only; the law's s, r and V from the log.

A controller other than the paper's logs only what its `log_layout` names: the figures that need
the law's signals (s, r, V, theta_hat) are left out for it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any, TypeVar

import numpy as np
import pinocchio as pin

from .control.decentralized import DecentralizedController
from .control.lyapunov import lyapunov_series
from .kernels import loop_module

F = TypeVar("F", bound=Callable[..., Any])


def _overflow_is_inf(function: F) -> F:
    """`function` without numpy's overflow and invalid-value warnings: they are its results.

    A diverged run's log holds numbers whose squares overflow; its errors and V are then inf
    or NaN (null in metrics.json), which the run's status already explains.
    """

    @functools.wraps(function)
    def quiet(*args: Any, **kwargs: Any) -> Any:
        with np.errstate(over="ignore", invalid="ignore"):
            return function(*args, **kwargs)

    return quiet  # type: ignore[return-value]


@_overflow_is_inf
def add_law_signals(
    arrays: MutableMapping[str, np.ndarray],
    controllers: Sequence[DecentralizedController],
    theta_true: Sequence[np.ndarray],
) -> None:
    """Each robot's s (26), r and V (32) from its logged dq, dq_r, dq_o, DF and theta_hat.

    s = dq - dq_r and r = dq - dq_o replace the logged dq_r and dq_o; V needs the true
    parameters (theta_hat - theta) and the controller's M and gains. They need the ground truth
    dq: a log without it (a plant without `ground_truth`) keeps dq_r and dq_o as logged and gets
    no s, r or V.
    """
    for c, theta in zip(controllers, theta_true, strict=True):
        name, count = c.name, arrays["t"].size
        dq = arrays.get(f"{name}.dq")
        if dq is None:
            continue
        arrays[f"{name}.s"] = dq - arrays.pop(f"{name}.dq_r")  # (11), s of (26)
        arrays[f"{name}.r"] = dq - arrays.pop(f"{name}.dq_o")  # the observer's error
        M = mass_matrices(c.model, c.data, arrays[f"{name}.q"])
        arrays[f"{name}.V"] = lyapunov_series(
            M.reshape(count, c.robot.nq, c.robot.nq),
            arrays[f"{name}.s"], arrays[f"{name}.r"], arrays[f"{name}.DF"], c.gains.gamma,
            arrays[f"{name}.theta_hat"] - theta, c.gains.Gamma,
        )  # fmt: skip


def mass_matrices(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """The mass matrix at each row of q (N x n x n), as `pin.crba` returns it.

    In one call of the compiled loop's module when it is built (the same Pinocchio call per
    row, equal bit for bit), else row by row.
    """
    loaded = loop_module()
    if loaded is None or model.nq != model.nv:
        return np.array([pin.crba(model, data, row) for row in q]).reshape(-1, model.nv, model.nv)
    out = np.empty((len(q), model.nv, model.nv))
    loaded.mass_matrices(model, np.ascontiguousarray(q, dtype=float), len(q), out)
    return out


def object_errors(arrays: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: object position error [m] and orientation error [rad] against the desired.

    The orientation error is |log3(R R_d')|, the angle of the relative quaternion
    c = a conj(b) of the logged (a) and desired (b) quaternions, 2 atan2(|c_xyz|, |c_w|): exact at
    small angles, where an arccos of a.b would lose half the digits.
    """
    pose, pose_d = arrays["object.pose"], arrays["object.pose_d"]
    position = np.linalg.norm(pose[:, :3] - pose_d[:, :3], axis=1)
    a_xyz, a_w, b_xyz, b_w = pose[:, 3:6], pose[:, 6:7], pose_d[:, 3:6], pose_d[:, 6:7]
    c_xyz = b_w * a_xyz - a_w * b_xyz - np.cross(a_xyz, b_xyz)  # vector part of a conj(b)
    c_w = a_w[:, 0] * b_w[:, 0] + np.einsum("nk,nk->n", a_xyz, b_xyz)
    orientation = 2.0 * np.arctan2(np.linalg.norm(c_xyz, axis=1), np.abs(c_w))
    return position, orientation


def _after(t: np.ndarray, values: np.ndarray, start: float) -> float:
    mask = t >= start
    return float(np.max(values[mask])) if mask.any() else float("nan")


def _late(t: np.ndarray, values: np.ndarray, window: float) -> float:
    """The largest value over the last `window` [s] of the log (NaN for an empty log)."""
    return _after(t, values, float(t[-1]) - window) if t.size else float("nan")


def _whole(values: np.ndarray) -> float:
    """The largest value over the whole log (NaN for an empty log, or where one is NaN)."""
    return float(np.max(values)) if values.size else float("nan")


def _law_metrics(arrays: Mapping[str, np.ndarray], name: str) -> dict[str, Any]:
    """s, r, V and theta_hat of the paper's law, when the log has them."""
    out: dict[str, Any] = {}
    for key in ("s", "r"):
        if f"{name}.{key}" in arrays:
            out[f"{key}_final"] = float(np.linalg.norm(arrays[f"{name}.{key}"][-1]))
    if f"{name}.V" in arrays:
        out["V_initial"] = float(arrays[f"{name}.V"][0])
        out["V_final"] = float(arrays[f"{name}.V"][-1])
    if f"{name}.theta_hat" in arrays:
        out["theta_hat_final"] = arrays[f"{name}.theta_hat"][-1].tolist()
    return out


CLIPPED = 1e-9  # a torque applied this far (relative) from the commanded one was clipped


def saturation_metrics(
    arrays: Mapping[str, np.ndarray],
    name: str,
    effort_limits: np.ndarray | None = None,
    joints: Sequence[str] | None = None,
) -> dict[str, Any]:
    """How much robot `name`'s actuators saturated, from its commanded and applied torques.

    `saturated_fraction` is the share of samples at which the plant applied another torque than
    the one commanded (some joint clipped at its limit), `saturated_time` the same in seconds
    (samples times the log period); `torque_peak` each joint's largest |commanded torque| over
    the finite samples, beside `torque_limit` (`effort_limits`, None where unlimited) and the
    joints' names (`joints`, when given). A log without applied torques (a plant that does not
    say) gives no saturation figures.
    """
    tau = arrays[f"{name}.tau"]
    finite = np.where(np.isfinite(tau), np.abs(tau), 0.0)
    out: dict[str, Any] = {"torque_peak": finite.max(axis=0).tolist() if tau.size else []}
    if effort_limits is not None:
        out["torque_limit"] = [float(x) if np.isfinite(x) else None for x in effort_limits]
    if joints is not None:
        out["joints"] = list(joints)
    applied = arrays.get(f"{name}.tau_applied")
    if applied is not None:
        # clipped: applied off the commanded beyond rounding (the continuous loop's logged
        # command and the stage's applied torque differ by 1e-14); NaN rows: not counted
        clipped = np.any(np.abs(tau - applied) > CLIPPED * (1.0 + np.abs(tau)), axis=1)
        t = arrays["t"]
        period = float(t[1] - t[0]) if t.size > 1 else 0.0
        out["saturated_fraction"] = float(np.mean(clipped)) if t.size else 0.0
        out["saturated_time"] = float(np.count_nonzero(clipped) * period)
    return out


OBJECT_METRICS = tuple(
    f"object_{quantity}_error_{which}"
    for which in ("final", "late", "max", "max_after_settle")
    for quantity in ("position", "orientation")
)
"""The figures of the object's errors, which need the ground truth (`object.pose`)."""


def _object_metrics(
    arrays: Mapping[str, np.ndarray], settle_time: float, window: float
) -> dict[str, float]:
    """The object's position [m] and orientation [rad] errors: final, late, whole, after settle."""
    t = arrays["t"]
    position, orientation = object_errors(arrays)
    out: dict[str, float] = {}
    for quantity, error in (("position", position), ("orientation", orientation)):
        key = f"object_{quantity}_error"
        out |= {
            f"{key}_final": float(error[-1]) if error.size else float("nan"),
            f"{key}_late": _late(t, error, window),
            f"{key}_max": _whole(error),
            f"{key}_max_after_settle": _after(t, error, settle_time),
        }
    return out


@_overflow_is_inf
def compute_metrics(
    arrays: Mapping[str, np.ndarray],
    robots: Sequence[str],
    settle_time: float = 4.0,
    effort_limits: Mapping[str, np.ndarray] | None = None,
    joints: Mapping[str, Sequence[str]] | None = None,
    window: float = 1.0,
) -> dict[str, Any]:
    """Final, late and after-`settle_time` [s] errors of the object and of each robot; torque RMS.

    The object's position [m] and orientation [rad] errors: the final one, the largest over
    the last `window` [s] (`..._late`, what `coop_pin.verdict.tracking_verdict` judges), the
    largest after `settle_time` and the largest over the whole run (`..._max`).

    Also each robot's actuator saturation (`saturation_metrics`, with its `effort_limits` and
    `joints` names when given) and, at the top, `saturated`: whether any robot's torques were
    clipped (None when the log does not say).

    `ground_truth` says whether the log has the plant's true state (`object.pose`): without it
    (a plant without `ground_truth`) the object's errors and `constraint_residual_max` are None,
    and the force errors are those of the readings.
    """
    t = arrays["t"]
    truth = "object.pose" in arrays
    metrics: dict[str, Any] = {
        "duration": float(t[-1]) if t.size else 0.0,
        "settle_time": settle_time,
        "window": window,
        "ground_truth": truth,
    }
    metrics |= (
        _object_metrics(arrays, settle_time, window) if truth else dict.fromkeys(OBJECT_METRICS)
    )
    residual = arrays.get("residual.position")
    metrics["constraint_residual_max"] = None if residual is None else _whole(residual)
    metrics["robots"] = {}
    for name in robots:
        force_error = np.linalg.norm(arrays[f"{name}.wrench"] - arrays[f"{name}.wrench_d"], axis=1)
        tau = arrays[f"{name}.tau"]
        metrics["robots"][name] = {
            "force_error_final": float(force_error[-1]),
            "force_error_max_after_settle": _after(t, force_error, settle_time),
            "torque_rms": float(np.sqrt(np.mean(np.sum(tau**2, axis=1)))),
            "torque_chatter_rms": float(np.sqrt(np.mean(np.sum(np.diff(tau, axis=0) ** 2, axis=1))))
            if len(tau) > 1
            else 0.0,
        } | _law_metrics(arrays, name)
        limits = effort_limits.get(name) if effort_limits is not None else None
        names = joints.get(name) if joints is not None else None
        metrics["robots"][name] |= saturation_metrics(arrays, name, limits, names)
    fractions = [m.get("saturated_fraction") for m in metrics["robots"].values()]
    metrics["saturated"] = None if None in fractions else any(f > 0.0 for f in fractions)
    return metrics
