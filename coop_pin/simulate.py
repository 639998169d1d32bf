"""Closing the loop between the plant and the per-robot controllers, two ways.

- `simulate_sampled` (default): each controller runs every control period on the measurement of
  that instant; its torque is held (zero-order hold) while the plant takes its steps.
- `simulate_continuous`: the controllers' laws and states are integrated with the plant in one ODE;
  the torque is affine in the measured force, so accelerations, forces and torques are solved
  together (theory §3, step 5). The adaptation uses (41) with the simulator's s + r
  (identical to (47), theory §2.7). It needs coop-pin's Pinocchio plant.

Both log the same arrays (see `coop_pin.log`); s, r and V are added from the log after the run
(`coop_pin.metrics.add_law_signals`). A run that produces NaN or leaves the constraint (checked
at every sample), or leaves its scene's physical range (`coop_pin.verdict.PhysicalRange`, checked
on the logged block every `CHECK_EVERY` samples: torques commanded far beyond the limits, the
object metres off) ends as "diverged", says what, where and when, and keeps its log; so does
Ctrl-C (and, during `run_experiment`, SIGTERM and SIGHUP: `coop_pin.app.interrupts`), as
"interrupted". An exception raised inside the loop (a user's controller or plant, a desired path
that leaves a workspace) ends it as "failed" with every sample computed before it, and the
result's `fault` says what raised, where and when, with its traceback (`RunFault`).
"""

from __future__ import annotations

import math
import signal
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, cast

import numpy as np

from .compiled_loop import CompiledRun, compiled_run
from .control.decentralized import ControllerState, DecentralizedController
from .desired.signals import DesiredSignals
from .desired.table import DesiredTable
from .desired.table import object_reference as object_reference_at
from .errors import CoopPinError, InvalidValue, PlantDiverged
from .interfaces import Controller, GroundTruth, Plant, RobotDesired, RobotMeasurement
from .log import LogBuffer
from .plant.integrators import LieGroupRK4
from .plant.plant import Plant as PinocchioPlant
from .scene import Scene
from .validation import one_line
from .verdict import CHECK_EVERY, DIVERGENCE_RESIDUAL, PhysicalRange, first_beyond


@dataclass(frozen=True)
class RunFault:
    """What raised inside a loop and ended its run "failed"; the samples before it are the log.

    Attributes:
        type: The exception's class: its name, with its module unless it is a builtin
            (`ValueError`, `my_robots.DriveFault`).
        message: The exception's message, on one line.
        sample: The sample the loop was on (from 0): it raised computing this sample, or
            stepping the plant towards it; samples 0 to `sample` - 1 are kept.
        t: The plant's time when it raised [s] (NaN when the plant could not say).
        where: The function the loop called that raised, `Class.method (file.py:line)`: the
            first frame of the traceback outside the loop's own module.
        traceback: The whole traceback, as Python prints it.
    """

    type: str
    message: str
    sample: int
    t: float
    where: str
    traceback: str

    @classmethod
    def of(cls, error: Exception, sample: int, t: float) -> RunFault:
        """The fault of `error`, raised on the way to sample `sample` at time `t` [s]."""
        kind = type(error)
        name = kind.__qualname__
        if kind.__module__ != "builtins":
            name = f"{kind.__module__}.{name}"
        trace = "".join(traceback.format_exception(error))
        return cls(name, _said(error), sample, t, _raiser(error.__traceback__), trace)

    def summary(self) -> dict[str, Any]:
        """Its fields but the traceback (JSON-ready: metadata.json's `error`)."""
        return {
            "type": self.type, "message": self.message, "sample": self.sample, "t": self.t,
            "where": self.where,
        }  # fmt: skip

    def status_message(self) -> str:
        """The one-line message of the run it ended."""
        said = f": {self.message}" if self.message else ""
        return (
            f"{self.type} raised by {self.where} at sample {self.sample} "
            f"(t = {self.t:.4f} s){said}; the {self.sample} samples before it are kept"
        )


def _said(error: BaseException) -> str:
    """An exception's message on one line (one whose `str` raises says so)."""
    try:
        return one_line(str(error))
    except Exception:  # a user's exception class may be broken too: the log still matters
        return "(its message could not be read: str() raised)"


