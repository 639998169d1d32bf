"""Linear-in-parameters dynamics for any robot: Pinocchio's joint torque regressor, reduced.

(6) of the paper: M ddq + C dq + D dq + G = Y(q, dq, ddq) theta. Pinocchio gives Y for the 10
inertial parameters of every body (`computeJointTorqueRegressor`); many columns are never excited or
only in combinations, so the columns are reduced to a base (identifiable) set by a column-pivoted QR
of the regressor stacked at random states (`pivoted_qr`, written out in numpy: a controller's
build needs no scipy, and exact ties go to the first column in the current order whatever the
BLAS's rounding). The controller's regressor (theory §2.4, Y(v) theta = C(q, dq_r) dq_r + D dq_r
+ G(q)) is the one at zero acceleration plus one viscous friction column per joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

TIE = 1e-9  # relative: squared column norms this close count as equal (the first one wins)


def inertial_parameters(model: pin.Model) -> np.ndarray:
    """Stacked dynamic parameters of the bodies: [m, mc, I(6)] about each joint origin (10 each)."""
    return np.concatenate(
        [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
    )


@dataclass(frozen=True)
class BaseParameterMap:
    """Columns of the full regressor that form a base, and how the others depend on them.

    Y theta = Y[:, independent] (theta[independent] + beta theta[dependent]).

    Attributes:
        independent: Indices of the base columns in the full regressor.
        dependent: Indices of the other excited columns.
        beta: Dependent columns as combinations of the base columns (r x len(dependent)).
    """

    independent: np.ndarray
    dependent: np.ndarray
    beta: np.ndarray

    @property
    def size(self) -> int:
        """Number of base parameters."""
        return int(self.independent.size)

    def base_parameters(self, theta: np.ndarray) -> np.ndarray:
        """Base parameters from the full (10 per body) parameter vector."""
        return theta[self.independent] + self.beta @ theta[self.dependent]


def find_base_parameters(
    model: pin.Model,
    *,
    with_acceleration: bool = True,
    samples: int = 60,
    seed: int = 0,
    rtol: float = 1e-9,
) -> BaseParameterMap:
    """Reduce the regressor of `model` to base parameters (column-pivoted QR of random samples).

    Args:
        model: The robot's model.
        with_acceleration: Sample random accelerations (full dynamics); False gives the base of
            C(q, v) v + G(q) alone, which is what the controller's regressor needs.
        samples: Number of random states stacked.
        seed: Seed of the random states.
        rtol: Rank threshold relative to the largest diagonal entry of R.
    """
    rng = np.random.default_rng(seed)
    data = model.createData()
    rows = []
    for _ in range(samples):
        # numpy's seeded generator (pin.randomConfiguration draws from C++'s unseeded one)
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
        v = rng.standard_normal(model.nv)
        a = rng.standard_normal(model.nv) if with_acceleration else np.zeros(model.nv)
        rows.append(pin.computeJointTorqueRegressor(model, data, q, v, a).copy())
    stacked = np.vstack(rows)
    perm, diag = pivoted_qr(stacked)
    rank = int(np.sum(diag > rtol * diag[0]))
    norms = np.linalg.norm(stacked, axis=0)
    excited = norms > rtol * norms.max()
    independent = np.sort(perm[:rank])
    dependent = np.array(
        [c for c in range(stacked.shape[1]) if excited[c] and c not in independent]
    )
    beta = np.linalg.lstsq(stacked[:, independent], stacked[:, dependent], rcond=None)[0]
    return BaseParameterMap(independent, dependent.astype(int), beta)


def pivoted_qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Householder QR with column pivoting (Businger-Golub): A[:, perm] = Q R.

    Step j moves to position j the remaining column of largest norm below row j (the first of
    those whose squared norm is within `TIE` of the largest, in the current column order, so
    that exact ties do not depend on rounding) and reflects it onto the axis. Returns perm and
    |R_jj| (non-increasing), min(rows, columns) of them; once a remaining block is exactly zero
    its entries are 0.
    """
    R = np.array(A, dtype=float)
    rows, columns = R.shape
    perm = np.arange(columns)
    diag = np.zeros(min(rows, columns))
    for j in range(diag.size):
        block = R[j:, j:]
        norms = np.einsum("ij,ij->j", block, block)
        p = j + int(np.argmax(norms >= norms.max() * (1.0 - TIE)))
        R[:, [j, p]], perm[[j, p]] = R[:, [p, j]], perm[[p, j]]
        x = R[j:, j]
        diag[j] = norm = math.sqrt(x.dot(x))
        if norm == 0.0:
            break
        v = x.copy()
        v[0] += math.copysign(norm, x[0])  # x - alpha e1, alpha = -sign(x0) |x|: no cancellation
        v /= math.sqrt(v.dot(v))
        R[j:, j:] -= 2.0 * np.outer(v, v.dot(R[j:, j:]))  # (I - 2 v v') applied to the block
    return perm, diag


class PinocchioRegressor:
    """Y(q, u) theta = C(q, u) u + D u + G(q) for any robot: base columns plus friction columns.

    theta = [base inertial parameters of C and G; viscous friction d_1..d_n] (theory §2.4).

    Args:
        model: The robot's model (only its structure matters for Y).
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.base = find_base_parameters(model, with_acceleration=False)
        self.n = model.nv
        self.size = self.base.size + self.n
        self._zero = np.zeros(self.n)
        self._base_columns = self.base.independent
        # flat indices of the friction block's diagonal in an n x p row-major array
        self._friction_diagonal = np.arange(self.n) * self.size + self.base.size + np.arange(self.n)

    @property
    def full_columns(self) -> int:
        """Columns of Pinocchio's full regressor (10 per body)."""
        return 10 * (self.model.njoints - 1)

    def full(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Pinocchio's regressor at (q, u, ddq = 0), every column (n x `full_columns`)."""
        return pin.computeJointTorqueRegressor(self.model, self.data, q, u, self._zero)

    def __call__(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Y(q, u) (n x p), a new array."""
        full = self.full(q, u)
        out = np.zeros((self.n, self.size))
        out[:, : self.base.size] = full.take(self._base_columns, axis=1)
        out.ravel()[self._friction_diagonal] = u
        return out

    def parameters(self, model: pin.Model, friction: np.ndarray | float = 0.0) -> np.ndarray:
        """Theta of a model (e.g. the true plant, or a belief) with viscous friction [N m s/rad]."""
        inertial = self.base.base_parameters(inertial_parameters(model))
        return np.concatenate([inertial, np.broadcast_to(friction, (self.n,))])

    @property
    def names(self) -> list[str]:
        """A label per parameter (the full-regressor column of each base parameter, then d_j)."""
        kinds = ["m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"]
        labels = [f"{kinds[c % 10]}_{c // 10 + 1}" for c in self.base.independent]
        return labels + [f"d_{j + 1}" for j in range(self.n)]
