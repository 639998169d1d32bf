"""One schema: each setting declared once, and every part of the package reads the declaration.

The scene file's reader and writer, the checks of a spec built in Python, `--set` and sweep
names, and the reference page all come from the `setting` on each spec field
(`coop_pin.schema`); `[run]` and `[sensors]` put every setting of a run in the file.
"""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from coop_pin import build_scene, read_run
from coop_pin.app.cli import main
from coop_pin.app.settings import check_point, parameters, parse_setting
from coop_pin.errors import SceneError, SceneFileError, SweepError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.experiments.config import OVERRIDES
from coop_pin.experiments.effective import effective_spec
from coop_pin.scene import builtin_scene, parse_scene_toml
from coop_pin.scene.spec import SETTING_NAMES, SETTING_TABLES, RunSpec, SensorConfig
from coop_pin.scene.toml import scene_toml
from coop_pin.schema import default_of, settings_of

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs"))
import hooks  # noqa: E402  (the docs site's generator: the scene reference page)

RUN_TABLES = """
[run]
duration = 0.2
baseline = "no_adaptation"

[sensors]
force_noise = 0.02
seed = 7

[plant]
torque_limits = false
"""


def _paper_text(extra: str = "") -> str:
    """The paper scene as a file without its `[run]`, `[sensors]`, `[plant]`, with `extra`."""
    blocks = scene_toml(builtin_scene("paper")).split("\n\n")
    kept = [b for b in blocks if not b.startswith(("[run]", "[sensors]", "[plant]"))]
    return "\n\n".join(kept) + extra


def _default_text(name: str) -> str:
    """A setting's default as `--set` writes it (a list as A,B,C)."""
    table, _, key = name.partition(".")
    value = getattr(getattr(builtin_scene("paper"), table), key)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return ",".join(repr(v) for v in value) if value else "none"
    return "none" if value in (None, "") else str(value)


def test_every_declared_setting_is_read_written_settable_and_documented():
    reference = hooks.scene_reference()
    names = parameters()
    for table, cls in SETTING_TABLES.items():
        assert f"### [{table}]" in reference
        for f, setting in settings_of(cls):
            name = f"{table}.{f.name}"
            assert f"| `{f.name}` |" in reference, name
            assert setting.doc and setting.doc in reference.replace("\\|", "|"), name
            if table == "tracking":  # the verdict's tolerances: the file's, not a run setting
                continue
            assert name in names, name
            assert name in OVERRIDES or table == "sensors", name
            text = _default_text(name)
            if text != "none":  # a value given is parsed and checked by its declaration
                value = parse_setting(name, text)
                assert value == pytest.approx(default_of(f)), name
    assert set(SETTING_NAMES) >= {n for n in names if "." in n and not n.startswith("gains.")}


def test_the_file_holds_every_setting_of_a_run_and_the_config_overrides_it():
    spec = parse_scene_toml(_paper_text(RUN_TABLES))
    assert spec.run == RunSpec(duration=0.2, baseline="no_adaptation")
    assert spec.sensors == SensorConfig(force_noise=0.02, seed=7)
    experiment = scene_experiment(build_scene(spec), ExperimentConfig())
    config = experiment.config
    assert config.run.duration == 0.2 and config.run.baseline == "no_adaptation"
    assert config.plant.sensor_settings == SensorConfig(force_noise=0.02, seed=7)
    assert config.plant.limited is False
    assert not np.any(experiment.controllers[0].gains.Gamma)  # the baseline reached the law
    result = experiment.run()
    assert result.arrays["t"][-1] == pytest.approx(0.2)
    # a config's value wins over the file's; the file's stands where the config leaves None
    shorter = scene_experiment(build_scene(spec), ExperimentConfig(duration=0.1)).config
    assert shorter.run.duration == 0.1 and shorter.run.baseline == "no_adaptation"
    seeded = check_point({"sensors.seed": 3}, ExperimentConfig(), spec)
    assert seeded.plant.sensor_settings == SensorConfig(force_noise=0.02, seed=3)