def _raiser(trace: TracebackType | None) -> str:
    """The first frame of a traceback outside this module (the loop): `qualname (file:line)`."""
    frames = list(traceback.walk_tb(trace))
    outside = [(f, line) for f, line in frames if f.f_code.co_filename != __file__]
    if not (outside or frames):
        return "the loop"
    frame, line = (outside or frames)[0]
    return f"{frame.f_code.co_qualname} ({Path(frame.f_code.co_filename).name}:{line})"


@dataclass(frozen=True)
class RunResult:
    """What a simulation returns: the log arrays, how it ended, and what raised if it failed.

    Attributes:
        arrays: The log (`coop_pin.log`), one row per sample computed.
        status: "completed", "diverged", "interrupted" or "failed".
        message: Why it ended so, on one line ("" when completed).
        fault: For a run that failed, what raised inside the loop (`RunFault`); else None.
        loop: The form of the loop that ran it: "python", "compiled" (`coop_pin.compiled_loop`),
            or "compiled to sample K, then python" (the Python loop computed a sample that
            could end the run or raise, and the rest).
    """

    arrays: dict[str, np.ndarray]
    status: str
    message: str
    fault: RunFault | None = None
    loop: str = "python"


class _Recorder:
    """Records one sample: the plant's ground truth (or its readings) and the controllers' signals.

    Per robot R the row holds R.q, R.dq (ground truth only), R.q_d, R.tau (commanded),
    R.tau_applied (held by the plant after saturation; when the plant says, `applied_torques`),
    R.wrench, R.wrench_d, then the controller's own `log_layout`. The layout is fixed by the
    first sample's sizes.
    """

    def __init__(
        self, controllers: Sequence[Controller], desired: DesiredSignals, samples: int
    ) -> None:
        self.controllers, self.desired, self.samples = controllers, desired, samples
        self.buffer: LogBuffer | None = None
        self.joints: list[slice] = []
        self._time = np.empty(1)

    def start_columns(self, sizes: Sequence[int], truth: bool, applied: bool) -> None:
        """Lay out the log: per robot `sizes` joints; with ground truth, with applied torques."""
        start = 0
        for n in sizes:
            self.joints.append(slice(start, start + n))
            start += n
        self.buffer = LogBuffer(self.samples, log_columns(self.controllers, sizes, truth, applied))

    def record(
        self,
        t: float,
        readings: Sequence[RobotMeasurement],
        truth: GroundTruth | None,
        desireds: Sequence[RobotDesired],
        taus: Sequence[np.ndarray],
        values: Sequence[Sequence[np.ndarray]],
        applied: Sequence[np.ndarray] | None = None,
    ) -> float:
        """Store one sample; returns the row's sum of squares (finite when every entry is).

        `values` holds each controller's `log_values()` of this sample; `applied` the torques
        the plant holds from this sample on (after saturation), when it says.
        """
        if self.buffer is None:
            sizes = [reading.q.size for reading in readings]
            self.start_columns(sizes, truth is not None, applied is not None)
            assert self.buffer is not None
        self._time[0] = t
        parts: list[np.ndarray] = [self._time]
        if truth is None:
            for i, (reading, desired) in enumerate(zip(readings, desireds, strict=True)):
                parts += (reading.q, desired.q, taus[i])
                if applied is not None:
                    parts.append(applied[i])
                parts += (reading.wrench_in_world, desired.wrench)
                parts += values[i]
            return self.buffer.write(parts)
        parts += (
            truth.object_pose, truth.object_velocity, truth.residual_position,
            truth.residual_velocity,
        )  # fmt: skip
        q, v, wrenches = truth.joint_positions, truth.joint_velocities, truth.wrenches
        for i, joints in enumerate(self.joints):
            desired = desireds[i]
            parts += (q[joints], v[joints], desired.q, taus[i])
            if applied is not None:
                parts.append(applied[i])
            parts += (wrenches[i], desired.wrench)
            parts += values[i]
        return self.buffer.write(parts)

    @property
    def count(self) -> int:
        """Samples recorded so far."""
        return 0 if self.buffer is None else self.buffer.count

    def finish(
        self, planar: bool, object_reference: np.ndarray | None, times: np.ndarray
    ) -> dict[str, np.ndarray]:
        """The log arrays and the object's desired pose and velocity.

        `object_reference` (N x 13) comes from the plan; without one it is computed from the
        desired motion at the logged `times`.
        """
        if self.buffer is None:
            return {"t": np.zeros(0)}
        arrays = self.buffer.arrays()
        count = arrays["t"].size
        if object_reference is None:
            object_reference = np.array(
                [object_reference_at(planar, self.desired.object_motion(float(t))) for t in times]
            ).reshape(count, 13)
        arrays["object.pose_d"] = object_reference[:count, :7].copy()
        arrays["object.velocity_d"] = object_reference[:count, 7:].copy()
        return arrays


