"""Closed-chain dynamics of the combined model: robots + object + one constraint per grasp.

    M(q) a + h(q, v) = tau - D v + J_c(q)' lambda,     J_c a = -Jdot_c v - Kd J_c v - Kp e   (4.6)

`pin.constraintDynamics` solves it with the proximal method (mu > 0: the z row of a point grasp in a
planar scene is redundant, and mu = 0 returns NaN silently, as seen with pin 4.1).
lambda_i is the wrench ON robot i BY the object at its grasp point, in world axes.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..scene import Scene
from .constraints import Baumgarte, grasp_constraints


def _task_rows(scene: Scene) -> np.ndarray:
    """Rows of the stacked constraint that carry each grasp's task axes (O_i per grasp)."""
    rows: list[int] = []
    offset = 0
    for grasp in scene.grasps:
        size = 6 if grasp.type == "weld" else 3
        axes = grasp.task_axes if size == 6 else [a for a in grasp.task_axes if a < 3]
        rows.extend(offset + a for a in axes)
        offset += size
    return np.array(rows, dtype=int)


def norm(values: list[float]) -> float:
    """The Euclidean norm, its squares summed in order (the compiled loop sums them alike)."""
    squares = 0.0
    for x in values:
        squares += x * x
    return math.sqrt(squares)


class ClosedChainDynamics:
    """Accelerations and grasp wrenches of the combined model (allocation-free where it can be).

    Args:
        scene: The built scene.
        friction: Viscous friction per combined velocity, D = diag(friction) [N m s/rad].
        baumgarte: Constraint stabilisation.
        proximal_mu: Proximal regularisation of the constraint solve (> 0).
        proximal_iterations: Proximal iterations (the solution is exact at convergence).
    """

    def __init__(
        self,
        scene: Scene,
        friction: np.ndarray,
        baumgarte: Baumgarte | None = None,
        proximal_mu: float = 1e-8,
        proximal_iterations: int = 10,
    ) -> None:
        self.scene = scene
        self.model = scene.model
        self.data = scene.model.createData()
        self.baumgarte = baumgarte or Baumgarte()
        self.constraint_models, self.constraint_datas = grasp_constraints(scene, self.baumgarte)
        pin.initConstraintDynamics(
            self.model, self.data, self.constraint_models, self.constraint_datas
        )
        self.settings = pin.ProximalSettings(1e-14, proximal_mu, proximal_iterations)
        self.friction = np.asarray(friction, dtype=float).copy()
        self.task_rows = _task_rows(scene)
        self._tau = np.zeros(self.model.nv)
        self._sizes = [6 if g.type == "weld" else 3 for g in scene.grasps]
        self.wrenches = np.zeros((len(scene.grasps), 6))
        self._wrench_entries = np.concatenate(
            [6 * i + np.arange(size) for i, size in enumerate(self._sizes)]
        )
        self._has_friction = bool(np.any(self.friction))
        # Pinocchio's arrays read after each solve, as numpy views of its data, held once: its
        # members are fixed-size storage that the solve overwrites in place (tested)
        self._multipliers = self.data.lambda_c
        self._wrench_rows = self.wrenches.reshape(-1)
        self._errors = [
            (getattr(c.contact_placement_error, part), getattr(c.contact_velocity_error, part))
            for c, size in zip(self.constraint_datas, self._sizes, strict=True)
            for part in ["vector" if size == 6 else "linear"]
        ]  # fmt: skip

    def acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """Joint accelerations a under torques `tau` (object entries ignored).

        The grasp wrenches of this call are read with `read_wrenches`. The grasps do not depend
        on time: `t` is accepted for the common plant interface.
        """
        if self._has_friction:
            np.multiply(self.friction, v, out=self._tau)
            np.subtract(tau, self._tau, out=self._tau)
            tau = self._tau
        return pin.constraintDynamics(
            self.model,
            self.data,
            q,
            v,
            tau,
            self.constraint_models,
            self.constraint_datas,
            self.settings,
        )

    def accelerator(self, tau: np.ndarray) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
        """(t, q, v) -> a under the torques held in the array `tau` (read at each call).

        The same as `acceleration`, with every argument bound once: the integrator calls it
        four times per RK4 step.
        """
        if self._has_friction:
            return lambda t, q, v: self.acceleration(q, v, tau, t)
        model, data, settings = self.model, self.data, self.settings
        constraint_models, constraint_datas = self.constraint_models, self.constraint_datas
        dynamics = pin.constraintDynamics

        def accelerate(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return dynamics(model, data, q, v, tau, constraint_models, constraint_datas, settings)

        return accelerate

    def read_wrenches(self) -> np.ndarray:
        """Fill and return `wrenches` (m x 6) from the last `acceleration` call."""
        # data.lambda_c stacks each constraint's contact_force (3 or 6 entries): one scatter
        self._wrench_rows[self._wrench_entries] = self._multipliers
        return self.wrenches

    def constraint_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Per grasp, the norms of the position and velocity errors of the last call [m, rad].

        Pinocchio evaluates them in the constraint solve: a point grasp's translation and
        relative velocity, a weld's log6 of the relative placement and relative twist (the
        geometric definitions, `grasp_residuals`, agree: tested).
        """
        positions, velocities = np.empty(len(self._errors)), np.empty(len(self._errors))
        for k, (position, velocity) in enumerate(self._errors):
            positions[k] = norm(position.tolist())
            velocities[k] = norm(velocity.tolist())
        return positions, velocities

    def acceleration_with_force_feedback(
        self, q: np.ndarray, v: np.ndarray, tau0: np.ndarray, gain: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """Accelerations when the torques depend on the measured wrenches: tau = tau0 + gain lambda.

        `gain` is nv x len(task_rows): it maps the task-axis components of the grasp wrenches to
        joint torques (theory §3 step 5: tau = tau0 + M J^+ gamma lambda). The
        accelerations, wrenches and torques are solved together (no one-step delay):
            M da = J' dl + G (l0 + dl),  J da = 0,   around the solution (a0, l0) for tau0.
        """
        a0 = self.acceleration(q, v, tau0).copy()
        self.read_wrenches()
        jacobian = pin.getConstraintsJacobian(
            self.model, self.data, self.constraint_models, self.constraint_datas
        )[self.task_rows]
        minv = pin.computeMinverse(self.model, self.data, q)
        minv = np.triu(minv) + np.triu(minv, 1).T
        lam0 = self.task_wrench_vector()
        jm = jacobian @ minv
        dlam = np.linalg.solve(jm @ (jacobian.T + gain), -jm @ gain @ lam0)
        a = a0 + minv @ (jacobian.T @ dlam + gain @ (lam0 + dlam))
        self._set_task_wrenches(lam0 + dlam)
        return a

    def task_wrench_vector(self) -> np.ndarray:
        """The task-axis components of every grasp wrench, stacked (sum of O_i entries)."""
        return np.concatenate(
            [self.wrenches[i, list(g.task_axes)] for i, g in enumerate(self.scene.grasps)]
        )

    def _set_task_wrenches(self, stacked: np.ndarray) -> None:
        offset = 0
        for i, grasp in enumerate(self.scene.grasps):
            n = len(grasp.task_axes)
            self.wrenches[i, list(grasp.task_axes)] = stacked[offset : offset + n]
            offset += n
