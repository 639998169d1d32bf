"""Bad input: random scene documents, random values in a scene spec and random command lines
only ever meet the package's own errors (one line, exit 2); a diverging run stops, says when and
which robot, and keeps its log."""

import json
import math
import os
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_pin.app.cli import main
from coop_pin.app.run import run_experiment
from coop_pin.errors import CoopPinError
from coop_pin.experiments import ExperimentConfig, paper_experiment
from coop_pin.scene import build_scene, paper_scene, parse_scene_toml
from coop_pin.scene.spec import MotionSpec
from coop_pin.simulate import simulate_sampled

KEYS = ["name", "urdf", "grasp_frame", "root_joint", "position", "rpy", "base_position",
        "posture", "friction", "robot", "object_frame", "type", "times", "poses", "gravity",
        "internal_force", "locked_joints", "colour", "x", "tool_xyz", "tool_rpy", "object_point",
        "object_rpy", "gains", "belief_urdf", "ell", "K", "K_scale", "Gamma_scale",
        "parameter_scale", "friction_estimate", "object_offset", "redundant_offset", "kind",
        "velocities", "file"]  # fmt: skip
TABLES = ["object", "robots", "grasps", "motion", "extra", "gains", "uncertainty"]

scalars = st.one_of(
    st.text(max_size=8), st.integers(-5, 5), st.floats(), st.booleans(),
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
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)  # TOML's nan, inf, -inf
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


# Random values in the fields of a valid spec: build_scene succeeds or raises coop-pin's error.
numbers = st.one_of(
    st.floats(), st.integers(-10, 10), st.sampled_from([1e300, -1e300, 1e-300, 0.0, -0.0]),
)  # fmt: skip
spec_values = st.one_of(
    numbers, st.none(), st.text(max_size=5), st.booleans(),
    st.lists(numbers, max_size=7).map(tuple), st.lists(st.text(max_size=3), max_size=3).map(tuple),
    st.lists(st.lists(numbers, max_size=7).map(tuple), max_size=4).map(tuple),
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(tuple),  # plausible: builds run
    st.dictionaries(st.sampled_from(["ell", "K", "KK", "K_scale"]), numbers, max_size=2),
)  # fmt: skip
ROBOT_FIELDS = ["name", "source", "grasp_frame", "base_position", "base_rpy", "locked_joints",
                "package_dirs", "posture", "friction", "tool_xyz", "tool_rpy", "gains",
                "belief_urdf"]  # fmt: skip
GRASP_FIELDS = ["robot", "object_frame", "type", "object_point", "object_rpy"]
UNCERTAINTY_FIELDS = ["parameter_scale", "friction_estimate", "object_offset", "redundant_offset"]
OBJECT_FIELDS = ["source", "root_joint", "position", "rpy", "name"]
MOTION_FIELDS = ["times", "poses", "internal_force", "redundancy", "align_offsets", "kind",
                 "velocities", "file"]  # fmt: skip
WAYPOINTS = MotionSpec(times=(0.0, 1.0), poses=((1.25, 1.0, 0.0), (1.2, 1.05, 0.1)))


@st.composite
def spec_changes(draw):
    spec = paper_scene()
    for _ in range(draw(st.integers(1, 3))):
        part = draw(
            st.sampled_from(
                ["robot", "object", "motion", "gravity", "grasp", "uncertainty", "gains"]
            )
        )
        value = draw(spec_values)
        if part == "robot":
            i = draw(st.integers(0, 1))
            robots = list(spec.robots)
            robots[i] = replace(robots[i], **{draw(st.sampled_from(ROBOT_FIELDS)): value})
            spec = replace(spec, robots=tuple(robots))
        elif part == "object":
            spec = replace(
                spec, object=replace(spec.object, **{draw(st.sampled_from(OBJECT_FIELDS)): value})
            )
        elif part == "motion":
            spec = replace(
                spec, motion=replace(WAYPOINTS, **{draw(st.sampled_from(MOTION_FIELDS)): value})
            )
        elif part == "grasp":
            i = draw(st.integers(0, 1))
            grasps = list(spec.grasps)
            grasps[i] = replace(grasps[i], **{draw(st.sampled_from(GRASP_FIELDS)): value})
            spec = replace(spec, grasps=tuple(grasps))
        elif part == "uncertainty":
            field = draw(st.sampled_from(UNCERTAINTY_FIELDS))
            spec = replace(spec, uncertainty=replace(spec.uncertainty, **{field: value}))
        elif part == "gains":
            spec = replace(spec, gains=value)
        else:
            spec = replace(spec, gravity=value)
    return spec


@settings(
    max_examples=120, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)  # fmt: skip
@given(spec_changes())
def test_random_values_in_a_spec_raise_only_our_errors(spec):
    try:
        build_scene(spec)
        ExperimentConfig(duration=0.01).resolved(spec)  # the scene's gains and uncertainty
    except CoopPinError:
        pass


