"""Mode B (theory §4.5): each robot alone, its grasp frame held on a prescribed path.

The object is kinematic (it follows the desired motion exactly and pushes back on nothing); each
robot i obeys

    M_i a_i + h_i + D_i v_i - J_i' lambda_i = tau_i,
    J_i a_i = ddp_di - Jdot_i v_i - Kd (J_i v_i - dp_di) - Kp (p_i - p_di)      (Baumgarte)

so Dp = dDp = 0 up to drift and the proof of Section IV applies exactly. Same interface as
`ClosedChainDynamics` (accelerations of the combined model; `wrenches` on each robot, world axes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from ..geometry import RootJointMotion, task_error
from ..scene import Scene
from .constraints import Baumgarte

# t -> per robot (placement, task velocity, task acceleration) of the prescribed grasp frame.
GraspPath = Callable[[float], Sequence[tuple[pin.SE3, np.ndarray, np.ndarray]]]


class PrescribedPathDynamics:
    """Robots on prescribed grasp paths; the object follows `object_motion` kinematically."""

    def __init__(
        self,
        scene: Scene,
        friction: np.ndarray,
        grasp_path: GraspPath,
        object_motion: Callable[[float], RootJointMotion],
        baumgarte: Baumgarte | None = None,
    ) -> None:
        self.scene = scene
        self.model = scene.model
        self.friction = np.asarray(friction, dtype=float).copy()
        self.grasp_path = grasp_path
        self.object_motion = object_motion
        self.baumgarte = baumgarte or Baumgarte()
        self._datas = [r.model.createData() for r in scene.robots]
        self._axes = [list(g.task_axes) for g in scene.grasps]
        self.wrenches = np.zeros((len(scene.grasps), 6))

    def _robot_system(
        self, i: int, q: np.ndarray, v: np.ndarray, target: tuple[pin.SE3, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """M_i, h_i + D_i v_i, J_i and the constraint right-hand side of robot i."""
        robot, data, axes = self.scene.robots[i], self._datas[i], self._axes[i]
        M = pin.crba(robot.model, data, q)
        h = pin.nonLinearEffects(robot.model, data, q, v)
        pin.computeJointJacobians(robot.model, data, q)
        pin.computeJointJacobiansTimeVariation(robot.model, data, q, v)
        pin.updateFramePlacements(robot.model, data)
        f, lwa = robot.grasp_frame_id, pin.LOCAL_WORLD_ALIGNED
        J = pin.getFrameJacobian(robot.model, data, f, lwa)[axes]
        Jdot = pin.getFrameJacobianTimeVariation(robot.model, data, f, lwa)[axes]
        placement, dp, ddp = target
        error = task_error(data.oMf[f], placement, axes)  # p_d - p
        b = self.baumgarte
        rhs = ddp - Jdot @ v - b.kd * (J @ v - dp) + b.kp * error
        start = self.scene.robot_v_index[i]
        return M, h + self.friction[start : start + robot.nq] * v, J, rhs

    def _solve(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float, gain: np.ndarray | None
    ) -> np.ndarray:
        a = np.zeros(self.model.nv)
        targets = self.grasp_path(t)
        column = 0
        for i, robot in enumerate(self.scene.robots):
            qs = self.scene.robot_q_index[i]
            vs = slice(self.scene.robot_v_index[i], self.scene.robot_v_index[i] + robot.nq)
            M, h, J, rhs = self._robot_system(i, q[qs : qs + robot.nq], v[vs], targets[i])
            n, o = robot.nq, J.shape[0]
            coupling = J.T if gain is None else J.T + gain[vs, column : column + o]
            column += o
            kkt = np.block([[M, -coupling], [J, np.zeros((o, o))]])
            solution = np.linalg.solve(kkt, np.concatenate([tau[vs] - h, rhs]))
            a[vs] = solution[:n]
            self.wrenches[i] = 0.0
            self.wrenches[i, self._axes[i]] = solution[n:]
        a[self.scene.object_v_index :] = self.object_motion(t).a
        return a

    def acceleration(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """Accelerations under torques `tau` at time t; fills `wrenches`."""
        return self._solve(q, v, tau, t, None)

    def read_wrenches(self) -> np.ndarray:
        """The wrenches (m x 6) of the last call (filled by every call here)."""
        return self.wrenches

    def acceleration_with_force_feedback(
        self, q: np.ndarray, v: np.ndarray, tau0: np.ndarray, gain: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """Accelerations when tau = tau0 + gain lambda (solved together, no delay)."""
        return self._solve(q, v, tau0, t, gain)
