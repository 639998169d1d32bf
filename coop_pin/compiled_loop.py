"""The sampled loop compiled: coop-pin's plants with the paper's controllers, in C++.

`simulate_sampled` hands a run to it when the plant is coop-pin's closed chain (`Plant`) or its
MuJoCo plant (`MujocoPlant`) and every controller is a `DecentralizedController` on the observer,
with a plan: the common case of runs, sweeps and tuning. Its C++ (`_compiled_loop.cpp`, built at
install, linked to the installed `pin`'s own library) computes each sample as the Python loop
does, operation for operation, so that the two logs are equal bit for bit (tested on every
built-in and example scene, on both plants). On MuJoCo's plant it calls the same mj_forward and
mj_step on the plant's own mjData, and the Python plant sums its weld's 3 x 3 products and its
residual norms in index order, as the C++ does (BLAS would sum them in another). Any other run
(a user's plant or controller, the baselines that use a velocity, the continuous loop) takes the
Python loop.

MuJoCo is not linked: its functions are found by name in the library `import mujoco` loaded,
and only when that is the version whose headers the build found (`MUJOCO_VERSION`); else MuJoCo
runs take the Python loop and `form()` says why.

The C++ runs a block of samples at a time (up to the range check's `CHECK_EVERY`): between blocks
Python checks the range, reports progress and answers signals, as after every sample of the
Python loop. A sample that could end the run or raise is left to the Python loop (the C++ stops
before it, having changed nothing), which computes it, and the rest of the run, and says why.

`form()` says which form runs ("compiled" or "python", and why); `coop-pin describe` prints it
and each run's metadata.json records the form that ran it. `COOP_PIN_PURE_PYTHON=1` or
`COOP_PIN_NO_KERNELS=loop` turn it off. A module built against another `pin` than the one
installed is refused at its import (`CompiledLoopMismatch`), never run.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from .control.decentralized import ControllerState, DecentralizedController, Handoff
from .control.sampled import SampleTerms
from .desired.table import DesiredTable
from .errors import CompiledLoopMismatch
from .kernels import PURE_PYTHON, loop_module, python_loop, switched_off
from .log import LogBuffer
from .plant.dynamics import ClosedChainDynamics
from .plant.mujoco import MujocoPlant, keep_warning, unstable_between
from .plant.plant import Plant
from .verdict import CHECK_EVERY, DIVERGENCE_RESIDUAL

BLOCK = CHECK_EVERY  # samples a call at most: between calls, the range, progress, signals


def form() -> str:
    """Which form of the loop runs coop-pin's plant with the paper's controllers, and why."""
    if PURE_PYTHON or switched_off("loop"):
        return "python (the compiled loop is switched off by COOP_PIN_PURE_PYTHON or _NO_KERNELS)"
    try:
        loaded = loop_module()
    except CompiledLoopMismatch as e:
        return f"refused: {e}"
    if loaded is None:
        return "python (the compiled loop was not built: no C++ compiler at install)"
    return f"compiled (C++, on pin {pin.__version__}; MuJoCo plants: {mujoco_form(loaded)})"


def mujoco_form(loaded: ModuleType) -> str:
    """Which loop runs MuJoCo plants with the paper's controllers: "compiled", or why not."""
    if not hasattr(loaded, "MUJOCO_VERSION"):
        return "python (the compiled loop was built without mujoco's headers)"
    try:
        mujoco = importlib.import_module("mujoco")
    except ImportError:
        return "python (mujoco is not installed)"
    global _mujoco_version
    if _mujoco_version is None:
        library = Path(str(mujoco.__file__)).parent / f"libmujoco.so.{mujoco.__version__}"
        try:
            _mujoco_version = int(loaded.bind_mujoco(str(library)))
        except RuntimeError as e:  # a wheel laid out otherwise
            return f"python ({e})"
    if _mujoco_version != loaded.MUJOCO_VERSION:
        return (
            f"python (the compiled loop was built for MuJoCo {_version(loaded.MUJOCO_VERSION)}, "
            f"{_version(_mujoco_version)} is installed: build it again with pip install "
            "--no-build-isolation -e ., or rm .venv/.installed && make)"
        )
    return "compiled"


_mujoco_version: int | None = None  # the installed MuJoCo's, once bound


def _version(number: int) -> str:
    """MuJoCo's version number as it prints it: 4002000 is 4.2.0, 337 (before 4.0) 3.3.7."""
    if number < 1000:
        return f"{number // 100}.{number // 10 % 10}.{number % 10}"
    return f"{number // 1000000}.{number // 1000 % 1000}.{number % 1000}"


# the members the Python loop calls: one set on an instance (a wrapper, a probe) is user code
PLANT_CALLS = ("measure", "ground_truth", "set_torques", "applied_torques", "advance")
CONTROLLER_CALLS = ("update", "log_values")


def _replaced(instance: object, calls: Sequence[str]) -> bool:
    """Whether one of `calls` is set on the instance itself, over its class's."""
    return any(name in vars(instance) for name in calls)


