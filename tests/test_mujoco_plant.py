"""The MuJoCo plant against coop-pin's own: same dynamics, same readings, same closed loop."""

import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco")

from coop_pin.errors import CoopPinError, SceneError  # noqa: E402
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment  # noqa: E402
from coop_pin.geometry import consistent_state, object_configuration  # noqa: E402
from coop_pin.interfaces import GroundTruth, Plant  # noqa: E402
from coop_pin.metrics import object_errors  # noqa: E402
from coop_pin.plant import mujoco as mujoco_plant  # noqa: E402
from coop_pin.plant.mujoco import MujocoConfig, MujocoNotInstalled, MujocoPlant  # noqa: E402
from coop_pin.plant.plant import Plant as PinocchioPlant  # noqa: E402
from coop_pin.plant.sensors import SensorConfig  # noqa: E402
from coop_pin.plant.statics import gravity_compensation  # noqa: E402
from coop_pin.scene import build_scene, builtin_scene  # noqa: E402

SCENES = ["paper", "panda_pair"]


def moving_state(scene):
    """A consistent state with the object moving (and turned, off its start)."""
    if scene.planar:
        q_object = object_configuration(scene, (1.25, 1.0, 0.0), (0.0, 0.0, 0.1))
        return consistent_state(scene, q_object, np.array([0.2, -0.1, 0.5]))
    q_object = object_configuration(scene, (0.0, 0.0, 0.4), (0.05, 0.0, 0.1))
    return consistent_state(scene, q_object, np.array([0.05, 0.02, -0.03, 0.1, 0.2, -0.1]))


def resting_state(scene):
    position = (1.25, 1.0, 0.0) if scene.planar else (0.0, 0.0, 0.4)
    return consistent_state(
        scene, object_configuration(scene, position, (0, 0, 0)), np.zeros(6 - 3 * scene.planar)
    )


def object_velocity_map(scene, q, v):
    """T and dT/dt v with v_mujoco = T v_pinocchio (the object's block; robots: identity).

    Planar: MuJoCo's slide velocities are R(theta) times Pinocchio's local ones; free: MuJoCo's
    linear velocity is world axes (R v_local), its angular one local like Pinocchio's.
    """
    T, Tdot_v = np.eye(scene.model.nv), np.zeros(scene.model.nv)
    o, q_object, v_object = (
        scene.object_v_index,
        q[scene.object_q_index :],
        v[scene.object_v_index :],
    )
    if scene.planar:
        c, s = q_object[2], q_object[3]
        R = np.array([[c, -s], [s, c]])
        T[o : o + 2, o : o + 2] = R
        Tdot_v[o : o + 2] = R @ (v_object[2] * np.array([-v_object[1], v_object[0]]))
    else:
        R = pin.XYZQUATToSE3(q_object).rotation
        T[o : o + 3, o : o + 3] = R
        Tdot_v[o : o + 3] = R @ np.cross(v_object[3:], v_object[:3])
    return T, Tdot_v


def random_configuration(model):
    """pin.randomConfiguration, with the object's unbounded position entries set to 0."""
    q = pin.randomConfiguration(model)
    q[~np.isfinite(q)] = 0.0
    return q


@pytest.fixture(scope="module", params=SCENES)
def scene(request):
    return build_scene(builtin_scene(request.param))


def test_the_plant_has_the_members_of_the_protocol(scene):
    plant = MujocoPlant(scene)
    assert isinstance(plant, Plant)
    assert plant.dt == 1e-3
    plant.reset(pin.neutral(scene.model), np.zeros(scene.model.nv))
    assert isinstance(plant.ground_truth(), GroundTruth)


