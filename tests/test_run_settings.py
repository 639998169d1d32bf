"""`[plant]` and `[control]` in the scene file, `--set plant.NAME` and `control.period` (issue 26,
item 6): the plant step, integrator, MuJoCo grasp settings and control period reach the run."""

import importlib.util
import json
from dataclasses import replace

import numpy as np
import pytest

from coop_pin import build_scene
from coop_pin.app.cli import main
from coop_pin.app.settings import check_point
from coop_pin.errors import InvalidValue, SceneError, SceneFileError, SweepError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.experiments.effective import effective_spec
from coop_pin.plant.plant import Plant
from coop_pin.scene import ControlSpec, PlantSpec, builtin_scene, paper_scene
from coop_pin.scene.spec import check_sampling
from coop_pin.scene.toml import parse_scene_toml, scene_toml


def _paper_with(tables: str) -> str:
    """The paper scene as a file, without its [plant] and [control] tables, plus `tables`."""
    blocks = scene_toml(builtin_scene("paper")).split("\n\n")
    kept = [b for b in blocks if not b.startswith(("[plant]", "[control]"))]
    return "\n\n".join(kept) + "\n" + tables + "\n"


def test_the_tables_load_and_reach_the_plant_controllers_and_log():
    spec = parse_scene_toml(
        _paper_with('[plant]\ndt = 0.0005\nintegrator = "euler"\n\n[control]\nperiod = 0.002')
    )
    assert spec.plant == PlantSpec(dt=5e-4, integrator="euler")
    assert spec.control == ControlSpec(period=2e-3)
    experiment = scene_experiment(build_scene(spec), ExperimentConfig(duration=0.02))
    assert isinstance(experiment.plant, Plant)
    assert experiment.plant.dt == 5e-4
    assert experiment.plant.config.integrator == "euler"
    assert all(law.dt == 2e-3 for law in experiment.laws())
    times = experiment.run().arrays["t"]
    np.testing.assert_allclose(np.diff(times), 2e-3, rtol=1e-9)
    assert experiment.plant.t == pytest.approx(0.02, rel=1e-12)
    written = effective_spec(experiment)
    assert (written.plant.dt, written.plant.integrator, written.control.period) == (
        5e-4,
        "euler",
        2e-3,
    )
    assert parse_scene_toml(scene_toml(written)).plant == written.plant


def test_a_config_value_wins_over_the_tables():
    spec = parse_scene_toml(_paper_with("[plant]\ndt = 0.0005\n\n[control]\nperiod = 0.002"))
    config = ExperimentConfig(duration=0.01, control_period=1e-3).resolved(spec)
    assert (config.control_period, config.plant.dt) == (1e-3, 5e-4)


def test_set_reaches_the_run_and_metadata_records_it(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "paper", "--duration", "0.02", "--no-plots", "--quiet", "--out", str(out)]
    sets = ["plant.dt=0.0005", "control.period=0.0015", "plant.integrator=euler"]
    assert main([*argv, *(a for s in sets for a in ("--set", s))]) == 0
    capsys.readouterr()
    metadata = json.loads((out / "metadata.json").read_text())
    assert (metadata["plant_step"], metadata["control_period"]) == (5e-4, 1.5e-3)
    assert metadata["integrator"] == "euler"
    assert metadata["mujoco_solref"] is None  # coop-pin's plant


