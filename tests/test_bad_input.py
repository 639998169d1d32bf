"""Bad input: random scene documents only ever raise the package's own errors; a diverging run
stops, says when and which robot, and keeps its log."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_pin import CoopPinError
from coop_pin.experiment import ExperimentConfig, paper_experiment
from coop_pin.run import run_experiment
from coop_pin.scene import parse_scene_toml
from coop_pin.simulate import simulate_sampled

KEYS = ["name", "urdf", "grasp_frame", "root_joint", "position", "rpy", "base_position",
        "posture", "friction", "robot", "object_frame", "type", "times", "poses", "gravity",
        "internal_force", "locked_joints", "colour", "x"]  # fmt: skip
TABLES = ["object", "robots", "grasps", "motion", "extra"]

scalars = st.one_of(
    st.text(max_size=8), st.integers(-5, 5), st.floats(allow_nan=False, allow_infinity=False),
    st.booleans(),
)  # fmt: skip
values = st.one_of(
    scalars, st.lists(scalars, max_size=4), st.lists(st.lists(scalars, max_size=3), max_size=3)
)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


@st.composite
def documents(draw):
    lines = [
        f"{k} = {toml_value(draw(values))}"
        for k in draw(st.lists(st.sampled_from(KEYS), max_size=3, unique=True))
    ]
    for table in draw(st.lists(st.sampled_from(TABLES), max_size=5)):
        header = (
            f"[[{table}]]"
            if table in ("robots", "grasps") and draw(st.booleans())
            else f"[{table}]"
        )
        lines.append(header)
        for key in draw(st.lists(st.sampled_from(KEYS), max_size=5, unique=True)):
            lines.append(f"{key} = {toml_value(draw(values))}")
    return "\n".join(lines)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_random_scene_documents_raise_only_our_errors(text):
    try:
        parse_scene_toml(text, "random.toml")
    except CoopPinError:
        pass


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_random_text_raises_only_our_errors(text):
    try:
        parse_scene_toml(text, "random.toml")
    except CoopPinError:
        pass


def test_a_diverging_run_stops_names_the_robot_and_keeps_its_log(tmp_path):
    """A damping gain far above l M on joint 3 (K_33 / M_33 = 1e5 1/s at 1 kHz) blows up."""
    experiment = paper_experiment(ExperimentConfig(duration=3.0, gains={"K": [20.0, 20.0, 3500.0]}))
    summary = run_experiment(experiment, tmp_path / "run", plots=False)
    assert summary.status == "diverged"
    assert summary.message.startswith("robot 'robot")
    assert " at t = " in summary.message
    meta = json.loads((tmp_path / "run" / "metadata.json").read_text())
    assert meta["status"] == "diverged" and meta["message"] == summary.message
    with np.load(tmp_path / "run" / "trajectory.npz", allow_pickle=False) as data:
        assert 1 < data["t"].size < 3001 and data["t"][-1] < 3.0


def test_an_unknown_velocity_source_is_rejected_before_the_loop():
    experiment = paper_experiment(ExperimentConfig(duration=0.01))
    with pytest.raises(ValueError, match="velocity_source 'encoder' unknown; use observer"):
        simulate_sampled(
            experiment.plant, experiment.controllers, experiment.desired, 0.01,
            velocity_source="encoder",
        )  # fmt: skip
    assert experiment.plant.t == 0.0  # nothing was simulated
