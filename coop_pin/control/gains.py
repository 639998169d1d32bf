"""Gains of the paper's law, validated, and the sufficient conditions (35)-(37).

alpha, Lambda, K (n x n); beta, gamma (O x O); ell, k_f scalars; Gamma (p x p). All symmetric
positive definite (Gamma may be zero: adaptation off, the non-adaptive baseline).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import CoopPinError
from ..scene import spec


class GainError(CoopPinError, ValueError):
    """A gain has the wrong size or is not positive definite."""


# the keywords of `Gains.build` (and of a policy's `overrides`, a sweep's `gains.NAME`), as the
# scene file names them (with the policies' multipliers K_scale and Gamma_scale)
GAIN_NAMES = spec.GAIN_NAMES
GAIN_SCALES = spec.GAIN_SCALES


def check_gain_overrides(overrides: Mapping[str, Any], robots: Sequence[str] = ()) -> None:
    """Raise `GainError` for a name the policies do not take, or a value that is not numbers.

    A name is a gain or scale (`ell`, `K_scale`) for every robot, or `ROBOT.NAME` for one of
    `robots` (any robot name when `robots` is empty). Sizes and definiteness depend on the robot
    and are checked by `Gains.build`.
    """
    for key, value in overrides.items():
        robot, _, name = key.rpartition(".")
        if robot and robots and robot not in robots:
            raise GainError(f"gain '{key}' names robot '{robot}', which is not in {list(robots)}")
        problem = spec.gain_problem(name, value)
        if problem:
            raise GainError(f"gain {key} {problem}")


def robot_overrides(overrides: Mapping[str, Any], robot: str) -> dict[str, Any]:
    """The overrides that apply to `robot`: those for every robot, then its own (`ROBOT.NAME`)."""
    shared = {k: v for k, v in overrides.items() if "." not in k}
    own = {k.split(".", 1)[1]: v for k, v in overrides.items() if k.startswith(f"{robot}.")}
    return shared | own


def apply_scales(options: Mapping[str, Any], n: int) -> dict[str, Any]:
    """`K_scale` and `Gamma_scale` applied to K and Gamma (`Gains.build`'s default K: 20 I)."""
    result = {k: v for k, v in options.items() if k not in GAIN_SCALES}
    if "K_scale" in options:
        result["K"] = options["K_scale"] * _as_matrix("K", result.get("K", 20.0), n)
    if "Gamma_scale" in options:
        result["Gamma"] = options["Gamma_scale"] * _numbers("Gamma", result["Gamma"])
    return result


def _numbers(name: str, value: Any) -> np.ndarray:
    """The gain as a float array: a number, a list of numbers or a matrix, all finite."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.ndim > 2 or isinstance(value, bool):
        raise GainError(
            f"gain {name} must be a number, a list of numbers (a diagonal) or a matrix, "
            f"got {value!r}"
        )
    shown = " ".join(np.array2string(array, threshold=9).split())  # one line
    if not np.all(np.isfinite(array)):
        raise GainError(f"gain {name} must be finite (no NaN or inf), got {shown}")
    if np.any(np.abs(array) > spec.MAX_GAIN):
        raise GainError(
            f"gain {name} must be at most {spec.MAX_GAIN:g} in size (each number), got {shown}"
        )
    return array


def _as_matrix(name: str, value: float | np.ndarray | list, size: int) -> np.ndarray:
    """A scalar becomes value * I; a vector a diagonal matrix; a matrix stays."""
    array = _numbers(name, value)
    if array.ndim == 0:
        return float(array) * np.eye(size)
    if array.ndim == 1:
        return np.diag(array)
    return array


def _check(name: str, matrix: np.ndarray, size: int, allow_zero: bool = False) -> None:
    if matrix.shape != (size, size):
        raise GainError(f"gain {name} must be {size} x {size}, got shape {matrix.shape}")
    if not np.allclose(matrix, matrix.T, atol=1e-12):
        raise GainError(f"gain {name} must be symmetric")
    smallest = float(np.linalg.eigvalsh(matrix)[0]) if size else 1.0
    if smallest < 0 or (smallest == 0 and not (allow_zero and not matrix.any())):
        raise GainError(
            f"gain {name} must be positive definite (smallest eigenvalue {smallest:.3g})"
            + ("; use Gamma = 0 to switch adaptation off" if allow_zero else "")
        )


@dataclass(frozen=True)
class Gains:
    """Per-robot gains of the law (11), (15), (22), (24)-(25), (41).

    Attributes:
        alpha: Null-space position gain (n x n).
        beta: Constraint-position gain (O x O).
        gamma: Force-integral compliance (O x O).
        Lambda: Observer gain (n x n).
        ell: Observer gain (scalar > 0).
        K: Damping gain (n x n).
        k_f: Force-integral gain (scalar > 0).
        Gamma: Adaptation gain (p x p); zero switches adaptation off.
    """

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    Lambda: np.ndarray
    ell: float
    K: np.ndarray
    k_f: float
    Gamma: np.ndarray

    @classmethod
    def build(
        cls,
        n: int,
        o: int,
        p: int,
        *,
        Gamma: float | np.ndarray,
        alpha: float | np.ndarray = 5.0,
        beta: float | np.ndarray = 10.0,
        gamma: float | np.ndarray = 0.02,
        Lambda: float | np.ndarray = 30.0,
        ell: float = 30.0,
        K: float | np.ndarray = 20.0,
        k_f: float = 5.0,
    ) -> Gains:
        """Gains from scalars (times I), diagonals or matrices; defaults of theory §4.7.

        Gamma has no default: Section V's is per parameter (`policies.PaperGains`), other
        robots' weighted by inertia (`policies.InertiaScaledGains`); 0 switches adaptation off.
        """
        for name, value in (("ell", ell), ("k_f", k_f)):
            if _numbers(name, value).ndim != 0:
                raise GainError(f"gain {name} must be a positive scalar, got {value!r}")
        gains = cls(
            alpha=_as_matrix("alpha", alpha, n),
            beta=_as_matrix("beta", beta, o),
            gamma=_as_matrix("gamma", gamma, o),
            Lambda=_as_matrix("Lambda", Lambda, n),
            ell=float(ell),
            K=_as_matrix("K", K, n),
            k_f=float(k_f),
            Gamma=_as_matrix("Gamma", Gamma, p),
        )
        gains.validate(n, o, p)
        return gains

    def validate(self, n: int, o: int, p: int) -> None:
        """Raise `GainError` on a wrong size or a gain that is not positive definite."""
        for name, size in (("alpha", n), ("Lambda", n), ("K", n), ("beta", o), ("gamma", o)):
            _check(name, getattr(self, name), size)
        _check("Gamma", self.Gamma, p, allow_zero=True)
        for name in ("ell", "k_f"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise GainError(f"gain {name} must be a positive scalar, got {value}")

    def without_adaptation(self) -> Gains:
        """The same gains with Gamma = 0 (the non-adaptive baseline)."""
        return replace(self, Gamma=np.zeros_like(self.Gamma))
