"""Interpolation from knots as linear maps, and rotations through their tangent space (§4.9).

A plan's samples between knots are linear in the knots' values: `hermite_maps` gives the quintic
Hermite interpolant of (p, v, a) and its two derivatives (the quintic of `spline.py`), and
`lagrange_weights` the polynomial through a stencil of knots (`RowMap` applies either: one row
per instant, the same number of knots in each). Rotations are interpolated as R_b exp(phi), phi
in the tangent space at a base rotation R_b (`tangent_rotations`), so every result is a rotation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .spline import UNIT_HERMITE, derivative_rows

_NEAR_PI = 3.0  # [rad]: beyond this angle log3 takes the axis from Pinocchio's log3


_ROW_BLOCK = 4096  # rows of a RowMap product gathered at a time (its memory: 6 x block x K)


@dataclass(frozen=True)
class RowMap:
    """A sparse linear map whose row n holds weights[n] at columns[n] (both n x m).

    `row_map @ values` (values: one row per knot, 2-D) sums each row's m weighted knots in
    column order, as a sparse matrix product does, with numpy alone, `_ROW_BLOCK` rows at a time.
    """

    columns: np.ndarray
    weights: np.ndarray

    def __matmul__(self, values: np.ndarray) -> np.ndarray:
        if values.ndim != 2:
            raise ValueError(f"a RowMap applies to a 2-D array (knots x K), got {values.shape}")
        n = self.columns.shape[0]
        out = np.empty((n, values.shape[1]))
        for start in range(0, n, _ROW_BLOCK):
            rows = slice(start, start + _ROW_BLOCK)
            gathered = values[self.columns[rows]]  # block x m x K
            np.einsum("nm,nmk->nk", self.weights[rows], gathered, out=out[rows])
        return out


def hermite_maps(
    t_knots: np.ndarray, left: np.ndarray, right: np.ndarray, t: np.ndarray
) -> tuple[RowMap, RowMap, RowMap]:
    """Maps from the knots' stacked [p; v; a] (3M rows) to the quintic's value, rate, acceleration.

    At instant t[n], inside the interval from knot left[n] to knot right[n] of times `t_knots`
    (M knots), each map's row applies `hermite_data` and `hermite_derivative` (theory §4.3.1) to
    the interval's two ends: the quintic with the knots' p, v and a at both ends.
    """
    M, h = t_knots.size, t_knots[right] - t_knots[left]
    tau = (t - t_knots[left]) / h
    scale = np.stack([np.ones_like(h), h, h * h, np.ones_like(h), h, h * h], axis=1)
    columns = np.stack([left, M + left, 2 * M + left, right, M + right, 2 * M + right], axis=1)
    maps = []
    for order in range(3):
        weights = (derivative_rows(order, tau) @ UNIT_HERMITE) * scale / h[:, None] ** order
        maps.append(RowMap(columns, weights))
    return maps[0], maps[1], maps[2]


def lagrange_weights(nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Weights w (n, m) with sum_j w_j f(nodes_j) the polynomial through m nodes, at t (n,)."""
    m = nodes.shape[1]
    off = ~np.eye(m, dtype=bool)
    gaps = (nodes[:, :, None] - nodes[:, None, :])[:, off].reshape(-1, m, m - 1)
    reach = np.broadcast_to((t[:, None] - nodes)[:, None, :], (t.size, m, m))
    return np.prod(reach[:, off].reshape(-1, m, m - 1) / gaps, axis=2)


def exp3(phi: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, one rotation per row of phi (n, 3) [rad]; series near 0."""
    theta2 = np.einsum("nk,nk->n", phi, phi)
    theta = np.sqrt(theta2)
    small = theta < 1e-3
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1 - theta2 / 6 + theta2**2 / 120, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24 + theta2**2 / 720, (1 - np.cos(safe)) / safe**2)
    K = np.zeros((phi.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -phi[:, 2], phi[:, 1], -phi[:, 0]
    K -= K.transpose(0, 2, 1)
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def log3(rotations: np.ndarray) -> np.ndarray:
    """The rotation vector [rad] of each rotation (n, 3, 3); Pinocchio's `log3` near pi."""
    R = rotations
    skew = 0.5 * np.stack(
        [R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1
    )
    sine = np.linalg.norm(skew, axis=1)
    theta = np.arctan2(sine, 0.5 * (np.einsum("nii->n", R) - 1.0))
    small = sine < 1e-8
    out = np.where(small, 1.0 + theta**2 / 6, theta / np.where(small, 1.0, sine))[:, None] * skew
    for k in np.flatnonzero(theta > _NEAR_PI):  # the axis from the skew part degrades near pi
        out[k] = pin.log3(R[k])
    return out


def tangent_rotations(
    rotations: np.ndarray, base: np.ndarray, stencil: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """R_b exp(sum_j w_j log(R_b' R_j)) per instant: b = base[n], j over stencil[n].

    Instants with the same base must share its stencil (an interval's, or a knot's left out):
    the logarithms are taken once per base.
    """
    bases, first, inverse = np.unique(base, return_index=True, return_inverse=True)
    relative = np.matmul(rotations[bases].transpose(0, 2, 1)[:, None], rotations[stencil[first]])
    tangents = log3(relative.reshape(-1, 3, 3)).reshape(*relative.shape[:2], 3)
    phi = np.einsum("nm,nmk->nk", weights, tangents[inverse])
    return np.matmul(rotations[base], exp3(phi))
