"""The closed-chain plant: energy, constraints, a closed-form KKT, statics, Newton on the object."""

import contextlib

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import paper_model as pm
from coop_pin.errors import InitialStateError
from coop_pin.geometry import consistent_state, object_configuration
from coop_pin.plant.constraints import Baumgarte, grasp_residuals
from coop_pin.plant.dynamics import ClosedChainDynamics
from coop_pin.plant.plant import Plant, PlantConfig
from coop_pin.plant.statics import gravity_compensation


def paper_state(scene, x_o=(1.25, 1.0, 0.0), dx_o=(0.0, 0.0, 0.0)):
    q_object = object_configuration(scene, (x_o[0], x_o[1], 0.0), (0.0, 0.0, x_o[2]))
    c, s = np.cos(x_o[2]), np.sin(x_o[2])
    v_object = np.array([c * dx_o[0] + s * dx_o[1], -s * dx_o[0] + c * dx_o[1], dx_o[2]])
    return consistent_state(scene, q_object, v_object)


def panda_state(scene):
    return consistent_state(scene, object_configuration(scene, (0, 0, 0.4), (0, 0, 0)), np.zeros(6))


def free_fall(scene, state, integrator="rk4", seconds=2.0):
    plant = Plant(scene, PlantConfig(integrator=integrator))
    plant.reset(*state)
    e0 = plant.energy()
    worst_energy = worst_residual = 0.0
    for _ in range(int(round(seconds / plant.config.dt))):
        plant.advance()
        worst_energy = max(worst_energy, abs(plant.energy() - e0))
        worst_residual = max(worst_residual, plant.constraint_residuals()[0].max())
    return worst_energy / abs(e0), worst_residual, plant


def test_paper_scene_falling_conserves_energy_and_constraints(paper):
    relative_energy, residual, plant = free_fall(paper, paper_state(paper))
    assert relative_energy < 2e-8  # measured 1.05e-8 (CF4; classical RK4 on the root: ~1e-6)
    assert residual < 1e-8  # measured 3.2e-9 m
    assert np.linalg.norm(plant.v) > 1.0  # it really fell


def test_semi_implicit_euler_is_the_fast_inaccurate_option(paper):
    relative_energy, residual, _ = free_fall(paper, paper_state(paper), "euler", seconds=0.5)
    assert relative_energy > 1e-5  # first order: visibly worse than RK4 ...
    assert residual < 1e-2  # ... but Baumgarte keeps it on the constraint


def test_rk4_is_fourth_order_on_the_planar_root_joint(paper):
    """The Lie-group RK4 (CF4) converges at order 4 on the object's SE(2) joint."""
    state = paper_state(paper, dx_o=(0.3, 0.5, 2.0))

    def final(dt):
        plant = Plant(paper, PlantConfig(dt=dt, baumgarte=Baumgarte(0.0)))
        plant.reset(*state)
        plant.advance(int(round(0.25 / dt)))
        return plant.q

    reference = final(1e-4)
    errors = [
        np.linalg.norm(pin.difference(paper.model, reference, final(h))) for h in (2e-3, 1e-3)
    ]
    assert 12 < errors[0] / errors[1] < 20


def closed_form_kkt(q, v, friction):
    """Dense KKT of theory §4.6 (no controller term), from the paper's closed forms only.

    Unknowns: ddq_1, ddq_2, xddot_o (world), lambda_1, lambda_2 (force on robot i, world).
    """
    x_o = np.array([q[6], q[7], np.arctan2(q[9], q[8])])
    c, s = np.cos(x_o[2]), np.sin(x_o[2])
    dx_o = np.array([c * v[6] - s * v[7], s * v[6] + c * v[7], v[8]])
    K = np.zeros((13, 13))
    rhs = np.zeros(13)
    for i in range(2):
        qi, dqi = q[3 * i : 3 * i + 3], v[3 * i : 3 * i + 3]
        rows, lam = slice(3 * i, 3 * i + 3), slice(9 + 2 * i, 11 + 2 * i)
        J, A = pm.jacobian(qi), pm.grasp_map(x_o, i + 1)
        K[rows, rows] = pm.mass_matrix(qi)
        K[rows, lam] = -J.T
        rhs[rows] = -pm.coriolis_matrix(qi, dqi) @ dqi - friction[3 * i : 3 * i + 3] * dqi
        rhs[rows] -= pm.gravity_torque(qi)
        K[6:9, lam] = A.T
        K[lam, rows] = J
        K[lam, 6:9] = -A
        rhs[lam] = -pm.jacobian_time_derivative(qi, dqi) @ dqi + pm.grasp_map_drift(
            x_o, dx_o, i + 1
        )
    K[6:9, 6:9] = pm.object_mass_matrix()
    rhs[6:9] = -pm.object_gravity()
    return np.linalg.solve(K, rhs), x_o, dx_o


