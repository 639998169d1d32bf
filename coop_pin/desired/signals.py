"""Each robot's desired signals from the object's desired motion (theory §4.3-4.5).

For robot i holding object frame c_i:
- p_di, dp_di, ddp_di: placement, velocity and classical acceleration of c_i along x_d(t);
- q_di: inverse kinematics of the grasp frame, with the redundant part fixed by n_i - O_i linear
  conditions S_i q = s_i(t) (so that [J_i; S_i] is square), hence exactly
      dq_di = [J; S]^-1 [dp_di; ds_i],   ddq_di = [J; S]^-1 [ddp_di - Jdot dq_di; dds_i]
  which gives J(q_d) dq_d = dp_d (3);
- lambda_di: the load share -W^+ (M_o a_o + h_o) plus an internal force in null(W) (4.5), with
  M_o and h_o of the object as the controllers believe it (the true one by default).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
import pinocchio as pin

from ..errors import CoopPinError, InitialStateError, SceneError
from ..geometry import axes_index, placement_error, solve_grasp
from ..interfaces import RobotDesired
from ..postures import PostureChoice, find_postures
from ..scene import Scene
from .trajectory import PlanarMotion, RootJointMotion, planar_root_motion

_IK_TOLERANCE = 1e-13  # norm of the task and selection errors
_EXTRAPOLATE = 0.05  # [s]: warm starts extrapolate the last solution this far at most
_SINGULAR = 1e-4  # smallest singular value of J along a desired path
_IK_ITERATIONS = 50


def _cholesky(A: np.ndarray) -> np.ndarray | None:
    """The lower Cholesky factor of the symmetric A, None when not positive definite (or NaN)."""
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        return None
    return L if np.isfinite(L.diagonal()).all() else None  # numpy passes NaN and inf through


def _positive_definite(A: np.ndarray) -> bool:
    """Whether the symmetric A is positive definite (its Cholesky factorization succeeds)."""
    return _cholesky(A) is not None


def _spd_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The x with A x = b by Cholesky, A symmetric; None when A is not positive definite."""
    L = _cholesky(A)
    return None if L is None else np.linalg.solve(L.T, np.linalg.solve(L, b))


def _square_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The x with A x = b; a result that is not finite (a NaN in A) is a singular A."""
    x = np.linalg.solve(A, b)
    if not np.isfinite(x).all():  # LAPACK can pass a NaN pivot through
        raise np.linalg.LinAlgError("Singular matrix")
    return x


def _load_share(W: np.ndarray, b: np.ndarray) -> np.ndarray:
    """W^+ b: W' (W W')^-1 b when the grasps constrain every object dof (Cholesky), else pinv."""
    if W.shape[0] <= W.shape[1]:
        x = _spd_solve(W.dot(W.T), b)
        if x is not None:  # else W's rows are dependent
            return W.T.dot(x)
    return np.linalg.pinv(W).dot(b)


def _constant(value: np.ndarray, motion: object) -> np.ndarray:
    """A signal that does not change: `value` whatever the object's motion."""
    return value


class DesiredPathError(CoopPinError, ValueError):
    """The desired path leaves a robot's workspace or passes a singularity (robot and time)."""


@dataclass(frozen=True)
class AlignLastLink:
    """Planar redundancy: the joint angles of each robot sum to theta_d(t) + offset_i.

    With the paper's robots this keeps link 3 aligned with the bar (theory §4.4:
    q_d3 = th_d - q_d1 - q_d2 + c_i, c_1 = 0, c_2 = pi).
    """

    offsets: tuple[float, ...]


@dataclass(frozen=True)
class HoldPosture:
    """Redundancy held at the initial posture: N' q = N' q_d(0), N a null basis of J(q_d(0))."""


Redundancy = AlignLastLink | HoldPosture


