"""Gains designed by the sampled loop's margin, the margin of an experiment, and `tune`.

The default gain policy (`inertia_scaled`: K from the robot's inertia, Gamma weighted by how hard
each parameter moves its joints) is a starting point. `designed_gains` holds it to the margin
of the loop as it runs (`coop_pin.margin`) with a reserve: the loop must also hold at twice the
control period. Where it does not, the gain of the part that limits the worst robot is changed
(`REMEDIES`), for that robot, until it does. A scene that gives gains of its own (or `--set`)
is taken as it is: `coop-pin check` then says whether the loop holds them.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .. import cache
from ..errors import UnstableGains
from ..margin import LIMITS, StabilityMargin, motion_margin
from ..scene.spec import MAX_GAIN

if TYPE_CHECKING:
    from ..scene import Scene
    from .built import Experiment
    from .config import ExperimentConfig

RESERVE = 2.0  # the designed loop holds at this many times the control period
ROUNDS = 3  # remedies applied at most, one per round
# the gains tried, in order, for a mode of each part: (name, factor on the robot's value); then
# each gain the scene or --set gave, back to the policy's own value (a given gain far off it)
REMEDIES: dict[str, tuple[tuple[str, float], ...]] = {
    "observer": (("ell", 10.0), ("ell", 3.0), ("K_scale", 0.3), ("ell", 1 / 3)),
    "adaptation": (("Gamma_scale", 0.3), ("Gamma_scale", 0.1), ("ell", 3.0)),
    "motion": (("ell", 3.0), ("K_scale", 0.3), ("Gamma_scale", 0.3)),
    "held torque": (("K_scale", 0.3), ("ell", 3.0), ("Gamma_scale", 0.3)),
    "force integral": (("k_f", 0.3), ("K_scale", 0.3), ("Gamma_scale", 0.3)),
}
SCALAR_GAINS = ("ell", "k_f")  # the gains a remedy sets; with the multipliers K_scale, Gamma_scale
_DESIGNED: dict[str, dict[str, float]] = {}  # this process's designs, by scene and settings


def experiment_margin(
    experiment: Experiment, spacing: float = 0.2, period: float | None = None
) -> StabilityMargin:
    """The margin of an experiment's laws and plant along its motion (`motion_margin`).

    The desired signals are a copy of the experiment's (its motion, its object belief), walked
    from the start; the experiment's own stay as they are. `period`: analyse the laws at this
    control period instead of their own (the reserve).
    """
    desired = copy.deepcopy(experiment.desired)
    return motion_margin(
        experiment.scene, experiment.laws(), experiment.config.plant, desired, spacing, period
    )


def _gains_of(experiment: Experiment) -> dict:
    """The overrides the experiment's laws run: the given ones and the design's."""
    return dict(experiment.config.gains) | experiment.design


def _value(experiment: Experiment, gains: dict, robot: str, name: str) -> float:
    """`robot`'s value of `name` under the overrides `gains` (its own, else the shared one).

    Without either: the policy's, as the experiment's law has it for a scalar gain (it ran
    with no override of that name), 1 for a multiplier.
    """
    for key in (f"{robot}.{name}", name):
        if key in gains:
            return float(gains[key])
    if name not in SCALAR_GAINS:
        return 1.0
    return float(getattr(next(c for c in experiment.laws() if c.name == robot).gains, name))


def _scaled(experiment: Experiment, gains: dict, name: str, factor: float) -> dict:
    """`gains` with every robot's `name` times `factor` (one value, or one per robot)."""
    values = {law.name: _value(experiment, gains, law.name, name) for law in experiment.laws()}
    out = {k: v for k, v in gains.items() if k != name and not k.endswith(f".{name}")}
    if len(set(values.values())) == 1:
        return out | {name: float(f"{next(iter(values.values())) * factor:.4g}")}
    return out | {f"{robot}.{name}": float(f"{v * factor:.4g}") for robot, v in values.items()}


def _powers_of_three(experiment: Experiment, start: dict, powers: dict[str, int]) -> dict:
    """`start` with each gain `name` times 3 ** `powers[name]`, rounded once from the start.

    (So that 3 and then 1/3 is the start's gain again, not 99.99 for 100.)
    """
    gains = start
    for name, power in powers.items():
        if power:
            gains = _scaled(experiment, gains, name, 3.0**power)
    return gains


def _with_gains(experiment: Experiment, gains: dict) -> Experiment:
    """The experiment's scene again with these gains, not designed."""
    return experiment.rebuilt(replace(experiment.config, gains=gains, gain_design=False))