# Random command lines: exit 0, 1 or 2, never a traceback; exit 2 is exactly one line.
# Nothing long runs: a run's duration is at most 0.02 s (or refused), no run folder exists for
# play and plot, and no scheduler address is one that waits. Output paths are fresh ones, the
# current folder, a folder of other files or an existing scene file (refused before any run).
SUBCOMMANDS = ["run", "demo", "check", "describe", "sweep", "compare", "play", "plot", "scenes",
               "robots", "fly", "--help", ""]  # fmt: skip
POSITIONALS = ["paper", "nowhere", "missing.toml", "bad.toml", "good_dir", ".", "", "-x"]
TOKENS = ["0", "-1", "1", "2", "1.5", "nan", "inf", "-inf", "1e9", "abc", "", "0.01", " "]
GRID_NAMES = [
    "seed", "gains.K", "gains.ell", "gains.KK", "sensors.force_noise", "sensors.seed",
    "parameter_scale", "mode", "literal_forces", "object_offset", "plant", "speed", "",
]  # fmt: skip


def axis(values: list[str]) -> st.SearchStrategy[str]:
    """NAME=V1,V2 with a name among GRID_NAMES and up to three values."""
    return st.builds(
        lambda n, v: f"{n}={','.join(v)}",
        st.sampled_from(GRID_NAMES),
        st.lists(st.sampled_from(values), max_size=3),
    )


VALUES = {
    "--duration": st.sampled_from(["0.01", "0.02", "0", "-1", "nan", "inf", "1e9", "abc", ""]),
    "--seed": st.sampled_from(["0", "3", "-1", "1.5", "x"]),
    "--workers": st.sampled_from(["1", "0", "-2", "x", "1000"]),
    "--samples": st.sampled_from(["1", "0", "x", "1000000"]),
    "--mode": st.sampled_from(["A", "B", "C"]),
    "--loop": st.sampled_from(["sampled", "continuous", "x"]),
    "--baseline": st.sampled_from(["none", "no_adaptation", "true_velocity", "x"]),
    "--plant": st.sampled_from(["pinocchio", "mujoco", "x"]),
    "--host": st.sampled_from(["127.0.0.1", "localhost", "nowhere.invalid", "192.0.2.1", "::1"]),
    "--seconds": st.sampled_from(["0.1", "-1", "nan", "x"]),
    "--scheduler": st.sampled_from(["tcp:/x", "foo://x:1", ""]),
    "--out": st.sampled_from(["runs/a", "runs/b", ".", "good_dir", "bad.toml"]),
    "--html": st.sampled_from(["html/a.html", "html/b.html", ".", "good_dir", "bad.toml"]),
    "--grid": axis([*TOKENS, "true", "A", "C"]),
    "--random": axis(TOKENS),
}  # fmt: skip
FLAGS = ["--no-plots", "--quiet", "--sensors", "--frobnicate", "--help"]
RUN = ["--duration", "--mode", "--loop", "--plant", "--baseline", "--out", "--seed", "--html",
       "--no-plots", "--quiet"]  # fmt: skip
OWN_OPTIONS = {
    "run": RUN, "demo": RUN, "compare": ["--duration", "--sensors"],
    "sweep": ["--grid", "--random", "--samples", "--seed", "--duration", "--out", "--scheduler",
              "--workers", "--quiet"],
    "play": ["--html", "--host", "--seconds"],
}  # fmt: skip
SAFE_PREFIX = {
    "run": ["--duration", "0.01", "--no-plots", "--quiet", "--out", "runs/run"],
    "demo": ["--duration", "0.01", "--no-plots", "--quiet", "--out", "runs/demo"],
    "compare": ["--duration", "0.01"],
    "sweep": ["--duration", "0.01", "--workers", "1", "--out", "sweeps/s.csv"],
}
SWEEP_OUT = st.sampled_from(["sweeps/s.csv", "sweeps/t.csv", ".", "good_dir", "bad.toml"])


@st.composite
def command_lines(draw):
    """A subcommand, maybe a positional, mostly its own options with their values, rarely junk."""
    command = draw(st.sampled_from(SUBCOMMANDS))
    args = [command] if command else []
    args += SAFE_PREFIX.get(command, [])
    if draw(st.integers(0, 3)):
        args.append(draw(st.sampled_from(POSITIONALS)))
    own = OWN_OPTIONS.get(command, [])
    for _ in range(draw(st.integers(0, 3))):
        foreign = not own or draw(st.integers(0, 9)) == 0
        name = draw(st.sampled_from(sorted(VALUES) + FLAGS if foreign else own))
        values = SWEEP_OUT if (command, name) == ("sweep", "--out") else VALUES.get(name)
        args += [name, draw(values)] if values is not None else [name]
    if draw(st.integers(0, 9)) == 0:
        args.insert(draw(st.integers(0, len(args))), draw(st.text(max_size=6)))
    return args