def test_constraint_dynamics_equals_a_kkt_built_from_the_closed_forms(paper, rng):
    friction = np.concatenate([rng.uniform(0, 0.5, 6), np.zeros(3)])
    dynamics = ClosedChainDynamics(paper, friction)
    data = paper.model.createData()
    root = paper.model.getJointId("object/root_joint")
    for _ in range(50):
        x_o = (rng.uniform(0.9, 1.1), rng.uniform(0.8, 1.2), rng.uniform(-0.5, 0.5))
        q, v = paper_state(paper, x_o, rng.normal(0, 1, 3))
        a = dynamics.acceleration(q, v, np.zeros(9))
        expected, _, _ = closed_form_kkt(q, v, friction[:6])
        np.testing.assert_allclose(a[:6], expected[:6], atol=1e-9)
        pin.forwardKinematics(paper.model, data, q, v, a)
        classical = pin.getFrameClassicalAcceleration(
            paper.model, data, paper.model.getFrameId("object/root_joint"), pin.LOCAL_WORLD_ALIGNED
        )
        assert data.oMi[root].translation[2] == 0.0
        np.testing.assert_allclose(classical.linear[:2], expected[6:8], atol=1e-9)
        np.testing.assert_allclose(a[8], expected[8], atol=1e-9)
        np.testing.assert_allclose(dynamics.read_wrenches()[:, :2].ravel(), expected[9:], atol=1e-9)
        np.testing.assert_allclose(dynamics.wrenches[:, 2:], 0.0, atol=1e-9)


def hold_still(scene, state, seconds=1.0):
    plant = Plant(scene)
    plant.reset(*state)
    holding = gravity_compensation(scene, plant.q)
    plant.set_torques(holding.torques)
    readings = plant.measure()
    plant.advance(int(round(seconds / plant.config.dt)))
    return plant, holding, readings


def test_paper_scene_held_still_reads_half_the_weight(paper):
    state = paper_state(paper)
    plant, holding, readings = hold_still(paper, state)
    assert np.abs(plant.v).max() < 1e-9
    assert np.abs(pin.difference(paper.model, state[0], plant.q)).max() < 1e-9
    for reading in readings:
        np.testing.assert_allclose(reading.wrench_in_world, [0, -3.4335, 0, 0, 0, 0], atol=1e-9)
    for reading in plant.measure():
        np.testing.assert_allclose(reading.wrench_in_world[:2], [0, -3.4335], atol=1e-9)


def test_panda_pair_held_still_reads_half_the_weight(panda_pair):
    state = panda_state(panda_pair)
    plant, holding, readings = hold_still(panda_pair, state, seconds=0.5)
    assert np.abs(plant.v).max() < 1e-8
    for reading in plant.measure():
        np.testing.assert_allclose(reading.wrench_in_world, [0, 0, -4.905, 0, 0, 0], atol=1e-8)


def test_panda_pair_falling_conserves_energy_and_constraints(panda_pair):
    relative_energy, residual, plant = free_fall(panda_pair, panda_state(panda_pair), seconds=1.0)
    assert relative_energy < 1e-6
    assert residual < 1e-6
    assert np.linalg.norm(plant.v) > 0.5