def test_a_period_that_is_not_a_whole_number_of_steps_is_refused_with_the_fix(capsys):
    text = _paper_with("[plant]\ndt = 0.001\n\n[control]\nperiod = 0.0015")
    with pytest.raises(SceneFileError) as e:
        parse_scene_toml(text, "scene.toml")
    line = text.splitlines().index("period = 0.0015") + 1
    assert str(e.value) == (
        f"scene.toml:{line}: key 'control.period': 0.0015 s must be a whole number (>= 1) of "
        "plant steps (plant.dt = 0.001 s), got 1.5 steps; use 0.001 s or 0.002 s, or change "
        "plant.dt"
    )
    with pytest.raises(SceneError, match=r"control_period: 0.001 s must be a whole number"):
        ExperimentConfig(plant=replace(ExperimentConfig().plant, dt=3e-4)).resolved(
            builtin_scene("paper")
        )
    with pytest.raises(InvalidValue, match=r"0.0005 s must be a whole number \(>= 1\)"):
        check_sampling(5e-4, 1e-3)  # shorter than one step
    assert main(["run", "paper", "--no-plots", "--set", "control.period=0.0025"]) == 2
    assert "use 0.002 s or 0.003 s, or change plant.dt" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("lines", "key", "problem"),
    [
        ("dt = 0.0", "plant.dt", "must be >= 1e-06 and <= 0.1 [s]"),
        ("dt = 1.0", "plant.dt", "must be >= 1e-06 and <= 0.1 [s]"),
        ('integrator = "rk5"', "plant.integrator", "rk4"),
        ("mujoco_solref = [0.002]", "plant.mujoco_solref", "a list of 2 finite numbers"),
        ("mujoco_solimp = [0.9, 0.95]", "plant.mujoco_solimp", "a list of 5 finite numbers"),
        ("step = 0.001", "plant.step", "unknown key; known keys: dt, integrator, mujoco_solimp"),
    ],
)
def test_bad_plant_values_name_the_key_and_line(lines, key, problem):
    text = _paper_with("[plant]\n" + lines)
    with pytest.raises(SceneFileError) as e:
        parse_scene_toml(text, "scene.toml")
    line = text.splitlines().index(lines) + 1
    assert str(e.value).startswith(f"scene.toml:{line}: key '{key}'"), str(e.value)
    assert problem in str(e.value), str(e.value)


def test_sweep_names_of_the_tables():
    point = {"plant.dt": 5e-4, "control.period": 2e-3, "plant.integrator": "euler"}
    config = check_point(point, ExperimentConfig(), paper_scene())
    assert (config.plant.dt, config.control_period, config.plant.integrator) == (
        5e-4,
        2e-3,
        "euler",
    )
    with pytest.raises(SweepError, match="control_period and control.period set the same thing"):
        check_point(
            {"control_period": 1e-3, "control.period": 2e-3}, ExperimentConfig(), paper_scene()
        )


needs_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None, reason="mujoco is not installed"
)


@needs_mujoco
def test_the_mujoco_grasp_settings_reach_the_mjmodel():
    spec = parse_scene_toml(
        _paper_with(
            "[plant]\ndt = 0.0005\nmujoco_solref = [0.004, 0.9]\n"
            "mujoco_solimp = [0.99, 0.995, 0.002, 0.4, 3.0]"
        )
    )
    experiment = scene_experiment(build_scene(spec), ExperimentConfig(simulator="mujoco"))
    model = experiment.plant.mj_model
    assert model.opt.timestep == 5e-4
    np.testing.assert_array_equal(model.eq_solref, [[0.004, 0.9]] * 2)
    np.testing.assert_array_equal(model.eq_solimp, [[0.99, 0.995, 0.002, 0.4, 3.0]] * 2)
    # a config value wins over the file; the default is the stiff one
    stiffer = ExperimentConfig(simulator="mujoco", mujoco_solref=(0.002, 1.0))
    model = scene_experiment(build_scene(spec), stiffer).plant.mj_model
    np.testing.assert_array_equal(model.eq_solref, [[0.002, 1.0]] * 2)
    default = scene_experiment(
        build_scene(builtin_scene("paper")), ExperimentConfig(simulator="mujoco")
    )
    from coop_pin.plant.mujoco import STIFF_SOLREF

    np.testing.assert_array_equal(default.plant.mj_model.eq_solref, [STIFF_SOLREF] * 2)


@needs_mujoco
def test_set_takes_the_mujoco_grasp_settings_as_lists(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "paper", "--duration", "0.02", "--no-plots", "--quiet", "--out", str(out)]
    argv += ["--plant", "mujoco", "--set", "plant.mujoco_solref=0.004,0.9"]
    assert main(argv) == 0
    capsys.readouterr()
    metadata = json.loads((out / "metadata.json").read_text())
    assert metadata["mujoco_solref"] == [0.004, 0.9]
    assert main([*argv[:-1], "plant.mujoco_solref=0.004"]) == 2
    assert "mujoco_solref: must be a list of 2 finite numbers" in capsys.readouterr().err


@needs_mujoco
def test_a_solref_below_two_steps_is_refused():
    spec = parse_scene_toml(_paper_with("[plant]\nmujoco_solref = [0.001, 1.0]"))
    with pytest.raises(SceneError, match="below 2 dt"):
        scene_experiment(build_scene(spec), ExperimentConfig(simulator="mujoco"))