def remedy(
    experiment: Experiment, margin: StabilityMargin, period: float | None = None
) -> tuple[str, float, StabilityMargin] | None:
    """A gain of the worst robot and a value whose margin holds (at `period`), or None.

    Tries the remedies of the worst mode's part in turn (`REMEDIES`), each a whole margin: for
    that robot alone (`ROBOT.NAME`) when it is the only unstable one, else for every robot.
    """
    worst, gains_now = margin.worst, _gains_of(experiment)
    alone = sum(not r.stable for r in margin.robots) == 1
    policy = _with_gains(experiment, {}) if experiment.config.gains else experiment
    given = [(key.rpartition(".")[2], None) for key in experiment.config.gains]  # back to policy
    for name, factor in (*REMEDIES[worst.mode.part], *given):
        if name not in (*SCALAR_GAINS, "K_scale", "Gamma_scale"):
            continue
        current = _value(experiment, gains_now, worst.robot, name)
        value = (
            float(f"{current * factor:.3g}")
            if factor is not None
            else _value(policy, {}, worst.robot, name)
        )
        if value == current or abs(value) > MAX_GAIN:  # (a gain past its bound is refused)
            continue
        key = f"{worst.robot}.{name}" if alone else name
        gains = gains_now | {key: value}
        trial = experiment_margin(_with_gains(experiment, gains), period=period)
        if trial.stable:
            return key, value, trial
    return None


def check_margin(experiment: Experiment) -> StabilityMargin:
    """The margin of the experiment's loop; raises `UnstableGains` when a mode grows.

    The error names the robot, its mode and a gain with a value that holds (`remedy`).
    """
    margin = experiment_margin(experiment)
    if margin.stable:
        return margin
    worst = margin.worst
    mode, period = worst.mode, margin.control_period
    found = remedy(experiment, margin)
    fix = (
        f"set --set gains.{found[0]}={found[1]:g} (its margin holds: growth "
        f"{found[2].worst.mode.rate(period):+.2g} 1/s)"
        if found
        else "no gain tried holds it: lower that part's gains or the control period, or move the "
        "bases or grasps (a path near a singular posture asks for fast joints)"
    )
    raise UnstableGains(
        f"robot '{worst.robot}': the sampled loop cannot hold these gains (spectral radius "
        f"{mode.radius:.5f} per {1e3 * period:g} ms: a mode of its {mode.part} grows at "
        f"{mode.rate(period):.3g} 1/s at t = {mode.time:g} s; {LIMITS[mode.part]}); {fix}"
    )


def designs_gains(scene: Scene, config: ExperimentConfig) -> bool:
    """Whether a run of `config` (resolved) gets designed gains: the default policy, no gains."""
    return (
        config.run.gain_design and scene.spec.gain_policy == "inertia_scaled" and not config.gains
    )


def design_basis(config: ExperimentConfig) -> ExperimentConfig:
    """The settings the design is made at: the paper's law, sampled, in Mode A, on coop-pin's plant.

    Its baselines, Mode B, the continuous loop and the MuJoCo plant run the same gains, so that
    they compare like with like. Not the duration, the sensors' noise, the initial estimates and
    errors: the margin is taken about the desired motion with ideal sensors and true parameters.
    """
    from ..plant.plant import PlantConfig
    from ..plant.sensors import SensorConfig
    from ..scene.spec import analysed_integrator

    plant = config.plant
    return replace(
        config, duration=1.0, mode="A", loop="sampled", simulator="pinocchio", baseline="none",
        gain_design=False, parameter_scale=None, belief_sources=(), friction_estimate=None,
        object_offset=None, redundant_offset=None, exact_start=False,
        plant=PlantConfig(
            integrator=analysed_integrator(plant.integrator), dt=plant.dt,
            baumgarte=plant.baumgarte, torque_limits=plant.torque_limits, sensors=SensorConfig(),
        ),
    )  # fmt: skip


def designed_gains(
    scene: Scene, config: ExperimentConfig, build: Callable[[Scene, ExperimentConfig], Experiment]
) -> dict[str, float]:
    """Overrides of the policy's gains with which the loop holds at `RESERVE` x the period.

    `build(scene, design_basis(config))` runs the policy's own gains. Each round takes the remedy
    that makes the worst robot hold at the reserve (`remedy`); none needed: no override; none
    found: none either (`coop-pin check` then says why). Kept per scene and basis for this
    process (a sweep over uncertainty designs once).
    """
    basis = design_basis(config)
    key = repr((scene.spec, basis))
    if key not in _DESIGNED:
        _DESIGNED[key] = _kept_design(build(scene, basis))
    return dict(_DESIGNED[key])


_KIND = "designed gains"  # the cache's kind


def _kept_design(experiment: Experiment) -> dict[str, float]:
    """`_design(experiment)`, read from the cache when designed before (`Experiment.content`)."""
    try:
        key = cache.digest("designed gains", experiment.content())
    except cache.Uncacheable:
        return _design(experiment)
    entry = cache.load(_KIND, key) or {}
    names, values = entry.get("names"), entry.get("values")
    if names is not None and values is not None and names.shape == values.shape == (names.size,):
        return {str(n): float(v) for n, v in zip(names, values, strict=True)}
    gains = _design(experiment)
    kept = {"names": np.array(list(gains), dtype=str), "values": np.array(list(gains.values()))}
    cache.store(_KIND, key, kept)
    return gains


