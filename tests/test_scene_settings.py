"""Gains and uncertainty in the scene file, `--set` on the command line, `describe --toml`."""

from dataclasses import replace

import numpy as np
import pytest

from coop_pin import build_scene, read_run
from coop_pin.app.cli import main
from coop_pin.control.gains import GainError
from coop_pin.errors import SceneFileError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.experiments.effective import effective_spec
from coop_pin.scene import UncertaintySpec, builtin_scene, load_scene_toml
from coop_pin.scene.toml import parse_scene_toml, scene_toml

FILE_SETTINGS = """
[gains]
ell = 60.0
K_scale = 0.5

[uncertainty]
parameter_scale = 1.0
redundant_offset = 0.02
"""
SAME_CONFIG = {
    "gains": {"ell": 60.0, "K_scale": 0.5, "robot1.gamma": 0.05},
    "parameter_scale": 1.0,
    "redundant_offset": 0.02,
}


def _paper_text() -> str:
    """The paper scene as a file, without its [gains] and [uncertainty] tables."""
    blocks = scene_toml(builtin_scene("paper")).split("\n\n")
    kept = [b for b in blocks if not b.startswith(("[gains]", "[uncertainty]"))]
    return "\n\n".join(kept)


def _with_robot_gain(text: str) -> str:
    """robot1 (the first [[robots]]) gets gains = { gamma = 0.05 } of its own."""
    head, tail = text.split("[[robots]]\n", 1)
    return head + "[[robots]]\ngains = { gamma = 0.05 }\n" + tail


def _arrays(spec, config):
    return scene_experiment(build_scene(spec), config).run().arrays


def test_file_tables_change_the_run_exactly_as_the_matching_config():
    paper = builtin_scene("paper")
    from_file = parse_scene_toml(_with_robot_gain(_paper_text()) + FILE_SETTINGS)
    assert from_file.gains == {"ell": 60.0, "K_scale": 0.5}
    assert from_file.robots[0].gains == {"gamma": 0.05}
    duration = ExperimentConfig(duration=0.2)
    by_file = _arrays(from_file, duration)
    by_config = _arrays(paper, replace(duration, **SAME_CONFIG))
    default = _arrays(paper, duration)
    for key in ("object.pose", "robot1.tau", "robot2.tau", "robot1.wrench"):
        np.testing.assert_array_equal(by_file[key], by_config[key], err_msg=key)
    assert np.abs(by_file["robot1.tau"] - default["robot1.tau"]).max() > 1e-3  # they did change


def test_k_scale_multiplies_the_policy_gain_and_a_robot_override_wins():
    scene = build_scene(builtin_scene("panda_pair"))
    base = scene_experiment(scene, ExperimentConfig(duration=0.01)).laws()
    gains = {"K_scale": 2.0, "right.K_scale": 3.0, "right.ell": 70.0}
    scaled = scene_experiment(scene, ExperimentConfig(duration=0.01, gains=gains)).laws()
    np.testing.assert_allclose(scaled[0].gains.K, 2.0 * base[0].gains.K, rtol=1e-14)
    np.testing.assert_allclose(scaled[1].gains.K, 3.0 * base[1].gains.K, rtol=1e-14)
    assert (scaled[0].gains.ell, scaled[1].gains.ell) == (base[0].gains.ell, 70.0)


def test_a_config_value_wins_over_the_scene_file():
    spec = replace(builtin_scene("paper"), uncertainty=UncertaintySpec(parameter_scale=1.2))
    scene = build_scene(spec)
    from_scene = scene_experiment(scene, ExperimentConfig(duration=0.01))
    explicit = scene_experiment(scene, ExperimentConfig(duration=0.01, parameter_scale=1.0))
    assert from_scene.config.parameter_scale == 1.2
    assert explicit.config.parameter_scale == 1.0


def test_set_on_the_command_line_equals_the_config_and_is_recorded(tmp_path):
    out = tmp_path / "run"
    argv = ["run", "paper", "--duration", "0.2", "--no-plots", "--quiet", "--out", str(out)]
    sets = ["--set", "gains.ell=60", "--set", "uncertainty.parameter_scale=1.0"]
    assert main(argv + sets) == 0
    config = ExperimentConfig(duration=0.2, gains={"ell": 60.0}, parameter_scale=1.0)
    expected = _arrays(builtin_scene("paper"), config)
    arrays, metadata, _ = read_run(out)
    for key in ("object.pose", "robot1.tau", "robot2.wrench"):
        np.testing.assert_array_equal(arrays[key], expected[key], err_msg=key)
    assert metadata["gain_overrides"] == {"ell": 60.0}
    assert metadata["uncertainty"]["parameter_scale"] == 1.0
    assert metadata["uncertainty"]["object_offset"] == [0.03, -0.03, 0.05]  # defaults recorded
    assert metadata["robots"][0]["gains"]["ell"] == 60.0


