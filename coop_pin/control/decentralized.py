"""The paper's per-robot law: output-feedback adaptive position/force control (equations.md 3).

Each `DecentralizedController` owns its robot's model (as the controller believes it: M known,
Assumption 3) and sees only its encoder positions q_i, its wrist force lambda_i and its own desired
signals. Per sample (Section 3):

1. z = q - qh,  d(qh)/dt = ph + (Lambda + l I) z,  dq_o = ph + l z                (24), (13)
2. J, J^+, Q at q; Jdot, J+dot, Qdot at (q, dq_o);  Dp = p(q) - p_d                 (4), (17)
3. dq_r = Q a + J^+ b                                                               (11)
4. ddq_r_hat = ddq_r0 + J^+ gamma Dlam                                              (17)
5. tau = M ddq_r_hat + Y(q, dq_r) thh - K (dq_o - dq_r) - J' (lambda_d - k_f DF)   (22)
   = tau0 + M J^+ gamma lambda   (affine in the measured force)
6. integrate (25), DF' = Dlam (15), and adapt: (47) discrete, or (41) in continuous mode.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..desired.signals import RobotDesired
from ..plant.initial import task_error
from ..robots import RobotModel
from .gains import Gains
from .observer import observer_momentum_rate, observer_output
from .projector import projector, spd_solve
from .reference import reference
from .regressor import PinocchioRegressor
from .sampled import SampledLaw, SampleTerms


class LawTerms(NamedTuple):
    """Everything one evaluation of the law gives; the torque is tau0 + force_gain lambda."""

    tau0: np.ndarray
    force_gain: np.ndarray
    z: np.ndarray
    qh_dot: np.ndarray
    dq_o: np.ndarray
    dq_r: np.ndarray
    ddq_r0: np.ndarray
    pinv_gamma: np.ndarray
    Minv_Jt: np.ndarray
    Y: np.ndarray
    Dp: np.ndarray


class ControllerState(NamedTuple):
    """Observer states qh, ph; force-error integral DF; parameter estimate thh."""

    qh: np.ndarray
    ph: np.ndarray
    DF: np.ndarray
    theta_hat: np.ndarray


class DecentralizedController:
    """One robot's controller.

    Args:
        robot: The robot's model as the controller believes it (its M is used as known).
        task_axes: Rows of the world-aligned 6D grasp velocity the grasp constrains (O_i).
        gains: Gains of the law.
        regressor: Y(q, u) with the parameters' meaning (default: Pinocchio base + friction).
        theta_hat_0: Initial parameter estimate (default: the model's own parameters, no friction).
        control_period: Sample period of the discrete observer and adaptation [s].
        compiled: Run `update` through the compiled kernel of the law (default: when it was
            built at install); False runs its numpy form (`SampledLaw.step_numpy`).
    """

    def __init__(
        self,
        robot: RobotModel,
        task_axes: tuple[int, ...],
        gains: Gains,
        regressor: PinocchioRegressor | None = None,
        theta_hat_0: np.ndarray | None = None,
        control_period: float = 1e-3,
        compiled: bool | None = None,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.axes = list(task_axes)
        self.regressor = regressor or PinocchioRegressor(robot.model)
        self.gains = gains
        gains.validate(robot.nq, len(self.axes), self.regressor.size)
        self.theta_hat_0 = (
            np.array(theta_hat_0, dtype=float)
            if theta_hat_0 is not None
            else self.regressor.parameters(robot.model)
        )
        self.dt = float(control_period)
        self.frame = robot.grasp_frame_id
        self.state = ControllerState(
            np.zeros(robot.nq),
            np.zeros(robot.nq),
            np.zeros(len(self.axes)),
            self.theta_hat_0.copy(),
        )
        self._sampled = SampledLaw(
            self.model, self.frame, self.axes, gains, self.regressor, self.dt, compiled
        )
        self.last: SampleTerms | None = None
        self._applied_state = self.state

    def reset(
        self, q: np.ndarray, qh: np.ndarray | None = None, ph: np.ndarray | None = None
    ) -> None:
        """Start the observer at qh(0) = q(0), ph(0) = 0 (equations.md 4.7) unless given."""
        n = self.robot.nq
        self.state = ControllerState(
            np.array(q if qh is None else qh, dtype=float),
            np.zeros(n) if ph is None else np.array(ph, dtype=float),
            np.zeros(len(self.axes)),
            self.theta_hat_0.copy(),
        )
        self._sampled.reset()

    def law(
        self,
        q: np.ndarray,
        state: ControllerState,
        desired: RobotDesired,
        velocity: np.ndarray | None = None,
    ) -> LawTerms:
        """Steps 1-5 of Section 3 at encoder reading q: the torque's affine form in lambda.

        `velocity` replaces the observer's dq_o by a measured velocity (the true-velocity
        baseline only; the paper's law never has one).
        """
        g = self.gains
        model, data = self.model, self.data
        obs = observer_output(q, state.qh, state.ph, g.Lambda, g.ell)
        if velocity is not None:
            obs = obs._replace(dq_o=velocity)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, self.frame)
        J = pin.getFrameJacobian(model, data, self.frame, pin.LOCAL_WORLD_ALIGNED)[self.axes]
        pin.computeJointJacobiansTimeVariation(model, data, q, obs.dq_o)
        Jdot = pin.getFrameJacobianTimeVariation(model, data, self.frame, pin.LOCAL_WORLD_ALIGNED)[
            self.axes
        ]
        P = projector(J, Jdot)
        Dp = -task_error(data.oMf[self.frame], desired.target, self.axes)
        ref = reference(
            P, J, state.qh, obs.qh_dot, obs.dq_o, desired.q, desired.dq, desired.ddq,
            Dp, desired.dp, desired.ddp, state.DF, -desired.force, g.alpha, g.beta, g.gamma,
        )  # fmt: skip
        M = pin.crba(model, data, q)
        Minv_Jt = spd_solve(M, J.T)
        Y = self.regressor(q, ref.dq_r).copy()
        pinv_gamma = P.pinv @ g.gamma
        # ref.ddq_r_hat holds J^+ gamma (0 - lambda_d); the measured lambda enters via force_gain.
        tau0 = (
            M @ ref.ddq_r_hat
            + Y @ state.theta_hat
            - g.K @ (obs.dq_o - ref.dq_r)
            - J.T @ (desired.force - g.k_f * state.DF)
        )
        return LawTerms(
            tau0, M @ pinv_gamma, obs.z, obs.qh_dot, obs.dq_o, ref.dq_r, ref.ddq_r0,
            pinv_gamma, Minv_Jt, Y, Dp,
        )  # fmt: skip

    def state_rates(
        self, terms: LawTerms, force: np.ndarray, desired: RobotDesired, state: ControllerState
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d(qh)/dt (24), d(ph)/dt (25) and d(DF)/dt = Dlam (15) under the measured force."""
        g = self.gains
        force_error = force - desired.force
        ddq_r_hat = terms.ddq_r0 + terms.pinv_gamma @ force_error
        ph_dot = observer_momentum_rate(
            ddq_r_hat, terms.z, terms.Minv_Jt, force_error, state.DF, g.Lambda, g.ell, g.k_f
        )
        return terms.qh_dot, ph_dot, force_error

    def update(
        self,
        q: np.ndarray,
        force: np.ndarray,
        desired: RobotDesired,
        velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """One sampled-data step: torque from the reading now; states advanced by one period.

        The same law as `law` + `state_rates` + (47), by matrix-vector products (`SampledLaw`).

        Args:
            q: Encoder joint positions at this sample.
            force: Wrist wrench on the task axes at this sample (world axes).
            desired: This robot's desired signals at this sample.
            velocity: Only for the true-velocity baseline (see `law`).
        """
        tau, theta_hat, (qh, ph, DF), self.last = self._sampled.step(
            q, force, desired, self.state, velocity
        )
        state = self.state
        self._applied_state = ControllerState(state.qh, state.ph, state.DF, theta_hat)
        self.state = ControllerState(qh, ph, DF, theta_hat)
        return tau

    @property
    def compiled(self) -> bool:
        """Whether `update` runs the compiled kernel of the law."""
        return self._sampled.compiled

    @property
    def applied_state(self) -> ControllerState:
        """The states the last torque was computed with (for logging)."""
        return self._applied_state