@pytest.mark.parametrize("scene_name", ["paper", "panda_pair"])
def test_newton_on_the_object_at_every_sample(request, scene_name):
    """M_o a_o + h_o = sum_i (-J_oi' lambda_i): the object is moved only by the grasp wrenches.

    The object's acceleration is taken from a fourth-order central difference of the logged
    velocity (1 ms samples: truncation O(dt^4), and RK4's own O(dt^4) error), not from the dynamics;
    a second-order difference leaves ~1e-4 N here, the fourth-order one ~1e-7 N.
    """
    scene = request.getfixturevalue(scene_name)
    state = paper_state(scene) if scene_name == "paper" else panda_state(scene)
    plant = Plant(scene)
    plant.reset(*state)
    plant.set_torques([0.3 * t for t in gravity_compensation(scene, plant.q).torques])
    obj = scene.object.model
    odata = obj.createData()
    log = []
    for _ in range(400):
        wrenches = plant.wrenches_in_world()
        log.append((plant.q.copy(), plant.v.copy(), wrenches))
        plant.advance()
    dt = plant.config.dt
    worst = 0.0
    velocity = np.array([entry[1][scene.object_v_index :] for entry in log])
    for k in range(2, len(log) - 2):
        q, v, wrenches = log[k]
        qo, vo = q[scene.object_q_index :], v[scene.object_v_index :]
        ao = (velocity[k - 2] - 8 * velocity[k - 1] + 8 * velocity[k + 1] - velocity[k + 2]) / (
            12 * dt
        )
        lhs = pin.rnea(obj, odata, qo, vo, ao)
        pin.computeJointJacobians(obj, odata, qo)
        pin.updateFramePlacements(obj, odata)
        rhs = np.zeros(obj.nv)
        for i, grasp in enumerate(scene.grasps):
            J = pin.getFrameJacobian(
                obj, odata, grasp.object_frame_id_in_object, pin.LOCAL_WORLD_ALIGNED
            )
            rhs -= J.T @ wrenches[i]
        worst = max(worst, np.abs(lhs - rhs).max())
    assert worst < 1e-6


def test_initial_state_closes_every_grasp(paper, panda_pair, rng):
    q_box = object_configuration(panda_pair, (0.02, 0.01, 0.42), (0.05, -0.03, 0.1))
    states = {
        "paper": (paper, paper_state(paper, dx_o=(0.1, 0.8, 0.4))),
        "panda": (panda_pair, consistent_state(panda_pair, q_box, rng.normal(0, 0.2, 6))),
    }
    for scene, state in states.values():
        plant = Plant(scene)
        plant.reset(*state)
        position, velocity = plant.constraint_residuals()
        assert position.max() < 1e-10 and velocity.max() < 1e-10


def test_unreachable_object_names_the_robot(paper):
    q_object = object_configuration(paper, (3.5, 1.0, 0.0), (0, 0, 0))
    with pytest.raises(InitialStateError, match=r"robot 'robot1': cannot reach its grasp"):
        consistent_state(paper, q_object, np.zeros(3))


@pytest.mark.parametrize("scene_name", ["paper", "panda_pair"])
def test_residuals_equal_the_constraint_errors_of_pinocchio(scene_name, request):
    """The residuals read from the constraint solve are the geometric ones at the same state."""
    scene = request.getfixturevalue(scene_name)
    state = paper_state(scene) if scene_name == "paper" else panda_state(scene)
    plant = Plant(scene, PlantConfig(integrator="euler", baumgarte=Baumgarte(omega=0.0)))
    plant.reset(*state)
    plant.advance(200)  # Euler without Baumgarte drifts visibly off the constraint
    residual_position, residual_velocity = plant.constraint_residuals()
    data = scene.model.createData()
    pin.forwardKinematics(scene.model, data, plant.q, plant.v)
    pin.updateFramePlacements(scene.model, data)
    position, velocity = grasp_residuals(scene.model, data, scene.grasps)
    assert residual_position.min() > 1e-5 and residual_velocity.min() > 1e-5
    np.testing.assert_allclose(residual_position, position, rtol=1e-9)
    np.testing.assert_allclose(residual_velocity, velocity, rtol=1e-9)
    plant.measure()  # a solve at this state with the torques held: the same residuals
    np.testing.assert_array_equal(plant.constraint_residuals()[0], residual_position)