def log_columns(
    controllers: Sequence[Controller], sizes: Sequence[int], truth: bool, applied: bool
) -> dict[str, tuple[int, ...]]:
    """The log's columns (name -> shape of one sample), in a row's order (`_Recorder`).

    Args:
        controllers: One per robot.
        sizes: Each robot's joint count.
        truth: The plant gives its ground truth (dq, the object, the residuals are logged).
        applied: The plant says the torques it holds (`applied_torques`).
    """
    m = len(controllers)
    columns: dict[str, tuple[int, ...]] = {"t": ()}
    if truth:
        columns |= {
            "object.pose": (7,), "object.velocity": (6,),
            "residual.position": (m,), "residual.velocity": (m,),
        }  # fmt: skip
    for c, n in zip(controllers, sizes, strict=True):
        common = {"q": (n,), "dq": (n,), "q_d": (n,), "tau": (n,), "tau_applied": (n,)}
        if not truth:
            del common["dq"]
        if not applied:
            del common["tau_applied"]
        common["wrench"] = (6,)
        common["wrench_d"] = (6,)
        columns |= {f"{c.name}.{key}": shape for key, shape in common.items()}
        columns |= {f"{c.name}.{key}": shape for key, shape in logged_layout(c).items()}
    return columns


def logged_layout(controller: Controller) -> Mapping[str, tuple[int, ...]]:
    """A controller's own signals the log keeps (`log_layout`, optional): name -> shape."""
    layout = getattr(controller, "log_layout", None)
    return {} if layout is None else layout()


def _no_values() -> list[np.ndarray]:
    return []


def _no_truth() -> None:
    return None


def _check(
    t: float,
    names: Sequence[str],
    taus: Sequence[np.ndarray],
    squares: float,
    truth: GroundTruth | None,
) -> str | None:
    """A message when the run has diverged (NaN, or a grasp opened), else None.

    `squares` is the logged sample's sum of squares (plant state, torques, controller states,
    residuals): finite only when every entry is. |residual| <= `DIVERGENCE_RESIDUAL` implies
    every residual is finite: the exact tests after the first are for the rest.
    """
    residual = truth.residual_position if truth is not None else None
    if math.isfinite(squares) and (
        residual is None or math.hypot(*residual.tolist()) <= DIVERGENCE_RESIDUAL
    ):
        return None
    for name, tau in zip(names, taus, strict=True):
        if not np.all(np.isfinite(tau)):
            return f"robot '{name}': torque is not finite at t = {t:.4f} s"
    if truth is None:
        return f"a logged signal is not finite at t = {t:.4f} s"
    if not (
        np.all(np.isfinite(truth.joint_positions)) and np.all(np.isfinite(truth.joint_velocities))
    ):
        return f"the plant state is not finite at t = {t:.4f} s"
    assert residual is not None
    worst = int(np.argmax(residual))
    if residual[worst] > DIVERGENCE_RESIDUAL or not np.isfinite(residual[worst]):
        return (
            f"robot '{names[worst]}': grasp residual {residual[worst]:.3g} m exceeds "
            f"{DIVERGENCE_RESIDUAL} m at t = {t:.4f} s"
        )
    return None


