"""Nothing silently wrong: what `check` refuses `run` refuses, and a run records what it ran.

Each case is one a hostile tester found running to "completed" (or diverging at t = 0) while
its scene could not be right: grasps that cannot carry the motion, grasps that do not close off
a planar scene's plane, a start offset of the wrong size or silently unused, poses given to a
trajectory that ignores them, a saturation reported where no torque was clipped.
"""

import json
import re

import numpy as np
import pytest

import coop_pin as cp
from coop_pin.app.cli import main
from coop_pin.errors import SceneError, SceneFileError
from coop_pin.metrics import saturation_metrics
from coop_pin.scene import builtin_scene, parse_scene_toml
from coop_pin.scene.toml import scene_toml


def _file(tmp_path, name: str, edit) -> str:
    """A built-in scene as a file, edited: its path."""
    path = tmp_path / f"{name}.toml"
    path.write_text(edit(scene_toml(builtin_scene(name))))
    return str(path)


def _roll_on_point_grasps(text: str) -> str:
    """The Panda pair on point grasps, rolling the box about the line through them."""
    text = text.replace('type = "weld"', 'type = "point"')
    text = re.sub(r"^times = .*$", "times = [0.0, 2.0]", text, flags=re.M)
    roll = "[[0.0, 0.0, 0.4, 0.0, 0.0, 0.0], [0.0, 0.0, 0.4, 0.2, 0.0, 0.0]]"
    return re.sub(r"^poses = .*$", f"poses = {roll}", text, flags=re.M)


def _tool_above_the_plane(text: str) -> str:
    """The paper scene with robot1's tool 5 cm above the plane the bar moves in."""
    return text.replace("tool_xyz = [0.0, 0.0, 0.0]", "tool_xyz = [0.0, 0.0, 0.05]", 1)


def _one_robot(text: str) -> str:
    """The paper scene without robot2 (and its grasp): one point grasp cannot turn the bar."""
    robots = text.split("[[robots]]")
    text = "[[robots]]".join(robots[:2]) + text[text.index("[[grasps]]") :]
    grasps = text.split("[[grasps]]")
    text = "[[grasps]]".join(grasps[:2]) + text[text.index("[motion]") :]
    return text.replace("align_offsets = [0.0, 3.141592653589793]", "align_offsets = [0.0]")


UNBALANCED = "the grasps cannot move the object along its motion"
OPEN = "the point grasp of robot 'robot1' does not close at the start: its frames are 0.05 m"


@pytest.mark.parametrize(
    ("name", "edit", "refusal"),
    [
        ("panda_pair", _roll_on_point_grasps, UNBALANCED),
        ("paper", _tool_above_the_plane, OPEN),
        ("paper", _one_robot, UNBALANCED),
    ],
)
def test_run_refuses_what_check_refuses_unless_forced(tmp_path, capsys, name, edit, refusal):
    scene = _file(tmp_path, name, edit)
    assert main(["check", scene]) == 2
    checked = capsys.readouterr().err
    assert refusal in checked
    out = tmp_path / "run"
    assert (
        main(["run", scene, "--duration", "0.05", "--no-plots", "--quiet", "--out", str(out)]) == 2
    )
    assert capsys.readouterr().err == checked  # the same one line, and nothing ran
    assert not out.exists()
    forced = ["run", scene, "--duration", "0.05", "--no-plots", "--quiet", "--out", str(out)]
    assert main([*forced, "--force"]) in (0, 1, 3)
    assert "running it anyway (--force)" in capsys.readouterr().err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["check"].startswith("refused, run with --force: ") and refusal in meta["check"]


def test_a_scene_check_passes_is_recorded_as_passed(tmp_path):
    out = tmp_path / "run"
    assert (
        main(["run", "paper", "--duration", "0.05", "--no-plots", "--quiet", "--out", str(out)])
        == 0
    )
    assert json.loads((out / "metadata.json").read_text())["check"] == "passed"


def test_a_free_objects_start_offset_is_applied_and_recorded(tmp_path):
    import pinocchio as pin

    offset = (0.01, 0.0, 0.02, 0.0, 0.0, 0.03)
    experiment = cp.experiment("panda_pair", object_offset=offset, duration=0.05)
    nq = experiment.scene.object.model.nq
    start = pin.XYZQUATToSE3(experiment.initial_state[0][-nq:])
    desired = pin.XYZQUATToSE3(experiment.desired.object_motion(0.0).q)
    np.testing.assert_allclose(start.translation - desired.translation, offset[:3], atol=1e-12)
    turned = pin.rpy.matrixToRpy(start.rotation @ desired.rotation.T)
    np.testing.assert_allclose(turned, offset[3:], atol=1e-12)
    assert experiment.config.object_offset == offset
    written = parse_scene_toml(scene_toml(cp.experiment("panda_pair").scene.spec))
    assert written.uncertainty.object_offset == ()  # none given: a free object starts on its pose
    out = tmp_path / "run"
    cp.run_experiment(experiment, out, plots=False)
    assert json.loads((out / "metadata.json").read_text())["object_offset"] == list(offset)


