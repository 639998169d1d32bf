"""The stability margin of the sampled loop: the one-sample map's eigenvalues (theory §8).

A sampled run maps the state of sample k to that of sample k + 1:

    x_k = (plant position and velocity on the constraint manifold, the torques held since
           k - 1, and per robot the observer's qh, ph, the force integral DF, the estimate
           theta_hat and the adaptation's carry of (47))
    x_{k+1} = F_k(x_k): the sensors read (the wrench under the held torque), each robot's law
           computes its torque from its own reading, the plant integrates it for one period.

`sampled_margin` differentiates F_k by forward differences about the desired motion at a few
instants (the robots on their desired joint paths, the observer matched, DF = 0 and the estimate
at the true parameters: the point the law drives the loop to) and takes the eigenvalues of the
Jacobian A_k. A mode with |eigenvalue| > 1 grows by that factor every period (how fast it may
grow before the loop is lost: below). The modes are attributed to a robot and a part of the loop
(motion, held torque, observer, force integral, adaptation) by their participation factors
|v_i w_i| (right and left eigenvectors), which do not depend on the states' units.

The estimate theta_hat (p per robot) reaches the rest of the loop only through the torque's
Y theta_hat (22), with Y frozen at the instant: the map is written in eta = Y theta_hat (n per
robot), which leaves out exactly the p - n directions no signal excites at that instant (their
eigenvalue is 1: neither stable nor unstable). Adaptation is therefore included, not frozen.

A frozen-time analysis of a time-varying loop: a mode that grows slower than the motion changes
the linearization does not make a run diverge (the paper scene's force integrals sit within
0.1 1/s of neutral, either side). A mode is called unstable when it grows faster than
`RATE_LIMIT`; theory §8 shows the margin against runs on gain grids.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .control.decentralized import DecentralizedController
from .control.sampled import SampledLaw, SampleTerms
from .desired.motion import initial_state
from .desired.signals import DesiredSignals
from .interfaces import RobotDesired
from .plant.dynamics import ClosedChainDynamics
from .plant.plant import Plant, PlantConfig
from .scene import Scene

RATE_LIMIT = 1.0  # [1/s]: a mode growing faster than this is one the loop cannot hold
PARTS = ("motion", "held torque", "observer", "force integral", "adaptation")
# what each part's gains weigh against: the words a mode's report ends with
LIMITS = {
    "motion": "K against the joints' inertia",
    "held torque": "the force read under the held torque: gamma and K against the inertia",
    "observer": "the observer's l and Lambda against the control period",
    "force integral": "the force integral's k_f and gamma",
    "adaptation": "Gamma against how hard the parameters move the joints",
}
_STEP = 1e-6  # forward-difference step in the state's units (1e-7 meets the solver's tolerance)


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of the one-sample map and where it lives.

    Attributes:
        eigenvalue: The eigenvalue (per control period).
        robot: The robot whose states take the largest share of the mode.
        part: The part of the loop that takes the largest share (`PARTS`).
        time: The instant of the motion it was found at [s].
    """

    eigenvalue: complex
    robot: str
    part: str
    time: float

    @property
    def radius(self) -> float:
        """|eigenvalue|: the factor the mode is multiplied by each period."""
        return abs(self.eigenvalue)

    def rate(self, period: float) -> float:
        """The mode's growth rate ln|eigenvalue| / T [1/s] (negative: it decays)."""
        return float(np.log(max(self.radius, 1e-300)) / period)


@dataclass(frozen=True)
class RobotMargin:
    """The slowest (or fastest-growing) mode a robot's states take part in most.

    Attributes:
        robot: The robot's name.
        mode: Its mode of largest |eigenvalue|.
        margin: `RATE_LIMIT` minus the mode's growth rate [1/s] (negative: the loop cannot
            hold this robot's mode).
        period: The control period T [s].
    """

    robot: str
    mode: Mode
    margin: float
    period: float

    @property
    def stable(self) -> bool:
        """Whether this robot's modes grow no faster than `RATE_LIMIT`."""
        return self.margin >= 0.0