def _design(experiment: Experiment) -> dict[str, float]:
    """The remedies of `designed_gains` for the policy's own gains of `experiment`."""
    gains: dict[str, float] = {}
    reserve = RESERVE * experiment.config.period
    current, margin = experiment, experiment_margin(experiment, period=reserve)
    for _ in range(ROUNDS):
        if margin.stable:
            break
        found = remedy(current, margin, reserve)
        if found is None:
            break
        gains[found[0]] = found[1]
        current, margin = _with_gains(experiment, gains), found[2]
    return gains if margin.stable else {}


@dataclass(frozen=True)
class Tuned:
    """What `tune` found: gains, their margin and how the object tracked with them.

    Attributes:
        gains: Overrides of the scene's policy (`NAME` for every robot, `ROBOT.NAME` for one).
        margin: Their margin at the control period.
        position_error: Largest object position error over the last `window` of the trial [m].
        orientation_error: The same for the orientation [rad].
        duration: The trial runs' duration [s].
        window: The end of the runs judged, the scene's `[tracking]` window [s].
        tried: Candidates evaluated.
    """

    gains: dict[str, float]
    margin: StabilityMargin
    position_error: float
    orientation_error: float
    duration: float
    window: float
    tried: int


TUNE_MOVES = (("ell", 1), ("ell", -1), ("K_scale", 1), ("K_scale", -1), ("Gamma_scale", 1),
              ("Gamma_scale", -1))  # fmt: skip
"""`tune`'s moves: a gain times 3 to the power given (each candidate from the start's gains)."""


@dataclass(frozen=True)
class Trial:
    """One candidate of `tune`: its score (None: refused, and why), margin and late errors."""

    score: float | None
    why: str
    margin: StabilityMargin | None = None
    position_error: float = float("nan")
    orientation_error: float = float("nan")


def _trial(experiment: Experiment, gains: dict, duration: float) -> Trial:
    """Whether the loop holds `gains` (at T and `RESERVE` T) and, if so, how the object tracks.

    The score is the larger of the late errors (over the scene's `[tracking]` window at the end
    of a `duration` [s] run) over its tolerances: below 1, the run converged.
    """
    from ..metrics import object_errors

    candidate = experiment.rebuilt(
        replace(experiment.config, gains=gains, gain_design=False, duration=duration)
    )
    margins = [
        experiment_margin(candidate, period=p) for p in (None, RESERVE * candidate.config.period)
    ]
    for margin in margins:
        if not margin.stable:
            mode, T = margin.worst.mode, margin.control_period
            return Trial(
                None, f"does not hold at T = {1e3 * T:g} ms: robot '{margin.worst.robot}' "
                f"{mode.part} grows at {mode.rate(T):.3g} 1/s",
            )  # fmt: skip
    run = candidate.run()
    if run.status != "completed":
        return Trial(None, f"its run {run.status}: {run.message}")
    tracking = experiment.scene.spec.tracking
    position, orientation = object_errors(run.arrays)
    late = run.arrays["t"] >= run.arrays["t"][-1] - tracking.window
    errors = float(position[late].max()), float(orientation[late].max())
    score = max(errors[0] / tracking.position, errors[1] / tracking.orientation)
    return Trial(score, f"score {score:.3g}", margins[0], *errors)


def tune(
    experiment: Experiment, rounds: int = 2, progress=None, duration: float | None = None
) -> Tuned:
    """Gains for margin and tracking: a coordinate search from the experiment's own gains.

    Each round scales ell, K or Gamma of every robot by 3 or 1/3 (`TUNE_MOVES`, from the start's
    gains: a gain scaled back is the start's again) and keeps the
    candidate whose loop holds (at T and at `RESERVE` T) and tracks best over the `[tracking]`
    window at the end of a run of `duration` [s] (default: the motion plus two seconds, at
    least 3 s); `progress(gains, result)` after each candidate.
    """
    from ..desired.motion import motion_duration

    duration = duration or max(3.0, motion_duration(experiment.scene) + 2.0)
    start = best_gains = _gains_of(experiment)
    best = _trial(experiment, best_gains, duration)
    tried, powers = 1, dict.fromkeys([name for name, _ in TUNE_MOVES], 0)  # the best's, of 3
    if progress is not None:
        progress(best_gains, best)
    for _ in range(rounds):
        improved, last = False, None
        for name, step in TUNE_MOVES:
            if last == (name, -step):
                continue  # back to the point just left
            moved = powers | {name: powers[name] + step}
            gains = _powers_of_three(experiment, start, moved)
            result = _trial(experiment, gains, duration)
            tried += 1
            if progress is not None:
                progress(gains, result)
            if result.score is not None and (best.score is None or result.score < best.score):
                best, best_gains, improved, last = result, gains, True, (name, step)
                powers = moved
        if not improved:
            break
    if best.score is None or best.margin is None:
        raise UnstableGains(
            f"scene '{experiment.scene.spec.name}': no gains tried ({tried}) hold the loop at "
            f"T and {RESERVE:g} T; see coop-pin check for the limiting part"
        )
    window = experiment.scene.spec.tracking.window
    return Tuned(
        best_gains, best.margin, best.position_error, best.orientation_error, duration, window,
        tried,
    )  # fmt: skip