class _RangeWatch:
    """The logged samples against the scene's physical range, a block of `CHECK_EVERY` at a time.

    It reads what the recorder logged (the commanded torques, the object's pose). A block in
    range costs one comparison per quantity; only one out of it is searched for the message.
    """

    def __init__(
        self,
        physical: PhysicalRange,
        recorder: _Recorder,
        names: Sequence[str],
        desired_positions: Callable[[int, int, np.ndarray], np.ndarray],
    ) -> None:
        """`desired_positions(start, stop, t)`: the object's desired positions [m] of the rows."""
        self.physical, self.recorder, self.names = physical, recorder, names
        self.desired_positions = desired_positions
        self.checked = 0  # the samples before this one are checked
        self._taus: list[slice] = []  # each robot's commanded torques in a row, once laid out
        self._columns = np.zeros(0, dtype=np.intp)  # all of them, for one gather per block
        self._bounds = np.concatenate(physical.torque)
        self._pose: slice | None = None
        self._squared = physical.object_position**2

    def after(self, k: int, last: bool) -> str | None:
        """After sample k: the divergence message of the block, when one is due; else None.

        A block is due every `CHECK_EVERY` samples, and at the `last` one the loop makes.
        """
        if not last and (k + 1) % CHECK_EVERY:
            return None
        buffer = self.recorder.buffer
        assert buffer is not None
        if not self._taus:
            self._taus = [cast(slice, buffer.span(f"{name}.tau")) for name in self.names]
            self._columns = np.concatenate([np.arange(s.start, s.stop) for s in self._taus])
            self._pose = buffer.span("object.pose")
        start, stop = self.checked, buffer.count
        self.checked = stop
        rows = buffer.rows(start, stop)
        t = rows[:, 0]  # (the log's first column)
        squared = None
        if self._pose is not None:
            offset = rows[:, self._pose.start : self._pose.start + 3]
            offset = offset - self.desired_positions(start, stop, t)
            squared = (offset * offset).sum(axis=1)
        if not (np.abs(rows[:, self._columns]) > self._bounds).any() and (
            squared is None or not (squared > self._squared).any()
        ):
            return None
        taus = [rows[:, columns] for columns in self._taus]
        return first_beyond(self.physical, t, taus, None if squared is None else np.sqrt(squared))


def _watch(
    plant: Plant,
    physical: PhysicalRange | None,
    recorder: _Recorder,
    names: Sequence[str],
    desired: DesiredSignals,
    plan: DesiredTable | None,
) -> _RangeWatch | None:
    """The range check of a run: `physical`, else the plant's scene's (None: a plant without)."""
    if physical is None:
        scene = getattr(plant, "scene", None)
        if not isinstance(scene, Scene):
            return None
        physical = PhysicalRange.of(scene)
    if len(physical.robots) != len(names):
        raise InvalidValue(
            "physical", f"has {len(physical.robots)} robots; the run has {len(names)} controllers"
        )
    planar = desired.scene.planar
    if plan is not None:
        reference = plan.object_reference

        def planned(start: int, stop: int, t: np.ndarray) -> np.ndarray:
            return reference[start:stop, :3]

        return _RangeWatch(physical, recorder, names, planned)

    def evaluated(start: int, stop: int, t: np.ndarray) -> np.ndarray:
        motions = (desired.object_motion(float(s)) for s in t)
        return np.array([object_reference_at(planar, m)[:3] for m in motions]).reshape(-1, 3)

    return _RangeWatch(physical, recorder, names, evaluated)


Sample = tuple[
    float,
    Sequence[RobotMeasurement],
    GroundTruth | None,
    Sequence[RobotDesired],
    list,
    list,
    Sequence[np.ndarray] | None,
]


def _drive(
    recorder: _Recorder,
    names: Sequence[str],
    samples: int,
    sample: Callable[[], Sample],
    advance: Callable[[list[np.ndarray]], None],
    progress: Callable[[float], None] | None,
    clock: Callable[[], float],
    watch: _RangeWatch | None,
    stop: Callable[[], int | None] | None,
    compiled: CompiledRun | None = None,
) -> tuple[str, str, RunFault | None]:
    """Run the samples until the end or a stop; its status, message and fault.

    With `compiled`, its blocks of samples run in C++ until it hands a sample to the Python loop
    (`coop_pin.compiled_loop`); the checks, signals and progress come after each block.

    A divergence stops it (a value that is not finite, a grasp that opens, a plant's
    `PlantDiverged`); so does `stop` (a signal's number) after a sample, and a Ctrl-C
    (`KeyboardInterrupt`, or the application's `SignalInterrupt`) at once. An exception (of a
    user's controller or plant, or a `CoopPinError` such as a desired path out of reach) ends
    it "failed" with its `RunFault`; `SystemExit` passes. A stop or an exception before the
    first sample is recorded raises (a log needs at least one sample).
    """
    asked = stop or _never
    k = 0
    try:  # without numpy's warnings: `_check` finds a value that is not finite and says where
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            while k < samples:
                problem = None
                if compiled is not None and compiled.active:  # a block of samples in C++
                    done = compiled.run(k)
                    if done == k or compiled.bailed:  # Python computes sample `done` next
                        k = done  # (the C++ has stepped the plant to it: see `compiled_loop`)
                        continue
                    k = done - 1
                else:
                    t, readings, truth, desireds, taus, values, applied = sample()
                    squares = recorder.record(t, readings, truth, desireds, taus, values, applied)
                    problem = _check(t, names, taus, squares, truth)
                ended = _after_sample(k, samples, problem, asked(), clock, watch)
                if ended:
                    return (*ended, None)
                fast = compiled is not None and compiled.active
                if not fast:  # (the C++ advances in its next block)
                    advance(taus)
                if progress is not None:
                    progress(compiled.next_time() if fast else clock())  # type: ignore[union-attr]
                k += 1
        return "completed", "", None
    except KeyboardInterrupt as e:
        if recorder.count == 0:  # nothing computed, nothing to keep
            raise
        return "interrupted", stop_message(getattr(e, "signum", signal.SIGINT), clock()), None
    except PlantDiverged as e:  # the plant's own simulation became unstable
        if recorder.count == 0:
            raise
        return "diverged", str(e), None
    except Exception as e:  # any fault of the code the loop calls: keep the log so far
        if recorder.count == 0:
            raise
        fault = RunFault.of(e, recorder.count, _time_of(clock))
        own = isinstance(e, CoopPinError)  # its message is written for the user already
        return "failed", fault.message if own else fault.status_message(), fault
    finally:
        if compiled is not None:  # the state back into the Python objects
            compiled.hand_over()


