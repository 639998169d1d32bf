"""Splines through waypoints and recorded poses (theory §4.3.1): interpolation, derivatives,
continuity at the knots, given velocities, the pose files and their errors, scenes and a run.
"""

import itertools
import json
from dataclasses import asdict, replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_pin.app.checks import check_scene
from coop_pin.desired.motion import motion_duration, motion_trajectory
from coop_pin.desired.rotation_spline import RotationSpline, jexp3_rate
from coop_pin.desired.spline import QuinticSpline
from coop_pin.desired.trajectory import (
    MinimumJerkPlanar,
    MinimumJerkSE3,
    SplinePlanar,
    SplineSE3,
)
from coop_pin.errors import CoopPinError, MotionFileError, SceneFileError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.metrics import object_errors
from coop_pin.scene import (
    build_scene,
    load_scene_toml,
    panda_pair_scene,
    paper_scene,
    parse_scene_toml,
)
from coop_pin.scene.pose_file import read_pose_file
from coop_pin.scene.spec import spec_from_dict

TIMES = (0.0, 0.8, 1.5, 2.6, 3.0)
PLANAR = ((1.25, 1.0, 0.0), (1.1, 1.2, 0.3), (1.0, 1.05, -0.1), (1.2, 0.9, 0.2), (1.25, 1.0, 0.0))
H = 1e-4  # finite-difference step [s]
EPS = np.finfo(float).eps


def free_poses(seed=3):
    rng = np.random.default_rng(seed)
    return [pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.normal(size=3)) for _ in TIMES]


def central(f, t, h=H):
    """(f(t + h) - f(t - h)) / 2h."""
    return (f(t + h) - f(t - h)) / (2 * h)


def fd_tolerance(rate_bound, scale, h=H):
    """Central differences err by h^2 / 6 max|f'''| plus rounding eps |f| / h; twice that."""
    return 2 * (h**2 / 6 * rate_bound + 4 * EPS * scale / h)


def derivative_bound(f, order):
    """An upper estimate (x 2) of max |d^order f / dt^order| inside the intervals, from finite
    differences of order `order` on a fine grid (the knots, where derivatives may jump, left out).
    """
    bound = 0.0
    for a, b in itertools.pairwise(TIMES):
        t = np.linspace(a + 1e-3, b - 1e-3, 400)
        values = np.array([f(x) for x in t])
        bound = max(bound, np.abs(np.diff(values, n=order, axis=0)).max() / (t[1] - t[0]) ** order)
    return 2 * bound


def interior_times():
    return np.concatenate(
        [np.linspace(a + 0.01, b - 0.01, 7) for a, b in itertools.pairwise(TIMES)]
    )


# --- the spline through waypoints


def test_the_planar_spline_passes_every_waypoint_without_stopping():
    spline = SplinePlanar(TIMES, PLANAR)
    for t, pose in zip(TIMES, PLANAR, strict=True):
        np.testing.assert_allclose(spline(t).pose, pose, rtol=0, atol=1e-12)
    for t in TIMES[1:-1]:
        assert np.linalg.norm(spline(t).velocity) > 0.05  # it does not stop there
    for t in (TIMES[0], TIMES[-1]):  # at rest at the ends: velocity and acceleration zero
        assert np.abs(np.concatenate(spline(t)[1:])).max() < 1e-12


def test_the_se3_spline_passes_every_waypoint_without_stopping():
    placements = free_poses()
    spline = SplineSE3(TIMES, placements)
    for t, placement in zip(TIMES, placements, strict=True):
        world, twist, _ = spline.world(t)
        np.testing.assert_allclose(world.translation, placement.translation, atol=1e-12)
        np.testing.assert_allclose(world.rotation, placement.rotation, atol=1e-12)
        q = spline(t).q  # the root joint's configuration is the same placement
        np.testing.assert_allclose(
            pin.XYZQUATToSE3(q).homogeneous, placement.homogeneous, atol=1e-12
        )
    for t in TIMES[1:-1]:
        twist = spline.world(t)[1]
        assert np.linalg.norm(twist[:3]) > 0.05 and np.linalg.norm(twist[3:]) > 0.05


