"""The object as the controllers believe it: `[uncertainty] object_*` (issue 26, item 5).

The desired forces' load share comes from the believed object; the plant keeps the true one.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from coop_pin import build_scene
from coop_pin.app.cli import main
from coop_pin.app.sweep import run_point
from coop_pin.errors import InvalidValue, SceneError, SceneFileError
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.experiments.effective import effective_spec
from coop_pin.geometry import RootJointMotion
from coop_pin.scene import builtin_scene
from coop_pin.scene.object_belief import believed_object_model
from coop_pin.scene.toml import parse_scene_toml, scene_toml

URDF = Path(__file__).resolve().parents[1] / "urdf"


@pytest.fixture(scope="module")
def paper():
    return build_scene(builtin_scene("paper"))


@pytest.fixture(scope="module")
def panda_pair():
    return build_scene(builtin_scene("panda_pair"))


def _static_forces(scene, **belief):
    experiment = scene_experiment(scene, ExperimentConfig(duration=0.01, **belief))
    desired = experiment.desired
    nv = scene.object.model.nv
    motion = RootJointMotion(desired.object_motion(0.0).q, np.zeros(nv), np.zeros(nv))
    return desired.forces(motion)


def test_a_mass_belief_scales_the_paper_bars_static_load_share_by_it(paper):
    """Held still, each pinned end carries half the believed weight, plus the 40 N tension."""
    mass, g = 0.7, 9.81
    for scale in (1.0, 1.2, 0.8):
        forces = _static_forces(paper, object_mass_scale=scale)
        for force in forces:  # [fx, fy] on each arm by the bar, world axes [N]
            np.testing.assert_allclose(force[1], -scale * mass * g / 2, rtol=1e-12)
        np.testing.assert_allclose([forces[0][0], forces[1][0]], [40.0, -40.0], rtol=1e-12)


def test_a_mass_belief_scales_the_3d_pairs_static_wrenches_and_keeps_the_squeeze(panda_pair):
    """Panda pair (welds): the believed weight is shared, the internal force is unchanged."""
    true = np.concatenate(_static_forces(panda_pair))
    believed = np.concatenate(_static_forces(panda_pair, object_mass_scale=1.2))
    mass, g = 1.0, 9.81
    vertical = believed[2] + believed[8]  # the two grasps' world-z forces on the arms [N]
    np.testing.assert_allclose(vertical, -1.2 * mass * g, rtol=1e-12)
    np.testing.assert_allclose(true[2] + true[8], -mass * g, rtol=1e-12)
    # the load share scales by 1.2, the internal (null-space) part is the same
    internal = panda_pair.spec.motion.internal_force
    assert internal != 0.0
    squeeze = _static_forces(panda_pair, object_mass_scale=1e-9)  # ~ no weight: the squeeze
    squeeze = np.concatenate(squeeze)
    np.testing.assert_allclose(believed - squeeze, 1.2 * (true - squeeze), atol=1e-7)


def test_the_centre_of_mass_belief_moves_the_share_between_the_grasps(paper):
    """A centre of mass believed 0.1 m toward grasp 2 (x = +0.5 m) loads it with 0.6 of it."""
    forces = _static_forces(paper, object_com_offset=(0.1, 0.0, 0.0))
    weight = 0.7 * 9.81
    np.testing.assert_allclose(forces[0][1], -0.4 * weight, rtol=1e-12)
    np.testing.assert_allclose(forces[1][1], -0.6 * weight, rtol=1e-12)


def test_the_plant_and_the_scene_keep_the_true_object(paper):
    experiment = scene_experiment(paper, ExperimentConfig(duration=0.01, object_mass_scale=1.2))
    believed = experiment.desired.believed_object
    assert believed.inertias[1].mass == pytest.approx(0.84, rel=1e-12)
    assert paper.object.model.inertias[1].mass == pytest.approx(0.7, rel=1e-12)
    object_joint = paper.model.njoints - 1  # the object comes last in the combined model
    assert experiment.plant.model.inertias[object_joint].mass == pytest.approx(0.7, rel=1e-12)
    # the residual of the desired forces is the true object's: 0.2 of the weight unbalanced
    residual = experiment.desired.object_residual(0.0, _static_forces(paper, object_mass_scale=1.2))
    assert residual > 0.1  # (at t = 0 the desired motion also accelerates)


def test_a_belief_urdf_gives_the_same_forces_as_the_matching_scale(paper, tmp_path):
    text = (URDF / "bar.urdf").read_text()
    assert '<mass value="0.7"/>' in text
    heavier = tmp_path / "bar_heavier.urdf"
    heavier.write_text(text.replace('<mass value="0.7"/>', '<mass value="0.84"/>'))
    by_urdf = _static_forces(paper, object_urdf=str(heavier))
    by_scale = _static_forces(paper, object_mass_scale=1.2)
    np.testing.assert_allclose(np.concatenate(by_urdf), np.concatenate(by_scale), rtol=1e-12)


def test_a_20_percent_heavier_belief_changes_the_run_but_not_the_physics(paper):
    """The robots push up for 0.2 m_o g more: the bar rises; the forces follow the true bar."""
    runs = {
        s: scene_experiment(paper, ExperimentConfig(duration=0.3, object_mass_scale=s)).run()
        for s in (1.0, 1.2)
    }
    true, heavy = runs[1.0].arrays, runs[1.2].arrays
    # the desired force of each arm differs by half the extra believed weight at t = 0
    for robot in ("robot1", "robot2"):
        difference = heavy[f"{robot}.wrench_d"][0, 1] - true[f"{robot}.wrench_d"][0, 1]
        np.testing.assert_allclose(difference, -0.2 * 0.7 * 9.81 / 2, rtol=1e-12)
    rise = (heavy["object.pose"] - heavy["object.pose_d"])[-1, 1]
    rise -= (true["object.pose"] - true["object.pose_d"])[-1, 1]
    assert rise > 5e-4  # [m] above the run that believes the true mass
    # the measured forces are the true bar's: within 0.1 N of each other, 0.6 N off the belief
    measured = heavy["robot1.wrench"][-1, 1] - true["robot1.wrench"][-1, 1]
    assert abs(measured) < 0.1
    assert abs(heavy["robot1.wrench"][-1, 1] - heavy["robot1.wrench_d"][-1, 1]) > 0.5


def test_a_sweep_plans_each_belief_anew(paper):
    """Points of one process that differ only in the object belief do not share a plan."""
    rows = [
        run_point("paper", {"duration": 0.2, "uncertainty.object_mass_scale": s})
        for s in (1.0, 1.2, 1.0)
    ]
    assert rows[0]["force_error_final_max"] == rows[2]["force_error_final_max"]
    alone = scene_experiment(paper, ExperimentConfig(duration=0.2, object_mass_scale=1.2)).run()
    assert rows[1]["force_error_final_max"] != rows[0]["force_error_final_max"]
    final = max(
        float(np.linalg.norm(alone.arrays[f"{r}.wrench"][-1] - alone.arrays[f"{r}.wrench_d"][-1]))
        for r in ("robot1", "robot2")
    )
    assert rows[1]["force_error_final_max"] == pytest.approx(final, rel=1e-9)


def _paper_with(lines: str) -> str:
    """The paper scene as a file, its [uncertainty] table holding only `lines`."""
    blocks = scene_toml(builtin_scene("paper")).split("\n\n")
    kept = [b for b in blocks if not b.startswith("[uncertainty]")]
    return "\n\n".join(kept) + "\n[uncertainty]\n" + lines + "\n"


def test_the_toml_keys_load_and_describe_writes_them_back(paper):
    spec = parse_scene_toml(
        _paper_with("object_mass_scale = 1.2\nobject_com_offset = [0.01, 0.0, 0.0]\n")
    )
    assert spec.uncertainty.object_mass_scale == 1.2
    assert spec.uncertainty.object_com_offset == (0.01, 0.0, 0.0)
    experiment = scene_experiment(build_scene(spec), ExperimentConfig(duration=0.01))
    written = effective_spec(experiment).uncertainty
    assert (written.object_mass_scale, written.object_com_offset) == (1.2, (0.01, 0.0, 0.0))
    again = parse_scene_toml(scene_toml(effective_spec(experiment)))
    assert again.uncertainty == written


@pytest.mark.parametrize(
    ("lines", "key", "problem"),
    [
        ("object_mass_scale = 0.0", "uncertainty.object_mass_scale", "must be > 0 and <= 10"),
        ("object_inertia_scale = 20.0", "uncertainty.object_inertia_scale", "<= 10"),
        ("object_com_offset = [0.1, 0.0]", "uncertainty.object_com_offset", "a list of 3"),
        ('object_mass_scale = "heavy"', "uncertainty.object_mass_scale", "must be a finite number"),
        (
            'object_mass_scale = 1.2\nobject_urdf = "bar"',
            "uncertainty.object_urdf",
            "give one or the other",
        ),
    ],
)
def test_bad_belief_values_name_the_key_and_line(lines, key, problem):
    text = _paper_with(lines)
    with pytest.raises(SceneFileError) as e:
        parse_scene_toml(text, "scene.toml")
    message = str(e.value)
    line = text.splitlines().index(lines.splitlines()[-1]) + 1
    assert message.startswith(f"scene.toml:{line}: key '{key}'"), message
    assert problem in message, message


def test_a_config_belief_beside_a_scene_urdf_is_refused(paper):
    spec = replace(paper.spec, uncertainty=replace(paper.spec.uncertainty, object_urdf="bar"))
    with pytest.raises(SceneError, match="object_urdf: gives the believed object's inertia"):
        ExperimentConfig(object_mass_scale=1.2).resolved(spec)
    with pytest.raises(InvalidValue, match="object_mass_scale: must be > 0 and <= 10"):
        believed_object_model(paper.object, paper.spec.gravity, mass_scale=-1.0)


def test_set_reaches_the_run_and_metadata_records_it(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "paper", "--duration", "0.05", "--no-plots", "--quiet", "--out", str(out)]
    assert main([*argv, "--set", "uncertainty.object_mass_scale=1.2"]) == 0
    capsys.readouterr()
    metadata = json.loads((out / "metadata.json").read_text())
    assert metadata["uncertainty"]["object_mass_scale"] == 1.2
    assert metadata["uncertainty"]["object_urdf"] == ""


def test_the_force_integrals_grow_by_the_believed_extra_weight(paper):
    """The momentum balance of the bar with a wrong belief (theory §4.5.1), along a run:

    sum_i DF_i + m v_o - m_b v_d - (m - m_b) g t = const: with m_b = 1.2 m the integrals of
    the force errors grow by 0.2 m g every second, without bound.
    """
    config = ExperimentConfig(duration=0.5, loop="continuous", object_mass_scale=1.2)
    a = scene_experiment(paper, config).run().arrays
    mass, believed = 0.7, 0.84
    gravity = np.array([0.0, -9.81])
    balance = (
        a["robot1.DF"] + a["robot2.DF"] + mass * a["object.velocity"][:, :2]
        - believed * a["object.velocity_d"][:, :2] - (mass - believed) * np.outer(a["t"], gravity)
    )  # fmt: skip
    assert np.abs(balance - balance[0]).max() < 1e-6
    growth = (a["robot1.DF"] + a["robot2.DF"])[-1, 1] - (a["robot1.DF"] + a["robot2.DF"])[0, 1]
    assert growth > 0.5  # [N s]: 0.2 x 0.7 x 9.81 x 0.5 s = 0.69 N s, less the velocity terms