@dataclass(frozen=True)
class StabilityMargin:
    """The margin of a scene's sampled loop at its gains and control period.

    Attributes:
        robots: Per robot, its worst mode.
        control_period: T [s].
        times: The instants of the motion the map was linearized at [s].
    """

    robots: tuple[RobotMargin, ...]
    control_period: float
    times: tuple[float, ...]

    @property
    def stable(self) -> bool:
        """Whether every mode decays at every instant."""
        return all(r.stable for r in self.robots)

    @property
    def worst(self) -> RobotMargin:
        """The robot with the smallest margin."""
        return min(self.robots, key=lambda r: r.margin)

    def lines(self) -> list[str]:
        """One line per robot: spectral radius, growth rate, the part that limits it."""
        out = []
        for r in self.robots:
            mode, T = r.mode, self.control_period
            verdict = "holds" if r.stable else "UNSTABLE"
            out.append(
                f"{r.robot}: {verdict}: its least stable mode changes by {mode.radius:.6f} per "
                f"{1e3 * T:g} ms ({mode.rate(T):+.3g} 1/s; the loop holds up to "
                f"+{RATE_LIMIT:g} 1/s), in its {mode.part} at t = {mode.time:g} s "
                f"({LIMITS[mode.part]})"
            )
        return out


@dataclass
class _Robot:
    """One robot's law and its nominal state at the linearization point."""

    name: str
    law: SampledLaw
    rows: slice | list[int]
    n: int
    o: int
    theta: np.ndarray
    desired: RobotDesired | None = None
    previous: SampleTerms | None = None


