"""The paper's per-robot law: output-feedback adaptive position/force control (theory §3).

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

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import ControllerError, ControllerNotReset, MeasurementError, SampleTimingError
from ..geometry import axes_index, task_error
from ..interfaces import RobotDesired
from ..robots import RobotModel
from .adaptation import continuous_rate
from .gains import Gains
from .observer import observer_momentum_rate, observer_output
from .projector import projector, spd_solve
from .reference import reference
from .regressor import PinocchioRegressor
from .sampled import SampledLaw, SampleTerms

_TIMING_TOLERANCE = 1e-3  # of a control period: a sample this far from its instant is off time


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
    """One robot's controller: the paper's law on its own model and its own readings.

    Build it with `coop_pin.control.factory.make_controllers` (gains by policy, theta_hat(0) by
    belief) or by hand; call `reset` with the first reading, then `update` once per sample.

    Args:
        robot: The robot's model as the controller believes it (its M is used as known).
        task_axes: Rows of the world-aligned 6D grasp velocity the grasp constrains (O_i).
        gains: Gains of the law.
        regressor: Y(q, u), e.g. `PinocchioRegressor(robot.model)` (base C/G parameters and
            friction).
        theta_hat_0: Initial parameter estimate, in the regressor's order; there is no default:
            the true parameters would hide the uncertainty the law is there for.
        control_period: Sample period T of the discrete observer and adaptation [s].
        compiled: Run `update` through the compiled kernel of the law (default: when it was
            built at install); False runs its numpy form (`SampledLaw.step_numpy`).
    """

    def __init__(
        self,
        robot: RobotModel,
        task_axes: Sequence[int],
        gains: Gains,
        regressor: PinocchioRegressor,
        theta_hat_0: np.ndarray,
        control_period: float = 1e-3,
        compiled: bool | None = None,
    ) -> None:
        self.robot = robot
        self.name = robot.name
        self.model = robot.model
        self.data = robot.model.createData()
        self.axes = list(task_axes)
        self._rows = axes_index(self.axes)
        self.regressor = regressor
        self.gains = gains
        gains.validate(robot.nq, len(self.axes), self.regressor.size)
        self.theta_hat_0 = np.array(theta_hat_0, dtype=float)
        if self.theta_hat_0.shape != (self.regressor.size,):
            raise ControllerError(
                f"controller of robot '{robot.name}': theta_hat_0 has shape "
                f"{self.theta_hat_0.shape}; the regressor has {self.regressor.size} parameters "
                f"({', '.join(self.regressor.names)})"
            )
        self.dt = float(control_period)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ControllerError(f"control_period must be > 0 [s], got {control_period}")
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
        self._is_reset = False
        self._t_last = 0.0  # time of the last sample [s] (reset sets it one period before t0)
        self._timing_tolerance = _TIMING_TOLERANCE * self.dt
        self._q_shape = (robot.nq,)
        self._sensor_data = robot.model.createData()

    def reset(
        self,
        q: np.ndarray,
        t: float = 0.0,
        *,
        qh: np.ndarray | None = None,
        ph: np.ndarray | None = None,
    ) -> None:
        """Start at encoder reading q at time t [s]: qh(0) = q(0), ph(0) = 0 (theory §4.7).

        `qh`, `ph` start the observer elsewhere (ph = dq(0) with qh = q(0) starts it matched).
        The force integral starts at 0 and the estimate at theta_hat_0.
        """
        n = self.robot.nq
        q = self._vector(q, n, "q")
        if not math.isfinite(q.dot(q) + float(t)):
            raise MeasurementError(
                f"controller of robot '{self.name}': reset() needs a finite first reading and "
                f"time, got q = {q.tolist()}, t = {t}"
            )
        self.state = ControllerState(
            q.copy() if qh is None else self._vector(qh, n, "qh").copy(),
            np.zeros(n) if ph is None else self._vector(ph, n, "ph").copy(),
            np.zeros(len(self.axes)),
            self.theta_hat_0.copy(),
        )
        self._applied_state = self.state
        self._sampled.reset()
        self.last = None
        self._t_last = float(t) - self.dt
        self._is_reset = True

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
        wrench: np.ndarray,
        desired: RobotDesired,
        *,
        frame: str = "world",
        t: float | None = None,
        velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """One sampled-data step: the torque from this sample's readings; states advance by T.

        Measurement contract (what a plant or a robot must give):

        - `q` and `wrench` are read at the same instant, while the torque returned by the
          previous `update` is still applied (zero-order hold); the torque returned now is meant
          to be held until the next sample, one `control_period` later.
        - `wrench` is the 6D wrench [fx, fy, fz, mx, my, mz] exerted ON the robot BY the object
          at the grasp point (the grasp frame's origin), in world axes (`frame="world"`) or in
          the grasp (sensor) frame's axes (`frame="sensor"`, rotated here with the controller's
          own kinematics at q). The law uses its task axes (O_i of the 6): for a point grasp
          the force, for a weld the force and the moment.
        - `t` [s], when given, is checked against the last sample plus one period: a skipped,
          repeated, early or late sample raises `SampleTimingError`.

        Same law as `law` + `state_rates` + (47), by matrix-vector products (`SampledLaw`).

        Args:
            q: Encoder joint positions at this sample [rad or m] (n values).
            wrench: The wrist wrench at this sample [N, N m] (6 values).
            desired: This robot's desired signals at this sample.
            frame: "world" or "sensor": the axes `wrench` is given in.
            t: Time of the sample [s] (optional).
            velocity: Only for the true-velocity baseline (see `law`).

        Raises:
            ControllerNotReset: Before the first `reset`.
            MeasurementError: A reading of the wrong size or not finite.
            SampleTimingError: `t` is not one period after the last sample.
        """
        if not self._is_reset:
            raise ControllerNotReset(self.name)
        try:  # once, alike for every form of the law (no copy of a float64 C array)
            q = np.ascontiguousarray(q, dtype=np.float64)
            wrench = np.ascontiguousarray(wrench, dtype=np.float64)
            valid = q.shape == self._q_shape and wrench.shape == (6,)
        except (TypeError, ValueError):
            valid = False
        if not (valid and math.isfinite(q.dot(q) + wrench.dot(wrench))):
            self._refuse_reading(q, wrench)
        if t is None:
            self._t_last += self.dt
        elif abs(t - self._t_last - self.dt) <= self._timing_tolerance:
            self._t_last = t
        else:
            self._refuse_time(t)
        if frame != "world":
            wrench = self._wrench_in_world(q, wrench, frame)
        if velocity is not None:
            velocity = self._vector(velocity, self.robot.nq, "velocity")
        return self.take_step(
            self._sampled.step(q, wrench[self._rows], desired, self.state, velocity)
        )

    def take_step(
        self,
        step: tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray], SampleTerms],
    ) -> np.ndarray:
        """Keep one `SampledLaw.step`'s result as this sample's: the states advance; its torque.

        `update`'s end, also the fused loop's (`coop_pin.simulate`), which calls the law itself.
        """
        tau, theta_hat, (qh, ph, DF), self.last = step
        state = self.state
        self._applied_state = ControllerState(state.qh, state.ph, state.DF, theta_hat)
        self.state = ControllerState(qh, ph, DF, theta_hat)
        return tau

    def _refuse_reading(self, q: object, wrench: object) -> None:
        """Raise the `MeasurementError` that says what is wrong with this reading."""
        q = self._vector(q, self.robot.nq, "q")  # type: ignore[arg-type]
        wrench = self._vector(wrench, 6, "wrench")  # type: ignore[arg-type]
        raise MeasurementError(
            f"controller of robot '{self.name}': the reading is not finite "
            f"(q = {q.tolist()}, wrench = {wrench.tolist()})"
        )

    def _vector(self, value: np.ndarray, size: int, name: str) -> np.ndarray:
        """`value` as a contiguous float64 vector of `size` entries (no copy when it is one)."""
        try:
            array = np.ascontiguousarray(value, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise MeasurementError(
                f"controller of robot '{self.name}': {name} must be {size} numbers ({e})"
            ) from None
        if array.shape != (size,):
            raise MeasurementError(
                f"controller of robot '{self.name}': {name} must have {size} entries, "
                f"got shape {array.shape}"
            )
        return array

    def _refuse_time(self, t: float) -> None:
        """Raise the `SampleTimingError` that says how t is off (not one period after the last)."""
        expected = self._t_last + self.dt
        step = float(t) - self._t_last
        periods = step / self.dt
        if not math.isfinite(step):
            problem = "is not a finite time"
        elif abs(step) <= _TIMING_TOLERANCE * self.dt:
            problem = "repeats the last sample"
        elif step < 0:
            problem = "goes back in time"
        elif abs(periods - round(periods)) <= _TIMING_TOLERANCE:
            problem = f"skips {round(periods) - 1} sample(s)"
        else:
            problem = "is early" if step < self.dt else "is late"
        raise SampleTimingError(
            f"controller of robot '{self.name}': the sample at t = {float(t):.6f} s {problem} "
            f"(expected t = {expected:.6f} s, one control period {self.dt:g} s after the last)"
        )

    def _wrench_in_world(self, q: np.ndarray, wrench: np.ndarray, frame: str) -> np.ndarray:
        """A sensor-frame wrench in world axes: (R f, R m), R the grasp frame's rotation at q."""
        if frame != "sensor":
            raise MeasurementError(
                f"controller of robot '{self.name}': frame '{frame}' unknown; use 'world' or "
                "'sensor'"
            )
        pin.forwardKinematics(self.model, self._sensor_data, q)
        R = pin.updateFramePlacement(self.model, self._sensor_data, self.frame).rotation
        return np.concatenate([R.dot(wrench[:3]), R.dot(wrench[3:])])

    def log_layout(self) -> dict[str, tuple[int, ...]]:
        """The law's signals the log keeps per sample (see `log_values`)."""
        n, o, p = self.robot.nq, len(self.axes), self.regressor.size
        return {"dq_r": (n,), "dq_o": (n,), "z": (n,), "DF": (o,), "theta_hat": (p,), "Dp": (o,)}

    def log_values(self) -> list[np.ndarray]:
        """dq_r (11), dq_o (13), z (10), DF, the theta_hat applied and Dp of the last `update`."""
        terms, state = self.last, self._applied_state
        assert terms is not None, "log_values() before update()"
        return [terms.dq_r, terms.dq_o, terms.z, state.DF, state.theta_hat, terms.Dp]

    def parameter_rate(self, terms: LawTerms, dq: np.ndarray) -> np.ndarray:
        """(41) in the continuous loop: d(thh)/dt = -Gamma Y' (s + r), s + r = 2 dq - dq_r - dq_o.

        Args:
            terms: The law's terms at this state.
            dq: The plant's joint velocities (the continuous loop integrates both).
        """
        return continuous_rate(self.gains.Gamma, terms.Y, 2 * dq - terms.dq_r - terms.dq_o)

    @property
    def compiled(self) -> bool:
        """Whether `update` runs the compiled kernel of the law."""
        return self._sampled.compiled

    @property
    def applied_state(self) -> ControllerState:
        """The states the last torque was computed with (for logging)."""
        return self._applied_state
