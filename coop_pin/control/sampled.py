"""One sample of the law (Section 3) for a measured force, by matrix-vector products only.

`DecentralizedController.law` builds J^+, Q and their rates as matrices and the torque's affine form
in lambda, which the continuous loop needs. A sampled controller has the force in hand, so every
projector product can be applied to vectors instead, with one Cholesky factor of G = J J'
(equations (4), (11), (17) rearranged, nothing dropped):

    a = dq_d - alpha (qh - q_d),   b = dp_d - beta Dp + gamma DF,   u = G^-1 (b - J a)
    dq_r = Q a + J^+ b = a + J' u                                                       (11)
    c = ddq_d - alpha (d(qh)/dt - dq_d),   v = c + Jdot' u
    ddq_r_hat = v - J' G^-1 (Jdot dq_r + J v - ddp_d + beta (J dq_o - dp_d) - gamma Dlam)  (17)

(J+dot w = Jdot' G^-1 w - J^+ (Jdot J' + J Jdot') G^-1 w and Qdot a = -J+dot J a - J^+ Jdot a
collect into the two lines above.) The test suite checks this against `law` at random states.

`step_numpy` is this algebra in numpy, the readable reference. `step` runs the sample in one
call of the compiled loop's own law (`LawStep` of `_compiled_loop.cpp`, built at install when a
C++ compiler is there): the same products around the same Pinocchio calls, in C++, so the
Python loop (your plant, MuJoCo, hardware) computes the law as the compiled loop does, bit for
bit. The tests hold it to `step_numpy` to 1e-10 (relative, at ill-conditioned random states).
A late sample (`interval`) takes `step_numpy`: its adaptation carry is changed mid-sample.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import KernelNotBuilt
from ..geometry import axes_index
from ..interfaces import RobotDesired
from ..kernels import law_step
from .gains import Gains
from .projector import SingularConstraint
from .regressor import PinocchioRegressor


class SampleTerms(NamedTuple):
    """Signals of one sample kept for the log and the next adaptation step."""

    z: np.ndarray
    dq_o: np.ndarray
    dq_r: np.ndarray
    Dp: np.ndarray
    Y: np.ndarray
    carry: np.ndarray  # this sample's part of the next adaptation increment (47)


class SampledLaw:
    """The sampled-data step of one robot's law; holds its model data and gains as arrays.

    Args:
        model: The robot's model as the controller believes it.
        frame: Grasp frame id.
        axes: Task axes of the world-aligned 6D grasp velocity.
        gains: Gains of the law.
        regressor: Y(q, u) (n x p), a new array each call.
        dt: Control period [s].
        compiled: Use the compiled step (default: when it is built and the regressor is a
            `PinocchioRegressor`); False runs `step_numpy`.
    """

    def __init__(
        self,
        model: pin.Model,
        frame: int,
        axes: list[int],
        gains: Gains,
        regressor: Callable[[np.ndarray, np.ndarray], np.ndarray],
        dt: float,
        compiled: bool | None = None,
    ) -> None:
        self.model, self.data, self.frame = model, model.createData(), frame
        self.rows = axes_index(axes)
        self.orientation = any(axis >= 3 for axis in axes)
        self.regressor, self.dt = regressor, float(dt)
        self.alpha, self.beta, self.gamma = gains.alpha, gains.beta, gains.gamma
        self.Lambda, self.K, self.Gamma = gains.Lambda, gains.K, gains.Gamma
        # 0-d arrays: numpy multiplies by them faster than by Python floats
        self.ell, self.k_f = float(gains.ell), np.array(float(gains.k_f))
        self._dt = np.array(self.dt)
        self.adapts = bool(gains.Gamma.any())
        self.n = model.nv
        self.observer_map = _observer_map(gains, self.n, self.dt)
        self._parts = tuple(slice(k * self.n, (k + 1) * self.n) for k in range(6))
        self.sigma_map = _sigma_map(gains, self.n, self.dt)
        self.previous: SampleTerms | None = None
        step = law_step()  # the compiled step's class (loaded on first use), or None
        if compiled and step is None:
            raise KernelNotBuilt("law step")
        if compiled and not isinstance(regressor, PinocchioRegressor):
            raise ValueError(
                "the compiled law reads Pinocchio's regressor: it needs a PinocchioRegressor "
                "(use compiled=None or False with another regressor)"
            )
        usable = step is not None and isinstance(regressor, PinocchioRegressor)
        self._kernel = (
            self._make_kernel(step, gains)
            if step is not None and usable and (compiled is None or compiled)
            else None
        )

    def reset(self) -> None:
        """Forget the previous sample (the adaptation restarts its sum)."""
        self.previous = None

    def _kinematics(self, q: np.ndarray, dq_o: np.ndarray):
        """J, Jdot(dq_o) on the task axes (world-aligned) and the grasp placement, one pass."""
        model, data, frame, lwa = self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED
        pin.computeJointJacobiansTimeVariation(model, data, q, dq_o)
        placement = pin.updateFramePlacement(model, data, frame)
        J = pin.getFrameJacobian(model, data, frame, lwa)[self.rows]
        Jdot = pin.getFrameJacobianTimeVariation(model, data, frame, lwa)[self.rows]
        return J, Jdot, placement

    def _position_error(self, placement: pin.SE3, target: pin.SE3) -> np.ndarray:
        """Dp = p(q) - p_d on the task axes: translation, and rotation log (world axes)."""
        if not self.orientation:
            return (placement.translation - target.translation)[self.rows]
        # log3(R R_d') = -log3(R_d R'): the negated task error of `geometry.task_error`
        log = pin.log3(placement.rotation.dot(target.rotation.T))
        return np.concatenate([placement.translation - target.translation, log])[self.rows]

    @property
    def compiled(self) -> bool:
        """Whether `step` runs the compiled step."""
        return self._kernel is not None

    def _make_kernel(self, step: type, gains: Gains) -> object:
        regressor = self.regressor
        assert isinstance(regressor, PinocchioRegressor)
        rows = [int(r) for r in np.arange(6)[self.rows]]  # `rows` may be a slice
        maps = (self.observer_map, self.sigma_map, gains.beta, gains.gamma, gains.K, gains.Gamma)
        return step(
            self.model, regressor.model, self.frame, rows,
            [int(j) for j in regressor.base.independent], regressor.full_columns,
            *[np.ascontiguousarray(m, dtype=float) for m in maps], float(gains.k_f), self.dt,
        )  # fmt: skip

    def step(
        self,
        q: np.ndarray,
        force: np.ndarray,
        desired: RobotDesired,
        state: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        velocity: np.ndarray | None = None,
        interval: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray], SampleTerms]:
        """Torque for encoder reading q and task-axis force; the states one period later.

        The arguments and results of `step_numpy`, computed by the compiled step when there is
        one and the sample is on time (a late one, `interval`, takes `step_numpy`). q and force
        must be float64 arrays.
        """
        kernel = self._kernel
        if kernel is None or interval is not None:
            return self.step_numpy(q, force, desired, state, velocity, interval)
        target, previous = desired.target, self.previous
        signals = (desired.q, desired.dq, desired.ddq, target.rotation, target.translation,
                   desired.dp, desired.ddp, desired.force)  # fmt: skip
        last = None if previous is None else (previous.Y, previous.carry)
        tau, theta, qh_next, ph_next, DF_next, *terms = kernel.step(  # type: ignore[attr-defined]
            q, force, signals, state, last, velocity
        )
        self.previous = kept = SampleTerms(*terms)
        return tau, theta, (qh_next, ph_next, DF_next), kept

    def step_numpy(
        self,
        q: np.ndarray,
        force: np.ndarray,
        desired: RobotDesired,
        state: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        velocity: np.ndarray | None = None,
        interval: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray], SampleTerms]:
        """Torque for encoder reading q and task-axis force; the states one period later.

        Args:
            q: Encoder joint positions [rad].
            force: Measured wrench on the task axes, world axes [N, N m].
            desired: This robot's desired signals at this sample.
            state: (qh, ph, DF, theta_hat) at this sample.
            velocity: Replaces dq_o (the true-velocity baseline only).
            interval: Time since the last sample [s] when it is not one period (a late
                sample): (47)'s trapezoid spans it (`_previous_over`); `state` must already be
                at this sample. The states returned are still one period ahead.

        Returns:
            (tau [N m], the theta_hat applied, (qh, ph, DF) at the next sample, SampleTerms).
        """
        from scipy.linalg import lapack  # the numpy form only: the compiled step needs no scipy

        qh, ph, DF, theta_hat = state
        n = self.n
        linear = self.observer_map.dot(
            np.concatenate([q, qh, ph, desired.q, desired.dq, desired.ddq])
        )
        s0, s1, s2, s3, s4, s5 = self._parts
        z, qh_next, a, c, ph_partial = linear[s0], linear[s2], linear[s3], linear[s4], linear[s5]
        dq_o = linear[s1] if velocity is None else velocity
        J, Jdot, placement = self._kinematics(q, dq_o)
        Jt = J.T
        Dp = self._position_error(placement, desired.target)
        factor, info = lapack.dpotrf(J.dot(Jt), lower=1)
        if info != 0:
            raise SingularConstraint(f"J J' is not positive definite (LAPACK potrf info {info})")
        b = desired.dp - self.beta.dot(Dp) + self.gamma.dot(DF)
        u = lapack.dpotrs(factor, b - J.dot(a), lower=1)[0]
        dq_r = a + Jt.dot(u)  # (11)
        v = c + Jdot.T.dot(u)
        force_error = force - desired.force
        e = (
            Jdot.dot(dq_r) + J.dot(v) - desired.ddp
            + self.beta.dot(J.dot(dq_o) - desired.dp) - self.gamma.dot(force_error)
        )  # fmt: skip
        ddq_r_hat = v - Jt.dot(lapack.dpotrs(factor, e, lower=1)[0])  # (17)
        Y = self.regressor(q, dq_r)
        sigma = self.sigma_map.dot(np.concatenate([q, z, dq_r]))
        terms = SampleTerms(z, dq_o, dq_r, Dp, Y, sigma[n:])
        previous = self.previous if interval is None else self._previous_over(interval, z, dq_r)
        if self.adapts and previous is not None:
            # (47): thh -= Gamma Y_{k-1}' (sigma_k - sigma_{k-1}), see `_sigma_map`
            theta_hat = theta_hat - self.Gamma.dot(previous.Y.T.dot(sigma[:n] + previous.carry))
        M = pin.crba(self.model, self.data, q)
        k_f_DF = self.k_f * DF
        tau = (
            M.dot(ddq_r_hat)
            + Y.dot(theta_hat)
            + self.K.dot(dq_r - dq_o)
            - Jt.dot(desired.force - k_f_DF)
        )  # (22) fmt: skip
        _, Minv_Jt_f, info = lapack.dposv(M, Jt.dot(force_error + k_f_DF), lower=1)
        if info != 0:
            raise SingularConstraint(f"the mass matrix is not positive definite (info {info})")
        dt = self._dt
        ph_next = ph_partial + dt * (ddq_r_hat + Minv_Jt_f)  # (25), the l Lambda z part in the map
        self.previous = terms  # last: a step that raises leaves the previous sample's
        return tau, theta_hat, (qh_next, ph_next, DF + dt * force_error), terms  # (24), (15)

    def _previous_over(
        self, interval: float, z: np.ndarray, dq_r: np.ndarray
    ) -> SampleTerms | None:
        """The last sample's terms with the carry of (47) for an interval h instead of dt.

        The trapezoid's two integrals of (47) over [t_k, t_k + h] differ from those over dt by
        (h - dt) / 2 (Lambda (z_k + z) - (dq_r,k + dq_r)) (see `_sigma_map`); the carry takes
        that difference, z and dq_r being this sample's. None when there is no last sample.
        """
        previous = self.previous
        if previous is None:
            return None
        change = self.Lambda.dot(previous.z + z) - (previous.dq_r + dq_r)
        return previous._replace(carry=previous.carry + 0.5 * (interval - self.dt) * change)


def _observer_map(gains: Gains, n: int, dt: float) -> np.ndarray:
    """[z, dq_o, qh+, a, c, ph + dt l Lambda z] = A [q, qh, ph, q_d, dq_d, ddq_d] (6n x 6n).

    z = q - qh (10); dq_o = ph + l z (13); d(qh)/dt = ph + (l I + Lambda) z (24), and the next
    sample's qh+ = qh + dt d(qh)/dt; a = dq_d - alpha (qh - q_d) (11);
    c = ddq_d - alpha (d(qh)/dt - dq_d) (17); the state part of ph + dt d(ph)/dt (25).
    """
    eye, Z, alpha = np.eye(n), np.zeros((n, n)), gains.alpha
    L = gains.ell * eye + gains.Lambda
    ell_Lambda = gains.ell * gains.Lambda
    rows = [
        [eye, -eye, Z, Z, Z, Z],
        [gains.ell * eye, -gains.ell * eye, eye, Z, Z, Z],
        [dt * L, eye - dt * L, dt * eye, Z, Z, Z],
        [Z, -alpha, Z, alpha, eye, Z],
        [-alpha @ L, alpha @ L, -alpha, Z, alpha, eye],
        [dt * ell_Lambda, -dt * ell_Lambda, eye, Z, Z, Z],
    ]
    return np.block(rows)


def _sigma_map(gains: Gains, n: int, dt: float) -> np.ndarray:
    """The two halves of (47)'s increment from [q, z, dq_r] of one sample (2n x 3n).

    sigma_k - sigma_{k-1} = (q_k - q_{k-1}) + (z_k - z_{k-1}) - h (dq_r,k + dq_r,k-1)
    + h Lambda (z_k + z_{k-1}), h = dt / 2 (trapezoid), splits into a part of sample k,
    q + (I + h Lambda) z - h dq_r, and a carry left by sample k - 1, -q - (I - h Lambda) z - h dq_r.
    """
    eye, h = np.eye(n), 0.5 * dt
    part = [eye, eye + h * gains.Lambda, -h * eye]
    carry = [-eye, -(eye - h * gains.Lambda), -h * eye]
    return np.block([part, carry])
