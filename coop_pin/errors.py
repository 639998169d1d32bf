"""The package's exception tree: every error a user can cause is a `CoopPinError`.

Each error carries what is needed to fix it (the file, the element, the valid choices) and mixes
in the builtin that callers would expect (`ValueError`, `FileNotFoundError`, `KeyError`).
Every one survives pickling with its message and attributes (a sweep's worker process sends
its errors back to the parent), whatever its constructor's signature.
"""

from __future__ import annotations

import difflib
import os
import signal
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _restore(cls: type[CoopPinError], args: tuple, state: dict) -> CoopPinError:
    """Rebuild a pickled error without its `__init__`, by its layout's builtin `__new__`."""
    layout: type = cls
    while layout.__module__ != "builtins":
        layout = layout.__base__ or BaseException
    error = layout.__new__(cls, *args)
    error.args = args
    error.__dict__.update(state)
    return error


class CoopPinError(Exception):
    """Base class of every error raised on purpose by coop-pin."""

    def __str__(self) -> str:
        """The message, also for the `KeyError` mix-ins (whose own `str` is the key's repr)."""
        return self.__dict__.get("_message") or super().__str__()

    def __reduce__(self) -> tuple:
        """Pickle as (class, args, attributes): subclasses' own `__init__` is not called again."""
        return _restore, (type(self), self.args, dict(self.__dict__))


class RobotLoadError(CoopPinError, ValueError):
    """A robot description cannot be turned into a usable model."""


class UrdfParseError(RobotLoadError):
    """A URDF file cannot be read: `problem` ("does not parse", "not found", ...), `reason`.

    `reason` is the parser's own explanation, or the fix.
    """

    def __init__(self, path: Path | str, reason: str, problem: str = "does not parse") -> None:
        self.path, self.reason, self.problem = Path(path), reason.strip(), problem
        super().__init__(f"URDF file {self.path} {problem}: {self.reason}")


class UrdfTooLarge(RobotLoadError):
    """A URDF file larger than coop-pin reads (bytes, links or moving joints), before it is parsed.

    Attributes:
        path: The file.
        found: What it has ("20000 links").
        limit: What coop-pin reads at most ("500 links").
    """

    def __init__(self, path: Path | str, found: str, limit: str, why: str = "") -> None:
        self.path, self.found, self.limit = Path(path), found, limit
        super().__init__(
            f"URDF file {self.path} has {found}; coop-pin reads at most {limit} ({why}real arms "
            "have far fewer): remove what the robot does not need (or make unused joints "
            'type="fixed"), or give the URDF of one arm'
        )


class MeshNotFound(RobotLoadError, FileNotFoundError):
    """A mesh referenced by a URDF is not found in any of the searched folders."""

    def __init__(self, urdf: Path | str, mesh: str, searched: Sequence[Path | str]) -> None:
        self.urdf, self.mesh, self.searched = Path(urdf), mesh, [str(p) for p in searched]
        where = ", ".join(self.searched) or "(no folder)"
        super().__init__(
            f"mesh '{mesh}' of {self.urdf} not found; searched: {where}. "
            "Pass package_dirs=[...] with the folder that holds the package."
        )


class FrameNotFound(RobotLoadError, KeyError):
    """A frame name is not in the model; `available` lists the valid names."""

    def __init__(self, name: str, available: Sequence[str], where: str = "the model") -> None:
        self.name, self.available = name, list(available)
        super().__init__(name)
        close = difflib.get_close_matches(name, self.available, n=1)
        guess = f"did you mean '{close[0]}'? " if close else ""
        self._message = (
            f"frame '{name}' not found in {os.path.normpath(where)}; {guess}available frames: "
            + ", ".join(self.available)
        )


class UnsupportedJoint(RobotLoadError):
    """A joint type the controllers cannot handle (they need nq == nv, one dof per joint)."""

    def __init__(self, urdf: Path | str, joint: str, joint_type: str) -> None:
        self.urdf, self.joint, self.joint_type = Path(urdf), joint, joint_type
        super().__init__(
            f"joint '{joint}' of {self.urdf} has type '{joint_type}', which is not supported; "
            "use 'revolute', 'continuous', 'prismatic' or 'fixed', or lock it with "
            "locked_joints=[...]"
        )


class MimicJoint(RobotLoadError):
    """A joint that mimics another: the controllers would take it for an independent one."""

    def __init__(self, urdf: Path | str, joint: str, mimicked: str) -> None:
        self.urdf, self.joint, self.mimicked = Path(urdf), joint, mimicked
        super().__init__(
            f"joint '{joint}' of {self.urdf} mimics joint '{mimicked}', which coop-pin does not "
            f"model (it would be an independent degree of freedom); lock it with "
            f"locked_joints=['{joint}'] (e.g. a gripper's finger), or remove its <mimic> element"
        )


