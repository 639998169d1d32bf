"""Gains designed by the margin: pairs of example-robot-data arms with no posture and no gains.

Each scene carries the shipped 1 kg box by two welds along the examples' motion (3 s through
three poses). `coop-pin check` must pass it and a 6 s run must converge: over its last second
the object within 2 mm and 5 mrad of its desired pose.
"""

import math

import numpy as np
import pytest

from coop_pin.app.cli import main
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.experiments.design import RESERVE, design_basis, experiment_margin
from coop_pin.metrics import object_errors
from coop_pin.scene import build_scene, load_scene_spec

PI = math.pi
# arm: (grasp frame, locked joints, base distance from the box's centre [m], tool rpy, tool xyz
# [m]). The distances and tools keep the arms clear of the box and of each other along the
# motion (`check` walks it): the UR3 at 0.35 m put its forearm through the box, the UR10s at
# 0.45 m their wrists into each other; the Kinova's hand points along its end-effector frame's
# x (tool z along it), and the Z1 holds 10 cm out from its flange. The bravo7 pair is left out: its
# forearm (link4) passes through the box along this motion at every base distance and tool tried
# (0.25-0.36 m, tools turned and offset), and the motion is past its 0.5 rad/s joint limits
# (tests/test_collisions.py finds it clear postures at the start).
ARMS = {
    "panda": ("panda_hand_tcp", ["panda_finger_joint1", "panda_finger_joint2"], 0.55, None, None),
    "ur3": ("tool0", [], 0.45, None, None),
    "ur5": ("tool0", [], 0.45, None, None),
    "ur10": ("tool0", [], 0.6, None, None),
    "xarm7": ("link_eef", [], 0.45, None, None),
    "kinova": ("j2s6s200_end_effector", [], 0.35, (PI / 2, PI / 2, 0.0), None),
    "z1": ("link06", ["jointGripper"], 0.45, (0.0, PI, PI), (0.1, 0.0, 0.0)),
    "bravo7_no_ee": ("end_effector_ball", [], 0.3, (0.0, 0.0, PI / 2), None),
}
MIXED = (("panda", "ur5"), ("kinova", "xarm7"))


MOTION = """
[motion]
times = [0.0, 1.5, 3.0]
poses = [
    [0.0, 0.0, 0.4, 0.0, 0.0, 0.0],
    [0.05, 0.05, 0.45, 0.0, 0.0, 0.15],
    [-0.03, -0.05, 0.42, 0.1, 0.0, -0.1],
]
internal_force = 10.0
"""


def robot_toml(name: str, arm: str, x: float, tool_rpy: tuple | None = None) -> str:
    """An arm of `ARMS` with its base at x [m] on the world's x axis, facing the box's centre
    (its own tool rpy unless `tool_rpy` is given)."""
    frame, locked, _, tool, offset = ARMS[arm]
    lines = [
        "[[robots]]",
        f'name = "{name}"',
        f'urdf = "{arm}"',
        f'grasp_frame = "{frame}"',
        f"base_position = [{x!r}, 0.0, 0.0]",
        "locked_joints = [" + ", ".join(f'"{j}"' for j in locked) + "]",
    ]
    if x > 0:
        lines.append(f"base_rpy = [0.0, 0.0, {PI!r}]")
    tool = tool_rpy or tool
    if tool is not None:
        lines.append("tool_rpy = [" + ", ".join(repr(a) for a in tool) + "]")
    if offset is not None:
        lines.append("tool_xyz = [" + ", ".join(repr(a) for a in offset) + "]")
    return "\n".join(lines)


def pair_toml(left: str, right: str) -> str:
    """Two arms facing each other across the box, welded to its two grasp frames."""
    return "\n\n".join([
        f'name = "{left}_{right}"',
        '[object]\nurdf = "box"\nroot_joint = "free"\nposition = [0.0, 0.0, 0.4]',
        robot_toml("left", left, -ARMS[left][2]),
        robot_toml("right", right, ARMS[right][2]),
        '[[grasps]]\nrobot = "left"\nobject_frame = "grasp_1"\ntype = "weld"',
        '[[grasps]]\nrobot = "right"\nobject_frame = "grasp_2"\ntype = "weld"',
        MOTION,
    ])  # fmt: skip


PAIRS = [(arm, arm) for arm in ARMS if arm != "bravo7_no_ee"] + list(MIXED)


@pytest.mark.parametrize(("left", "right"), PAIRS, ids=[f"{a}-{b}" for a, b in PAIRS])
def test_a_pair_with_no_posture_and_no_gains_passes_check_and_converges(
    left, right, tmp_path, capsys
):
    path = tmp_path / f"{left}_{right}.toml"
    path.write_text(pair_toml(left, right))
    assert main(["check", str(path)]) == 0, capsys.readouterr().err
    assert "sampled-loop margin" in capsys.readouterr().out
    scene = build_scene(load_scene_spec(str(path)))
    result = scene_experiment(scene, ExperimentConfig(duration=6.0)).run()
    assert result.status == "completed", result.message
    position, orientation = object_errors(result.arrays)
    late = result.arrays["t"] >= result.arrays["t"][-1] - 1.0
    assert position[late].max() < 2e-3 and orientation[late].max() < 5e-3, (
        position[late].max(),
        orientation[late].max(),
    )