def test_mass_matrix_and_bias_forces_equal_pinocchio(scene, rng):
    """M(q) and C(q, v) v + G(q) at random states, in Pinocchio's coordinates.

    With v_mj = T v: M = T' M_mj T and C v + G = T' (b_mj + M_mj dT/dt v). Only the raised zero
    masses and inertias (1e-10, paper scene) separate them: 6e-10 and 2e-9 measured.
    """
    plant, model = MujocoPlant(scene), scene.model
    data = model.createData()
    for _ in range(20):
        q, v = random_configuration(model), rng.normal(0, 1, model.nv)
        plant.reset(q, v)
        plant.wrenches_in_world()  # runs mj_forward
        M_mj = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(plant.mj_model, plant.mj_data, M_mj)
        T, Tdot_v = object_velocity_map(scene, q, v)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(T.T @ M_mj @ T, M, atol=1e-8)
        bias = T.T @ (plant.mj_data.qfrc_bias + M_mj @ Tdot_v)
        np.testing.assert_allclose(bias, pin.rnea(model, data, q, v, np.zeros(model.nv)), atol=1e-8)


def test_reset_round_trip_and_the_object_state_match_pinocchio(scene, rng):
    """q, v in and out; the object's pose and world velocity are Pinocchio's root joint's."""
    plant, model = MujocoPlant(scene), scene.model
    data = model.createData()
    root = model.getJointId("object/root_joint")
    for _ in range(10):
        q, v = random_configuration(model), rng.normal(0, 1, model.nv)
        plant.reset(q, v, t=0.25)
        np.testing.assert_allclose(plant.q, q, atol=1e-14)  # quaternions keep their sign
        np.testing.assert_allclose(plant.v, v, atol=1e-14)
        assert plant.t == 0.25
        pin.forwardKinematics(model, data, q, v)
        truth = plant.ground_truth()
        expected_pose = pin.SE3ToXYZQUAT(data.oMi[root])
        np.testing.assert_allclose(truth.object_pose[:3], expected_pose[:3], atol=1e-12)
        rotation = pin.Quaternion(*truth.object_pose[[6, 3, 4, 5]]).matrix()
        np.testing.assert_allclose(rotation, data.oMi[root].rotation, atol=1e-12)
        world = pin.getVelocity(model, data, root, pin.LOCAL_WORLD_ALIGNED).vector
        np.testing.assert_allclose(truth.object_velocity, world, atol=1e-12)
        np.testing.assert_allclose(truth.joint_positions, q[: scene.object_q_index])
        np.testing.assert_allclose(truth.joint_velocities, v[: scene.object_v_index])


