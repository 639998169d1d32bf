"""Gains designed by the sampled loop's margin, the margin of an experiment, and `tune`.

The default gain policy (`inertia_scaled`: K from the robot's inertia, Gamma weighted by how hard
each parameter moves its joints) is a starting point. `designed_gains` holds it to the margin
of the loop as it runs (`coop_pin.margin`) with a reserve: the loop must also hold at twice the
control period. Where it does not, the gain of the part that limits the worst robot is changed
(`REMEDIES`), for that robot, until it does. A scene that gives gains of its own (or `--set`)
is taken as it is: `coop-pin check` then says whether the loop holds them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from ..desired.motion import desired_signals
from ..exceptions import UnstableGains
from ..margin import StabilityMargin, motion_margin

if TYPE_CHECKING:
    from ..scene import Scene
    from .config import ExperimentConfig
    from .experiment import Experiment

RESERVE = 2.0  # the designed loop holds at this many times the control period
ROUNDS = 3  # remedies applied at most, one per round
# the gains tried, in order, for a mode of each part: (name, factor on the robot's value)
REMEDIES: dict[str, tuple[tuple[str, float], ...]] = {
    "observer": (("ell", 10.0), ("ell", 3.0), ("K_scale", 0.3), ("ell", 1 / 3)),
    "adaptation": (("Gamma_scale", 0.3), ("Gamma_scale", 0.1), ("ell", 3.0)),
    "motion": (("ell", 3.0), ("K_scale", 0.3), ("Gamma_scale", 0.3)),
    "held torque": (("K_scale", 0.3), ("ell", 3.0), ("Gamma_scale", 0.3)),
    "force integral": (("k_f", 0.3), ("K_scale", 0.3), ("Gamma_scale", 0.3)),
}
_DESIGNED: dict[str, dict[str, float]] = {}  # this process's designs, by scene and settings


def experiment_margin(
    experiment: Experiment, spacing: float = 0.2, period: float | None = None
) -> StabilityMargin:
    """The margin of an experiment's laws and plant along its scene's motion (`motion_margin`).

    `period`: analyse the laws at this control period instead of their own (the reserve).
    """
    config = experiment.config
    desired = desired_signals(experiment.scene, config.internal_force, config.literal_forces)
    return motion_margin(
        experiment.scene, experiment.laws(), config.plant, desired, spacing, period
    )


def _value_in(experiment: Experiment, gains: dict, name: str) -> float:
    """The first robot's value of `name` under `gains` (over the experiment's own law)."""
    law = experiment.laws()[0]
    own = getattr(law.gains, name) if name in ("ell", "k_f") else 1.0
    return float(gains.get(f"{law.name}.{name}", gains.get(name, own)))


def _gain_value(experiment: Experiment, robot: str, name: str) -> float:
    """A robot's current value of `name` (the multipliers are 1 unless overridden)."""
    law = next(c for c in experiment.laws() if c.name == robot)
    if name in ("ell", "k_f"):
        return float(getattr(law.gains, name))
    given = experiment.config.gains
    return float(given.get(f"{robot}.{name}", given.get(name, 1.0)))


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
    worst = margin.worst
    alone = sum(not r.stable for r in margin.robots) == 1
    for name, factor in REMEDIES[worst.mode.part]:
        value = float(f"{_gain_value(experiment, worst.robot, name) * factor:.3g}")
        key = f"{worst.robot}.{name}" if alone else name
        gains = dict(experiment.config.gains) | {key: value}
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
        f"{mode.rate(period):.3g} 1/s at t = {mode.time:g} s); {fix}"
    )


def designs_gains(scene: Scene, config: ExperimentConfig) -> bool:
    """Whether a run of `config` (resolved) gets designed gains: the default policy, no gains.

    The design is the paper's law's in Mode A; its baselines and other plants run the same
    gains, so that they compare like with like.
    """
    return (
        config.gain_design
        and scene.spec.gain_policy == "inertia_scaled"
        and not config.gains
        and config.mode == "A"
    )


def _design_key(experiment: Experiment) -> str:
    """What the margin depends on: the scene, the plant's model and step, the law's settings.

    Not the duration, the sensors' noise or the initial estimates and errors (the margin is
    taken about the desired motion with ideal sensors and the true parameters).
    """
    c = experiment.config
    plant = c.plant
    return repr((
        experiment.scene.spec, c.mode, c.period, plant.dt, plant.integrator, plant.baumgarte,
        plant.torque_limits, c.adaptation_gain_scale, c.internal_force, c.literal_forces,
        c.object_mass_scale, c.object_com_offset, c.object_inertia_scale, c.object_urdf,
        c.belief_sources,
    ))  # fmt: skip