def test_planar_velocity_and_acceleration_are_the_derivatives_of_the_pose():
    spline = SplinePlanar(TIMES, PLANAR)
    jerk = derivative_bound(lambda t: spline(t).acceleration, 1)
    snap = derivative_bound(lambda t: spline(t).acceleration, 2)
    for t in interior_times():
        velocity = central(lambda x: spline(x).pose, t)
        acceleration = central(lambda x: spline(x).velocity, t)
        assert np.abs(velocity - spline(t).velocity).max() < fd_tolerance(jerk, 2.0)
        assert np.abs(acceleration - spline(t).acceleration).max() < fd_tolerance(snap, 2.0)


def test_se3_twist_and_its_rate_are_the_derivatives_of_the_placement():
    """v = d/dt p; w = R log(R(t - h)' R(t + h)) / 2h; dv, dw by central differences of v, w."""
    spline = SplineSE3(TIMES, free_poses())
    jerk = derivative_bound(lambda t: spline.world(t)[2], 1)
    snap = derivative_bound(lambda t: spline.world(t)[2], 2)
    for t in interior_times():
        placement, twist, rate = spline.world(t)
        before, after = spline.world(t - H)[0], spline.world(t + H)[0]
        omega = placement.rotation @ pin.log3(before.rotation.T @ after.rotation) / (2 * H)
        velocity = (after.translation - before.translation) / (2 * H)
        assert np.abs(np.concatenate([velocity, omega]) - twist).max() < fd_tolerance(jerk, 10.0)
        assert np.abs(central(lambda x: spline.world(x)[1], t) - rate).max() < fd_tolerance(
            snap, 10
        )
    assert fd_tolerance(snap, 10.0) < 1e-4  # sharp: a wrong term would be O(1)


def test_the_root_joint_motion_is_the_world_twist_in_pinocchio_convention():
    spline = SplineSE3(TIMES, free_poses())
    for t in (0.3, 1.9):
        placement, twist, _ = spline.world(t)
        motion = spline(t)
        np.testing.assert_allclose(placement.rotation @ motion.v[3:], twist[3:], atol=1e-12)
        np.testing.assert_allclose(placement.rotation @ motion.v[:3], twist[:3], atol=1e-12)
        body_rate = central(lambda x: spline(x).v, t)
        np.testing.assert_allclose(motion.a, body_rate, atol=1e-6)


def acceleration_jumps(f, knots, delta=1e-7):
    """max |f(t_k + delta) - f(t_k - delta)| over the interior knots."""
    return max(np.abs(f(t + delta) - f(t - delta)).max() for t in knots)


def test_acceleration_is_continuous_across_the_knots():
    """Left and right limits agree to 2 delta max|jerk| (the jump of a C1 curve would be O(1))."""
    planar = SplinePlanar(TIMES, PLANAR)
    free = SplineSE3(TIMES, free_poses())
    delta = 1e-8
    for f in (lambda t: planar(t).acceleration, lambda t: free.world(t)[2]):
        jerk = derivative_bound(f, 1)
        assert acceleration_jumps(f, TIMES[1:-1], delta) < 2 * delta * jerk + 1e-9
        assert 2 * delta * jerk < 1e-4


def test_the_position_spline_is_c4_and_c3_with_given_velocities():
    """At each interior knot the two quintics share p, v, a, jerk and snap (snap: not with v)."""
    values = np.array(PLANAR)
    free = QuinticSpline(TIMES, values)
    given = QuinticSpline(TIMES, values, np.random.default_rng(1).normal(size=values.shape))

    def gap(spline, k, order):
        h = TIMES[k] - TIMES[k - 1]
        left = spline.derivative(k - 1, order, h)
        return np.abs(left - spline.derivative(k, order, 0.0)).max() / (1 + np.abs(left).max())

    for spline, orders in ((free, range(5)), (given, range(4))):
        for k in range(1, len(TIMES) - 1):
            assert max(gap(spline, k, order) for order in orders) < 1e-9
    assert gap(given, 1, 4) > 1e-3  # given velocities leave the snap free: only C3


