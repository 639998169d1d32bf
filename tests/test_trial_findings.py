"""What a hostile trial from a fresh clone found, each now refused in one line before any run."""

import os

import numpy as np
import pytest

import coop_pin as cp
from coop_pin.app.cli import main
from coop_pin.control.factory import ControllerConfig
from coop_pin.desired.motion import desired_signals, initial_state
from coop_pin.experiments import ExperimentFinished

ONE_ROBOT = """name = "one"
gravity = [0.0, -9.81, 0.0]
[object]
urdf = "bar"
root_joint = "planar"
position = [1.25, 1.0, 0.0]
[[robots]]
name = "robot1"
urdf = "planar_3r"
grasp_frame = "tool"
posture = [1.823, -1.791, -0.032]
[[grasps]]
robot = "robot1"
object_frame = "grasp_1"
[motion]
times = [0.0, 2.0]
poses = [[1.25, 1.0, 0.0], [1.0, 1.3, 0.3]]
"""


def one_line_error(capsys, args):
    code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("coop-pin: error: "), (code, err)
    return err[0]


def test_a_sweep_table_is_not_written_through_a_link_or_into_a_fifo(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "link.csv").symlink_to(victim)
    os.mkfifo(tmp_path / "fifo")
    for out, kind in (("link.csv", "symbolic link"), ("fifo", "FIFO")):
        args = ["sweep", "paper", "--grid", "seed=1", "--duration", "0.05", "--workers", "1"]
        assert kind in one_line_error(capsys, [*args, "--out", str(tmp_path / out)])
    assert victim.read_text() == "precious"


@pytest.mark.plumbing
def test_a_playback_is_not_written_into_a_run_folder(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", "paper", "--duration", "0.05", "--out", str(run), "--quiet"]) == 0
    capsys.readouterr()
    before = (run / "trajectory.npz").read_bytes()
    for args in (
        ["play", str(run), "--html", str(run / "trajectory.npz")],
        ["run", "paper", "--duration", "0.05", "--out", str(run), "--html", str(run / "m.json")],
    ):
        message = one_line_error(capsys, args)
        assert f"is in the run folder {run}," in message and "write it beside the folder" in message
    assert (run / "trajectory.npz").read_bytes() == before
    assert main(["plot", str(run)]) == 0


def test_empty_output_paths_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert "working directory" in one_line_error(capsys, ["run", "paper", "--out", ""])
    assert "--html '' is empty" in one_line_error(
        capsys, ["run", "paper", "--duration", "0.05", "--out", "r", "--html", ""]
    )
    assert not (tmp_path / "r").exists()


def test_check_refuses_grasps_that_cannot_move_the_object(tmp_path, capsys):
    scene = tmp_path / "one.toml"
    scene.write_text(ONE_ROBOT)
    message = one_line_error(capsys, ["check", str(scene)])
    assert "the grasps cannot move the object along its motion" in message


def test_library_edges_refuse_nan_starts_bad_states_and_durations(paper):
    desired = desired_signals(paper)
    q0, v0 = initial_state(paper, desired)
    controller = cp.make_controllers(paper, ControllerConfig.for_scene(paper), q0)[0]
    with pytest.raises(
        cp.errors.MeasurementError, match="reset\\(\\) needs a finite first reading"
    ):
        controller.reset(np.full(3, np.nan))
    plant = cp.PinocchioPlant(paper)
    with pytest.raises(cp.errors.InvalidValue, match="q and v must have 10 and 9 entries"):
        plant.reset(q0[:3], v0)
    plant.reset(q0, v0)
    for duration in (float("nan"), -1.0):
        with pytest.raises(cp.errors.InvalidValue, match="duration: must be a finite number > 0"):
            cp.simulate_sampled(plant, [controller], desired, duration)
    assert issubclass(ExperimentFinished, cp.errors.CoopPinError)