def test_the_weld_moment_is_read_through_mujocos_weld_jacobian(rng):
    """The rows decoded in `_read_wrenches` are MuJoCo's weld rows.

    J = [Jp_arm - Jp_object; A (Jr_arm - Jr_object)], site Jacobians in world axes.
    """
    scene = build_scene(builtin_scene("panda_pair"))
    plant = MujocoPlant(scene)
    plant.reset(*moving_state(scene))
    plant.wrenches_in_world()
    m, d = plant.mj_model, plant.mj_data
    J = np.zeros((d.nefc, m.nv))
    if d.efc_J.size == d.nefc * m.nv:
        J[:] = d.efc_J.reshape(d.nefc, m.nv)
    else:
        mujoco.mju_sparse2dense(J, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
    for k, row in enumerate(plant._efc_rows):
        jacobians = []
        for site in (plant._arm_sites[k], plant._object_sites[k]):
            jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
            jacobians.append((jacp, jacr))
        (jp_arm, jr_arm), (jp_object, jr_object) = jacobians
        np.testing.assert_allclose(J[row : row + 3], jp_arm - jp_object, atol=1e-14)
        np.testing.assert_allclose(
            J[row + 3 : row + 6], plant._weld_map(k) @ (jr_arm - jr_object), atol=1e-14
        )
    # and J' efc_force is MuJoCo's constraint force
    np.testing.assert_allclose(J.T @ d.efc_force, d.qfrc_constraint, atol=1e-10)


def test_wrenches_agree_with_pinocchio_and_the_states_stay_close(scene, rng):
    """Same consistent moving state and torques (gravity compensation + 0.2 N m noise), 0.2 s.

    The wrenches differ by MuJoCo's soft constraint: at t = 0 by its regularisation
    (1 - dmax = 1e-4 of A's diagonal), later by the residual's spring-damper force, integrated
    by RK4 across a 2 ms constraint time constant at 1 ms steps (the Panda's fast wrists feel it
    most: at 0.25 ms steps the difference drops tenfold). Measured, relative to the largest
    force: 6.1e-4 (paper) and 4.1e-3 (Panda); states after 0.2 s within 1.0e-9 rad and
    9.4e-7 rad/s (paper), 1.4e-7 rad and 2.2e-5 rad/s (Panda), grasp residuals 1.6e-9 and
    1.4e-7 m.
    """
    q, v = moving_state(scene)
    taus = [t + rng.normal(0, 0.2, t.size) for t in gravity_compensation(scene, q).torques]
    reference, plant = PinocchioPlant(scene), MujocoPlant(scene)
    for p in (reference, plant):
        p.reset(q, v)
        p.set_torques(taus)
    worst_wrench = 0.0
    for k in range(201):
        if k % 20 == 0:
            expected, got = reference.wrenches_in_world(), plant.wrenches_in_world()
            worst_wrench = max(worst_wrench, np.abs(got - expected).max() / np.abs(expected).max())
        if k < 200:
            reference.advance()
            plant.advance()
    position, velocity, wrench = (1e-8, 1e-5, 2e-3) if scene.planar else (1e-6, 2e-4, 1e-2)
    assert worst_wrench < wrench
    assert np.abs(pin.difference(scene.model, reference.q, plant.q)).max() < position
    assert np.abs(reference.v - plant.v).max() < velocity
    assert plant.constraint_residuals()[0].max() < 1e-6


def test_paper_scene_held_still_reads_half_the_weight():
    """Gravity compensation: each wrist reads (0, -3.4335) N, at once and after 1 s held still."""
    scene = build_scene(builtin_scene("paper"))
    q, v = resting_state(scene)
    plant = MujocoPlant(scene)
    plant.reset(q, v)
    plant.set_torques(gravity_compensation(scene, q).torques)
    first = plant.measure()
    plant.advance(1000)
    for reading in (*first, *plant.measure()):
        np.testing.assert_allclose(reading.wrench_in_world, [0, -3.4335, 0, 0, 0, 0], atol=2e-4)
    assert np.abs(plant.v).max() < 1e-6
    assert np.abs(pin.difference(scene.model, q, plant.q)).max() < 1e-7


def test_panda_pair_held_still_reads_half_the_weight_at_pinocchios_grasp_frames():
    scene = build_scene(builtin_scene("panda_pair"))
    q, v = resting_state(scene)
    plant = MujocoPlant(scene)
    plant.reset(q, v)
    plant.set_torques(gravity_compensation(scene, q).torques)
    plant.advance(500)
    data = scene.model.createData()
    pin.framesForwardKinematics(scene.model, data, plant.q)
    for i, (reading, grasp) in enumerate(zip(plant.measure(), scene.grasps, strict=True)):
        np.testing.assert_allclose(reading.wrench_in_world, [0, 0, -4.905, 0, 0, 0], atol=1e-3)
        placement = data.oMf[grasp.robot_frame_id]  # MuJoCo's sensor site is Pinocchio's frame
        site = plant.mj_model.site(f"grasp{i}/arm").id
        np.testing.assert_allclose(plant.mj_data.site_xpos[site], placement.translation, atol=1e-6)
        rotation = plant.mj_data.site_xmat[site].reshape(3, 3)
        np.testing.assert_allclose(rotation, placement.rotation, atol=1e-6)


def newton_residual(scene, config, seconds=0.3):
    """Worst |M_o a_o + h_o + sum_i J_oi' w_i| over a logged run [N, N m], a_o two ways.

    a_o: MuJoCo's own qacc at the sample (converted to Pinocchio's coordinates), and a
    fourth-order central difference of the logged object velocity.
    """
    q, v = moving_state(scene)
    plant = MujocoPlant(scene, config)
    plant.reset(q, v)
    plant.set_torques([0.3 * t for t in gravity_compensation(scene, q).torques])
    obj, log = scene.object.model, []
    data = obj.createData()
    for _ in range(round(seconds / plant.dt)):
        wrenches = plant.wrenches_in_world()  # runs mj_forward: qacc of this sample
        log.append((plant.q, plant.v, wrenches, plant.mj_data.qacc.copy()))
        plant.advance()
    velocity = np.array([entry[1][scene.object_v_index :] for entry in log])
    worst_qacc = worst_difference = 0.0
    for k in range(2, len(log) - 2):
        q_k, v_k, wrenches, qacc = log[k]
        q_object, v_object = q_k[scene.object_q_index :], v_k[scene.object_v_index :]
        T, Tdot_v = object_velocity_map(scene, q_k, v_k)
        a_mujoco = np.linalg.solve(T, qacc - Tdot_v)[scene.object_v_index :]
        a_difference = (
            velocity[k - 2] - 8 * velocity[k - 1] + 8 * velocity[k + 1] - velocity[k + 2]
        ) / (12 * plant.dt)
        pin.computeJointJacobians(obj, data, q_object)
        pin.updateFramePlacements(obj, data)
        grasp_forces = np.zeros(obj.nv)
        for i, grasp in enumerate(scene.grasps):
            frame = grasp.object_frame_id_in_object
            J = pin.getFrameJacobian(obj, data, frame, pin.LOCAL_WORLD_ALIGNED)
            grasp_forces -= J.T @ wrenches[i]
        for a, worst in ((a_mujoco, "qacc"), (a_difference, "difference")):
            error = np.abs(pin.rnea(obj, data, q_object, v_object, a) - grasp_forces).max()
            if worst == "qacc":
                worst_qacc = max(worst_qacc, error)
            else:
                worst_difference = max(worst_difference, error)
    return worst_qacc, worst_difference


def test_newton_on_the_object_from_the_log(scene):
    """M_o a_o + h_o = sum_i (-J_oi' w_i): the logged wrenches are what moves the object.

    With MuJoCo's qacc: 8e-13 N (paper) and 4e-12 N (Panda) measured. With the velocity's
    finite difference at 1 ms steps: 2.2e-3 and 1.3e-2 N, because the stiff constraint force
    varies within a step (time constant 2 ms) and the log sees it at the sample only; at
    0.25 ms steps (same solref) 7e-6 and 4e-5 N.
    """
    worst_qacc, _ = newton_residual(scene, MujocoConfig())
    assert worst_qacc < 1e-9
    _, worst_difference = newton_residual(scene, MujocoConfig(dt=2.5e-4))
    assert worst_difference < 2e-4


def test_free_fall_keeps_energy_and_the_grasps(scene):
    """No torque from rest for 0.4 s: energy kept to 3.8e-8 (paper) and 1.8e-7 (Panda).

    0.4 s stops before the Panda pair falls through a near-singular posture at 0.5 s (34 rad/s),
    where MuJoCo's soft constraint (its damping acts on the residual velocity) loses 7e-5 of the
    energy and coop-pin's plant 1.3e-7.
    """
    plant = MujocoPlant(scene)
    plant.reset(*resting_state(scene))
    e0 = plant.energy()
    worst_energy = worst_residual = 0.0
    for _ in range(400):
        plant.advance()
        worst_energy = max(worst_energy, abs(plant.energy() - e0))
        worst_residual = max(worst_residual, plant.constraint_residuals()[0].max())
    assert worst_energy / abs(e0) < 1e-6
    assert worst_residual < 5e-6  # measured: 1.0e-7 (paper), 2.9e-6 m (Panda)
    assert np.linalg.norm(plant.v) > 5.0  # it really fell


def test_readings_follow_the_state_not_the_last_step():
    """After `advance` the wrench is read at the new state (mj_forward first)."""
    scene = build_scene(builtin_scene("paper"))
    q, v = moving_state(scene)
    plant = MujocoPlant(scene)
    plant.reset(q, v)
    plant.advance(10)
    stepped = plant.measure()[0].wrench_in_world
    fresh = MujocoPlant(scene)
    fresh.reset(plant.q, plant.v)
    fresh.mj_data.qacc_warmstart[:] = plant.mj_data.qacc_warmstart
    np.testing.assert_allclose(stepped, fresh.measure()[0].wrench_in_world, atol=1e-9)


def test_sensor_noise_reaches_the_readings_not_the_ground_truth():
    scene = build_scene(builtin_scene("paper"))
    sensors = SensorConfig(encoder_noise=1e-3, force_noise=0.1, seed=3)
    plant, ideal = MujocoPlant(scene, MujocoConfig(sensors=sensors)), MujocoPlant(scene)
    for p in (plant, ideal):
        p.reset(*moving_state(scene))
    noisy, exact = plant.measure(), ideal.measure()
    truth = plant.ground_truth()
    np.testing.assert_allclose(truth.wrenches, [m.wrench_in_world for m in exact], atol=1e-12)
    for m_noisy, m_exact in zip(noisy, exact, strict=True):
        assert 0 < np.abs(m_noisy.q - m_exact.q).max() < 5e-3
        assert 0 < np.abs(m_noisy.wrench_in_world - m_exact.wrench_in_world).max() < 0.5


def test_settings_are_checked():
    with pytest.raises(SceneError, match="integrator"):
        MujocoConfig(integrator="rk45")
    with pytest.raises(SceneError, match="dt"):
        MujocoConfig(dt=0.0)
    with pytest.raises(SceneError, match="2 dt"):
        MujocoConfig(dt=2e-3, solref=(0.002, 1.0))
    with pytest.raises(SceneError, match="solimp"):
        MujocoConfig(solimp=(0.9, 1.5, 0.001, 0.5, 2.0))
    for mixed in [(0.004, -1.0), (0.004, 0.0), (0.0, 1.0), (-100.0, 10.0)]:  # MuJoCo's default
        with pytest.raises(SceneError, match="mixes forms"):  # would replace them silently
            MujocoConfig(solref=mixed)
    for direct in [(-1e4, -100.0), (-1e4, 0.0)]:  # stiffness and damping: MuJoCo's direct form
        MujocoConfig(solref=direct)
    with pytest.raises(SceneError, match="clamps above it"):  # MuJoCo clamps it to 0.9999
        MujocoConfig(solimp=(0.99999, 0.9999, 0.001, 0.5, 2.0))


def test_a_longer_plant_step_builds_with_a_time_constant_that_fits_it():
    """The grasps' solref is checked with the run's step, not the default's first (a trial's
    finding: plant.dt = 2 ms was refused whatever solref was given)."""
    config = ExperimentConfig(
        duration=0.01, simulator="mujoco", control_period=2e-3, mujoco_solref=(0.004, 1.0),
        plant=replace(ExperimentConfig().plant, dt=2e-3),
    )  # fmt: skip
    plant = paper_experiment(config).plant
    assert plant.config.dt == 2e-3 and plant.config.solref == (0.004, 1.0)


def test_an_unsupported_joint_is_named():
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="link")
    with pytest.raises(SceneError, match="robot/wheel"):
        mujoco_plant._add_robot_joint(body, pin.JointModelRUBZ(), "robot/wheel", 0.0)


