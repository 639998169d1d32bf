"""Closing the loop between the plant and the per-robot controllers, two ways.

- `simulate_sampled` (default): each controller runs every control period on the measurement of
  that instant; its torque is held (zero-order hold) while the plant takes its steps.
- `simulate_continuous`: the controllers' laws and states are integrated with the plant in one ODE;
  the torque is affine in the measured force, so accelerations, forces and torques are solved
  together (equations.md Section 3 step 5). The adaptation uses (41) with the simulator's s + r
  (identical to (47), equations.md 2.7).

Both log the same arrays (see `coop_pin.log`). A run that produces NaN or leaves the constraint
stops, says when and which robot, and keeps its log; so do Ctrl-C and an error of the package
raised on the way (a desired path that leaves a workspace: status "failed").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .control.decentralized import ControllerState, DecentralizedController, LawTerms
from .control.lyapunov import lyapunov_series
from .control.sampled import SampleTerms
from .desired.signals import DesiredSignals, RobotDesired
from .desired.table import DesiredTable
from .desired.table import object_reference as object_reference_at
from .exceptions import CoopPinError
from .log import LogBuffer
from .plant.initial import axes_index
from .plant.integrators import LieGroupRK4
from .plant.plant import Plant

DIVERGENCE_RESIDUAL = 1e-2  # [m]: a grasp this far open means the run has failed


@dataclass(frozen=True)
class RunResult:
    """What a simulation returns: the log arrays, and how it ended."""

    arrays: dict[str, np.ndarray]
    status: str
    message: str


# s = dq - dq_r and r = dq - dq_o are formed after the run (`_Recorder.finish`), from the
# controller's dq_r and dq_o as logged
_ROBOT_COLUMNS = tuple("q dq q_d tau wrench wrench_d dq_r dq_o z DF theta_hat Dp".split())


def _layout(plant: Plant, controllers: Sequence[DecentralizedController]) -> dict[str, tuple]:
    """The log's columns, in the order `_Recorder.record` writes a sample."""
    m = len(controllers)
    columns: dict[str, tuple] = {"t": ()}
    columns |= {
        "object.pose": (7,), "object.velocity": (6,),
        "residual.position": (m,), "residual.velocity": (m,),
    }  # fmt: skip
    for c in controllers:
        n, o, p, name = c.robot.nq, len(c.axes), c.regressor.size, c.robot.name
        sizes = (n, n, n, n, 6, 6, n, n, n, o, p, o)
        columns |= {
            f"{name}.{key}": (size,) for key, size in zip(_ROBOT_COLUMNS, sizes, strict=True)
        }
    return columns