class ObjectNotRigid(RobotLoadError):
    """The object's URDF has a joint that moves: the held object must be one rigid body."""

    def __init__(self, urdf: Path | str, joint: str, joint_type: str) -> None:
        self.urdf, self.joint, self.joint_type = Path(urdf), joint, joint_type
        super().__init__(
            f"joint '{joint}' of the object {self.urdf} has type '{joint_type}': the held object "
            "must be one rigid body; make the joint 'fixed' (or merge its links)"
        )


class GraspFrameError(RobotLoadError):
    """A grasp frame that exists but cannot hold: the world frame, a joint frame, the fixed base."""

    def __init__(
        self, urdf: Path | str, frame: str, problem: str, candidates: Sequence[str]
    ) -> None:
        self.urdf, self.frame, self.problem = Path(urdf), frame, problem
        self.candidates = list(candidates)
        super().__init__(
            f"grasp_frame '{frame}' of {self.urdf} {problem}; use a link or an operational "
            "frame that a joint moves: " + (", ".join(self.candidates) or "(none: no moving link)")
        )


class NonPhysicalInertia(RobotLoadError):
    """A link's mass or rotational inertia is not physical."""

    def __init__(self, urdf: Path | str, link: str, problem: str) -> None:
        self.urdf, self.link, self.problem = Path(urdf), link, problem
        super().__init__(f"link '{link}' of {self.urdf}: {problem}")


class UnknownRobot(RobotLoadError, KeyError):
    """A robot source that is neither a URDF file nor an example-robot-data name."""

    def __init__(self, source: str, available: Sequence[str]) -> None:
        self.source, self.available = source, list(available)
        super().__init__(source)
        close = difflib.get_close_matches(source, self.available, n=1)
        guess = f"did you mean '{close[0]}'? " if close else ""
        self._message = (
            f"robot '{source}' is neither an existing .urdf file nor an example-robot-data "
            f"name; {guess}fixed-base names: " + ", ".join(self.available)
        )


class SceneError(CoopPinError, ValueError):
    """A scene description is inconsistent (wrong sizes, unknown names, bad values)."""


class SceneFileError(SceneError):
    """A scene TOML file is wrong at a given key (and line, when known).

    Two keys are the file as a whole: "(file)" (missing, a folder, not UTF-8), named by the
    file alone, and "(syntax)" (not TOML), said so.
    """

    def __init__(self, path: Path | str, key: str, problem: str, line: int | None = None) -> None:
        self.path, self.key, self.line, self.problem = Path(path), key, line, problem
        at = f"{self.path}:{line}" if line is not None else str(self.path)
        where = {"(file)": "", "(syntax)": "not valid TOML: "}.get(key, f"key '{key}': ")
        super().__init__(f"{at}: {where}{problem}")


class MotionFileError(SceneError):
    """A motion's pose file (CSV or NPZ) is missing or wrong: names the file, the place, the fix.

    Attributes:
        path: The file.
        where: The place in it ("line 4, column 't'", "poses[3, 1] ('y')"), or "" for the file.
        problem: What is wrong and how to fix it.
    """

    def __init__(self, path: Path | str, where: str, problem: str) -> None:
        self.path, self.where, self.problem = Path(path), where, problem
        super().__init__(
            f"motion file {self.path}" + (f", {where}" if where else "") + f": {problem}"
        )


class LimitExceeded(SceneError):
    """The desired motion asks a joint for more than its URDF limit (effort, velocity, position).

    Attributes:
        robot: The robot's name.
        joint: The joint's (prefixed) name.
        quantity: "torque", "velocity" or "position".
        value: What the motion needs [N m or N; rad/s or m/s; rad or m].
        limit: The joint's limit, same unit (the bound it passes).
        t: The first time of the desired motion at which it does [s].
    """

    def __init__(
        self, robot: str, joint: str, quantity: str, value: float, limit: float, t: float
    ) -> None:
        self.robot, self.joint, self.quantity = robot, joint, quantity
        self.value, self.limit, self.t = value, limit, t
        if quantity == "torque":
            problem = (
                f"needs a torque of {value:.4g} N m to hold and move the object along the desired "
                f"motion, beyond its effort limit {limit:.4g} N m; the arms cannot carry this "
                "payload: lighten the object, add robots or grasps, or slow the motion "
                "(coop-pin run --no-limits still simulates the ideal, unsaturated law)"
            )
        elif quantity == "velocity":
            problem = (
                f"needs a speed of {value:.4g} on the desired path, beyond its velocity limit "
                f"{limit:.4g}; slow the motion (more time between its poses) so that every "
                "joint stays within its URDF velocity limit"
            )
        else:
            problem = (
                f"would reach {value:.4g} on the desired path, beyond its position limit "
                f"{limit:.4g}; move the object's poses (or the robots' bases) so that the path "
                "stays inside the joint's range"
            )
        super().__init__(f"robot '{robot}': joint '{joint}' at t = {t:.3f} s {problem}")