def designed_gains(experiment: Experiment) -> dict[str, float]:
    """Overrides of the policy's gains with which the loop holds at `RESERVE` x the period.

    `experiment` runs the policy's own gains. Each round takes the remedy that makes the worst
    robot hold at the reserve (`remedy`); none needed: no override. Kept per scene and settings
    for this process (a sweep over uncertainty designs once).
    """
    key = _design_key(experiment)
    if key not in _DESIGNED:
        gains: dict[str, float] = {}
        reserve = RESERVE * experiment.config.period
        current, margin = experiment, experiment_margin(experiment, period=reserve)
        for _ in range(ROUNDS):
            if margin.stable:
                break
            found = remedy(current, margin, reserve)
            if found is None:
                gains = {}
                break
            gains[found[0]] = found[1]
            current, margin = _with_gains(experiment, gains), found[2]
        _DESIGNED[key] = gains if margin.stable else {}
    return dict(_DESIGNED[key])


@dataclass(frozen=True)
class Tuned:
    """What `tune` found: gains, their margin and how the object tracked with them.

    Attributes:
        gains: Overrides of the scene's policy (`NAME` for every robot, `ROBOT.NAME` for one).
        margin: Their margin at the control period.
        position_error: Largest object position error over the last second of the trial [m].
        orientation_error: The same for the orientation [rad].
        duration: The trial runs' duration [s].
        tried: Candidates evaluated.
    """

    gains: dict[str, float]
    margin: StabilityMargin
    position_error: float
    orientation_error: float
    duration: float
    tried: int


TUNE_MOVES = (("ell", 3.0), ("ell", 1 / 3), ("K_scale", 3.0), ("K_scale", 1 / 3),
              ("Gamma_scale", 3.0), ("Gamma_scale", 1 / 3))  # fmt: skip


def _trial(experiment: Experiment, gains: dict, duration: float):
    """(score, margin, position, orientation) of gains: None where the loop does not hold them.

    Held: stable at the control period and at `RESERVE` times it. The score is the larger of the
    late errors over the scene's `[tracking]` tolerances (below 1: converged).
    """
    from ..metrics import object_errors

    candidate = _with_gains(experiment, gains)
    margin = experiment_margin(candidate)
    reserve = experiment_margin(candidate, period=RESERVE * experiment.config.period)
    if not (margin.stable and reserve.stable):
        return None
    run = scene_experiment_for(candidate, duration).run()
    if run.status != "completed":
        return None
    position, orientation = object_errors(run.arrays)
    late = run.arrays["t"] >= run.arrays["t"][-1] - 1.0
    tolerance = experiment.scene.spec.tracking
    errors = float(position[late].max()), float(orientation[late].max())
    score = max(errors[0] / tolerance.position, errors[1] / tolerance.orientation)
    return score, margin, *errors


def scene_experiment_for(experiment: Experiment, duration: float) -> Experiment:
    """A fresh experiment of the same scene and settings, `duration` [s] long."""
    return experiment.rebuilt(replace(experiment.config, duration=duration))


def tune(
    experiment: Experiment, rounds: int = 2, progress=None, duration: float | None = None
) -> Tuned:
    """Gains for margin and tracking: a coordinate search from the experiment's own gains.

    Each round scales ell, K or Gamma of every robot by 3 or 1/3 (`TUNE_MOVES`) and keeps the
    candidate whose loop holds (at T and at `RESERVE` T) and tracks best over the last second of
    a run of `duration` [s] (default: the motion plus two seconds, at least 3 s);
    `progress(gains, result)` after each candidate.
    """
    from ..desired.motion import motion_duration

    duration = duration or max(3.0, motion_duration(experiment.scene) + 2.0)
    best_gains = dict(experiment.config.gains)
    best = _trial(experiment, best_gains, duration)
    tried = 1
    for _ in range(rounds):
        improved = False
        for name, factor in TUNE_MOVES:
            value = float(f"{_value_in(experiment, best_gains, name) * factor:.3g}")
            gains = {k: v for k, v in best_gains.items() if not k.endswith(f".{name}")}
            gains[name] = value
            result = _trial(experiment, gains, duration)
            tried += 1
            if progress is not None:
                progress(gains, result)
            if result is not None and (best is None or result[0] < best[0]):
                best, best_gains, improved = result, gains, True
        if not improved:
            break
    if best is None:
        raise UnstableGains(
            f"scene '{experiment.scene.spec.name}': no gains tried ({tried}) hold the loop at "
            f"T and {RESERVE:g} T; see coop-pin check for the limiting part"
        )
    _, margin, position, orientation = best
    return Tuned(best_gains, margin, position, orientation, duration, tried)