def test_a_missing_mujoco_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MujocoNotInstalled, match=r"pip install coop-pin\[mujoco\]") as caught:
        MujocoPlant(build_scene(builtin_scene("paper")))
    assert isinstance(caught.value, CoopPinError) and isinstance(caught.value, ImportError)


def test_paper_controllers_on_mujoco_follow_the_pinocchio_run():
    """The issue's acceptance: within 5e-5 m of coop-pin's run over 6 s; final errors within 10 %.

    The same factory controllers, plan and initial state, through the same loop and log.
    Measured: 1.2e-5 m apart at most; final object errors 2.71e-4 / 2.67e-4 m; final force errors
    0.0281 / 0.0293 N and 0.0294 / 0.0297 N (coop-pin / MuJoCo). About 3 s.
    """
    config = ExperimentConfig(duration=6.0)
    runs = [paper_experiment(replace(config, simulator=s)).run() for s in ("pinocchio", "mujoco")]
    assert [r.status for r in runs] == ["completed", "completed"]
    ours, theirs = (r.arrays for r in runs)
    difference = np.linalg.norm(ours["object.pose"][:, :3] - theirs["object.pose"][:, :3], axis=1)
    assert difference.max() < 5e-5
    own, other = (object_errors(a)[0][-1] for a in (ours, theirs))
    assert abs(other - own) < 0.1 * own
    for name in ("robot1", "robot2"):
        own, other = (
            np.linalg.norm(a[f"{name}.wrench"][-1] - a[f"{name}.wrench_d"][-1])
            for a in (ours, theirs)
        )
        assert abs(other - own) < 0.1 * own
    # MuJoCo's grasps are soft: the log keeps how far they open
    assert 1e-10 < theirs["residual.position"].max() < 1e-7