class CollisionOnPath(SceneError):
    """The desired motion puts two bodies into each other (robots, object, floor).

    Attributes:
        first, second: The intersecting collision objects' names (e.g. "left/panda_link5_0",
            "object/box_0", "floor").
        t: The first time of the desired motion at which they intersect [s].
    """

    def __init__(self, first: str, second: str, t: float, fix: str) -> None:
        self.first, self.second, self.t = first, second, t
        super().__init__(
            f"the desired motion puts '{first}' and '{second}' into each other at t = {t:.3f} s; "
            f"{fix}"
        )


class InitialStateError(CoopPinError, ValueError):
    """No joint state closes the grasps at t = 0 (unreachable or singular); names the robot."""

    def __init__(self, robot: str, problem: str) -> None:
        self.robot, self.problem = robot, problem
        super().__init__(f"robot '{robot}': {problem}")


class GraspOutOfReach(InitialStateError):
    """A grasp lies farther from the robot's first joint than its links reach."""


class PostureOutsideLimits(InitialStateError):
    """A grasp closes only with a joint outside its position limits."""


class SingularGrasp(InitialStateError):
    """Every posture that closes a grasp is singular (the task Jacobian loses rank)."""


class InverseKinematicsFailed(InitialStateError):
    """No seed of the inverse kinematics converged on a grasp that looks reachable."""


class PostureCollides(InitialStateError):
    """Every posture that closes the grasps puts a robot into another, the object or the floor."""


class JointNotFound(RobotLoadError, KeyError):
    """A joint name (e.g. in `locked_joints`) is not in the model; `available` lists the names."""

    def __init__(self, name: str, available: Sequence[str], where: str = "the model") -> None:
        self.name, self.available = name, list(available)
        super().__init__(name)
        self._message = f"joint '{name}' not found in {where}; available joints: " + ", ".join(
            self.available
        )


class RunFolderError(CoopPinError, FileNotFoundError):
    """A folder that is not one complete run: missing, damaged or mismatched files (names which)."""


class OutputPathError(CoopPinError, ValueError):
    """An output path coop-pin will not replace (a FIFO, device, link, or a folder of other files).

    Raised before any simulation, so that a wrong `--out` or `--html` costs no computation.
    """


class OutputWriteError(CoopPinError, OSError):
    """The file system refused to write an output (permission, read-only, full disk, quota).

    Attributes:
        path: The output that could not be written.
        errno: The operating system's error number (e.g. `errno.ENOSPC`).
        rescued: Where the run was saved instead (a run folder in the system's temporary
            directory), or None when nothing was saved.
        metrics: The run's metrics when a computed run could not be written (so that its numbers
            are not lost), else None.
    """

    def __init__(
        self,
        message: str,
        path: Path | str,
        errno: int | None,
        rescued: Path | None = None,
        metrics: dict | None = None,
    ) -> None:
        super().__init__(message)
        self.path, self.errno, self.rescued, self.metrics = Path(path), errno, rescued, metrics


class LogTooLarge(CoopPinError, MemoryError):
    """A run whose log would not fit in the memory available, refused before it starts.

    Attributes:
        samples: The run's samples.
        needed: The memory its log would take at its peak [bytes].
        available: The memory available when it was asked [bytes].
        fits: The longest duration whose log fits [s].
    """

    def __init__(self, samples: int, needed: int, available: int, fits: float) -> None:
        self.samples, self.needed, self.available, self.fits = samples, needed, available, fits
        super().__init__(
            f"the run's log of {samples} samples would need about {_bytes(needed)} of memory, "
            f"and {_bytes(available)} are available; shorten the run (at most {fits:.4g} s fits "
            "now: --duration, [run] duration) or lengthen the control period (fewer samples: "
            "[control] period, --set control.period=...)"
        )


def _bytes(count: int) -> str:
    """A memory size in GB (or MB below 1 GB), three digits."""
    return f"{count / 1e9:.3g} GB" if count >= 1e9 else f"{count / 1e6:.3g} MB"


