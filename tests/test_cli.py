"""The command line and the run folder's file contract."""

import json
import re

import numpy as np
from terminal import ctrl_c_as_in_a_terminal

from coop_pin.app.cli import main
from coop_pin.app.compare import compare_baselines, markdown_table
from coop_pin.experiments import ExperimentConfig

REQUIRED = [
    "t", "object.pose", "object.pose_d", "object.velocity", "residual.position",
    *[
        f"robot1.{k}"
        for k in ("q", "dq", "q_d", "tau", "wrench", "wrench_d", "s", "r", "theta_hat", "V")
    ],
]  # fmt: skip


def test_run_writes_the_file_contract(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "paper", "--duration", "0.3", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "run completed" in text and f"wrote {out}/" in text
    form = json.loads((out / "metadata.json").read_text())["loop_form"]
    assert f"\nran on coop-pin's plant, {form} loop\n" in text  # as metadata.json says
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        for key in REQUIRED:
            assert key in data.files, key
        assert data["t"].shape == (301,)
        assert data["robot1.wrench"].shape == (301, 6)
        np.testing.assert_allclose(data["robot1.wrench"][:, 2:], 0.0)  # point grasp: no moment
        assert data["object.pose"].shape == (301, 7)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "completed" and meta["mode"] == "A" and meta["loop"] == "sampled"
    assert meta["gravity"] == [0.0, -9.81, 0.0]
    assert [r["grasp_type"] for r in meta["robots"]] == ["point", "point"]
    assert meta["robots"][0]["true_friction"] == [0.0, 0.0, 0.0]
    assert set(meta["robots"][0]["gains"]) == {
        "alpha",
        "beta",
        "gamma",
        "Lambda",
        "ell",
        "K",
        "k_f",
        "Gamma",
    }
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and "object_position_error_final" in metrics
    for figure in ("fig1_object", "fig2_force", "fig3_residual_s", "fig4_torque", "lyapunov"):
        assert (out / f"{figure}.png").stat().st_size > 10_000


def test_run_options_and_errors(tmp_path, capsys):
    out = tmp_path / "b"
    args = ["run", "paper", "--duration", "0.1", "--mode", "B", "--baseline", "no_adaptation"]
    assert main([*args, "--out", str(out), "--no-plots", "--quiet"]) == 0
    assert not list(out.glob("*.png"))
    assert json.loads((out / "metadata.json").read_text())["baseline"] == "no_adaptation"
    still = tmp_path / "still.toml"
    text = SCENE_TOML.split("[motion]")[0].replace("lanky.urdf", "planar_3r")
    still.write_text(text.replace('"palm"', '"tool"'))
    assert main(["run", str(still), "--duration", "0.1", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "scene 'lanky_pair' has no desired motion; add a [motion] table" in err


def test_adaptation_beats_the_non_adaptive_baseline():
    rows = compare_baselines(ExperimentConfig(duration=2.0), ["none", "no_adaptation"])
    adaptive, fixed = rows
    assert adaptive["object_error_final"] < 0.1 * fixed["object_error_final"]
    table = markdown_table(rows)
    assert table.count("\n") == 3 and "non-adaptive (Gamma = 0)" in table


def test_the_paper_law_beats_a_classic_joint_pd_on_position_and_force():
    """The PD baseline (nominal gravity compensation, J' feedforward, no force feedback) runs
    through the same loop and metrics. Measured at 3 s: the paper's law tracks the bar about 37x
    closer (1.8e-4 against 6.4e-3 m) and the force about 38x (0.023 against 0.85 N)."""
    law, pd = compare_baselines(ExperimentConfig(duration=3.0), ["none", "joint_pd"])
    assert pd["status"] == "completed" and "joint PD" in pd["label"]
    assert law["object_error_final"] < 0.05 * pd["object_error_final"]
    assert law["force_error_final"] < 0.05 * pd["force_error_final"]


def test_ctrl_c_stops_the_run_and_keeps_the_log(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "interrupted"
    command = [
        sys.executable,
        "-m",
        "coop_pin",
        "run",
        "paper",
        "--duration",
        "60",
        "--out",
        str(out),
    ]
    progress = tmp_path / "progress.txt"  # the progress line on stderr: "... t = 0.512 / ..."
    with progress.open("w") as err:
        process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=err, text=True,
            preexec_fn=ctrl_c_as_in_a_terminal,
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:  # a second into the loop
            reached = [float(t) for t in re.findall(r"t = +([0-9.]+) /", progress.read_text())]
            if reached and max(reached) >= 1.0:
                break
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        stdout, _ = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGINT  # 130, as for any command Ctrl-C ends
    assert "run interrupted: interrupted by the user at t = " in stdout
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "interrupted" and meta["samples"] > 10
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        assert data["t"].size == meta["samples"] and np.all(np.isfinite(data["robot1.q"]))


ARM_URDF = """<?xml version="1.0"?>
<robot name="lanky">
  <link name="root"/>
  <joint name="shoulder" type="revolute"><parent link="root"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-6.3" upper="6.3" effort="300" velocity="10"/></joint>
  <link name="upper"><inertial><origin xyz="0.5 0 0"/><mass value="1.2"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="1.1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="300" velocity="10"/></joint>
  <link name="fore"><inertial><origin xyz="0.45 0 0"/><mass value="0.9"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.06"/></inertial></link>
  <joint name="wrist" type="revolute"><parent link="fore"/><child link="hand"/>
    <origin xyz="0.9 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="10"/></joint>
  <link name="hand"><inertial><origin xyz="0 0 0"/><mass value="0.2"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.02"/></inertial></link>
  <joint name="palm_joint" type="fixed"><parent link="hand"/><child link="palm"/></joint>
  <link name="palm"/>
</robot>
"""

SCENE_TOML = """
name = "lanky_pair"
gravity = [0.0, -9.81, 0.0]

[object]
urdf = "bar"
root_joint = "planar"
position = [1.0, 1.2, 0.0]

[[robots]]
name = "west"
urdf = "lanky.urdf"
grasp_frame = "palm"
base_position = [0.0, 0.0, 0.0]
posture = [1.9, -1.9, 0.0]

[[robots]]
name = "east"
urdf = "lanky.urdf"
grasp_frame = "palm"
base_position = [2.0, 0.0, 0.0]
posture = [1.2, 1.9, 0.0]

[[grasps]]
robot = "west"
object_frame = "grasp_1"

[[grasps]]
robot = "east"
object_frame = "grasp_2"

[motion]
times = [0.0, 1.5, 3.0]
poses = [[1.0, 1.2, 0.0], [1.1, 1.35, 0.2], [1.0, 1.25, -0.1]]
internal_force = 20.0
"""


def test_own_urdf_scene_from_toml_runs_to_convergence(tmp_path, capsys):
    """An arm that exists nowhere else in the repository, two of them, from a TOML file."""
    (tmp_path / "lanky.urdf").write_text(ARM_URDF)
    (tmp_path / "lanky_pair.toml").write_text(SCENE_TOML)
    out = tmp_path / "run"
    args = ["run", str(tmp_path / "lanky_pair.toml"), "--duration", "5", "--out", str(out)]
    assert main([*args, "--quiet", "--no-plots", "--html", str(tmp_path / "lanky.html")]) == 0
    text = capsys.readouterr().out
    assert "opens with no server" in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["object_position_error_final"] < 1e-3
    for robot in ("west", "east"):
        assert metrics["robots"][robot]["force_error_final"] < 0.05
    with np.load(out / "trajectory.npz", allow_pickle=False) as data:
        assert data["residual.position"].max() < 1e-6
        position = np.linalg.norm(data["object.pose"][:, :2] - data["object.pose_d"][:, :2], axis=1)
    assert position[0] > 0.03  # it started off the path (the default offsets)


def test_observer_beats_encoder_finite_differences_on_chatter(capsys):
    assert main(["compare", "paper", "--sensors", "--duration", "1.0"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| adaptive")]
    observer, differences = (float(line.split("|")[5]) for line in lines)
    assert differences > 5 * observer  # the quantized encoders' difference quotients chatter


def _blas_settings_after_main(environment: dict[str, str]) -> dict[str, str]:
    """The BLAS thread variables a fresh interpreter has after `coop-pin --help`."""
    import os
    import subprocess
    import sys

    from coop_pin.app.blas import BLAS_THREAD_VARIABLES

    probe = (
        "import json, os\nfrom coop_pin.app.cli import main\nmain(['--help'])\n"
        f"print(json.dumps({{v: os.environ.get(v) for v in {BLAS_THREAD_VARIABLES!r}}}))"
    )
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES} | environment
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_command_runs_one_blas_thread_unless_the_user_says_otherwise():
    """Small matrices: a second BLAS thread only contends (a Panda's QR: 2 ms against 1.1 s)."""
    assert set(_blas_settings_after_main({}).values()) == {"1"}
    assert _blas_settings_after_main({"OPENBLAS_NUM_THREADS": "2"})["OPENBLAS_NUM_THREADS"] == "2"


def test_a_mesh_that_does_not_load_fails_check_and_a_playback_run_before_it_simulates(
    tmp_path, capsys
):
    """A run loads no mesh; `check` and `run --html` load them first and name the file."""
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "palm.stl").write_text("this is not a mesh")
    visual = '<visual><geometry><mesh filename="meshes/palm.stl"/></geometry></visual>'
    urdf = ARM_URDF.replace('<link name="palm"/>', f'<link name="palm">{visual}</link>')
    (tmp_path / "lanky.urdf").write_text(urdf)
    (tmp_path / "lanky_pair.toml").write_text(SCENE_TOML)
    scene = str(tmp_path / "lanky_pair.toml")
    assert main(["check", scene]) == 2
    assert "palm.stl" in capsys.readouterr().err
    out, html = tmp_path / "run", tmp_path / "lanky.html"
    args = ["run", scene, "--duration", "5", "--quiet", "--no-plots", "--out", str(out)]
    assert main([*args, "--html", str(html)]) == 2
    assert "palm.stl" in capsys.readouterr().err
    assert not out.exists() and not html.exists()  # refused before any simulation
    assert main([*args[:3], "0.01", *args[4:]]) == 0  # without the playback: no mesh is read


def test_a_ctrl_c_while_the_arguments_are_parsed_exits_130_in_one_line(monkeypatch, capsys):
    """Parsing imports the scene's modules (about 0.1 s): a Ctrl-C then printed a traceback."""
    import argparse

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", interrupted)
    assert main(["run", "paper"]) == 130
    assert capsys.readouterr().err == "coop-pin: interrupted\n"