def compiled_run(
    plant: object,
    controllers: Sequence[object],
    plan: DesiredTable | None,
    velocity_source: str,
    recorder: Any,
    substeps: int,
) -> CompiledRun | None:
    """The compiled form of this run, or None when it must take the Python loop (see above).

    `recorder` (the loop's `_Recorder`) gets its log laid out for it.
    """
    if plan is None or velocity_source != "observer" or _replaced(plant, PLANT_CALLS):
        return None
    if type(plant) is Plant:
        if not isinstance(plant.dynamics, ClosedChainDynamics):
            return None
        sizes = [s.stop - s.start for s in plant.robot_slices]
    elif type(plant) is MujocoPlant:
        layout = plant.loop_layout(substeps)
        sizes = layout["robot_sizes"]
    else:
        return None
    if not all(
        type(c) is DecentralizedController and c.compiled and not _replaced(c, CONTROLLER_CALLS)
        for c in controllers
    ):
        return None
    loaded = loop_module()
    if loaded is None or len(controllers) != len(sizes):
        return None
    if type(plant) is MujocoPlant:
        if mujoco_form(loaded) != "compiled":
            return None
        loop = loaded.MujocoLoop(layout)
    else:
        loop = pinocchio_loop(loaded, plant, substeps)  # type: ignore[arg-type]
    recorder.start_columns(sizes, True, True)
    return CompiledRun(loop, plant, controllers, plan, recorder.buffer, substeps)  # type: ignore[arg-type]


def pinocchio_loop(loaded: ModuleType, plant: Plant, substeps: int) -> Any:
    """The compiled loop on coop-pin's plant, at the plant's state (copied in)."""
    dynamics, sensors = plant.dynamics, plant.sensors
    assert isinstance(dynamics, ClosedChainDynamics)
    config = sensors.config
    loop = loaded.Loop(
        plant.model, dynamics.constraint_models, dynamics.settings,
        np.ascontiguousarray(dynamics.friction, dtype=float), plant.torque_bounds.copy(),
        str(plant.config.integrator), plant.dt, substeps, plant.object_joint,
        [s.stop - s.start for s in plant.robot_slices], sensors.resolution,
        float(config.encoder_noise), float(config.force_noise),
    )  # fmt: skip
    q, v, tau = (np.ascontiguousarray(x, dtype=float).copy() for x in (plant.q, plant.v, plant.tau))
    loop.set_state(q, v, plant.t, tau)
    return loop