class FiguresNotDrawn(CoopPinError, RuntimeError):
    """Some figures of a run could not be drawn; the others, and the run's files, are written.

    Attributes:
        failed: File name -> why it was not drawn (the exception's type and message).
        paths: The figures that were written.
    """

    def __init__(self, failed: dict[str, str], paths: list[Path]) -> None:
        listing = "; ".join(f"{name}: {why}" for name, why in failed.items())
        super().__init__(
            f"{len(failed)} figure(s) not drawn ({listing}); the others are written, and the "
            "run's data files are unaffected"
        )
        self.failed, self.paths = failed, paths


class SignalInterrupt(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP stopped coop-pin: Ctrl-C's exception, with the signal's number.

    Not a `CoopPinError`: like `KeyboardInterrupt`, `except Exception` does not catch it.

    Attributes:
        signum: The signal (`signal.SIGTERM`, ...); the command line exits with 128 + signum.
        written: The run folder that was written completely before the signal was acted on
            (it came while the folder was being written), or None.
        summary: That run's `RunSummary` (its status, message and metrics), or None.
    """

    def __init__(self, signum: int, written: Path | None = None, summary: Any = None) -> None:
        super().__init__(signum)
        self.signum, self.written, self.summary = int(signum), written, summary

    @property
    def name(self) -> str:
        """The signal's name, e.g. 'SIGTERM'."""
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    def __str__(self) -> str:
        return f"interrupted by {self.name}" + (
            f" after the run folder {self.written} was written completely" if self.written else ""
        )


class KernelNotBuilt(CoopPinError, RuntimeError):
    """A compiled kernel was asked for (`compiled=True`) but the install did not build it."""

    def __init__(self, kernel: str) -> None:
        super().__init__(
            f"the compiled {kernel} is not available: reinstall with a C++ compiler "
            "(COOP_PIN_REQUIRE_KERNEL=1 pip install -e . reports why), unset COOP_PIN_PURE_PYTHON, "
            "or pass compiled=None to use the numpy form"
        )


class CompiledLoopMismatch(CoopPinError, ImportError):
    """The compiled loop was built against another `pin` than the one installed.

    Or it does not load with it; the message names both and the fix (`coop_pin.compiled_loop`).
    """


class PlantDiverged(CoopPinError, RuntimeError):
    """A plant's simulation became unstable (MuJoCo's NaN, inf or huge acceleration).

    The run that steps it ends "diverged" with this message, its samples before kept.
    """


class PlantNotReset(CoopPinError, RuntimeError):
    """A plant was measured or advanced before `reset` gave it a state."""

    def __init__(self, call: str) -> None:
        super().__init__(
            f"{call}() before reset(); call reset(q, v) with a state that closes every "
            "grasp (coop_pin.initial_state(scene, desired) gives one)"
        )


class UnstableGains(CoopPinError, ValueError):
    """The sampled loop cannot hold a scene's gains: a mode of its one-sample map grows.

    The message names the robot, the mode's spectral radius and growth rate, the part of the
    loop it lives in, and a gain with a value whose margin holds (`coop_pin.margin`).
    """


class ControllerError(CoopPinError, ValueError):
    """A controller was called against its contract (see `coop_pin.interfaces`)."""


class ControllerNotReset(ControllerError, RuntimeError):
    """`update` was called before `reset` gave the controller its first reading."""

    def __init__(self, name: str) -> None:
        super().__init__(
            f"controller of robot '{name}': update() before reset(); call "
            "reset(q0, t0) with the first encoder reading"
        )


class MeasurementError(ControllerError):
    """A reading has the wrong size or type, or is not finite (names the robot and the signal)."""


class SampleTimingError(ControllerError):
    """A sample came at another time than one control period after the last one."""


class InvalidValue(CoopPinError, ValueError):
    """A value fails its check (`coop_pin.validation`): names the key, the problem, a valid value.

    Callers that know where the key lives (a robot, a file and line, a sweep point, an option)
    re-raise it with that context; `key` and `problem` are kept for them.
    """

    def __init__(self, key: str, problem: str) -> None:
        self.key, self.problem = key, problem
        super().__init__(f"{key}: {problem}")


class SweepError(CoopPinError, ValueError):
    """A sweep cannot start: an unknown parameter, a bad value, a point, the output file."""


class SchedulerUnreachable(CoopPinError, ConnectionError):
    """No Dask scheduler answers at the given address within the timeout."""

    def __init__(self, address: str, timeout: float, reason: str) -> None:
        self.address, self.timeout, self.reason = address, timeout, reason
        super().__init__(
            f"no Dask scheduler answers at {address} within {timeout:g} s ({reason}); start one "
            "(dask scheduler prints its address), check the address, or leave out --scheduler "
            "to run on local processes"
        )


class ViewerError(CoopPinError, OSError):
    """The live viewer cannot start: a host that is not this machine's, or a server that fails."""
