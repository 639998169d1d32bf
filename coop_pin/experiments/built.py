"""An experiment, built and ready: `run()` simulates it once and returns its log."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cache import Uncacheable, file_digest
from ..control.decentralized import DecentralizedController
from ..desired.plan_cache import kept_knot_plan
from ..desired.signals import DesiredSignals
from ..desired.table import DesiredTable, plan_width, tabulate
from ..errors import CoopPinError
from ..interfaces import Controller
from ..interfaces import Plant as PlantProtocol
from ..log.memory import check_log_memory
from ..metrics import add_law_signals, compute_metrics
from ..plant.plant import Plant
from ..scene import Scene
from ..scene.build import input_files
from ..simulate import RunResult, log_columns, simulate_continuous, simulate_sampled
from ..verdict import judge
from .config import ExperimentConfig


class ExperimentFinished(CoopPinError, RuntimeError):
    """`run()` was called on an experiment that has already run."""


@dataclass
class Experiment:
    """Everything a run needs: the scene, settings, plant, desired signals and controllers.

    Attributes:
        controllers: One per robot: the paper's law (`DecentralizedController`) from the
            factory, or any `Controller` put in its place before `run`.
        theta_true: Per robot, the true plant's parameters in its regressor's order (for V and
            the parameter error; the controllers never see them).
        initial_state: The combined (q, v) the plant started from.
        design: The gains the margin-driven design changed over the policy's (`ROBOT.NAME` or
            `NAME`: value), empty when the policy's own hold (`coop_pin.experiments.design`).
    """

    scene: Scene
    config: ExperimentConfig
    plant: Plant | PlantProtocol
    desired: DesiredSignals
    controllers: list[Controller]
    theta_true: list[np.ndarray]
    initial_state: tuple[np.ndarray, np.ndarray]
    design: dict[str, float] = field(default_factory=dict)
    _ran: bool = field(default=False, repr=False)
    _build: Callable[[ExperimentConfig], Experiment] | None = field(default=None, repr=False)

    def rebuilt(self, config: ExperimentConfig) -> Experiment:
        """The same scene (and motion) built again with other settings: a fresh experiment."""
        if self._build is None:
            raise CoopPinError("this experiment was not made by build_experiment: build a new one")
        return self._build(config)

    def metrics(self, result: RunResult) -> dict[str, Any]:
        """A run's figures of merit (as in a run folder's metrics.json) and its verdict.

        `status` and `message` are the run's as judged: a completed run that did not track
        within the scene's `[tracking]` tolerances is "completed, not converged"
        (`coop_pin.verdict.judge`). Undefined values are NaN (JSON files write them null).
        """
        robots, tracking = self.scene.robots, self.scene.spec.tracking
        metrics = compute_metrics(
            result.arrays, [r.name for r in robots], tracking.settle_time,
            effort_limits={r.name: r.effort_limits for r in robots},
            joints={r.name: r.joint_names for r in robots}, window=tracking.window,
        )  # fmt: skip
        status, message = judge(result.status, result.message, metrics, tracking)
        return metrics | {"status": status, "message": message}

    def laws(self) -> list[DecentralizedController]:
        """The controllers that are the paper's law (all of them, unless some were replaced)."""
        return [c for c in self.controllers if isinstance(c, DecentralizedController)]

    def content(self) -> tuple:
        """What its plan, gain design and checks compute from (`coop_pin.cache.digest`).

        The scene's spec, the files it reads (`input_files`) and its combined model, the
        settings, the desired signals' inputs (`DesiredSignals.content`), the start state, each
        law's (`DecentralizedController.content`), the true parameters and the gains designed.

        Raises:
            Uncacheable: A controller of the user's own (its content is not known).
        """
        if len(self.laws()) != len(self.controllers):
            raise Uncacheable("a controller of the user's own")
        files = input_files(self.scene.spec)
        return (
            dataclasses.asdict(self.scene.spec), [(str(f), file_digest(f)) for f in files],
            self.scene.model, dataclasses.asdict(self.config), self.desired.content(),
            self.initial_state, [c.content() for c in self.laws()], self.theta_true,
            self.design,
        )  # fmt: skip

    def log_size(self) -> tuple[int, int]:
        """The run's samples, and the numbers its log and plan hold per sample."""
        c = self.config
        samples = int(round(c.run.duration / c.period)) + 1
        sizes = [r.nq for r in self.scene.robots]
        truth = getattr(self.plant, "ground_truth", None) is not None
        applied = getattr(self.plant, "applied_torques", None) is not None
        columns = log_columns(self.controllers, sizes, truth, applied)
        width = sum(math.prod(shape) for shape in columns.values())
        return samples, width + (plan_width(self.scene) if c.loop == "sampled" else 0)

    def check_memory(self) -> None:
        """Raise `LogTooLarge` for a run whose log and plan would not fit in the memory free now.

        `plan` and `run` ask first; the memory is read from the system (`coop_pin.log.memory`).
        """
        check_log_memory(*self.log_size(), self.config.period)

    def plan(self, exact: bool = False) -> DesiredTable:
        """The desired signals at every sample instant of a sampled run (theory §4.9).

        Exact at knots 20 ms apart (and at the motion's breakpoints), interpolated between them
        with the error checked (`knot_plan`), the knots read from the cache when this scene,
        motion and grid were solved before (`plan_cache`); `exact` solves every sample
        (`tabulate`). Raises `DesiredPathError` (robot and time) before any simulation when the
        path leaves a workspace or passes a singularity. The plan can be passed to `run` of this
        or any experiment with the same scene, motion, start time and control period (a sweep
        over gains or uncertainty). The desired signals are left warm-started at the first
        sample.
        """
        self.check_memory()
        c = self.config
        samples = int(round(c.run.duration / c.period)) + 1
        times = self.plant.t + c.period * np.arange(samples)
        return tabulate(self.desired, times) if exact else kept_knot_plan(self.desired, times).table

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        plan: DesiredTable | None = None,
        stop: Callable[[], int | None] | None = None,
    ) -> RunResult:
        """Simulate for `config.duration` in the configured loop.

        The sampled loop reads the desired signals from `plan`, made first by `plan()` when none
        is given (a path out of reach raises `DesiredPathError` then, before any simulation);
        the continuous loop evaluates them at its own instants and ignores `plan`. An experiment
        runs once (its plant and controllers move on): build a new one to run again. The log
        gets each robot's s, r and V (`coop_pin.metrics.add_law_signals`). Plan and run use one
        `stop`: as `simulate_sampled`'s.
        """
        if self._ran:
            raise ExperimentFinished(
                "this experiment has already run (its plant and controllers have moved on); "
                "build a new one, e.g. coop_pin.experiment(scene), to run again"
            )
        self.check_memory()
        c = self.config
        if plan is None and c.loop == "sampled":
            plan = self.plan()
        self._ran = True
        laws = self.laws()
        if c.loop == "continuous":
            if not isinstance(self.plant, Plant) or len(laws) != len(self.controllers):
                raise CoopPinError(
                    "the continuous loop needs coop-pin's plant and the paper's controllers"
                )
            result = simulate_continuous(
                self.plant, laws, self.desired, c.run.duration, c.period, progress, stop=stop
            )
        else:
            result = simulate_sampled(
                self.plant, self.controllers, self.desired, c.run.duration, c.period,
                c.velocity_source, progress, plan, stop=stop,
            )  # fmt: skip
        if result.arrays["t"].size and len(laws) == len(self.controllers):
            add_law_signals(result.arrays, laws, self.theta_true)
        return result