@pytest.fixture()
def cli_folder(tmp_path):
    """A working folder with a bad scene file and an empty folder; the test runs inside it."""
    (tmp_path / "bad.toml").write_text('name = "bad"\n[object]\nurdf = 3\n')
    (tmp_path / "good_dir").mkdir()
    (tmp_path / "good_dir" / "notes.txt").write_text("a file of the user's")
    here = os.getcwd()
    os.chdir(tmp_path)
    yield tmp_path
    os.chdir(here)


@settings(
    max_examples=200, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)  # fmt: skip
@given(args=command_lines())
def test_random_command_lines_exit_0_1_or_2_without_a_traceback(cli_folder, capsys, args):
    code = main(args)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (args, code, err)
    assert "Traceback" not in out + err, (args, err)
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("coop-pin: error: "), (args, err)


def test_a_diverging_run_stops_names_the_robot_and_keeps_its_log(tmp_path):
    """A damping gain far above l M on joint 3 (K_33 / M_33 = 1e5 1/s at 1 kHz) blows up.

    Without torque limits: the 500 N m saturation of the paper's robot would bound the torque.
    """
    from coop_pin.plant.plant import PlantConfig

    config = ExperimentConfig(
        duration=3.0, gains={"K": [20.0, 20.0, 3500.0]}, plant=PlantConfig(torque_limits=False)
    )
    experiment = paper_experiment(config)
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


def _plant(kind: str):
    """The paper scene's plant of `kind` (the test skipped when MuJoCo is not installed)."""
    from coop_pin.plant.plant import Plant

    if kind == "pinocchio":
        return Plant(build_scene(paper_scene()))
    from coop_pin.plant.mujoco import MujocoNotInstalled, MujocoPlant

    try:
        return MujocoPlant(build_scene(paper_scene()))
    except MujocoNotInstalled:
        pytest.skip("mujoco is not installed")


@pytest.mark.parametrize("kind", ["pinocchio", "mujoco"])
def test_a_plant_measured_or_advanced_before_reset_says_to_reset_it(kind):
    from coop_pin.errors import PlantNotReset

    plant = _plant(kind)
    for call in (plant.measure, plant.advance, plant.ground_truth, plant.wrenches_in_world):
        with pytest.raises(PlantNotReset, match=r"before reset\(\); call reset\(q, v\)"):
            call()


@pytest.mark.parametrize("steps", [0, -5, 1.5, True, "2"])
def test_advancing_a_plant_by_other_than_a_whole_number_of_steps_is_refused(steps):
    import pinocchio as pin

    from coop_pin.errors import InvalidValue
    from coop_pin.plant.plant import Plant

    plant = Plant(build_scene(paper_scene()))
    plant.reset(pin.neutral(plant.model), np.zeros(plant.model.nv))  # (the refusal comes first)
    with pytest.raises(InvalidValue, match=r"a whole number >= 1 of steps"):
        plant.advance(steps)


@pytest.mark.parametrize("kind", ["pinocchio", "mujoco"])
@pytest.mark.parametrize("steps", [10**30, 3_600_001])
def test_advancing_a_plant_beyond_the_longest_run_is_refused_before_a_step(kind, steps):
    """10**30 steps looped without bound; the most is MAX_DURATION / dt (3.6e6 at 1 ms)."""
    import pinocchio as pin

    from coop_pin.errors import InvalidValue
    from coop_pin.plant.plant import max_steps

    plant = _plant(kind)
    assert max_steps(plant.config.dt) == 3_600_000
    model = plant.scene.model
    plant.reset(pin.neutral(model), np.zeros(model.nv))
    with pytest.raises(InvalidValue) as e:
        plant.advance(steps)
    assert str(e.value) == (
        f"steps: advance takes at most 3600000 steps of 0.001 s at once (the longest run, 3600 s), "
        f"got {steps}; advance in shorter calls"
    )
    assert plant.t == 0.0


@pytest.mark.parametrize(
    "torques",
    [
        [np.zeros(3)],
        [np.zeros(2), np.zeros(3)],
        [np.zeros((3, 1)), np.zeros(3)],
        ["a", np.zeros(3)],
        None,
        1.0,
    ],
)
def test_torques_of_the_wrong_count_or_size_name_what_set_torques_needs(torques):
    from coop_pin.errors import InvalidValue
    from coop_pin.plant.mujoco import MujocoNotInstalled, MujocoPlant
    from coop_pin.plant.plant import Plant

    plants = [Plant(build_scene(paper_scene()))]
    try:
        plants.append(MujocoPlant(build_scene(paper_scene())))
    except MujocoNotInstalled:
        pass
    for plant in plants:
        with pytest.raises(
            InvalidValue, match=r"one float vector per robot, in robot order, of \[3, 3\]"
        ):
            plant.set_torques(torques)
    plant = plants[0]
    with pytest.raises(
        InvalidValue, match=r"one float vector per robot, in robot order, of \[3, 3\]"
    ):
        plant.set_torques(torques)