def test_given_waypoint_velocities_are_met():
    rng = np.random.default_rng(7)
    planar_velocities = rng.normal(scale=0.3, size=(len(TIMES), 3))
    planar = SplinePlanar(TIMES, PLANAR, planar_velocities)
    free_velocities = rng.normal(scale=0.3, size=(len(TIMES), 6))
    free = SplineSE3(TIMES, free_poses(), free_velocities)
    for k, t in enumerate(TIMES):
        np.testing.assert_allclose(planar(t).velocity, planar_velocities[k], atol=1e-12)
        np.testing.assert_allclose(free.world(t)[1], free_velocities[k], atol=1e-12)
        np.testing.assert_allclose(planar(t).pose, PLANAR[k], atol=1e-12)


def test_two_waypoints_give_the_minimum_jerk_segment():
    """The minimum-jerk spline between two rests is the rest-to-rest quintic of `waypoints`."""
    times, poses = (0.5, 2.0), (PLANAR[0], PLANAR[1])
    spline, segment = SplinePlanar(times, poses), MinimumJerkPlanar(times, poses)
    placements = free_poses()[:2]
    free, free_segment = SplineSE3(times, placements), MinimumJerkSE3(times, placements)
    for t in np.linspace(0.5, 2.0, 13):
        for a, b in zip(spline(t), segment(t), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
        for a, b in zip(free(t), free_segment(t), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)


def test_rotations_about_one_axis_follow_the_scalar_spline_of_the_angle():
    angles = np.array([0.0, 0.7, 1.9, 1.2, 2.8])
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    rotation = RotationSpline(TIMES, [pin.exp3(a * axis) for a in angles])
    scalar = QuinticSpline(TIMES, angles[:, None])
    for t in np.linspace(0.0, 3.0, 31):
        angle = scalar(t)
        R, omega, alpha = rotation(t)
        np.testing.assert_allclose(R, pin.exp3(angle.value[0] * axis), atol=1e-12)
        np.testing.assert_allclose(omega, angle.velocity[0] * axis, atol=1e-10)
        np.testing.assert_allclose(alpha, angle.acceleration[0] * axis, atol=1e-9)


# --- pose files

PLANAR_COLUMNS = "t, x, y, theta"


def write_csv(path, times, poses, header=PLANAR_COLUMNS):
    lines = ([header] if header else []) + [
        ", ".join(repr(float(v)) for v in (t, *p)) for t, p in zip(times, poses, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_csv_and_an_npz_file_give_the_same_trajectory(tmp_path):
    times = np.linspace(0.0, 2.0, 9)
    poses = np.column_stack([1.25 + 0.1 * np.sin(times), 1.0 + 0.05 * times, 0.2 * np.cos(times)])
    csv_series = read_pose_file(write_csv(tmp_path / "p.csv", times, poses), "planar")
    np.savez(tmp_path / "p.npz", t=times, poses=poses)
    npz_series = read_pose_file(tmp_path / "p.npz", "planar")
    plain = read_pose_file(write_csv(tmp_path / "q.csv", times, poses, header=""), "planar")
    for series in (npz_series, plain):
        np.testing.assert_array_equal(series.times, csv_series.times)
        np.testing.assert_array_equal(series.poses, csv_series.poses)
    a = SplinePlanar(csv_series.times, csv_series.poses, ends="free")
    b = SplinePlanar(npz_series.times, npz_series.poses, ends="free")
    for t in np.linspace(0.0, 2.0, 17):
        for x, y in zip(a(t), b(t), strict=True):
            np.testing.assert_array_equal(x, y)
    for t, pose in zip(times, poses, strict=True):  # through every sample
        np.testing.assert_allclose(a(t).pose, pose, atol=1e-12)


def test_a_file_motion_follows_its_samples_and_lasts_until_the_last(tmp_path):
    """A recorded sin(t): the spline's velocity and acceleration approach cos and -sin."""
    times = np.linspace(0.0, 3.0, 61)
    poses = np.column_stack([1.25 + 0.05 * np.sin(times), np.full_like(times, 1.0), 0.0 * times])
    path = write_csv(tmp_path / "sine.csv", times, poses)
    spec = replace(paper_scene(), motion=replace(paper_scene().motion, kind="file", file=str(path)))
    scene = build_scene(spec)
    assert motion_duration(scene) == 3.0
    trajectory = motion_trajectory(scene)
    for t in np.linspace(0.5, 2.5, 9):
        motion = trajectory(t)
        assert motion.velocity[0] == pytest.approx(0.05 * np.cos(t), abs=1e-6)
        assert motion.acceleration[0] == pytest.approx(-0.05 * np.sin(t), abs=1e-4)


def bad_csv(tmp_path, text, name="bad.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_FILES = [
    (
        "time not increasing",
        "t, x, y, theta\n0.0, 1, 1, 0\n0.5, 1, 1, 0\n0.5, 1, 1, 0\n",
        ", line 4, column 't': time 0.5 s is less than 1e-06 s after the previous 0.5 s; times "
        "must increase (sort the samples and drop repeated times)",
    ),
    (
        "NaN",
        "0.0, 1, 1, 0\n0.5, 1, nan, 0\n",
        ", line 2, column 'y': nan is not finite; give every sample finite numbers",
    ),
    (
        "wrong columns",
        "0.0, 1, 1, 0\n0.5, 1, 1, 0, 0, 0, 0\n",
        ", line 2: has 7 columns, expected 4 (t, x, y, theta); write one sample per line",
    ),
    (
        "one row",
        "# one sample only\n0.0, 1, 1, 0\n",
        ": has 1 sample(s); a motion needs at least 2 (t, x, y, theta)",
    ),
    (
        "not a number",
        "0.0, 1, 1, 0\n0.5, one, 1, 0\n",
        ", line 2, column 'x': 'one' is not a number; write numbers only (a header may name the "
        "columns on the first line)",
    ),
    (
        "wrong header",
        "t, x, y, z\n0.0, 1, 1, 0\n0.5, 1, 1, 0\n",
        ", line 1: the header t, x, y, z is not t, x, y, theta; name these columns in this order, "
        "or start with the first sample",
    ),
    (
        "negative time",
        "-0.5, 1, 1, 0\n0.5, 1, 1, 0\n",
        ", line 1, column 't': time -0.5 s is < 0; the run starts at t = 0 s, so give times >= 0",
    ),
]


@pytest.mark.parametrize(
    ("text", "message"), [c[1:] for c in BAD_FILES], ids=[c[0] for c in BAD_FILES]
)
def test_a_bad_csv_file_names_its_line_column_and_fix(tmp_path, text, message):
    path = bad_csv(tmp_path, text)
    with pytest.raises(MotionFileError) as e:
        read_pose_file(path, "planar")
    assert str(e.value) == f"motion file {path}{message}"


def test_a_missing_or_misnamed_file_is_reported_with_the_fix(tmp_path):
    with pytest.raises(MotionFileError) as e:
        read_pose_file(tmp_path / "none.csv", "free")
    assert str(e.value) == (
        f"motion file {tmp_path / 'none.csv'}: not found (or not a file); give a path relative "
        "to the scene file, or absolute"
    )
    with pytest.raises(MotionFileError, match=r"must be a \.csv or \.npz file"):
        read_pose_file(bad_csv(tmp_path, "0, 1, 1, 0\n", "poses.txt"), "planar")


def test_bad_npz_files_name_the_array_and_the_fix(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, t=np.array([0.0, 1.0]))
    with pytest.raises(MotionFileError) as e:
        read_pose_file(path, "free")
    assert (
        str(e.value) == f"motion file {path}: has no array 'poses'; save np.savez(path, t=, poses=)"
    )
    np.savez(path, t=np.array([0.0, 1.0]), poses=np.zeros((2, 3)))
    with pytest.raises(
        MotionFileError, match=r"need t of shape \(n,\) and poses of numbers of shape \(n, 6\)"
    ):
        read_pose_file(path, "free")
    np.savez(path, t=np.array([0.0, 1.0]), poses=np.array([[0, 1, 1, 0], [1, 1, None, 0]], object))
    with pytest.raises(MotionFileError, match="cannot be read as NPZ without pickle"):
        read_pose_file(path, "planar")
    np.savez(path, t=np.array([0.0, 2.0, 1.0]), poses=np.zeros((3, 3)))
    with pytest.raises(MotionFileError) as e:
        read_pose_file(path, "planar")
    assert str(e.value).startswith(
        f"motion file {path}, sample 2 (t[2], poses[2]), column 't': time 1 s is less than"
    )


# --- scenes: the TOML keys, the metadata round trip, check and a closed-loop run

SCENE = """\
name = "spline_scene"
gravity = [0.0, -9.81, 0.0]
gain_policy = "paper"

[object]
urdf = "bar"
root_joint = "planar"
position = [1.25, 1.0, 0.0]

[[robots]]
name = "robot1"
urdf = "planar_3r"
grasp_frame = "tool"
posture = [1.823, -1.791, -0.032]

[[robots]]
name = "robot2"
urdf = "planar_3r"
grasp_frame = "tool"
base_position = [2.0, 0.0, 0.0]
posture = [0.786, 2.059, 0.296]

[[grasps]]
robot = "robot1"
object_frame = "grasp_1"

[[grasps]]
robot = "robot2"
object_frame = "grasp_2"

[motion]
kind = "spline"
times = [0.0, 1.0, 2.0, 3.0]
poses = [[1.25, 1.0, 0.0], [1.1, 1.2, 0.2], [1.0, 1.0, 0.1], [1.25, 1.0, 0.0]]
velocities = [[0.0, 0.0, 0.0], [-0.2, 0.0, 0.0], [0.0, -0.2, 0.0], [0.0, 0.0, 0.0]]
internal_force = 40.0
redundancy = "align"
align_offsets = [0.0, 3.141592653589793]
"""


def test_a_spline_scene_file_loads_and_rebuilds_from_its_metadata():
    spec = parse_scene_toml(SCENE)
    assert spec.motion.kind == "spline" and spec.motion.velocities[1] == (-0.2, 0.0, 0.0)
    assert spec_from_dict(json.loads(json.dumps(asdict(spec)))) == spec
    trajectory = motion_trajectory(build_scene(spec))
    assert trajectory(1.0).velocity == pytest.approx([-0.2, 0.0, 0.0], abs=1e-12)


def test_a_file_scene_reads_its_file_relative_to_the_scene(tmp_path):
    (tmp_path / "data").mkdir()
    write_csv(tmp_path / "data" / "poses.csv", [0.0, 1.0, 2.0], PLANAR[:3])
    text = SCENE.split("[motion]")[0] + '[motion]\nkind = "file"\nfile = "data/poses.csv"\n'
    (tmp_path / "scene.toml").write_text(text)
    spec = load_scene_toml(tmp_path / "scene.toml")
    assert spec.motion.file == str(tmp_path / "data" / "poses.csv")
    assert spec_from_dict(json.loads(json.dumps(asdict(spec)))) == spec
    assert motion_duration(build_scene(spec)) == 2.0


TOML_CASES = [
    (
        "velocities of 6 on a planar object",
        ("[0.0, -0.2, 0.0], [0.0, 0.0, 0.0]]", "[0.0, -0.2, 0.0], [0.0, 0.0, 0.0, 0, 0, 0]]"),
        "scene.toml:35: key 'motion.velocities': velocity 3 of a planar object must be 3 finite",
    ),
    (
        "velocities fewer than poses",
        ("[0.0, -0.2, 0.0], [0.0, 0.0, 0.0]]", "[0.0, -0.2, 0.0]]"),
        "scene.toml:35: key 'motion.velocities': must be one per pose (4), got 3; or none",
    ),
    (
        "velocity NaN",
        ("[0.0, -0.2, 0.0]", "[0.0, nan, 0.0]"),
        "scene.toml:35: key 'motion.velocities': velocity 2 of a planar object must be 3 finite "
        "numbers (xdot, ydot, thetadot) [m/s, rad/s]",
    ),
    (
        "velocities on minimum-jerk waypoints",
        ('kind = "spline"', 'kind = "waypoints"'),
        "scene.toml:35: key 'motion.velocities': are for kind 'spline' (kind 'waypoints' stops "
        "at each pose)",
    ),
    (
        "unknown kind",
        ('kind = "spline"', 'kind = "splines"'),
        "scene.toml:32: key 'motion.kind': must be one of waypoints, spline, file, paper; got "
        "'splines'",
    ),
    (
        "file without kind file",
        ('kind = "spline"', 'kind = "spline"\nfile = "p.csv"'),
        "scene.toml:33: key 'motion.file': is for kind 'file', not 'spline'; remove it",
    ),
    (
        "kind file without a file",
        ('kind = "spline"', 'kind = "file"'),
        "scene.toml:31: key 'motion.file': missing (required)",
    ),
    (
        "kind file with poses",
        ('kind = "spline"', 'kind = "file"\nfile = "p.csv"'),
        "scene.toml:34: key 'motion.times': must be left out with kind 'file' (the file holds the "
        "poses)",
    ),
    (
        "spline without times",
        ("times = [0.0, 1.0, 2.0, 3.0]\n", ""),
        "scene.toml:31: key 'motion.times': missing (required)",
    ),
]


@pytest.mark.parametrize(
    ("edit", "message"), [c[1:] for c in TOML_CASES], ids=[c[0] for c in TOML_CASES]
)
def test_a_bad_motion_value_names_its_key_and_line(tmp_path, edit, message):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.replace(*edit))
    with pytest.raises(SceneFileError) as e:
        load_scene_toml(path)
    assert str(e.value).startswith(f"{tmp_path}/{message}"), str(e.value)


def test_a_bad_pose_file_is_reported_at_the_scene_key_and_line(tmp_path):
    bad_csv(tmp_path, "0.0, 1.25, 1.0, 0.0\n0.0, 1.2, 1.0, 0.0\n", "poses.csv")
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.split("[motion]")[0] + '[motion]\nkind = "file"\nfile = "poses.csv"\n')
    with pytest.raises(SceneFileError) as e:
        load_scene_toml(path)
    assert str(e.value) == (
        f"{path}:33: key 'motion.file': motion file {tmp_path / 'poses.csv'}, line 2, column 't': "
        "time 0 s is less than 1e-06 s after the previous 0 s; times must increase (sort the "
        "samples and drop repeated times)"
    )
    assert isinstance(e.value.__cause__, MotionFileError)


def test_the_paper_scene_follows_a_spline_and_converges():
    """Closed loop (Mode A, adaptive) along the spline of SCENE, from the offset start of 4.7."""
    scene = build_scene(parse_scene_toml(SCENE))
    arrays = scene_experiment(scene, ExperimentConfig(duration=4.0)).run().arrays
    position, orientation = object_errors(arrays)
    late = arrays["t"] > 3.0
    assert position[0] > 0.04
    assert position[late].max() < 2e-4 and orientation[-1] < 1e-3
    assert arrays["residual.position"].max() < 1e-6


def test_check_accepts_the_panda_pair_along_a_spline_with_velocities():
    motion = panda_pair_scene().motion
    velocities = ((0.0,) * 6, (0.02, 0.0, 0.0, 0.0, 0.0, 0.1), (0.0,) * 6)
    spec = replace(panda_pair_scene(), motion=replace(motion, kind="spline", velocities=velocities))
    report = check_scene(spec)
    assert "desired path 0-3 s (81 samples): reachable, not singular" in report


@pytest.mark.slow
def test_the_panda_pair_follows_a_spline_and_its_errors_decay():
    motion = panda_pair_scene().motion
    scene = build_scene(replace(panda_pair_scene(), motion=replace(motion, kind="spline")))
    arrays = scene_experiment(scene, ExperimentConfig(duration=5.0)).run().arrays
    position, orientation = object_errors(arrays)
    assert position[-1] < 1e-3 and orientation[-1] < 1e-3
    assert position[-1] < 0.1 * position.max()


@pytest.mark.parametrize("angle", [0.0, 1e-6, 5e-3, 2e-2, 1.0, 3.0])
def test_the_rate_of_the_right_jacobian_matches_finite_differences(angle):
    """(d/dt J_r(phi)) phi' against central differences of Jexp3, across the series' switch."""
    rng = np.random.default_rng(11)
    axis = rng.normal(size=3)
    phi, u = angle * axis / np.linalg.norm(axis), rng.normal(size=3)
    h = 1e-6
    expected = (pin.Jexp3(phi + h * u) - pin.Jexp3(phi - h * u)) @ u / (2 * h)
    np.testing.assert_allclose(jexp3_rate(phi, u), expected, atol=1e-8)


numbers = st.one_of(st.floats(), st.floats(-2.0, 2.0), st.sampled_from([0.0, 1e300, -1e-300]))
rows = st.lists(st.lists(numbers, min_size=2, max_size=4).map(tuple), max_size=4).map(tuple)


@settings(
    max_examples=80, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    times=st.lists(numbers, min_size=1, max_size=4).map(tuple),
    poses=rows,
    velocities=rows,
)
def test_random_spline_motions_meet_our_errors_or_pass_their_poses(paper, times, poses, velocities):
    """A random kind = "spline" motion: a typed error, or a curve through every pose."""
    motion = replace(paper_scene().motion, kind="spline", times=times, poses=poses)
    spec = replace(paper_scene(), motion=replace(motion, velocities=velocities))
    try:
        trajectory = motion_trajectory(build_scene(spec))
    except CoopPinError:
        return
    for t, pose in zip(times, poses, strict=True):
        np.testing.assert_allclose(trajectory(t).pose, pose, rtol=1e-9, atol=1e-9)


def test_a_pose_file_with_too_many_samples_is_refused_before_it_is_read(tmp_path, monkeypatch):
    """The NPZ header's length, or the CSV's lines up to the limit: never the whole file."""
    import coop_pin.scene.pose_file as pose_file

    monkeypatch.setattr(pose_file, "MAX_SAMPLES", 10)
    t = np.arange(11) * 0.1
    np.savez(tmp_path / "p.npz", t=t, poses=np.zeros((11, 3)))

    def unread(self, key):
        raise AssertionError(f"array {key} was read")

    monkeypatch.setattr(np.lib.npyio.NpzFile, "__getitem__", unread)
    with pytest.raises(
        MotionFileError, match=r"p\.npz, t: has 11 samples; a motion takes at most 10"
    ):
        read_pose_file(tmp_path / "p.npz", "planar")
    lines = "".join(f"{k * 0.1},0,0,0\n" for k in range(1000))
    (tmp_path / "p.csv").write_text(lines)
    with pytest.raises(MotionFileError, match=r"p\.csv, line 11: has more than 10 samples"):
        read_pose_file(tmp_path / "p.csv", "planar")


def test_a_npy_named_npz_is_refused_in_one_line(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros((3, 4)))
    (tmp_path / "a.npy").rename(tmp_path / "a.npz")
    with pytest.raises(MotionFileError, match=r"it holds one array, not named arrays \(a \.npy"):
        read_pose_file(tmp_path / "a.npz", "planar")
