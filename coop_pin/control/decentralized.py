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
from typing import NamedTuple, NoReturn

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

TIMING_TOLERANCE = 1e-3  # of a control period: a sample within it of its instant is on time
MAX_SAMPLE_INTERVAL = 10.0  # control periods: a longer gap since the last sample needs a reset
_ROTATION_TOLERANCE = 1e-6  # on R'R - I and det R - 1 of a sensor mounting rotation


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


class Handoff(NamedTuple):
    """A controller's whole sampled state, to carry a run between loops (`handoff`, `take_over`).

    Attributes:
        state: (qh, ph, DF, theta_hat) for the next sample.
        applied: The states the last torque was computed with.
        t_last: The time of the last sample [s].
        last: The last sample's terms (None before the first sample after `reset`).
    """

    state: ControllerState
    applied: ControllerState
    t_last: float
    last: SampleTerms | None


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

    The sample clock (when `update` is given its sample's time t, see docs/hardware.md): a
    sample within `timing_tolerance` x T of one control period T after the last is on time, and
    the states advance by T; a later one (late, or after skipped samples) up to
    `max_sample_interval` x T after the last is accepted, and the observer (24)-(25), the force
    integral (15) and the adaptation (47) integrate the true interval h = t - t_last; an
    earlier one, a repeat, or a longer gap is refused (`SampleTimingError`). A refused call
    changes nothing.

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
        timing_tolerance: How far from its instant (one period after the last sample) a sample
            still counts as on time, as a fraction of T (default 1e-3, i.e. 1 us at 1 kHz);
            0 < timing_tolerance < 0.5.
        max_sample_interval: The longest interval since the last sample that is integrated, in
            control periods (default 10); a longer gap is refused (call `reset`). 1 refuses
            every late sample.
        sensor_rotation: The wrist sensor's axes in the grasp frame (3 x 3 rotation R_gs: a
            wrench read in the sensor's axes is R_gs w in the grasp frame's), for
            `update(..., frame="sensor")`; None (default): the sensor's axes are the grasp
            frame's.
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
        *,
        timing_tolerance: float = TIMING_TOLERANCE,
        max_sample_interval: float = MAX_SAMPLE_INTERVAL,
        sensor_rotation: np.ndarray | None = None,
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
        self.timing_tolerance, self.max_sample_interval = check_sample_clock(
            timing_tolerance, max_sample_interval
        )
        self._timing_tolerance = self.timing_tolerance * self.dt  # [s]
        self._longest_interval = (self.max_sample_interval + self.timing_tolerance) * self.dt
        self.sensor_rotation = checked_sensor_rotation(sensor_rotation, robot.name)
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
        """One sampled-data step: the torque from this sample's readings (Section 3, 1-6).

        Measurement contract (what a plant or a robot must give; docs/hardware.md):

        - `q` and `wrench` are read at the same instant, while the torque returned by the
          previous `update` is still applied (zero-order hold); the torque returned now is meant
          to be held until the next sample, one `control_period` later.
        - `wrench` is the 6D wrench [fx, fy, fz, mx, my, mz] exerted ON the robot BY the object
          at the grasp point (the grasp frame's origin), in world axes (`frame="world"`) or in
          the sensor's axes (`frame="sensor"`: the grasp frame's, turned by `sensor_rotation`;
          rotated here with the controller's own kinematics at q). The law uses its task axes
          (O_i of the 6): for a point grasp the force, for a weld the force and the moment.
        - `t` [s], when given, is the sample's time. Within `timing_tolerance` x T of one period
          after the last sample it is on time: the states advance by T, as without `t`. Later
          (a late sample, or skipped ones), up to `max_sample_interval` x T after the last, the
          observer (24)-(25) and the force integral (15) are integrated over the true interval
          h = t - t_last by the law's own forward Euler step from the last sample's rates, and
          the trapezoid of (47) spans h. Earlier, a repeat, a longer gap, or a late first
          sample after `reset` raises `SampleTimingError`.
        - A refused call (any error below) changes nothing: every check comes before any state
          moves, and a correct retry acts as if the refused call never happened.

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
            MeasurementError: A reading of the wrong size or not finite, or an unknown frame.
            SampleTimingError: `t` is not on time and not a late sample that can be integrated.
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
        if velocity is not None:
            velocity = self._vector(velocity, self.robot.nq, "velocity")
        if t is None:
            t_now = self._t_last + self.dt
        elif abs(t - self._t_last - self.dt) <= self._timing_tolerance:
            t_now = t
        else:
            return self._late_update(q, wrench, desired, frame, t, velocity)
        if frame != "world":
            wrench = self._wrench_in_world(q, wrench, frame)
        step = self._sampled.step(q, wrench[self._rows], desired, self.state, velocity)
        self._t_last = t_now  # the first state change: every check is above, the law's too
        return self._take_step(step)

    def _take_step(
        self,
        step: tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray], SampleTerms],
    ) -> np.ndarray:
        """Keep one `SampledLaw.step`'s result as this sample's: the states advance; its torque."""
        tau, theta_hat, (qh, ph, DF), self.last = step
        state = self.state
        self._applied_state = ControllerState(state.qh, state.ph, state.DF, theta_hat)
        self.state = ControllerState(qh, ph, DF, theta_hat)
        return tau

    def _late_update(
        self,
        q: np.ndarray,
        wrench: np.ndarray,
        desired: RobotDesired,
        frame: str,
        t: float,
        velocity: np.ndarray | None,
    ) -> np.ndarray:
        """`update` of a sample off its instant: integrated over h = t - t_last, or refused."""
        interval = self._late_interval(t)
        if frame != "world":
            wrench = self._wrench_in_world(q, wrench, frame)
        state = self._state_after(interval)
        step = self._sampled.step(q, wrench[self._rows], desired, state, velocity, interval)
        self._t_last, self.state = t, state  # (the step raised nothing)
        return self._take_step(step)

    def _state_after(self, interval: float) -> ControllerState:
        """The states a late sample finds: (24), (25), (15) by forward Euler over h, not T.

        The last `update` advanced them by one period, x_k+1 = x_k + T f_k, f_k the rates at
        sample k; over the interval h they are x_k + h f_k = x_k + (h / T) (x_k+1 - x_k).
        """
        last, ahead, scale = self._applied_state, self.state, interval / self.dt
        return ControllerState(
            last.qh + scale * (ahead.qh - last.qh),
            last.ph + scale * (ahead.ph - last.ph),
            last.DF + scale * (ahead.DF - last.DF),
            ahead.theta_hat,
        )

    def _late_interval(self, t: float) -> float:
        """The interval h = t - t_last [s] of a late sample to integrate; else `_refuse_time`.

        Late: more than `timing_tolerance` periods after its instant, at most
        `max_sample_interval` periods after the last sample, and not the first after `reset`
        (whose state has no rates to integrate).
        """
        interval = float(t) - self._t_last
        late = self.dt + self._timing_tolerance < interval <= self._longest_interval
        if late and math.isfinite(interval) and self.last is not None:
            return interval
        self._refuse_time(t)

    def _refuse_reading(self, q: object, wrench: object) -> None:
        """Raise the `MeasurementError` that says what is wrong with this reading."""
        q = self._vector(q, self.robot.nq, "q")  # type: ignore[arg-type]
        wrench = self._vector(wrench, 6, "wrench")  # type: ignore[arg-type]
        finite = bool(np.isfinite(q).all() and np.isfinite(wrench).all())
        what = (
            "so large that its squares overflow (a plant that blew up?)" if finite else "not finite"
        )
        raise MeasurementError(
            f"controller of robot '{self.name}': the reading is {what} "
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

    def _refuse_time(self, t: float) -> NoReturn:
        """Raise the `SampleTimingError` that says how t is off and what to do."""
        expected = self._t_last + self.dt
        interval = float(t) - self._t_last
        periods = interval / self.dt
        if not math.isfinite(interval):
            problem, fix = "is not a finite time", "give the sample's time in seconds"
        elif abs(interval) <= self._timing_tolerance:
            problem, fix = "repeats the last sample", "give each sample once"
        elif interval < 0:
            problem, fix = "goes back in time", "give the samples in time order"
        elif interval < self.dt:
            problem = f"is early ({periods:.6g} control periods after the last)"
            fix = "check the clock and control_period (timing_tolerance widens the window)"
        elif self.last is None:
            problem = "is late for the first sample after reset(), which has no rates to integrate"
            fix = "call reset(q, t) with the first sample's time"
        else:
            problem = (
                f"comes {periods:.6g} control periods after the last, more than "
                f"max_sample_interval = {self.max_sample_interval:g}"
            )
            fix = (
                "the states are too old to integrate over that gap: call reset(q, t) with this "
                "reading, or raise max_sample_interval"
            )
        raise SampleTimingError(
            f"controller of robot '{self.name}': the sample at t = {float(t):.6f} s {problem} "
            f"(expected t = {expected:.6f} s, one control period {self.dt:g} s after the last, "
            f"within timing_tolerance = {self.timing_tolerance:g} of a period); {fix}"
        )

    def _wrench_in_world(self, q: np.ndarray, wrench: np.ndarray, frame: str) -> np.ndarray:
        """A sensor-axes wrench in world axes: (R f, R m), R = R_wg(q) R_gs.

        R_wg is the grasp frame's rotation at q (the controller's own kinematics), R_gs the
        sensor's mounting rotation in the grasp frame (`sensor_rotation`; identity: None).
        """
        if frame != "sensor":
            raise MeasurementError(
                f"controller of robot '{self.name}': frame '{frame}' unknown; use 'world' or "
                "'sensor'"
            )
        pin.forwardKinematics(self.model, self._sensor_data, q)
        R = pin.updateFramePlacement(self.model, self._sensor_data, self.frame).rotation
        if self.sensor_rotation is not None:
            R = R.dot(self.sensor_rotation)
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
    def sampled_law(self) -> SampledLaw:
        """The sampled law `update` runs: its gains, maps and models (the compiled loop's too)."""
        return self._sampled

    def content(self) -> tuple:
        """What its law computes from, for a key by content (`coop_pin.cache.digest`).

        The model, grasp frame and task axes, the regressor's model, the gains, theta_hat_0, the
        control period, the timing settings and the sensor rotation.
        """
        return (
            self.model, self.frame, self.axes, self.regressor.model, self.gains, self.theta_hat_0,
            self.dt, self.timing_tolerance, self.max_sample_interval, self.sensor_rotation,
        )  # fmt: skip

    def handoff(self) -> Handoff:
        """Everything `update` carries from one sample to the next (for another loop to go on)."""
        return Handoff(self.state, self._applied_state, self._t_last, self.last)

    def take_over(self, handoff: Handoff) -> None:
        """Go on from `handoff` (another loop's samples), as if `update` had computed them."""
        self.state, self._applied_state, self._t_last = handoff[:3]
        self.last = self._sampled.previous = handoff.last

    @property
    def compiled(self) -> bool:
        """Whether `update` runs the compiled kernel of the law."""
        return self._sampled.compiled

    @property
    def applied_state(self) -> ControllerState:
        """The states the last torque was computed with (for logging)."""
        return self._applied_state


def check_sample_clock(timing_tolerance: float, max_sample_interval: float) -> tuple[float, float]:
    """The sample clock's settings (fractions of a control period T), checked.

    0 < timing_tolerance < 0.5 keeps the on-time window apart from a repeat's and from the next
    instant's; max_sample_interval >= 1 (1: no late sample is integrated; inf: any is).

    Raises:
        ControllerError: A setting out of its range (the message gives the range).
    """
    tolerance, longest = float(timing_tolerance), float(max_sample_interval)
    if not 0 < tolerance < 0.5:
        raise ControllerError(
            f"timing_tolerance must be a fraction of the control period in (0, 0.5), got "
            f"{timing_tolerance}; use e.g. 1e-3 (the default), or 0.05 for a jittery clock"
        )
    if not longest >= 1:
        raise ControllerError(
            f"max_sample_interval must be >= 1 control period, got {max_sample_interval}; use "
            "e.g. 10 (the default), or 1 to refuse every late sample"
        )
    return tolerance, longest


def checked_sensor_rotation(rotation: object, robot: str) -> np.ndarray | None:
    """A sensor mounting rotation R_gs (3 x 3, R'R = I, det R = 1) as an array; None: identity.

    Raises:
        ControllerError: Not a 3 x 3 rotation (to `_ROTATION_TOLERANCE`).
    """
    if rotation is None:
        return None
    fix = "give the sensor's x, y, z axes in the grasp frame as columns (e.g. pin.rpy.rpyToMatrix)"
    try:
        R = np.array(rotation, dtype=float)
    except (TypeError, ValueError):
        R = np.full(1, np.nan)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ControllerError(
            f"controller of robot '{robot}': sensor_rotation must be a finite 3 x 3 rotation, "
            f"got {rotation!r}; {fix}"
        )
    orthogonality = np.abs(R.T @ R - np.eye(3)).max()
    if orthogonality > _ROTATION_TOLERANCE or abs(np.linalg.det(R) - 1) > _ROTATION_TOLERANCE:
        raise ControllerError(
            f"controller of robot '{robot}': sensor_rotation is not a rotation (|R'R - I| = "
            f"{orthogonality:.2g}, det R = {np.linalg.det(R):.6g}; a mirror has det -1); {fix}"
        )
    return None if np.array_equal(R, np.eye(3)) else R
