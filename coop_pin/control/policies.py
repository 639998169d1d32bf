"""Gain policies: how a robot's gains are chosen from its model, grasp and start (theory §4.7).

A policy is a small frozen object with one method, `gains(robot, task_axes, regressor, q0)`.
Two are built in:

- `PaperGains`: Section V's numbers (alpha = 5, beta = 10, gamma = 0.02, Lambda = l = 30,
  K = 20, k_f = 5) and the adaptation gain Gamma per parameter (theory §7).
- `InertiaScaledGains`: for other robots. K = kappa diag M(q0), l = 100, gamma per task axis
  (force or moment), Gamma weighted by how hard each parameter moves the joints.

`GAIN_POLICIES` maps the names a scene file uses to them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..numerics import median
from ..robots import RobotModel
from .gains import Gains, apply_scales, robot_overrides
from .regressor import PinocchioRegressor


def paper_adaptation_gain(names: Sequence[str]) -> np.ndarray:
    """Gamma of the paper scene, per parameter name (see `PinocchioRegressor.names`).

    8 on the C/G base parameters and 5 on d_1, d_2; 0.5 on what joint 3's torque depends on (the
    first moments mcx_3, mcy_3 of link 3, and d_3): joint 3 carries only I3 = 0.035 kg m^2, so
    those estimates excite a fast mode and drift under sampled-data adaptation with larger gains
    (seen with Gamma = 5 on them).
    """
    gains = []
    for name in names:
        if name in ("mcx_3", "mcy_3", "d_3"):
            gains.append(0.5)
        else:
            gains.append(5.0 if name.startswith("d_") else 8.0)
    return np.array(gains)


def acceleration_weighted_gamma(
    regressor: PinocchioRegressor, q0: np.ndarray, mass_matrix: np.ndarray, gamma: float
) -> np.ndarray:
    """Gamma per parameter: `gamma`, reduced where a parameter moves the robot much more than most.

    a_j = |M^-1 Y_j(q0, u)| (u a unit velocity) is how hard parameter j's estimate error pushes the
    joint accelerations; Gamma_j = gamma min(1, median(a) / a_j). The estimates that act on light
    joints (the paper robot's link 3, M_33 = 0.035 kg m^2; a Panda's wrist, M_77 = 0.007) excite
    fast modes and drift with the gain the heavy links take.
    """
    n = mass_matrix.shape[0]
    Y = regressor(q0, np.ones(n) / np.sqrt(n)).copy()
    effect = np.linalg.norm(np.linalg.solve(mass_matrix, Y), axis=0)
    reference = median(effect[effect > 0]) if np.any(effect > 0) else 1.0
    return np.diag(gamma * np.minimum(1.0, reference / np.maximum(effect, 1e-12)))


@dataclass(frozen=True)
class PaperGains:
    """Section V's gains (theory §4.7) with Gamma per parameter (`paper_adaptation_gain`).

    Attributes:
        adaptation_gain_scale: Multiplies Gamma (0: no adaptation).
        overrides: Replacements of `Gains.build` keywords (alpha, beta, gamma, Lambda, ell, K,
            k_f, Gamma) and the multipliers K_scale, Gamma_scale, applied last; `ROBOT.NAME`
            for one robot only (`gains.robot_overrides`).
    """

    adaptation_gain_scale: float = 1.0
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def gains(
        self,
        robot: RobotModel,
        task_axes: Sequence[int],
        regressor: PinocchioRegressor,
        q0: np.ndarray,
    ) -> Gains:
        """The gains of `robot` holding its grasp on `task_axes`, starting at `q0`."""
        Gamma = self.adaptation_gain_scale * np.asarray(paper_adaptation_gain(regressor.names))
        options: dict[str, Any] = {"Gamma": Gamma} | robot_overrides(self.overrides, robot.name)
        return Gains.build(
            robot.nq, len(task_axes), regressor.size, **apply_scales(options, robot.nq)
        )


@dataclass(frozen=True)
class InertiaScaledGains:
    """Gains scaled to the robot's inertia, for robots other than the paper's (theory §7).

    The r dynamics (27) carry -l M r + K r, so K must stay below l M on every joint: a fixed
    K = 20 I destabilises a light wrist (M_jj ~ 0.01 kg m^2: K / M = 2000 1/s against l = 30 1/s).

    Attributes:
        damping_per_inertia: kappa in K = kappa diag M(q0) [1/s].
        ell: Observer gain l [1/s]; (37) asks for a large one (the Panda pair drifts with 30).
        gamma_force: Force-integral compliance on force axes.
        gamma_moment: The same on moment axes (two Panda welds: 0.02 there leaves an unstable
            internal mode of about 6 1/s; 1.0 is stable).
        adaptation_gain: Gamma of the heaviest joint's parameters, before the weighting.
        adaptation_gain_scale: Multiplies Gamma (0: no adaptation).
        overrides: Replacements of `Gains.build` keywords and the multipliers K_scale,
            Gamma_scale, applied last (`ROBOT.NAME` for one robot only).
    """

    damping_per_inertia: float = 10.0
    ell: float = 100.0
    gamma_force: float = 0.02
    gamma_moment: float = 1.0
    adaptation_gain: float = 2.0
    adaptation_gain_scale: float = 1.0
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def gains(
        self,
        robot: RobotModel,
        task_axes: Sequence[int],
        regressor: PinocchioRegressor,
        q0: np.ndarray,
    ) -> Gains:
        """The gains of `robot` holding its grasp on `task_axes`, starting at `q0`."""
        M0 = pin.crba(robot.model, robot.model.createData(), q0)
        scale = self.adaptation_gain_scale * np.asarray(self.adaptation_gain)
        options: dict[str, Any] = {
            "K": self.damping_per_inertia * np.diag(np.diag(M0)),
            "ell": self.ell,
            "Gamma": acceleration_weighted_gamma(regressor, q0, M0, float(scale)),
            "gamma": np.array(
                [self.gamma_force if a < 3 else self.gamma_moment for a in task_axes]
            ),
        }
        options |= robot_overrides(self.overrides, robot.name)
        return Gains.build(
            robot.nq, len(task_axes), regressor.size, **apply_scales(options, robot.nq)
        )


GainPolicy = PaperGains | InertiaScaledGains

GAIN_POLICIES: dict[str, type[PaperGains] | type[InertiaScaledGains]] = {
    "paper": PaperGains,
    "inertia_scaled": InertiaScaledGains,
}