def test_the_design_changes_the_gain_that_limits_a_loop_and_holds_it_with_the_reserve(tmp_path):
    """The z1 pair: the policy's own gains lose its observer modes; the design mends them."""
    path = tmp_path / "z1.toml"
    path.write_text(pair_toml("z1", "z1"))
    scene = build_scene(load_scene_spec(str(path)))
    policy = scene_experiment(scene, ExperimentConfig(duration=0.1, gain_design=False))
    margin = experiment_margin(policy)
    assert not margin.stable and margin.worst.mode.part == "observer"
    designed = scene_experiment(scene, ExperimentConfig(duration=0.1))
    assert designed.design and not designed.config.gains  # what the design changed, apart
    assert experiment_margin(designed).stable
    period = designed.config.period
    assert experiment_margin(designed, period=RESERVE * period).stable
    # the design is what the margin depends on, not the run's length, seed or initial estimate
    other = scene_experiment(scene, ExperimentConfig(duration=3.0, parameter_scale=1.2))
    assert design_basis(other.config) == design_basis(designed.config)
    assert other.design == designed.design
    # its baselines and Mode B run the same gains
    for settings in ({"baseline": "no_adaptation"}, {"mode": "B"}):
        assert scene_experiment(scene, ExperimentConfig(duration=0.1, **settings)).design == (
            designed.design
        )


def test_given_gains_are_not_designed_and_check_refuses_what_the_loop_cannot_hold(tmp_path, capsys):
    path = tmp_path / "z1.toml"
    path.write_text(pair_toml("z1", "z1"))
    scene = build_scene(load_scene_spec(str(path)))
    given = scene_experiment(scene, ExperimentConfig(duration=0.1, gains={"ell": 100.0}))
    assert given.config.gains == {"ell": 100.0}
    assert main(["check", str(path), "--set", "gains.ell=100"]) == 2
    assert "cannot hold these gains" in capsys.readouterr().err


def test_tune_prints_gains_that_hold_and_track(tmp_path, capsys):
    assert main(["tune", "paper", "--set", "gains.ell=10", "--duration", "3", "--rounds", "1"]) == 0
    out = capsys.readouterr().out
    assert "[gains]" in out and "hold the loop at T and 2 T" in out
    gains = dict(
        (key.strip(), float(value))
        for key, value in (
            line.split("=")
            for line in out.split("[gains]")[1].splitlines()
            if "=" in line and not line.startswith("#")
        )
    )
    assert gains["ell"] != 10.0
    experiment = scene_experiment(
        build_scene(load_scene_spec("paper")), ExperimentConfig(duration=0.1, gains=gains)
    )
    assert experiment_margin(experiment).stable


def test_describe_toml_shows_the_margin_beside_the_gains(capsys):
    assert main(["describe", "panda_pair", "--toml"]) == 0
    out = capsys.readouterr().out
    header = [line for line in out.splitlines() if line.startswith("# ")]
    headline = "of the default gains (they hold"
    assert any(h.startswith("# sampled-loop margin (") and headline in h for h in header)
    assert any(h.startswith("# left: holds: its least stable mode changes by") for h in header)
    assert np.isfinite(float(out.split("changes by ")[1].split()[0]))


@pytest.mark.parametrize("found", [{}, {"robot1.ell": 90.0}, {"ell": 90.0}])
def test_tune_says_when_the_scenes_own_gains_stay(found, monkeypatch, capsys):
    """The search itself is stubbed: what is printed for what it found, nothing or overrides."""
    import dataclasses

    import coop_pin.experiments.design as design

    real = design.tune

    def stub(experiment, **kwargs):
        kwargs["rounds"] = 0  # no candidate: the experiment's own gains, evaluated once
        return dataclasses.replace(real(experiment, **kwargs), gains=dict(found))

    monkeypatch.setattr(design, "tune", stub)
    assert main(["tune", "paper", "--duration", "0.5"]) == 0
    before, table = capsys.readouterr().out.split("[gains]")
    assert ("no candidate did better than the scene's own gains: keep them" in before) == (
        not found
    )
    assert ("ell = 90.0" in table.splitlines()) == ("ell" in found)
    assert ("gains = { ell = 90.0 }" in table) == ("robot1.ell" in found)


def test_tune_scales_each_gain_from_the_start_so_a_move_back_is_the_start_again():
    """3 then 1/3, rounded each time, gave 99.99 for 100: the powers of 3 apply to the start."""
    from coop_pin.experiments.design import _powers_of_three, _scaled

    experiment = paper_experiment(ExperimentConfig(duration=0.1))
    start = {"ell": 100.0, "K_scale": 1.0}
    assert _scaled(experiment, _scaled(experiment, start, "ell", 1 / 3), "ell", 3.0)["ell"] == 99.99
    assert _powers_of_three(experiment, start, {"ell": -1})["ell"] == 33.33  # 4 digits, as printed
    assert _powers_of_three(experiment, start, {"ell": 0, "K_scale": 0}) == start
    both = _powers_of_three(experiment, start, {"ell": 1, "K_scale": -1})
    assert both == {"ell": 300.0, "K_scale": 0.3333}