def _time_of(clock: Callable[[], float]) -> float:
    """The plant's time [s], or NaN when asking raises (a plant that failed may)."""
    try:
        return float(clock())
    except Exception:  # the fault being reported is the one that matters
        return math.nan


def _never() -> int | None:
    return None


def stop_message(signum: int, t: float) -> str:
    """The status message of a run a signal stopped at time `t` [s]."""
    who = "the user" if signum == signal.SIGINT else signal.Signals(signum).name
    return f"interrupted by {who} at t = {t:.4f} s"


def _after_sample(
    k: int,
    samples: int,
    problem: str | None,
    asked: int | None,
    clock: Callable[[], float],
    watch: _RangeWatch | None,
) -> tuple[str, str] | None:
    """How a loop ends after sample k: diverged, completed or interrupted; None: it goes on.

    `problem` is the sample's own (`_check`); `watch` checks the range when a block is due (at
    the last sample, or a stop's, too: a run that left the range before a signal diverged).
    """
    if not problem and watch is not None:
        problem = watch.after(k, k == samples - 1 or asked is not None)
    if problem:
        return "diverged", problem
    if k == samples - 1:
        return "completed", ""
    if asked is not None:
        return "interrupted", stop_message(asked, clock())
    return None


def simulate_sampled(
    plant: Plant,
    controllers: Sequence[Controller],
    desired: DesiredSignals,
    duration: float,
    control_period: float = 1e-3,
    velocity_source: str = "observer",
    progress: Callable[[float], None] | None = None,
    plan: DesiredTable | None = None,
    physical: PhysicalRange | None = None,
    stop: Callable[[], int | None] | None = None,
) -> RunResult:
    """Sampled-data closed loop with zero-order hold, on any plant (see `coop_pin.interfaces`).

    Args:
        plant: Any `Plant` (coop-pin's, `MujocoPlant`, a user's), set to its initial state.
        controllers: One `Controller` per robot, in the plant's robot order, reset.
        desired: The desired signals (the plan is made of them).
        duration: Simulated time [s].
        control_period: T [s], a whole number of plant steps.
        velocity_source: "observer" (the paper's law), or for baselines "true" (the plant's
            joint velocities) or "finite_difference" (backward differences of the encoders).
        progress: Called with the plant's time after each sample.
        plan: The desired signals at the sample instants (`tabulate`), e.g. shared by the runs
            of a sweep; without it the desired signals are evaluated at each sample.
        physical: The range beyond which the run has diverged; None (default): the plant's
            scene's (`PhysicalRange.of`), or none for a plant without a `scene`.
        stop: Asked after every sample: a signal's number ends the run there, "interrupted"
            (the command line's handler of SIGTERM and SIGHUP answers it); None: never. A
            Ctrl-C (`KeyboardInterrupt`) ends the run "interrupted" too, at once.
    """
    for key, value in (("duration", duration), ("control_period", control_period)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidValue(key, f"must be a finite number > 0 [s], got {value}")
    if velocity_source not in ("observer", "true", "finite_difference"):
        raise ValueError(
            f"velocity_source '{velocity_source}' unknown; use observer, true or finite_difference"
        )
    substeps = max(1, int(round(control_period / plant.dt)))
    samples = int(round(duration / control_period)) + 1
    if plan is not None and len(plan) < samples:
        raise ValueError(f"the plan has {len(plan)} samples; this run needs {samples}")
    times = plant.t + control_period * np.arange(samples)  # the instants `Experiment.plan` uses
    desired_at = plan.row if plan is not None else (lambda k: desired(float(times[k])))
    recorder = _Recorder(controllers, desired, samples)
    names = [c.name for c in controllers]
    watch = _watch(plant, physical, recorder, names, desired, plan)

    compiled = compiled_run(plant, controllers, plan, velocity_source, recorder, substeps)

    def clock() -> float:
        return compiled.time() if compiled is not None and compiled.active else plant.t

    previous: list[np.ndarray | None] = [None] * len(controllers)
    # a plant that saturates says what it holds (optional: `coop_pin.interfaces`)
    applied_torques = getattr(plant, "applied_torques", None)
    ground_truth = getattr(plant, "ground_truth", _no_truth)  # optional, as are the controllers'
    logged = [getattr(c, "log_values", _no_values) for c in controllers]  # own signals

    def velocities(readings: Sequence[RobotMeasurement], truth: GroundTruth | None) -> list:
        """Each robot's velocity of the baseline: the plant's, or the encoders' differences."""
        if velocity_source == "true":
            if truth is None:
                raise CoopPinError("the true-velocity baseline needs a plant with ground truth")
            stops = np.cumsum([m.q.size for m in readings])
            return np.split(truth.joint_velocities.copy(), stops[:-1])
        out = []
        for i, m in enumerate(readings):  # "finite_difference"
            last, previous[i] = previous[i], m.q
            out.append(np.zeros_like(m.q) if last is None else (m.q - last) / control_period)
        return out

    def sample() -> Sample:
        t = plant.t
        readings = plant.measure()
        truth = ground_truth()
        desireds = desired_at(recorder.count)
        inputs = zip(controllers, readings, desireds, strict=True)
        if velocity_source == "observer":  # the paper's law: no velocity from the plant
            taus = [c.update(m.q, m.wrench_in_world, d, t=m.t) for c, m, d in inputs]
        else:
            taus = [
                c.update(m.q, m.wrench_in_world, d, t=m.t, velocity=u)  # type: ignore[call-arg]
                for (c, m, d), u in zip(inputs, velocities(readings, truth), strict=True)
            ]
        plant.set_torques(taus)  # held from now on (the readings above were taken before)
        applied = applied_torques() if applied_torques is not None else None
        return t, readings, truth, desireds, taus, [values() for values in logged], applied

    def advance(taus: list[np.ndarray]) -> None:
        plant.advance(substeps)

    status, message, fault = _drive(
        recorder, names, samples, sample, advance, progress, clock, watch, stop, compiled
    )
    reference = plan.object_reference if plan is not None else None
    arrays = recorder.finish(desired.scene.planar, reference, times[: recorder.count])
    return RunResult(arrays, status, message, fault, _form(compiled, recorder.count))


def _form(compiled: CompiledRun | None, count: int) -> str:
    """`RunResult.loop` of a run: which loop computed its samples."""
    if compiled is None:
        return "python"
    if compiled.recorded == count:
        return "compiled"
    return f"compiled to sample {compiled.recorded}, then python"


class _ContinuousLoop:
    """The joint ODE of plant and controllers: y = [v; x_1; ...; x_m], x_i = [qh, ph, DF, thh]."""

    def __init__(
        self,
        plant: PinocchioPlant,
        controllers: Sequence[DecentralizedController],
        desired: DesiredSignals,
    ):
        self.plant, self.controllers, self.desired = plant, controllers, desired
        nv = plant.model.nv
        self.sizes = [2 * c.robot.nq + len(c.axes) + c.regressor.size for c in controllers]
        self.offsets = nv + np.concatenate([[0], np.cumsum(self.sizes)])
        self.n_task = sum(len(c.axes) for c in controllers)
        self.bounds = np.full(nv, np.inf)  # the robots' torque bounds; the object's rows free
        self.bounds[: plant.torque_bounds.size] = plant.torque_bounds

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
        a, tau = self._saturated_solve(t, q, v, tau0, gain)
        return a, plant.dynamics.wrenches.copy(), desireds, states, terms, tau

    def _saturated_solve(
        self, t: float, q: np.ndarray, v: np.ndarray, tau0: np.ndarray, gain: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations and applied torques, tau = tau0 + gain lambda saturated at the bounds.

        The torque is solved with the accelerations; a joint whose torque exceeds its bound is
        then held at the bound (its row of `gain` zeroed, so that it no longer depends on the
        force) and the solve repeated, until no further joint exceeds: at most once per joint.
        """
        dynamics, bounds = self.plant.dynamics, self.bounds
        while True:
            a = dynamics.acceleration_with_force_feedback(q, v, tau0, gain, t)
            wrenches = dynamics.wrenches
            force = np.concatenate([wrenches[i, c.axes] for i, c in enumerate(self.controllers)])
            tau = tau0 + gain @ force
            over = np.abs(tau) > bounds
            if not over.any():
                return a, tau
            tau0 = np.where(over, np.clip(tau, -bounds, bounds), tau0)
            gain = np.where(over[:, None], 0.0, gain)

    def derivative(self, t: float, q: np.ndarray, y: np.ndarray) -> np.ndarray:
        a, wrenches, desireds, states, terms, _ = self.evaluate(t, q, y)
        out = np.empty_like(y)
        out[: self.plant.model.nv] = a
        for i, c in enumerate(self.controllers):
            force = wrenches[i, c.axes]
            qh_dot, ph_dot, DF_dot = c.state_rates(terms[i], force, desireds[i], states[i])
            rows = self.plant.robot_slices[i]
            theta_dot = c.parameter_rate(terms[i], y[rows])  # (41)
            out[self.offsets[i] : self.offsets[i + 1]] = np.concatenate(
                [qh_dot, ph_dot, DF_dot, theta_dot]
            )
        return out


def simulate_continuous(
    plant: PinocchioPlant,
    controllers: Sequence[DecentralizedController],
    desired: DesiredSignals,
    duration: float,
    log_period: float = 1e-3,
    progress: Callable[[float], None] | None = None,
    physical: PhysicalRange | None = None,
    stop: Callable[[], int | None] | None = None,
) -> RunResult:
    """Continuous-time closed loop (RK4 at the plant step; logged every `log_period`).

    coop-pin's Pinocchio plant and the paper's controllers only: the torque is solved with the
    accelerations (it is affine in the force the sensors read). `physical` and `stop`: as
    `simulate_sampled`'s.
    """
    loop = _ContinuousLoop(plant, controllers, desired)
    substeps = max(1, int(round(log_period / plant.dt)))
    samples = int(round(duration / log_period)) + 1
    recorder = _Recorder(controllers, desired, samples)
    names = [c.name for c in controllers]
    watch = _watch(plant, physical, recorder, names, desired, None)
    state = {"y": loop.pack()}
    rk4_step = LieGroupRK4()
    logged_times: list[float] = []

    def sample() -> Sample:
        t = plant.t
        _, wrenches, desireds, states, terms, held = loop.evaluate(t, plant.q, state["y"])
        taus = [
            law.tau0 + law.force_gain @ wrenches[i, c.axes]
            for i, (c, law) in enumerate(zip(controllers, terms, strict=True))
        ]
        truth = plant.ground_truth()._replace(wrenches=wrenches)
        readings = [
            RobotMeasurement(t, plant.q[joints], wrenches[i])
            for i, joints in enumerate(plant.robot_slices)
        ]
        values = [
            [law.dq_r, law.dq_o, law.z, x.DF, x.theta_hat, law.Dp]
            for law, x in zip(terms, states, strict=True)
        ]
        logged_times.append(t)
        applied = [held[joints] for joints in plant.robot_slices]
        return t, readings, truth, desireds, taus, values, applied

    def advance(taus: list[np.ndarray]) -> None:  # the torques live inside the ODE here
        for _ in range(substeps):
            q, state["y"] = rk4_step(
                plant.model, plant.t, plant.q, state["y"], plant.dt, loop.derivative
            )
            plant.set_state(q, state["y"][: plant.model.nv], plant.t + plant.dt)

    def clock() -> float:
        return plant.t

    status, message, fault = _drive(
        recorder, names, samples, sample, advance, progress, clock, watch, stop
    )
    for i, c in enumerate(controllers):
        c.state = loop.unpack_state(i, state["y"])
    arrays = recorder.finish(desired.scene.planar, None, np.array(logged_times[: recorder.count]))
    return RunResult(arrays, status, message, fault)
