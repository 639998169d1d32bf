"""An experiment, built and ready: `run()` simulates it once and returns its log."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..control.decentralized import DecentralizedController
from ..desired.signals import DesiredSignals
from ..desired.table import DesiredTable, tabulate
from ..exceptions import CoopPinError
from ..interfaces import Controller
from ..interfaces import Plant as PlantProtocol
from ..metrics import add_law_signals
from ..plant.plant import Plant
from ..scene import Scene
from ..simulate import RunResult, simulate_continuous, simulate_sampled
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
    """

    scene: Scene
    config: ExperimentConfig
    plant: Plant | PlantProtocol
    desired: DesiredSignals
    controllers: list[Controller]
    theta_true: list[np.ndarray]
    initial_state: tuple[np.ndarray, np.ndarray]
    _ran: bool = field(default=False, repr=False)

    def laws(self) -> list[DecentralizedController]:
        """The controllers that are the paper's law (all of them, unless some were replaced)."""
        return [c for c in self.controllers if isinstance(c, DecentralizedController)]

    def plan(self) -> DesiredTable:
        """The desired signals at every sample instant of a sampled run (`tabulate`).

        Raises `DesiredPathError` (robot and time) before any simulation when the path leaves a
        workspace; the plan can be passed to `run` of this or any experiment with the same scene,
        motion, start time and control period (a sweep over gains or uncertainty).
        """
        c = self.config
        samples = int(round(c.duration / c.control_period)) + 1
        return tabulate(self.desired, self.plant.t + c.control_period * np.arange(samples))

    def check_path(self, step: float = 0.01) -> None:
        """Walk the desired path every `step` [s] on a fresh copy of the desired signals.

        Raises `DesiredPathError` (robot and time) when it leaves a workspace or passes a
        singularity: the cheap check before a long run (the run itself evaluates every sample).
        """
        probe = self.desired.fresh()
        for t in np.arange(0.0, self.config.duration + 0.5 * step, step):
            probe(self.plant.t + float(t))

    def run(
        self, progress: Callable[[float], None] | None = None, plan: DesiredTable | None = None
    ) -> RunResult:
        """Simulate for `config.duration` in the configured loop (`plan`: sampled loop only).

        An experiment runs once (its plant and controllers move on): build a new one to run
        again. The log gets each robot's s, r and V (`coop_pin.metrics.add_law_signals`).
        """
        if self._ran:
            raise ExperimentFinished(
                "this experiment has already run (its plant and controllers have moved on); "
                "build a new one, e.g. scene_experiment(scene, config), to run again"
            )
        self._ran = True
        c = self.config
        laws = self.laws()
        if c.loop == "continuous":
            if not isinstance(self.plant, Plant) or len(laws) != len(self.controllers):
                raise CoopPinError(
                    "the continuous loop needs coop-pin's plant and the paper's controllers"
                )
            result = simulate_continuous(
                self.plant, laws, self.desired, c.duration, c.control_period, progress
            )
        else:
            result = simulate_sampled(
                self.plant, self.controllers, self.desired, c.duration, c.control_period,
                c.velocity_source, progress, plan,
            )  # fmt: skip
        if result.arrays["t"].size and len(laws) == len(self.controllers):
            add_law_signals(result.arrays, laws, self.theta_true)
        return result