class _OneSampleMap:
    """F_k of the sampled loop about the desired motion at one instant (module docstring).

    x = [plant position and velocity (2m, on the constraint manifold), the held torques,
    per robot qh, ph, DF, then per robot eta = Y theta_hat and the carry of (47)]. A sample is
    read (the plant's state and held torques give the wrenches), then each robot's law gives
    its torque and next states, then the plant advances under the new torques. The plant's
    advance is linear in the new torque about the reference, G = d(q, v)+/d tau, so only the
    plant's own states need a whole sample per direction: a held torque changes the reading
    only, a controller state its own robot's law only, eta and the carry the torque only
    (linearly, (22) and (47)). Forward differences of step `_STEP`.
    """

    def __init__(self, plant: Plant, robots: list[_Robot], substeps: int) -> None:
        self.plant, self.robots, self.substeps = plant, robots, substeps
        self.model = plant.model
        self.torque_size = plant.robot_slices[-1].stop
        self.joints = list(plant.robot_slices)

    def linearize_at(
        self, q0: np.ndarray, v0: np.ndarray, t: float, desired: Sequence[RobotDesired]
    ) -> np.ndarray:
        """The Jacobian of F at the nominal state of instant t (columns: state directions)."""
        self.q0, self.v0, self.t = q0, v0, t
        self.basis = _constraint_tangent(self.plant, q0, v0)
        self.solve = np.linalg.pinv(self.basis)
        m = self.basis.shape[1]
        for robot, d in zip(self.robots, desired, strict=True):
            robot.desired, robot.previous = d, None
        self.states0 = [
            (q0[s].copy(), v0[s].copy(), np.zeros(r.o), r.theta.copy(), np.zeros(r.n))
            for r, s in zip(self.robots, self.joints, strict=True)
        ]
        self.tau0 = np.zeros(self.torque_size)
        # (47) at rest on the motion: the previous sample's Y, and a carry that leaves no
        # increment (sigma_k - sigma_{k-1} = 0 where s = 0), so the estimate stays true
        for robot, (_, _, sample), state in zip(
            self.robots, self._laws(self._read()), self.states0, strict=True
        ):
            h = 0.5 * robot.law.dt
            robot.previous = sample._replace(carry=-(state[0] - h * sample.dq_r))
        self.states0 = [
            s[:4] + (r.previous.carry,)  # type: ignore[union-attr]
            for s, r in zip(self.states0, self.robots, strict=True)
        ]
        self.tau0 = self._held_fixed_point()
        self.readings0 = self._read()
        self.laws0 = self._laws(self.readings0)
        self.Y = [sample.Y for _, _, sample in self.laws0]  # frozen at this instant
        self.commanded0 = self._commanded(self.laws0)
        self.after0 = self._advance(np.zeros(2 * m), self.commanded0)
        response = np.column_stack([
            (self._advance(np.zeros(2 * m), self.commanded0 + _unit(self.torque_size, j, _STEP))
             - self.after0) / _STEP
            for j in range(self.torque_size)
        ])  # fmt: skip
        columns = [self._plant_column(j, m) for j in range(2 * m)]
        columns += [self._held_column(j, response) for j in range(self.torque_size)]
        for i, robot in enumerate(self.robots):
            columns += [
                self._controller_column(i, j, response) for j in range(2 * robot.n + robot.o)
            ]
        columns += self._adaptation_columns(response)
        return np.column_stack(columns)

    def _torque(self, held: np.ndarray) -> np.ndarray:
        """The torques the laws command at the nominal state under the held torques `held`."""
        return self._commanded(self._laws(self._read(held_step=held - self.tau0)))

    def _held_fixed_point(self) -> np.ndarray:
        """The held torque the laws command again, tau = f(tau): one Newton step from 0.

        The wrenches, hence the torques, are affine in the held torque at a fixed state, so the
        step with D = df/dtau lands on it to the differences' accuracy (a few 1e-7 N m on the
        paper and Panda scenes); the torque loop's own stability is the margin's to judge.
        """
        zero = np.zeros(self.torque_size)
        commanded = self._torque(zero)
        D = np.column_stack([
            (self._torque(_unit(self.torque_size, j, _STEP)) - commanded) / _STEP
            for j in range(self.torque_size)
        ])  # fmt: skip
        try:
            return np.linalg.solve(np.eye(self.torque_size) - D, commanded)
        except np.linalg.LinAlgError:
            return commanded

    @staticmethod
    def _commanded(laws) -> np.ndarray:
        """The torques of `_laws`' results, robot after robot."""
        return np.concatenate([tau for tau, _, _ in laws])

    @property
    def fast_size(self) -> int:
        """Entries of x before eta and the carry: plant, held torques, qh, ph, DF."""
        return 2 * self.basis.shape[1] + self.torque_size + sum(2 * r.n + r.o for r in self.robots)

    def layout(self) -> list[tuple[str, str]]:
        """(robot, part) of each entry of x ("": the plant's motion)."""
        m = self.basis.shape[1]
        out = [("", "motion")] * (2 * m)
        out += [(r.name, "held torque") for r in self.robots for _ in range(r.n)]
        for r in self.robots:
            out += [(r.name, "observer")] * (2 * r.n) + [(r.name, "force integral")] * r.o
        for r in self.robots:
            out += [(r.name, "adaptation")] * (2 * r.n)
        return out

    def _read(self, plant_step: np.ndarray | None = None, held_step: np.ndarray | None = None):
        """The readings at the nominal state (moved by `plant_step`) under the held torques."""
        plant = self.plant
        plant.set_state(*self._state(plant_step), self.t)
        held = self.tau0 if held_step is None else self.tau0 + held_step
        plant.set_torques([held[s] for s in self.joints])
        return plant.measure()

    def _state(self, plant_step: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) moved along the constraint manifold by [dq, dv] (m each)."""
        if plant_step is None:
            return self.q0.copy(), self.v0.copy()
        m = self.basis.shape[1]
        q = pin.integrate(self.model, self.q0, self.basis @ plant_step[:m])
        return q, self.v0 + self.basis @ plant_step[m:]

    def _laws(self, readings, robot_only: int | None = None, state_step: np.ndarray | None = None):
        """Per robot (torque, next states, terms) from `readings` (one robot's state moved)."""
        out = []
        for i, (robot, reading) in enumerate(zip(self.robots, readings, strict=True)):
            if robot_only is not None and i != robot_only:
                out.append(self.laws0[i])
                continue
            qh, ph, DF, theta, carry = self.states0[i]
            if state_step is not None:
                n = robot.n
                qh, ph, DF = (
                    qh + state_step[:n],
                    ph + state_step[n : 2 * n],
                    DF + state_step[2 * n :],
                )
            law = robot.law
            law.previous = robot.previous._replace(carry=carry) if robot.previous else None
            assert robot.desired is not None, "linearize_at sets each robot's desired signals"
            # the estimate returned is the one (47) moved with the previous sample's Y and carry
            tau, theta1, (qh1, ph1, DF1), sample = law.step(
                reading.q, reading.wrench_in_world[robot.rows], robot.desired, (qh, ph, DF, theta)
            )
            out.append((tau, (qh1, ph1, DF1, theta1, sample.carry), sample))
        return out

    def _advance(self, plant_step: np.ndarray, commanded: np.ndarray) -> np.ndarray:
        """The plant's [dq, dv] one period later from the moved state under `commanded`."""
        plant = self.plant
        plant.set_state(*self._state(plant_step), self.t)
        plant.set_torques([commanded[s] for s in self.joints])
        plant.advance(self.substeps)
        return np.concatenate([
            self.solve @ pin.difference(self.model, self.q0, plant.q),
            self.solve @ (plant.v - self.v0),
        ])  # fmt: skip

    def _column(self, plant: np.ndarray, laws) -> np.ndarray:
        """X's change from the reference: the plant's [dq, dv] change and the laws' results."""
        fast, slow = [plant, self._commanded(laws) - self.commanded0], []
        for (_, own, _), (_, nominal, _), Y in zip(laws, self.laws0, self.Y, strict=True):
            fast.extend(a - b for a, b in zip(own[:3], nominal[:3], strict=True))
            slow.extend([Y @ (own[3] - nominal[3]), own[4] - nominal[4]])
        return np.concatenate(fast + slow) / _STEP

    def whole_sample(self, step: np.ndarray) -> np.ndarray:
        """F(x0 + step) - F(x0) by one whole sample, every fast state moved at once.

        The reference the factored columns of `linearize_at` are held to (tests): `step` moves
        the plant, the held torques and every robot's qh, ph, DF (`fast_size` entries).
        """
        m2, size = 2 * self.basis.shape[1], self.torque_size
        readings = self._read(plant_step=step[:m2], held_step=step[m2 : m2 + size])
        offset, laws = m2 + size, []
        for i, robot in enumerate(self.robots):
            width = 2 * robot.n + robot.o
            own = self._laws(readings, i, step[offset : offset + width])
            laws.append(own[i])
            offset += width
        commanded = self._commanded(laws)
        return _STEP * self._column(self._advance(step[:m2], commanded) - self.after0, laws)

    def _plant_column(self, j: int, m: int) -> np.ndarray:
        """A direction of the plant's state: a whole sample."""
        step = _unit(2 * m, j, _STEP)
        laws = self._laws(self._read(plant_step=step))
        return self._column(self._advance(step, self._commanded(laws)) - self.after0, laws)

    def _held_column(self, j: int, response: np.ndarray) -> np.ndarray:
        """A held torque: it changes the reading; the plant moves by G times the laws' change."""
        laws = self._laws(self._read(held_step=_unit(self.torque_size, j, _STEP)))
        return self._column(response @ (self._commanded(laws) - self.commanded0), laws)

    def _controller_column(self, i: int, j: int, response: np.ndarray) -> np.ndarray:
        """A state of robot i's controller: its law alone, on the reference readings."""
        robot = self.robots[i]
        laws = self._laws(self.readings0, i, _unit(2 * robot.n + robot.o, j, _STEP))
        return self._column(response @ (self._commanded(laws) - self.commanded0), laws)

    def _adaptation_columns(self, response: np.ndarray) -> list[np.ndarray]:
        """Columns of eta = Y theta_hat and of the carry: through the torque (22) and (47)."""
        m2, size = 2 * self.basis.shape[1], self.fast_size
        columns, slot = [], size
        for robot, Y, joints in zip(self.robots, self.Y, self.joints, strict=True):
            previous, law = robot.previous, robot.law
            # (47): theta_hat moves by -Gamma Y_prev' (sigma part + carry); eta by Y times that
            carry_to_eta = (
                -Y @ law.Gamma @ previous.Y.T
                if previous is not None and law.adapts
                else np.zeros((robot.n, robot.n))
            )
            for d_eta in np.hstack([np.eye(robot.n), carry_to_eta]).T:
                d_tau = np.zeros(self.torque_size)
                d_tau[joints] = d_eta
                column = np.zeros(size + 2 * sum(r.n for r in self.robots))
                column[:m2] = response @ d_tau
                column[m2 : m2 + self.torque_size] = d_tau
                column[slot : slot + robot.n] = d_eta
                columns.append(column)
            slot += 2 * robot.n
        return columns


def _unit(size: int, j: int, value: float) -> np.ndarray:
    """Value times the j-th unit vector of `size` entries."""
    e = np.zeros(size)
    e[j] = value
    return e


def _constraint_tangent(plant: Plant, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the velocities that keep every grasp closed at q (nv x m)."""
    dynamics = plant.dynamics
    assert isinstance(dynamics, ClosedChainDynamics), "Mode A's closed chain only"
    model, data = plant.model, dynamics.data
    pin.constraintDynamics(
        model, data, q, v, np.zeros(model.nv), dynamics.constraint_models,
        dynamics.constraint_datas, dynamics.settings,
    )  # fmt: skip
    jacobian = pin.getConstraintsJacobian(
        model, data, dynamics.constraint_models, dynamics.constraint_datas
    )
    _, singular, rows = np.linalg.svd(jacobian)
    rank = int(np.sum(singular > 1e-9 * singular[0]))
    return rows[rank:].T.copy()


def _robots(
    scene: Scene, controllers: Sequence[DecentralizedController], period: float | None = None
) -> list[_Robot]:
    """Each robot's law rebuilt from its controller's model, gains and period (no shared state)."""
    from .control.belief import true_parameters

    robots = []
    for i, c in enumerate(controllers):
        law = SampledLaw(c.model, c.frame, c.axes, c.gains, c.regressor, period or c.dt)
        theta = true_parameters(scene, i, c.regressor)
        robots.append(_Robot(c.name, law, law.rows, c.robot.nq, len(c.axes), theta))
    return robots


def _modes(A: np.ndarray, layout: list[tuple[str, str]], t: float) -> list[Mode]:
    """The modes of A, each with its robot and part (the largest participation)."""
    values, right = np.linalg.eig(A)
    left = np.linalg.inv(right)
    participation = np.abs(right * left.T)  # [state, mode]
    robots = sorted({r for r, _ in layout if r})
    of_robot = np.array([[owner == r for owner, _ in layout] for r in robots], dtype=float)
    of_part = np.array([[part == p for _, part in layout] for p in PARTS], dtype=float)
    by_robot, by_part = of_robot @ participation, of_part @ participation
    return [
        Mode(complex(value), robots[int(np.argmax(by_robot[:, i]))],
             PARTS[int(np.argmax(by_part[:, i]))], t)
        for i, value in enumerate(values)
    ]  # fmt: skip


def sampled_margin(
    scene: Scene,
    controllers: Sequence[DecentralizedController],
    desired: DesiredSignals,
    plant_config: PlantConfig,
    times: Sequence[float],
    walk: Sequence[float] = (),
    period: float | None = None,
) -> StabilityMargin:
    """The loop's modes at `times` of the desired motion, and per robot the worst.

    Args:
        scene: The built scene.
        controllers: The paper's law per robot (their models, gains, regressors, period).
        desired: The scene's desired signals.
        plant_config: The plant's settings (step, integrator, limits); its sensors are ideal
            here (noise is no part of the map). MuJoCo's "implicitfast" is analysed as
            coop-pin's semi-implicit Euler (they differ only in velocity-dependent forces).
        times: Instants to linearize at [s], increasing.
        walk: Instants the desired signals are evaluated at first, in order (their inverse
            kinematics is warm-started along the path).
        period: The control period T [s] to analyse the laws at (default: their own); a whole
            number of plant steps.
    """
    from dataclasses import replace

    from .plant.sensors import SensorConfig
    from .scene.spec import analysed_integrator

    config = replace(plant_config, sensors=SensorConfig())
    config = replace(config, integrator=analysed_integrator(config.integrator))
    plant = Plant(scene, config)
    robots = _robots(scene, controllers, period)
    period = period or controllers[0].dt
    substeps = max(1, int(round(period / plant.dt)))
    one_sample = _OneSampleMap(plant, robots, substeps)
    modes: list[Mode] = []
    pending = sorted(walk)
    for t in times:
        while pending and pending[0] < t:
            desired(pending.pop(0))
        q0, v0 = initial_state(scene, desired, matched=True, t0=t)
        A = one_sample.linearize_at(q0, v0, t, desired(t))
        modes.extend(_modes(A, one_sample.layout(), t))
    worst = []
    for r in robots:
        own = [m for m in modes if m.robot == r.name] or modes
        mode = max(own, key=lambda m: m.radius)
        worst.append(RobotMargin(r.name, mode, RATE_LIMIT - mode.rate(period), period))
    return StabilityMargin(tuple(worst), period, tuple(times))


def motion_margin(
    scene: Scene,
    controllers: Sequence[DecentralizedController],
    plant_config: PlantConfig,
    desired: DesiredSignals,
    spacing: float = 0.2,
    period: float | None = None,
) -> StabilityMargin:
    """`sampled_margin` every `spacing` seconds of the scene's motion (at `period`).

    One period of a periodic motion, the whole of a waypoint motion (after it the robots hold
    its last pose). `desired` is walked from the start (use desired signals of the margin's
    own: a run's are left warm-started at the end of the motion).
    """
    from .desired.motion import motion_duration

    end = motion_duration(scene)
    times = sorted({*np.arange(0.0, end, spacing).round(9).tolist(), end})
    walk = np.linspace(0.0, end, max(2, int(round(end / 0.05)) + 1)).tolist()
    return sampled_margin(scene, controllers, desired, plant_config, times, walk, period)