@pytest.mark.parametrize("scene_name", ["paper", "panda_pair"])
def test_the_arrays_held_from_pinocchio_follow_every_solve(scene_name, request, rng):
    """The dynamics reads the multipliers and errors through views held once: they are live."""
    scene = request.getfixturevalue(scene_name)
    plant = Plant(scene)
    plant.reset(*(paper_state(scene) if scene_name == "paper" else panda_state(scene)))
    d, weld = plant.dynamics, scene.grasps[0].type == "weld"
    for _ in range(20):
        q = pin.integrate(scene.model, plant.q, 0.02 * rng.standard_normal(scene.model.nv))
        d.acceleration(q, rng.standard_normal(scene.model.nv), plant.tau)
        wrenches = np.zeros((len(scene.grasps), 6))
        for i, c in enumerate(d.constraint_datas):
            force = c.contact_force.vector if weld else c.contact_force.linear
            wrenches[i, : force.size] = force
        np.testing.assert_array_equal(d.read_wrenches(), wrenches)
        part = "vector" if weld else "linear"
        fresh = [
            [
                np.linalg.norm(getattr(getattr(c, f"contact_{kind}_error"), part))
                for c in d.constraint_datas
            ]
            for kind in ("placement", "velocity")
        ]
        np.testing.assert_allclose(np.array(d.constraint_errors()), fresh, rtol=1e-15, atol=0)
        assert min(fresh[0]) > 0


def test_residuals_follow_the_state_they_are_read_at(paper):
    """Read after a step, the residuals are those of the new state, not of the last solve."""
    plant = Plant(paper, PlantConfig(integrator="euler", baumgarte=Baumgarte(omega=0.0)))
    plant.reset(*paper_state(paper))
    plant.measure()
    before = plant.constraint_residuals()[0]
    plant.advance(100)
    after = plant.constraint_residuals()[0]
    data = paper.model.createData()
    pin.forwardKinematics(paper.model, data, plant.q, plant.v)
    pin.updateFramePlacements(paper.model, data)
    np.testing.assert_allclose(after, grasp_residuals(paper.model, data, paper.grasps)[0], 1e-9)
    assert after.min() > 100 * before.max()


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("scene_name", ["paper", "panda_pair"])
def test_the_compiled_plant_step_is_the_python_integrators_bit_for_bit(scene_name, integrator):
    """`advance` in the compiled loop's module against the integrator's Python form: viscous
    friction, saturated torques, several steps a call, 300 steps."""
    import dataclasses

    from coop_pin.kernels import PURE_PYTHON, loop_module, python_loop
    from coop_pin.scene import build_scene, builtin_scene

    if PURE_PYTHON:
        pytest.skip("COOP_PIN_PURE_PYTHON=1: the Python forms only")
    assert loop_module() is not None  # built by the install (make test fails without it)
    spec = builtin_scene(scene_name)
    robots = tuple(dataclasses.replace(r, friction=0.7) for r in spec.robots)
    scene = build_scene(dataclasses.replace(spec, robots=robots))
    state = paper_state(scene) if scene_name == "paper" else panda_state(scene)
    plants = []
    for compiled in (True, False):
        plant = Plant(scene, PlantConfig(integrator=integrator))
        assert np.any(plant.dynamics.friction)
        plant.reset(*state)
        torques = gravity_compensation(scene, plant.q).torques
        bounds = [plant.torque_bounds[s] for s in plant.robot_slices]
        saturated = False
        with contextlib.nullcontext() if compiled else python_loop():
            for k in range(100):  # peaks past the effort limits
                push = 1.2 * np.sin(0.3 * k)
                plant.set_torques([t + push * b for t, b in zip(torques, bounds, strict=True)])
                saturated |= any(
                    np.any(np.abs(a) == b)
                    for a, b in zip(plant.applied_torques(), bounds, strict=True)
                )
                plant.advance(3)
        assert saturated
        plants.append(plant)
    fast, slow = plants
    assert fast._stepper is not None and slow._stepper is None and slow.t == fast.t
    np.testing.assert_array_equal(fast.q, slow.q)
    np.testing.assert_array_equal(fast.v, slow.v)
