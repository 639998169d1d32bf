"""Every error of the package survives pickling (a sweep's workers send theirs to the parent)."""

import importlib
import pickle
import pkgutil
from pathlib import Path

import pytest

import coop_pin
from coop_pin import errors as ex
from coop_pin.control.gains import GainError
from coop_pin.control.projector import SingularConstraint
from coop_pin.desired.signals import DesiredPathError
from coop_pin.experiments.built import ExperimentFinished
from coop_pin.plant.mujoco import MujocoNotInstalled

# One instance of every CoopPinError class, built with its own constructor.
EXAMPLES = [
    ex.CoopPinError("plain"),
    ex.RobotLoadError("robot 'r' cannot be loaded"),
    ex.UrdfParseError("/tmp/a.urdf", "  file not found \n"),
    ex.UrdfTooLarge("/tmp/a.urdf", "201 moving joints", "200", "memory grows as the cube; "),
    ex.MeshNotFound("/tmp/a.urdf", "package://p/m.stl", ["/x/p/m.stl", "/y/p/m.stl"]),
    ex.FrameNotFound("wrist", ["base", "tool"], "/tmp/a.urdf"),
    ex.UnsupportedJoint("/tmp/a.urdf", "j1", "planar"),
    ex.MimicJoint("/tmp/a.urdf", "finger2", "finger1"),
    ex.NonPhysicalInertia("/tmp/a.urdf", "l1", "mass -1 kg must be finite and >= 0"),
    ex.UnknownRobot("pandaa", ["panda", "ur5"]),
    ex.SceneError("scene 's' has no robot"),
    ex.SceneFileError("/tmp/s.toml", "robots[0].posture", "must be a list of numbers", 12),
    ex.MotionFileError("/tmp/p.csv", "line 3, column 't'", "times must increase strictly"),
    ex.InitialStateError("robot1", "cannot reach its grasp"),
    ex.GraspOutOfReach("robot1", "its grasp at t = 0 is 2 m from its first joint"),
    ex.PostureOutsideLimits("robot1", "its grasp closes only with joint 'j2' at 3.1"),
    ex.SingularGrasp("robot1", "every posture that closes its grasp is singular"),
    ex.InverseKinematicsFailed("robot1", "did not converge from 15 seeds"),
    ex.LimitExceeded("left", "left/panda_joint2", "torque", 120.0, 87.0, 1.5),
    ex.PostureCollides("left", "every posture puts 'left/link5_0' and 'object/box_0' together"),
    ex.CollisionOnPath("left/panda_link5_0", "right/panda_link5_0", 1.2, "move a base"),
    ex.JointNotFound("finger", ["j1", "j2"], "/tmp/a.urdf"),
    ex.RunFolderError("/tmp/x is not a run folder"),
    ex.KernelNotBuilt("law kernel"),
    ex.CompiledLoopMismatch("the compiled loop was built against pin 4.1.0; pin 4.2.0 is here"),
    ex.ControllerError("update() against the contract"),
    ex.ControllerNotReset("robot1"),
    ex.PlantNotReset("Plant.measure"),
    ex.PlantDiverged("MuJoCo found a NaN at t = 0.001 s and reset its state"),
    ex.LogTooLarge(3600001, 14_000_000_000, 8_000_000_000, 2000.0),
    ex.FiguresNotDrawn({"lyapunov.png": "OverflowError: too big"}, [Path("/tmp/r/fig1.png")]),
    ex.MeasurementError("robot 'robot1': q has NaN"),
    ex.SampleTimingError("robot 'robot1': sample at t = 0.002 s, expected 0.001 s"),
    ex.InvalidValue("duration", "must be > 0 [s], got nan"),
    ex.SweepError("setting 'speed' unknown"),
    ex.SchedulerUnreachable("tcp://127.0.0.1:1", 5.0, "Timed out"),
    ex.ViewerError("host 'nowhere' does not resolve"),
    ex.UnstableGains("robot 'robot1': the sampled loop cannot hold these gains; set gains.ell=30"),
    ex.ObjectNotRigid("/tmp/bar.urdf", "hinge", "revolute"),
    ex.GraspFrameError("/tmp/a.urdf", "universe", "is the world frame", ["l1", "tool"]),
    ex.OutputPathError("--html /tmp/fifo is a FIFO; give the path of a regular file"),
    ex.OutputWriteError("cannot write /tmp/r: no space left", "/tmp/r", 28, None, {"a": 1.0}),
    GainError("gain K must be positive definite"),
    SingularConstraint("J J' is not positive definite"),
    DesiredPathError("robot 'robot1' cannot follow the path at t = 1 s"),
    ExperimentFinished("run() was called twice"),
    MujocoNotInstalled(),
]


def _all_error_classes() -> set[type]:
    """Every subclass of CoopPinError defined anywhere in the package (all modules imported)."""
    for module in pkgutil.walk_packages(coop_pin.__path__, "coop_pin."):
        if module.name != "coop_pin.__main__":  # that one runs the command line
            importlib.import_module(module.name)
    found, todo = set(), [ex.CoopPinError]
    while todo:
        cls = todo.pop()
        found.add(cls)
        todo.extend(cls.__subclasses__())
    return {c for c in found if c.__module__.startswith("coop_pin")}


def test_the_examples_cover_every_error_class():
    assert _all_error_classes() == {type(e) for e in EXAMPLES}


@pytest.mark.parametrize("error", EXAMPLES, ids=lambda e: type(e).__name__)
def test_an_error_survives_pickling(error):
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is type(error)
    assert str(again) == str(error) and str(error)
    assert again.args == error.args
    assert vars(again) == vars(error)
    assert isinstance(again, ex.CoopPinError)