class CompiledRun:
    """One run in the compiled loop: its arrays in, blocks of samples, its state back out.

    Args:
        loop: The compiled loop (`Loop` or `MujocoLoop`) on the run's plant, at its state.
        plant: The run's plant.
        controllers: One per robot, reset.
        plan: The desired signals at the sample instants.
        buffer: The log (laid out with ground truth and applied torques).
        substeps: Plant steps per sample.
    """

    def __init__(
        self,
        loop: Any,
        plant: Plant | MujocoPlant,
        controllers: Sequence[DecentralizedController],
        plan: DesiredTable,
        buffer: LogBuffer,
        substeps: int,
    ) -> None:
        self.loop, self.plant, self.controllers, self.buffer = loop, plant, controllers, buffer
        self.samples = len(plan)
        self.period = substeps * plant.dt
        self.rng = plant.sensors.rng
        self.loop.bound_squared = DIVERGENCE_RESIDUAL**2
        self._arrays: list[Any] = []  # every array the C++ reads or writes, kept alive
        for i, c in enumerate(controllers):
            self._add(i, c, plan)
        self.loop.set_log(buffer.rows(0, self.samples), self.samples, buffer.width)
        for i, c in enumerate(controllers):
            h = c.handoff()
            previous = (None, None) if h.last is None else self._kept(h.last.Y, h.last.carry)
            self.loop.set_robot_state(
                i, self._kept(*h.state), self._kept(*h.applied[:3]), h.t_last, *previous
            )
        self.per_sample = self.loop.draws_per_sample()
        self.recorded = self.first = buffer.count  # samples the log holds
        self.bailed = False  # the C++ stopped before sample `recorded`: Python computes it
        self.active = True
        # the sensors' draws of the samples drawn_from..drawn_to - 1, and the generator's state
        # before them
        self._normals, self._drawn_from, self._drawn_to = np.zeros(0), 0, 0
        self._rng_state: Mapping[str, Any] | None = None

    def _kept(self, *arrays: np.ndarray) -> list[np.ndarray]:
        kept = [np.ascontiguousarray(a, dtype=float).copy() for a in arrays]
        self._arrays.extend(kept)
        return kept

    def _add(self, i: int, c: DecentralizedController, plan: DesiredTable) -> None:
        law, gains = c.sampled_law, c.gains
        regressor = c.regressor
        self.loop.add_robot(
            c.model, regressor.model, c.frame, list(c.axes),
            [int(j) for j in regressor.base.independent], regressor.full_columns,
            *self._kept(law.observer_map, law.sigma_map, gains.beta, gains.gamma, gains.K,
                        gains.Gamma),
            float(gains.k_f), law.dt, c.timing_tolerance * law.dt,
        )  # fmt: skip
        table = plan.robots[i]
        order = ("q", "dq", "ddq", "translation", "rotation", "dp", "ddp", "force", "wrench")
        columns = [np.ascontiguousarray(table[name][: self.samples], dtype=float) for name in order]
        self._arrays.extend(columns)
        self.loop.set_plan(i, self.samples, *columns)

    def time(self) -> float:
        """The plant's time now [s]: the last sample's (its step to the next is pending)."""
        return float(self.loop.time())

    def next_time(self) -> float:
        """The time of the next sample [s] (the progress the Python loop reports after a step)."""
        return self.time() + self.period

    def run(self, k: int) -> int:
        """Samples from k to the end of their block: the samples the log holds after them.

        It stops early before a sample the Python loop must compute; `run` of that sample
        returns it (k), having handed the state back. When MuJoCo found its state unstable in
        the steps to sample k, it raises `PlantDiverged` there, as `MujocoPlant.advance` does.
        """
        if not self.bailed:
            stop = min(self.samples, (k // BLOCK + 1) * BLOCK)
            if self.per_sample and k >= self._drawn_to:
                self._draw(k, stop)
            try:
                done = int(self.loop.run(k, stop, k > self.first))
            except Exception:  # (MuJoCo's error in a step): the samples before it are logged
                self.recorded = self.buffer.count = int(self.loop.ran_to())
                self.bailed = True
                raise
            finally:
                if isinstance(self.plant, MujocoPlant):
                    for text in self.loop.take_warnings():
                        keep_warning(text)
            self.recorded = self.buffer.count = done
            self.bailed = done < stop
            if done > k:
                return done
        self.hand_over()
        if isinstance(self.plant, MujocoPlant) and self.loop.unstable():
            raise unstable_between(self.time() - self.period, self.time())
        return k

    def _draw(self, first: int, stop: int) -> None:
        """The sensors' normal draws of samples first..stop - 1, from the plant's generator."""
        self._rng_state = self.rng.bit_generator.state
        self._drawn_from, self._drawn_to = first, stop
        self._normals = self.rng.standard_normal((stop - first) * self.per_sample)
        self.loop.set_normals(self._normals, first, stop - first)

    def hand_over(self) -> None:
        """The state back into the plant, the controllers and the log; the C++ stops here."""
        if not self.active:
            return
        self.active = False
        # the C++'s own count: right even when an exception (a Ctrl-C) came between the return
        # of its last call and `run`'s count of it
        self.recorded = max(self.recorded, int(self.loop.ran_to()))
        self._rewind_generator()
        if self.recorded == self.first:  # nothing computed here: nothing moved
            return
        plant = self.plant
        wrenches = np.empty_like(plant.last_true_wrenches)
        if isinstance(plant, MujocoPlant):  # its state is in its mj_data already
            self.loop.get_wrenches(wrenches)
            plant.take_over(self.time(), wrenches)
        else:
            q, v, tau = np.empty(plant.model.nq), np.empty(plant.model.nv), np.empty(plant.model.nv)
            self.loop.get_state(q, v, tau, wrenches)
            plant.set_state(q, v, self.time())
            plant.set_torques([tau[s] for s in plant.robot_slices])
            plant.last_true_wrenches = wrenches
        for i, c in enumerate(self.controllers):
            c.take_over(self._handoff(i, c))
        self.buffer.count = self.recorded

    def _rewind_generator(self) -> None:
        """The sensors' generator as if it had drawn for the recorded samples only."""
        if self._rng_state is not None:
            self.rng.bit_generator.state = self._rng_state
            self.rng.standard_normal((self.recorded - self._drawn_from) * self.per_sample)

    def _handoff(self, i: int, c: DecentralizedController) -> Handoff:
        n, o, p = c.robot.nq, len(c.axes), c.regressor.size
        sizes = [n, n, o, p, n, n, o, n, n, n, o]
        out = [np.empty(size) for size in sizes] + [np.empty((n, p)), np.empty(n)]
        t_last = float(self.loop.get_robot_state(i, out))
        qh, ph, DF, theta, applied_qh, applied_ph, applied_DF, z, dq_o, dq_r, Dp, Y, carry = out
        state = ControllerState(qh, ph, DF, theta)
        applied = ControllerState(applied_qh, applied_ph, applied_DF, theta)
        return Handoff(state, applied, t_last, SampleTerms(z, dq_o, dq_r, Dp, Y, carry))


__all__ = [
    "BLOCK",
    "CompiledRun",
    "compiled_run",
    "form",
    "loop_module",
    "mujoco_form",
    "pinocchio_loop",
    "python_loop",
]