def test_run_uses_the_files_duration_and_its_options_override_it(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(_paper_text(RUN_TABLES))
    assert main(["run", str(scene), "--out", str(tmp_path / "a"), "--no-plots", "--quiet"]) == 0
    assert read_run(tmp_path / "a")[0]["t"][-1] == pytest.approx(0.2)
    meta = json.loads((tmp_path / "a" / "metadata.json").read_text())
    assert meta["sensors"]["seed"] == 7 and meta["torque_limits"] is False
    args = ["run", str(scene), "--no-plots", "--quiet", "--duration", "0.1", "--seed", "2"]
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    assert read_run(tmp_path / "b")[0]["t"][-1] == pytest.approx(0.1)
    assert json.loads((tmp_path / "b" / "metadata.json").read_text())["sensors"]["seed"] == 2
    assert main([*args, "--out", str(tmp_path / "c"), "--set", "run.duration=0.3"]) == 2
    error = capsys.readouterr().err
    assert "--duration and --set run.duration set the same thing; give it once" in error


def test_describe_toml_writes_every_table_and_reads_back_to_the_same_run(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(_paper_text(RUN_TABLES))
    assert main(["describe", str(scene), "--toml", "--set", "sensors.encoder_noise=1e-4"]) == 0
    written = capsys.readouterr().out
    for header in ("[run]", "[sensors]", "[plant]", "[control]", "[uncertainty]", "[tracking]"):
        assert f"\n{header}\n" in written, header
    again = parse_scene_toml(written, tmp_path / "again.toml")
    assert again.sensors == SensorConfig(encoder_noise=1e-4, force_noise=0.02, seed=7)
    assert again.plant.torque_limits is False and again.run.baseline == "no_adaptation"
    first = scene_experiment(build_scene(again), ExperimentConfig(duration=0.01))
    second = scene_experiment(build_scene(effective_spec(first)), ExperimentConfig(duration=0.01))
    assert first.config == second.config


@pytest.mark.parametrize(
    ("table", "line", "key", "problem"),
    [
        ('[run]\nmode = "C"', 2, "run.mode", "must be one of A, B; got 'C'"),
        ("[run]\nduration = -1.0", 2, "run.duration", "must be > 0 and <= 3600 [s], got -1.0"),
        ('[run]\nsimulator = "mujoco"\nloop = "continuous"', 2, "run.simulator", "MuJoCo plant"),
        ("[sensors]\nseed = 1.5", 2, "sensors.seed", "must be an integer >= 0, got 1.5"),
        (
            "[sensors]\nforce_noise = -0.1",
            2,
            "sensors.force_noise",
            "must be >= 0 and <= 1e+06 [N]",
        ),  # fmt: skip
        ("[plant]\ntorque_limits = 1", 2, "plant.torque_limits", "must be true or false, got 1"),
        ("[run]\nspeed = 2.0", 2, "run.speed", "unknown key; known keys: adaptation_gain_scale"),
    ],
)
def test_a_bad_run_setting_in_the_file_names_its_key_and_line(tmp_path, table, line, key, problem):
    text = _paper_text()
    before = text.count("\n") + 1  # the added table starts on the line after the text
    with pytest.raises(SceneFileError) as e:
        parse_scene_toml(text + "\n" + table + "\n", tmp_path / "scene.toml")
    message = str(e.value)
    assert message.startswith(f"{tmp_path}/scene.toml:{before + line}: key '{key}': "), message
    assert problem in message, message


def test_a_spec_built_in_python_is_checked_by_the_same_declarations():
    paper = builtin_scene("paper")
    for bad, expected in (
        (dataclasses.replace(paper, run=RunSpec(duration=0.0)), "run.duration: must be > 0 and"),
        (dataclasses.replace(paper, run=RunSpec(loop="fast")), "run.loop: must be one of"),
    ):
        with pytest.raises(SceneError, match=expected.replace("[", r"\[").replace("]", r"\]")):
            build_scene(bad)
    with pytest.raises(SceneError, match="SensorConfig.encoder_noise: must be a finite number"):
        SensorConfig(encoder_noise=np.nan)
    with pytest.raises(SceneError, match="ExperimentConfig.mode: must be one of A, B; got 'C'"):
        ExperimentConfig(mode="C")
    with pytest.raises(SweepError, match="run.mode: must be one of A, B"):
        parse_setting("run.mode", "C")
    with pytest.raises(SweepError, match="'run' is a table; set its keys: run.duration, run.mode"):
        parse_setting("run", "1")


def test_a_setting_of_an_unknown_kind_is_refused_where_it_is_declared():
    from coop_pin.schema import KINDS, setting

    with pytest.raises(ValueError, match="setting kind 'nubmer' unknown; the kinds are"):
        setting(1.0, kind="nubmer", doc="a typo")
    assert "number" in KINDS and "urdf" in KINDS