class _Recorder:
    """Records one sample: plant ground truth and controller signals, in one write.

    V_i and the object's desired motion are added after the run from the log (`finish`).
    """

    def __init__(
        self,
        plant: Plant,
        controllers: Sequence[DecentralizedController],
        desired: DesiredSignals,
        theta_true: Sequence[np.ndarray],
        samples: int,
    ) -> None:
        self.plant, self.controllers, self.desired = plant, controllers, desired
        self.theta_true = theta_true
        self.buffer = LogBuffer(samples, _layout(plant, controllers))
        self._time = np.empty(1)

    def record(
        self,
        wrenches: np.ndarray,
        desireds: Sequence[RobotDesired],
        taus: Sequence[np.ndarray],
        terms: Sequence[LawTerms | SampleTerms],
        states: Sequence[ControllerState],
    ) -> tuple[float, np.ndarray]:
        """Store one sample; returns the row's sum of squares and the grasp position residuals."""
        plant = self.plant
        residual_position, residual_velocity = plant.constraint_residuals()
        self._time[0] = plant.t
        parts = [
            self._time, plant.object_pose(), plant.object_velocity(), residual_position,
            residual_velocity,
        ]  # fmt: skip
        for i, joints in enumerate(plant.robot_slices):
            q, dq = plant.q[joints], plant.v[joints]
            term, state, desired = terms[i], states[i], desireds[i]
            parts += (
                q, dq, desired.q, taus[i], wrenches[i], desired.wrench, term.dq_r, term.dq_o,
                term.z, state.DF, state.theta_hat, term.Dp,
            )  # fmt: skip
        return self.buffer.write(parts), residual_position

    def finish(
        self, object_reference: np.ndarray | None = None, times: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """The log arrays with each robot's V (32) and the object's desired pose and velocity.

        `object_reference` (N x 13, from the plan) is otherwise computed from the desired motion
        at `times` (default: the logged t).
        """
        arrays = self.buffer.arrays()
        planar, count = self.plant.scene.planar, arrays["t"].size
        if object_reference is None:
            times = arrays["t"] if times is None else times[:count]
            object_reference = np.array(
                [object_reference_at(planar, self.desired.object_motion(float(t))) for t in times]
            ).reshape(count, 13)
        arrays["object.pose_d"] = object_reference[:count, :7].copy()
        arrays["object.velocity_d"] = object_reference[:count, 7:].copy()
        for c, theta_true in zip(self.controllers, self.theta_true, strict=True):
            name = c.robot.name
            dq = arrays[f"{name}.dq"]
            arrays[f"{name}.s"] = dq - arrays.pop(f"{name}.dq_r")  # (11), s of (26)
            arrays[f"{name}.r"] = dq - arrays.pop(f"{name}.dq_o")  # the observer's error
            M = np.array([pin.crba(c.model, c.data, q) for q in arrays[f"{name}.q"]])  # new arrays
            arrays[f"{name}.V"] = lyapunov_series(
                M.reshape(count, c.robot.nq, c.robot.nq),
                arrays[f"{name}.s"], arrays[f"{name}.r"], arrays[f"{name}.DF"], c.gains.gamma,
                arrays[f"{name}.theta_hat"] - theta_true, c.gains.Gamma,
            )  # fmt: skip
        return arrays


def _check(
    plant: Plant, taus: Sequence[np.ndarray], squares: float, residual: np.ndarray
) -> str | None:
    """A message when the run has diverged (NaN, or a grasp opened), else None.

    `squares` is the logged sample's sum of squares (plant state, torques, controller states,
    residuals): finite only when every entry is.
    """
    # |residual| <= limit implies every entry is: the exact test below is for the rare rest
    if math.isfinite(squares) and residual.dot(residual) <= DIVERGENCE_RESIDUAL**2:
        return None
    names = [r.name for r in plant.scene.robots]
    for name, tau in zip(names, taus, strict=True):
        if not np.all(np.isfinite(tau)):
            return f"robot '{name}': torque is not finite at t = {plant.t:.4f} s"
    if not (np.all(np.isfinite(plant.q)) and np.all(np.isfinite(plant.v))):
        return f"the plant state is not finite at t = {plant.t:.4f} s"
    worst = int(np.argmax(residual))
    if residual[worst] > DIVERGENCE_RESIDUAL or not np.isfinite(residual[worst]):
        return (
            f"robot '{names[worst]}': grasp residual {residual[worst]:.3g} m exceeds "
            f"{DIVERGENCE_RESIDUAL} m at t = {plant.t:.4f} s"
        )
    return None


Sample = tuple[np.ndarray, Sequence[RobotDesired], list[np.ndarray], list, list]


def _drive(
    plant: Plant,
    recorder: _Recorder,
    samples: int,
    sample: Callable[[], Sample],
    advance: Callable[[list[np.ndarray]], None],
    progress: Callable[[float], None] | None,
) -> tuple[str, str]:
    """The loop both modes share: sample, record, check, advance; Ctrl-C and divergence stop it."""
    try:
        for k in range(samples):
            wrenches, desireds, taus, terms, states = sample()
            squares, residual = recorder.record(wrenches, desireds, taus, terms, states)
            problem = _check(plant, taus, squares, residual)
            if problem:
                return "diverged", problem
            if k == samples - 1:
                break
            advance(taus)
            if progress is not None:
                progress(plant.t)
    except KeyboardInterrupt:
        return "interrupted", f"interrupted by the user at t = {plant.t:.4f} s"
    except CoopPinError as e:  # e.g. the desired path leaves a workspace: keep the log so far
        return "failed", str(e)
    return "completed", ""


def simulate_sampled(
    plant: Plant,
    controllers: Sequence[DecentralizedController],
    desired: DesiredSignals,
    theta_true: Sequence[np.ndarray],
    duration: float,
    control_period: float = 1e-3,
    velocity_source: str = "observer",
    progress: Callable[[float], None] | None = None,
    plan: DesiredTable | None = None,
) -> RunResult:
    """Sampled-data closed loop with zero-order hold (see the module docstring).

    `velocity_source` is "observer" (the paper's law), or for baselines "true" (the plant's
    joint velocities) or "finite_difference" (backward differences of the encoder readings).
    `plan` is the desired signals at the sample instants (`tabulate`), e.g. shared by the runs
    of a sweep; without it the desired signals are evaluated at each sample.
    """
    if velocity_source not in ("observer", "true", "finite_difference"):
        raise ValueError(
            f"velocity_source '{velocity_source}' unknown; use observer, true or finite_difference"
        )
    substeps = max(1, int(round(control_period / plant.config.dt)))
    samples = int(round(duration / control_period)) + 1
    if plan is not None and len(plan) < samples:
        raise ValueError(f"the plan has {len(plan)} samples; this run needs {samples}")
    times = plant.t + control_period * np.arange(samples)  # the instants `Experiment.plan` uses
    desired_at = plan.row if plan is not None else (lambda k: desired(float(times[k])))
    recorder = _Recorder(plant, controllers, desired, theta_true, samples)
    robots = list(zip(controllers, [axes_index(c.axes) for c in controllers], strict=True))
    previous: list[np.ndarray | None] = [None] * len(controllers)

    def velocity_of(i: int, q_read: np.ndarray) -> np.ndarray:
        if velocity_source == "true":
            return plant.robot_velocity(i)
        last, previous[i] = previous[i], q_read  # "finite_difference"
        return np.zeros_like(q_read) if last is None else (q_read - last) / control_period

    def sample() -> Sample:
        readings = plant.measure()
        desireds = desired_at(recorder.buffer.count)
        inputs = zip(robots, readings, desireds, strict=True)
        if velocity_source == "observer":  # the paper's law: no velocity from the plant
            taus = [c.update(m.q, m.wrench_in_world[axes], d) for (c, axes), m, d in inputs]
        else:
            taus = [
                c.update(m.q, m.wrench_in_world[axes], d, velocity_of(i, m.q))
                for i, ((c, axes), m, d) in enumerate(inputs)
            ]
        states = [c.applied_state for c in controllers]
        terms = [c.last for c in controllers]
        return plant.last_true_wrenches, desireds, taus, terms, states

    def advance(taus: list[np.ndarray]) -> None:
        plant.set_torques(taus)
        plant.advance(substeps)

    status, message = _drive(plant, recorder, samples, sample, advance, progress)
    reference = plan.object_reference if plan is not None else None
    return RunResult(recorder.finish(reference, times), status, message)


class _ContinuousLoop:
    """The joint ODE of plant and controllers: y = [v; x_1; ...; x_m], x_i = [qh, ph, DF, thh]."""

    def __init__(
        self, plant: Plant, controllers: Sequence[DecentralizedController], desired: DesiredSignals
    ):
        self.plant, self.controllers, self.desired = plant, controllers, desired
        nv = plant.model.nv
        self.sizes = [2 * c.robot.nq + len(c.axes) + c.regressor.size for c in controllers]
        self.offsets = nv + np.concatenate([[0], np.cumsum(self.sizes)])
        self.n_task = sum(len(c.axes) for c in controllers)

    def pack(self) -> np.ndarray:
        parts = [self.plant.v] + [np.concatenate(c.state) for c in self.controllers]
        return np.concatenate(parts)

    def unpack_state(self, i: int, y: np.ndarray) -> ControllerState:
        c, x = self.controllers[i], y[self.offsets[i] : self.offsets[i + 1]]
        n, o = c.robot.nq, len(c.axes)
        return ControllerState(x[:n], x[n : 2 * n], x[2 * n : 2 * n + o], x[2 * n + o :])

    def evaluate(self, t: float, q: np.ndarray, y: np.ndarray):
        """Accelerations, wrenches, torques and law terms at (t, q, y)."""
        plant, nv = self.plant, self.plant.model.nv
        v = y[:nv]
        desireds = self.desired(t)
        tau0 = np.zeros(nv)
        gain = np.zeros((nv, self.n_task))
        states, terms, column = [], [], 0
        for i, c in enumerate(self.controllers):
            state = self.unpack_state(i, y)
            start = plant.scene.robot_q_index[i]
            law = c.law(q[start : start + c.robot.nq], state, desireds[i])
            rows = slice(plant.scene.robot_v_index[i], plant.scene.robot_v_index[i] + c.robot.nq)
            tau0[rows] = law.tau0
            gain[rows, column : column + len(c.axes)] = law.force_gain
            column += len(c.axes)
            states.append(state)
            terms.append(law)
        a = plant.dynamics.acceleration_with_force_feedback(q, v, tau0, gain, t)
        return a, plant.dynamics.wrenches.copy(), desireds, states, terms

    def derivative(self, t: float, q: np.ndarray, y: np.ndarray) -> np.ndarray:
        a, wrenches, desireds, states, terms = self.evaluate(t, q, y)
        out = np.empty_like(y)
        out[: self.plant.model.nv] = a
        for i, c in enumerate(self.controllers):
            force = wrenches[i, c.axes]
            qh_dot, ph_dot, DF_dot = c.state_rates(terms[i], force, desireds[i], states[i])
            rows = slice(
                self.plant.scene.robot_v_index[i], self.plant.scene.robot_v_index[i] + c.robot.nq
            )
            dq = y[rows]
            s_plus_r = 2 * dq - terms[i].dq_r - terms[i].dq_o
            theta_dot = -c.gains.Gamma @ (terms[i].Y.T @ s_plus_r)
            out[self.offsets[i] : self.offsets[i + 1]] = np.concatenate(
                [qh_dot, ph_dot, DF_dot, theta_dot]
            )
        return out


def simulate_continuous(
    plant: Plant,
    controllers: Sequence[DecentralizedController],
    desired: DesiredSignals,
    theta_true: Sequence[np.ndarray],
    duration: float,
    log_period: float = 1e-3,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Continuous-time closed loop (RK4 at the plant step; logged every `log_period`)."""
    loop = _ContinuousLoop(plant, controllers, desired)
    substeps = max(1, int(round(log_period / plant.config.dt)))
    samples = int(round(duration / log_period)) + 1
    recorder = _Recorder(plant, controllers, desired, theta_true, samples)
    state = {"y": loop.pack()}
    rk4_step = LieGroupRK4()

    def sample() -> Sample:
        _, wrenches, desireds, states, terms = loop.evaluate(plant.t, plant.q, state["y"])
        taus = [
            law.tau0 + law.force_gain @ wrenches[i, c.axes]
            for i, (c, law) in enumerate(zip(controllers, terms, strict=True))
        ]
        return wrenches, desireds, taus, terms, states

    def advance(taus: list[np.ndarray]) -> None:  # the torques live inside the ODE here
        for _ in range(substeps):
            q, state["y"] = rk4_step(
                plant.model, plant.t, plant.q, state["y"], plant.config.dt, loop.derivative
            )
            plant.reset(q, state["y"][: plant.model.nv], plant.t + plant.config.dt)

    status, message = _drive(plant, recorder, samples, sample, advance, progress)
    for i, c in enumerate(controllers):
        c.state = loop.unpack_state(i, state["y"])
    return RunResult(recorder.finish(), status, message)