class DesiredSignals:
    """The desired signals of every robot along a desired object motion.

    Args:
        scene: The built scene.
        trajectory: t -> PlanarMotion (planar scenes) or RootJointMotion.
        internal_force: Tension [N] along each grasp's direction to the grasp centroid, projected
            on null(W) (the paper's 40 N; 0 for none).
        redundancy: How the redundant joints move (default: hold the initial posture).
        literal_paper_forces: Use the paper's literal lambda_d1 = lambda_d2 = 40 [cos; sin] th_d
            (inconsistent with the object's dynamics; for Mode B and the consistency check).
        believed_object: The object's model the load share is computed from (its inertia as the
            controllers believe it, `coop_pin.scene.object_belief`); None: the true object.
            The grasp kinematics and `object_residual` always use the true object.
    """

    def __init__(
        self,
        scene: Scene,
        trajectory: Callable[[float], PlanarMotion | RootJointMotion],
        internal_force: float = 0.0,
        redundancy: Redundancy | None = None,
        literal_paper_forces: bool = False,
        believed_object: pin.Model | None = None,
    ) -> None:
        self.scene = scene
        self.believed_object = believed_object
        believed = scene.object.model if believed_object is None else believed_object
        self._believed = (believed, believed.createData())
        self.trajectory = trajectory
        self.internal_force = float(internal_force)
        self.literal_paper_forces = literal_paper_forces
        self.redundancy = redundancy or HoldPosture()
        self._object_data = scene.object.model.createData()
        self._motion: tuple = (None, None, None)  # (t, trajectory output, root-joint motion)
        self._robot_data = [r.model.createData() for r in scene.robots]
        self._axes = [list(g.task_axes) for g in scene.grasps]  # n_i >= O_i: build_scene checks
        if literal_paper_forces and not paper_force_axes(scene):
            raise SceneError(
                f"scene '{scene.spec.name}': literal_forces = true is the paper's force "
                "40 [cos; sin] th_d on each point grasp of a planar scene (2 axes); these grasps "
                f"have {[len(a) for a in self._axes]} axes: leave literal_forces out"
            )
        self._rows = [axes_index(a) for a in self._axes]  # slices where the axes are contiguous
        self._q_guess = [choice.q for choice in self.start_postures()]
        self._last: list[tuple] = [(None, q, None, None) for q in self._q_guess]
        self._singular_shift = [_SINGULAR**2 * np.eye(len(a)) for a in self._axes]
        self._selection = self._selections()
        self._internal_in_object = np.column_stack(self._internal_directions())  # 3 x m
        # the stacked task-axis entries of the m 6D wrenches (grasp-major), for `_internal`
        self._internal_entries = np.concatenate(
            [6 * g + np.asarray(a, dtype=int) for g, a in enumerate(self._axes)]
        )
        self._orientation = [max(a) >= 3 for a in self._axes]
        bounds = np.cumsum([0] + [len(a) for a in self._axes])
        self._task_parts = [slice(bounds[i], bounds[i + 1]) for i in range(len(self._axes))]

    def fresh(self, believed: bool = True) -> DesiredSignals:
        """A new instance with the same settings and no warm-start history.

        `believed` False: its forces from the true object instead of the believed one.
        """
        return DesiredSignals(
            self.scene, self.trajectory, self.internal_force, self.redundancy,
            self.literal_paper_forces, self.believed_object if believed else None,
        )  # fmt: skip

    def content(self) -> tuple:
        """What its signals are computed from, for a key by content (`coop_pin.cache.digest`).

        Each robot's model and grasp frame, the object's model and root joint, the grasps, the
        believed object, the trajectory, the settings, and the warm start (where each robot's
        next solve begins; the first one's is the start posture).
        """
        scene = self.scene
        return (
            [(r.model, r.grasp_frame_id) for r in scene.robots], scene.object.model,
            scene.object.root_joint, scene.grasps, self._believed[0], self.trajectory,
            self.internal_force, self.literal_paper_forces, self.redundancy, self._last,
        )  # fmt: skip

    def start_postures(self) -> list[PostureChoice]:
        """Each robot's posture with its grasp on the desired path at t = 0 (found, theory §4.8).

        Collision-free when a search runs (`find_postures`).

        Raises:
            InitialStateError: A subclass saying why a robot has none (out of reach, collides).
        """
        motion = self.object_motion(0.0)
        targets = [target for target, _, _ in self._targets(motion)]
        return find_postures(self.scene, targets, motion.q, "on the desired path at t = 0")

    def object_motion(self, t: float) -> RootJointMotion:
        """The object's root-joint motion at t (the last instant's is kept: a log asks again)."""
        if self._motion[0] == t:
            return self._motion[2]
        raw = self.trajectory(t)
        motion = planar_root_motion(raw) if isinstance(raw, PlanarMotion) else raw
        self._motion = (t, raw, motion)
        return motion

    def _selections(self) -> list[tuple[np.ndarray, Callable[[object], np.ndarray]]]:
        """S_i and (trajectory output at t) -> [s_i, ds_i, dds_i] (rows) for each robot."""
        result: list[tuple[np.ndarray, Callable[[object], np.ndarray]]] = []
        targets = self._targets(self.object_motion(0.0))
        for i, robot in enumerate(self.scene.robots):
            n, o = robot.nq, len(self._axes[i])
            if isinstance(self.redundancy, AlignLastLink):
                if n - o != 1 or not self.scene.planar:
                    raise SceneError(
                        f'[motion] redundancy = "align" needs a planar scene whose robots each '
                        f"have one joint more than their grasp's axes; robot '{robot.name}' has "
                        f'{n} joints for {o} axes: use redundancy = "hold"'
                    )
                result.append((np.ones((1, n)), partial(self._aligned, self.redundancy.offsets[i])))
                continue
            q0 = self._solve_task_only(i, targets[i][0], self._q_guess[i])
            basis = np.linalg.svd(self._jacobian(i, q0))[2][o:] if n > o else np.zeros((0, n))
            held = np.vstack([basis @ q0, np.zeros(n - o), np.zeros(n - o)])
            result.append((basis, partial(_constant, held)))
        return result

    def _aligned(self, offset: float, motion: object) -> np.ndarray:
        """Rows [s, ds, dds] of AlignLastLink: theta_d(t) + offset and its derivatives."""
        if not isinstance(motion, PlanarMotion):
            raise SceneError("AlignLastLink needs a planar trajectory")
        return np.array([[motion.pose[2] + offset], [motion.velocity[2]], [motion.acceleration[2]]])

    def _jacobian(self, i: int, q: np.ndarray) -> np.ndarray:
        robot, data = self.scene.robots[i], self._robot_data[i]
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacement(robot.model, data, robot.grasp_frame_id)
        return pin.getFrameJacobian(
            robot.model, data, robot.grasp_frame_id, pin.LOCAL_WORLD_ALIGNED
        )[self._rows[i]]

    def _solve_task_only(self, i: int, target: pin.SE3, q: np.ndarray) -> np.ndarray:
        """The grasp frame on `target` (the plant's minimum-norm Newton solve)."""
        try:
            return solve_grasp(self.scene, i, target, q)
        except InitialStateError as e:
            raise DesiredPathError(
                f"robot '{e.robot}': the desired path at t = 0 is out of reach ({e.problem})"
            ) from e

    def grasp_path(self, t: float) -> list[tuple[pin.SE3, np.ndarray, np.ndarray]]:
        """Per robot: desired placement, task velocity and task acceleration of its grasp frame."""
        return self._targets(self.object_motion(t))

    def _targets(self, motion: RootJointMotion) -> list[tuple[pin.SE3, np.ndarray, np.ndarray]]:
        """Placement, task velocity and task acceleration of each held object frame."""
        model, data = self.scene.object.model, self._object_data
        pin.forwardKinematics(model, data, motion.q, motion.v, motion.a)
        pin.updateFramePlacements(model, data)
        out = []
        for grasp, axes in zip(self.scene.grasps, self._axes, strict=True):
            f, lwa = grasp.object_frame_id_in_object, pin.LOCAL_WORLD_ALIGNED
            velocity = pin.getFrameVelocity(model, data, f, lwa).vector[axes]
            acceleration = pin.getFrameClassicalAcceleration(model, data, f, lwa).vector[axes]
            out.append((data.oMf[f].copy(), velocity, acceleration))
        return out

    def _guess(self, i: int, t: float) -> np.ndarray:
        """Warm start: the last solution, extrapolated to t by its velocity and acceleration."""
        t_last, q, dq, ddq = self._last[i]
        if t_last is None or abs(t - t_last) > _EXTRAPOLATE:
            return q.copy()
        h = t - t_last
        return pin.integrate(self.scene.robots[i].model, q, h * dq + (0.5 * h * h) * ddq)

    def resume(self, t: float, row: Sequence[RobotDesired]) -> None:
        """Warm-start the next evaluations from `row`, the signals at t [s] (a plan's knot)."""
        self._last = [(t, d.q, d.dq, d.ddq) for d in row]

    def _inverse_kinematics(self, i: int, t: float, target: pin.SE3, S: np.ndarray, s: np.ndarray):
        """Joints with the grasp on `target` and S q = s (Newton on [J; S]); J, [J; S] there."""
        robot = self.scene.robots[i]
        # numpy views of the grasp placement, which updateFramePlacement overwrites in place
        # (taken per call, not held: a copy of these signals has data of its own)
        placement = self._robot_data[i].oMf[robot.grasp_frame_id]
        translation, rotation = placement.translation, placement.rotation
        translation_d, rotation_d, rows = target.translation, target.rotation, self._rows[i]
        q = self._guess(i, t)
        for _ in range(_IK_ITERATIONS):
            J = self._jacobian(i, q)  # (and the grasp placement, into the views)
            task = placement_error(
                translation, rotation, translation_d, rotation_d, rows, self._orientation[i]
            )
            error = np.concatenate([task, s - S.dot(q)])
            augmented = np.concatenate([J, S])
            if error.dot(error) < _IK_TOLERANCE**2:
                break
            q = pin.integrate(robot.model, q, self._solve(i, t, augmented, error))
        else:
            raise DesiredPathError(
                f"robot '{robot.name}': the desired path leaves its workspace at t = {t:.3f} s "
                f"(inverse kinematics error {np.linalg.norm(error):.3g})"
            )
        # J J' - s^2 I is positive definite exactly when every singular value of J exceeds s
        if not _positive_definite(J.dot(J.T) - self._singular_shift[i]):
            raise DesiredPathError(
                f"robot '{robot.name}': the desired path is singular at t = {t:.3f} s"
            )
        return q, J, augmented

    def _solve(self, i: int, t: float, augmented: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """The x with [J; S] x = rhs (robot i at t [s]); a singular [J; S] is a path error."""
        try:
            return _square_solve(augmented, rhs)
        except np.linalg.LinAlgError:
            raise DesiredPathError(
                f"robot '{self.scene.robots[i].name}': the desired path is singular at "
                f"t = {t:.3f} s (its Jacobian and joint selection [J; S] are singular)"
            ) from None

    def grasp_matrix(
        self, motion: RootJointMotion, believed: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """W = [J_o1' ... J_om'] (task axes) and M_o a_o + h_o, so that W lambda = -(M_o a + h).

        `believed`: M_o a_o + h_o of the believed object (`believed_object`), not the true one.
        """
        model, data = self.scene.object.model, self._object_data
        dynamics, dynamics_data = self._believed if believed else (model, data)
        inertial = pin.rnea(dynamics, dynamics_data, motion.q, motion.v, motion.a).copy()
        pin.computeJointJacobians(model, data, motion.q)
        pin.updateFramePlacements(model, data)
        lwa = pin.LOCAL_WORLD_ALIGNED
        W = np.hstack(
            [
                pin.getFrameJacobian(model, data, g.object_frame_id_in_object, lwa)[a].T
                for g, a in zip(self.scene.grasps, self._axes, strict=True)
            ]
        )
        return W, inertial

    def forces(self, motion: RootJointMotion) -> list[np.ndarray]:
        """Desired task-axis wrenches: load share plus internal force (4.5), or the literal ones."""
        if self.literal_paper_forces:
            theta = np.arctan2(motion.q[3], motion.q[2])
            return [40.0 * np.array([np.cos(theta), np.sin(theta)]) for _ in self.scene.grasps]
        W, inertial = self.grasp_matrix(motion, believed=True)
        raw = self._internal(self._object_data)
        stacked = raw - _load_share(W, W.dot(raw) + inertial)  # internal part in null(W), share
        return [stacked[part] for part in self._task_parts]

    def _internal_directions(self) -> list[np.ndarray]:
        """Per grasp: the unit vector to the grasp centroid, in the object root's axes."""
        model, data = self.scene.object.model, self.scene.object.model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))  # root at the identity
        points = [data.oMf[g.object_frame_id_in_object].translation for g in self.scene.grasps]
        centroid = np.mean(points, axis=0)
        return [(centroid - p) / max(np.linalg.norm(centroid - p), 1e-12) for p in points]

    def _internal(self, data: pin.Data) -> np.ndarray:
        """Raw internal forces: tension `internal_force` toward the grasp centroid, per grasp.

        Each grasp's 6D wrench is [R d_g; 0] (d_g its direction in the object's axes); the
        task-axis entries of all of them, stacked.
        """
        rotation = data.oMi[1].rotation  # the object's root joint is its first joint
        wrenches = np.zeros((len(self._axes), 6))
        wrenches[:, :3] = rotation.dot(self._internal_in_object).T
        return self.internal_force * wrenches.ravel()[self._internal_entries]

    def __call__(self, t: float) -> tuple[RobotDesired, ...]:
        """Every robot's desired signals at t [s]."""
        motion = self.object_motion(t)
        raw = self._motion[1]
        targets = self._targets(motion)
        forces = self.forces(motion)
        lwa = pin.LOCAL_WORLD_ALIGNED
        out = []
        for i, robot in enumerate(self.scene.robots):
            S, values = self._selection[i]
            s = values(raw)
            target, dp, ddp = targets[i]
            q, J, augmented = self._inverse_kinematics(i, t, target, S, s[0])
            dq = self._solve(i, t, augmented, np.concatenate([dp, s[1]]))
            data = self._robot_data[i]
            pin.computeJointJacobiansTimeVariation(robot.model, data, q, dq)
            Jdot = pin.getFrameJacobianTimeVariation(robot.model, data, robot.grasp_frame_id, lwa)
            rhs = np.concatenate([ddp - Jdot[self._rows[i]].dot(dq), s[2]])
            ddq = self._solve(i, t, augmented, rhs)
            self._last[i] = (t, q, dq, ddq)
            wrench = np.zeros(6)
            wrench[self._rows[i]] = forces[i]
            out.append(RobotDesired(q, dq, ddq, target, dp, ddp, forces[i], wrench))
        return tuple(out)

    def object_residual(self, t: float, forces: Sequence[np.ndarray] | None = None) -> float:
        """|W lambda_d + M_o a_d + h_o| of the true object: the desired forces' violation."""
        motion = self.object_motion(t)
        forces = list(forces) if forces is not None else self.forces(motion)
        W, inertial = self.grasp_matrix(motion)
        return float(np.linalg.norm(W @ np.concatenate(forces) + inertial))


def paper_force_axes(scene: Scene) -> bool:
    """Whether every grasp takes a 2-number force, as the paper's literal lambda_d does.

    (A planar scene's point grasps.)
    """
    return scene.planar and all(len(g.task_axes) == 2 for g in scene.grasps)