def test_the_start_offset_recorded_is_the_one_applied():
    assert cp.experiment("paper").config.object_offset == (0.03, -0.03, 0.05)  # Section V's
    assert cp.experiment("panda_pair").config.object_offset == ()  # starts on its pose
    assert cp.experiment("paper", mode="B").config.object_offset == ()  # its path prescribed


@pytest.mark.parametrize(
    ("name", "offset", "expected"),
    [
        ("panda_pair", "0.03", "a free object's start error is 6 numbers (x, y, z, roll, pitch"),
        ("panda_pair", "0.03, 0.0, 0.05", "a free object's start error is 6 numbers"),
        ("paper", "0.03", "a planar object's start error is 3 numbers (x, y, theta)"),
    ],
)
def test_a_start_offset_of_the_wrong_size_is_refused_at_its_line(tmp_path, name, offset, expected):
    def edit(text):
        return re.sub(r"^object_offset = .*$", f"object_offset = [{offset}]", text, flags=re.M)

    text = scene_toml(builtin_scene(name))
    if "object_offset" not in text:
        text = text.replace("[uncertainty]\n", "[uncertainty]\nobject_offset = []\n")
    path = tmp_path / "s.toml"
    path.write_text(edit(text))
    with pytest.raises(SceneFileError, match=re.escape(expected)) as e:
        cp.load_scene_spec(str(path))
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1) if "object_offset" in t)
    assert f"s.toml:{line}: key 'uncertainty.object_offset'" in str(e.value)
    with pytest.raises(SceneError, match=re.escape(expected)):
        cp.experiment(name, object_offset=tuple(float(x) for x in offset.split(",")))


def test_the_papers_trajectory_takes_no_poses_and_no_free_object(tmp_path):
    text = scene_toml(builtin_scene("paper")).replace(
        'kind = "paper"', 'kind = "paper"\ntimes = [0.0, 1.0]'
    )
    with pytest.raises(
        SceneFileError, match="key 'motion.times': must be left out with kind 'paper'"
    ):
        parse_scene_toml(text, tmp_path / "s.toml")
    free = re.sub(r"^(times|poses) = .*\n", "", scene_toml(builtin_scene("panda_pair")), flags=re.M)
    free = free.replace('kind = "waypoints"', 'kind = "paper"')
    with pytest.raises(SceneFileError, match="key 'motion.kind': 'paper' is Section V's planar"):
        parse_scene_toml(free, tmp_path / "s.toml")


def test_saturation_counts_clipped_torques_not_rounding():
    t = np.arange(5) * 1e-3
    tau = np.array([[10.0, -3.0]] * 5)
    rounded = {"t": t, "r.tau": tau, "r.tau_applied": tau + 7e-15}  # the continuous loop's logs
    assert saturation_metrics(rounded, "r")["saturated_fraction"] == 0.0
    clipped = tau.copy()
    clipped[1:3, 0] = 5.0  # clipped at a 5 N m limit at two samples
    fraction = saturation_metrics({"t": t, "r.tau": tau, "r.tau_applied": clipped}, "r")
    assert fraction["saturated_fraction"] == pytest.approx(0.4)


def _welds(text: str) -> str:
    """The paper scene on weld grasps (3 axes each), its redundant joints held."""
    return text.replace('type = "point"', 'type = "weld"').replace(
        'redundancy = "align"', 'redundancy = "hold"'
    )


def test_the_papers_literal_forces_need_its_point_grasps(tmp_path, capsys):
    """The paper's lambda_d = 40 [cos; sin] is 2 numbers a grasp: on weld grasps (3 axes) it is
    refused in one line, and the paper's trajectory on welds without it is weighed, not a
    traceback of the literal forces' line of `check` (a matmul of mismatched sizes before)."""
    literal = _file(tmp_path, "paper", lambda t: _welds(t).replace(
        "literal_forces = false", "literal_forces = true"))  # fmt: skip
    assert main(["check", literal]) == 2
    assert capsys.readouterr().err == (
        "coop-pin: error: scene 'paper': literal_forces = true is the paper's force 40 [cos; sin] "
        "th_d on each point grasp of a planar scene (2 axes); these grasps have [3, 3] axes: "
        "leave literal_forces out\n"
    )
    from coop_pin.app.checks import refusals
    from coop_pin.experiments import ExperimentConfig, scene_experiment
    from coop_pin.scene import build_scene, load_scene_spec

    welds = build_scene(load_scene_spec(_file(tmp_path, "paper", _welds)))
    lines, _ = refusals(scene_experiment(welds, ExperimentConfig(duration=0.1)))
    assert any("object residual" in line and "consistent" in line for line in lines)
    assert not any("literal" in line for line in lines)  # no 2-number force to weigh


def test_align_on_a_robot_without_a_redundant_joint_names_the_fix(tmp_path, capsys):
    weld = _file(tmp_path, "paper", lambda t: t.replace('type = "point"', 'type = "weld"'))
    assert main(["check", weld]) == 2
    assert capsys.readouterr().err == (
        'coop-pin: error: [motion] redundancy = "align" needs a planar scene whose robots each '
        "have one joint more than their grasp's axes; robot 'robot1' has 3 joints for 3 axes: "
        'use redundancy = "hold"\n'
    )