def test_panda_pair_converges_on_mujoco(panda_pair):
    """Object position error under 2 mm over the last second of 4 s (measured: 7.2e-4 m)."""
    result = scene_experiment(panda_pair, ExperimentConfig(duration=4.0, simulator="mujoco")).run()
    assert result.status == "completed"
    t = result.arrays["t"]
    assert object_errors(result.arrays)[0][t >= 3.0].max() < 2e-3


def test_coop_pin_run_on_mujoco_writes_the_same_files_and_plays(tmp_path, capsys):
    from coop_pin.app.cli import main
    from coop_pin.app.runs import read_run

    out = tmp_path / "run"
    assert main(["run", "paper", "--plant", "mujoco", "--duration", "0.5", "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    arrays, metadata, metrics = read_run(out)
    assert f"\nran on MuJoCo's plant, {metadata['loop_form']} loop\n" in capsys.readouterr().out
    assert metadata["simulator"] == "mujoco" and metadata["status"] == "completed"
    assert arrays["robot1.V"].size == 501 and metrics["constraint_residual_max"] < 1e-7
    assert (out / "fig1_object.png").is_file()
    assert main(["play", str(out), "--html", str(tmp_path / "play.html")]) == 0
    assert (tmp_path / "play.html").stat().st_size > 1e5


def test_the_collision_geometry_sits_where_pinocchio_places_it_and_changes_no_dynamics(
    panda_pair, rng
):
    """`collision_geometry`: every `<collision>` shape of the scene a massless geom at the pose
    Pinocchio gives it (random configurations), a floor across gravity; with contacts off the
    run is the run without them, bit for bit."""
    import mujoco

    from coop_pin.experiments import experiment

    plant = MujocoPlant(panda_pair, MujocoConfig(collision_geometry=True))
    model, geometry = panda_pair.model, panda_pair.collision_model
    assert plant.mj_model.ngeom == len(geometry.geometryObjects) + 1  # and the floor
    for _ in range(3):
        q = random_configuration(model)
        plant.reset(q, np.zeros(model.nv))
        mujoco.mj_kinematics(plant.mj_model, plant.mj_data)
        data, placed = model.createData(), geometry.createData()
        pin.updateGeometryPlacements(model, data, geometry, placed, q)
        for k, item in enumerate(geometry.geometryObjects):
            geom = plant.mj_data.geom(str(item.name))
            at = pin.SE3(geom.xmat.reshape(3, 3), geom.xpos.copy())
            mesh = int(plant.mj_model.geom(str(item.name)).dataid[0])
            if mesh >= 0:  # MuJoCo moved the mesh's vertices to its inertial frame, and the geom
                w, x, y, z = plant.mj_model.mesh_quat[mesh]
                moved = pin.Quaternion(w, x, y, z).toRotationMatrix()
                at = at * pin.SE3(moved, plant.mj_model.mesh_pos[mesh].copy()).inverse()
            np.testing.assert_allclose(at.translation, placed.oMg[k].translation, atol=1e-9)
            np.testing.assert_allclose(at.rotation, placed.oMg[k].rotation, atol=1e-9)
    floor = plant.mj_data.geom("floor")  # z = 0, across the default gravity
    np.testing.assert_array_equal(floor.xpos, np.zeros(3))
    np.testing.assert_allclose(floor.xmat.reshape(3, 3), np.eye(3), atol=1e-15)
    runs = [
        experiment(panda_pair, ExperimentConfig(duration=0.2, simulator="mujoco"),
                   plant=MujocoPlant(panda_pair, MujocoConfig(collision_geometry=shapes))).run()
        for shapes in (False, True)
    ]  # fmt: skip
    for key in ("object.pose", "left.q", "right.tau", "left.wrench"):
        np.testing.assert_array_equal(runs[0].arrays[key], runs[1].arrays[key])


def test_with_contacts_the_links_coal_finds_intersecting_touch_in_mujoco():
    """Random configurations of the Panda pair (bases 0.6 m apart) and the box (fixed seed):
    each pair that coal
    finds intersecting (two arms, an arm and the box but at its grasp, an arm and the floor) is
    a contact of MuJoCo's with contacts on (it tests the meshes' convex hulls, which hold the
    meshes: coal's intersection implies its contact)."""
    import mujoco

    from coop_pin.collisions import SceneCollisions

    spec = builtin_scene("panda_pair")
    closer = [replace(r, base_position=(0.3 * np.sign(r.base_position[0]), 0.0, 0.0))
              for r in spec.robots]  # fmt: skip
    scene = build_scene(replace(spec, robots=tuple(closer)))
    plant = MujocoPlant(scene, MujocoConfig(collision_geometry=True, contacts=True))
    collisions, model = SceneCollisions(scene), scene.model
    pin.seed(11)
    kinds, box = set(), object_configuration(scene, (0.0, 0.0, 0.4), (0.0, 0.0, 0.0))
    for _ in range(200):
        q = random_configuration(model)
        q[scene.object_q_index :] = box  # between the arms, as it starts
        robots = [q[s : s + r.nq] for s, r in zip(scene.robot_q_index, scene.robots, strict=True)]
        found = collisions.contacts(robots, q[scene.object_q_index :])
        plant.reset(q, np.zeros(model.nv))
        mujoco.mj_forward(plant.mj_model, plant.mj_data)
        touching = {
            frozenset(plant.mj_model.geom(int(g)).name for g in (c.geom1, c.geom2))
            for c in plant.mj_data.contact[: plant.mj_data.ncon]
        }
        for contact in found:
            assert frozenset((contact.first, contact.second)) in touching, contact
            kinds.add(
                tuple(sorted({"robot" if o in ("left", "right") else o for o in contact.owners}))
            )
    assert kinds == {("robot",), ("object", "robot"), ("floor", "robot")}  # each kind was seen
    plant.reset(*resting_state(scene))  # the hands on the box: excluded, as coal leaves them
    mujoco.mj_forward(plant.mj_model, plant.mj_data)
    touched = [g for c in plant.mj_data.contact[: plant.mj_data.ncon] for g in (c.geom1, c.geom2)]
    bodies = {plant.mj_model.body(int(plant.mj_model.geom_bodyid[g])).name for g in touched}
    assert "object/root_joint" not in bodies