@pytest.mark.parametrize("order", [("plant.dt", "control.period"), ("control.period", "plant.dt")])
def test_the_step_and_the_period_set_together_are_checked_as_they_end_up(order):
    """Each set once, all together: 2 ms and 2 ms fit, whichever comes first (a trial's
    finding: the step set first was checked against the old 1 ms period, and refused)."""
    values = {"plant.dt": 2e-3, "control.period": 2e-3}
    config = ExperimentConfig().with_settings(paper_scene(), {k: values[k] for k in order})
    assert (config.period, config.plant.step) == (2e-3, 2e-3)
    with pytest.raises(SceneError, match="whole number"):
        ExperimentConfig().with_settings(paper_scene(), {"plant.dt": 2e-3, "control.period": 3e-3})


def test_an_unknown_setting_is_a_typed_error_with_the_nearest_name():
    with pytest.raises(
        SceneError, match=r"setting 'run.duraton' unknown; did you mean run\.duration"
    ):
        ExperimentConfig().with_settings(paper_scene(), {"run.duraton": 1.0})
    with pytest.raises(SceneError, match="setting 'gains.ell' unknown"):
        ExperimentConfig().with_settings(paper_scene(), {"gains.ell": 1.0})


@pytest.mark.parametrize(
    ("option", "setting"),
    [
        (["--duration", "0.3"], "duration=0.6"),
        (["--seed", "3"], "sensors.seed=4"),
        (["--no-limits"], "torque_limits=true"),
        (["--plant", "mujoco"], "simulator=pinocchio"),
        (["--mode", "B"], "mode=A"),
    ],
)
def test_a_setting_given_by_an_option_and_by_set_is_refused(tmp_path, capsys, option, setting):
    """`--duration 0.3 --set duration=0.6` ran 0.6 s without a word; now neither wins."""
    from coop_pin.app.cli import main

    out = tmp_path / "run"
    assert main(["run", "paper", *option, "--set", setting, "--no-plots", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "set the same thing; give it once" in err and setting.split("=")[0] in err
    assert not out.exists()


def test_a_setting_given_once_is_recorded_as_run(tmp_path):
    import json

    from coop_pin.app.cli import main

    out = tmp_path / "run"
    assert (
        main(["run", "paper", "--set", "duration=0.05", "--quiet", "--no-plots", "--out", str(out)])
        == 0
    )
    assert json.loads((out / "metadata.json").read_text())["duration"] == 0.05


def test_mujocos_implicitfast_is_refused_on_coop_pins_plant_with_the_fix():
    from coop_pin.plant.plant import PlantConfig

    config = ExperimentConfig(plant=PlantConfig(integrator="implicitfast"))
    with pytest.raises(SceneError, match=r"'implicitfast' is MuJoCo's: run on its plant"):
        scene_experiment(build_scene(paper_scene()), config)
    with pytest.raises(SceneError, match=r"'implicitfast' is MuJoCo's: run on its plant"):
        Plant(build_scene(paper_scene()), PlantConfig(integrator="implicitfast"))


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs mujoco")
def test_a_scene_on_implicitfast_runs_when_set_on_mujoco_as_its_refusal_says():
    """The fix the refusal names works: the plant is asked for after the settings are set."""
    spec = parse_scene_toml(_paper_with('[plant]\nintegrator = "implicitfast"'))
    config = ExperimentConfig().with_settings(spec, {"run.simulator": "mujoco"})
    assert config.simulator == "mujoco" and config.plant.integrator == "implicitfast"


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs mujoco")
def test_set_takes_mujocos_implicitfast_for_the_mujoco_plant(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "paper", "--plant", "mujoco", "--set", "plant.integrator=implicitfast",
            "--duration", "0.2", "--no-plots", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    metadata = json.loads((out / "metadata.json").read_text())
    assert metadata["integrator"] == "implicitfast"


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs mujoco")
def test_mujocos_implicitfast_is_the_mjmodels_integrator():
    import mujoco

    config = ExperimentConfig(
        duration=0.01,
        simulator="mujoco",
        plant=replace(ExperimentConfig().plant, integrator="implicitfast"),
    )
    plant = scene_experiment(build_scene(paper_scene()), config).plant
    assert plant.mj_model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_a_tracking_setting_is_the_scene_files_not_a_runs():
    with pytest.raises(SceneError, match="'tracking.window' is the scene file's, not a run's"):
        ExperimentConfig().with_settings(paper_scene(), {"tracking.window": 2.0})