def test_set_refuses_an_unknown_name_and_a_robot_that_is_not_there(capsys):
    assert main(["run", "paper", "--set", "gains.KK=1", "--quiet"]) == 2
    assert "--set gains.KK=1: setting 'gains.KK' unknown" in capsys.readouterr().err
    assert main(["run", "paper", "--set", "gains.left.ell=60", "--quiet"]) == 2
    assert "names robot 'left', which is not in ['robot1', 'robot2']" in capsys.readouterr().err


def test_describe_toml_writes_a_file_that_runs_the_same(tmp_path, capsys):
    assert main(["describe", "examples/scenes/ur5_pair.toml", "--toml"]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "effective.toml"
    path.write_text(text)
    effective = load_scene_toml(path)
    assert all(r.posture is not None and "K" in r.gains for r in effective.robots)
    config = ExperimentConfig(duration=0.3)
    original = _arrays(load_scene_toml("examples/scenes/ur5_pair.toml"), config)
    rerun = _arrays(effective, config)
    for key in ("object.pose", "left.tau", "right.tau", "left.wrench"):
        np.testing.assert_allclose(rerun[key], original[key], atol=1e-9, rtol=0, err_msg=key)


def test_effective_spec_writes_every_gain_of_every_robot():
    experiment = scene_experiment(build_scene(builtin_scene("paper")), ExperimentConfig(0.01))
    spec = effective_spec(experiment)
    for robot, law in zip(spec.robots, experiment.laws(), strict=True):
        assert set(robot.gains) == {"alpha", "beta", "gamma", "Lambda", "ell", "K", "k_f", "Gamma"}
        np.testing.assert_array_equal(np.diag(robot.gains["Gamma"]), law.gains.Gamma)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("[gains]\nkappa = 3.0", "key 'gains.kappa': is unknown; gains are alpha, beta"),
        ("[gains]\nell = 'fast'", "key 'gains.ell': must be a number, a list"),
        ("[uncertainty]\nparameter_scale = -1.0", "key 'uncertainty.parameter_scale': must be > 0"),
        ("[uncertainty]\nseed = 3", "key 'uncertainty.seed': unknown key"),
    ],
)
def test_bad_gains_and_uncertainty_name_the_key_and_line(table, message):
    text = _paper_text() + "\n" + table + "\n"
    line = text.splitlines().index(table.splitlines()[1]) + 1
    with pytest.raises(SceneFileError) as error:
        parse_scene_toml(text, "paper.toml")
    assert f"paper.toml:{line}: {message}" in str(error.value)


def test_a_bad_robot_gain_is_refused_naming_it():
    text = _with_robot_gain(_paper_text()).replace("gamma", "gama")
    with pytest.raises(
        SceneFileError, match=r"robots\[0\]\.gains\.gama': is unknown; gains are alpha"
    ):
        parse_scene_toml(text, "paper.toml")
    with pytest.raises(GainError, match="gain K_scale must be one number >= 0"):
        ExperimentConfig(gains={"K_scale": -1.0})


@pytest.mark.parametrize("text", ["20,25,30", "[20, 25, 30]"])
def test_set_takes_a_gains_diagonal_as_numbers_separated_by_commas(text):
    """`--set gains.K=20,25,30` (or the file's `[20, 25, 30]`) is the diagonal K = diag(20, 25,
    30), as `K = [20, 25, 30]` in a scene file is; it was refused as not a number."""
    from coop_pin.app.cli import _with_sets

    spec = builtin_scene("paper")
    config = _with_sets(ExperimentConfig(duration=0.1), [f"gains.K={text}"], spec)
    assert config.gains["K"] == (20.0, 25.0, 30.0)
    law = scene_experiment(build_scene(spec), config).laws()[0]
    np.testing.assert_array_equal(law.gains.K, np.diag([20.0, 25.0, 30.0]))
