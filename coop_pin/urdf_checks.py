"""Checks of a URDF file that Pinocchio does not make, with errors that say the fix.

urdfdom (inside Pinocchio) prints the real reason of a parse failure on C-level stderr and raises a
generic error, loads a link whose `<inertial>` it cannot read as massless, and rejects neither
negative masses nor non-PSD inertias (checked by hand on pin 4.1). These functions close those
gaps; they read the file's `UrdfDescription` (`urdf_description`, the stdlib's XML parser).
"""

from __future__ import annotations

import os
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import numpy as np

from .errors import (
    MeshNotFound,
    MimicJoint,
    NonPhysicalInertia,
    ObjectNotRigid,
    UnsupportedJoint,
    UrdfParseError,
    UrdfTooLarge,
)
from .urdf_description import UrdfDescription, read_description

SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
# The largest URDF read, checked on its size and its bytes before any parser runs (a 20,000-link
# file took minutes in silence). Real ones are far below: example-robot-data's largest,
# tiago_dual, is 211 kB of 130 links and 101 moving joints.
MAX_URDF_BYTES = 10_000_000
MAX_URDF_LINKS = 500
# Moving joints: Pinocchio's `Data` of a model grows as the cube of its degrees of freedom (about
# 65 nv^3 bytes, measured on pin 4.1: 0.5 GB at 200, 8 GB at 500); a scene's total is bounded too
MAX_DOF = 200
_LINK = re.compile(rb"<link[\s/>]")
_MOVING_JOINT = re.compile(
    rb"<joint\s[^>]*?\btype\s*=\s*[\"'](revolute|continuous|prismatic|planar|floating)[\"']"
)
_UNBOUNDED = "1e300"  # [rad]: the range written for a continuous joint (the model's is then inf)
_INERTIA_TOLERANCE = 1e-12
T = TypeVar("T")


def read_urdf_bytes(path: Path) -> bytes:
    """The file's bytes; a missing file, a folder or an unreadable file raise `UrdfParseError`."""
    if path.is_dir():
        raise UrdfParseError(path, "name the .urdf file inside it", "is a folder, not a file")
    if not path.is_file():
        raise UrdfParseError(
            path,
            "check the path (in a scene file, a relative path starts at its folder)",
            "not found",
        )
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise UrdfTooLarge(path, f"{size} bytes", str(MAX_URDF_BYTES))
        text = path.read_bytes()
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise UrdfParseError(path, f"it cannot be read ({reason}); check its permissions") from e
    check_urdf_size(path, text)
    return text


def check_urdf_size(path: Path, text: bytes) -> None:
    """Raise `UrdfTooLarge` for more `<link>`s or moving joints than coop-pin reads.

    Counted on the bytes (a regular expression, milliseconds): before any XML parser runs.
    """
    links = len(_LINK.findall(text))
    if links > MAX_URDF_LINKS:
        raise UrdfTooLarge(path, f"{links} links", str(MAX_URDF_LINKS))
    moving = len(_MOVING_JOINT.findall(text))
    if moving > MAX_DOF:
        why = "Pinocchio's memory grows as the cube of their count; "
        raise UrdfTooLarge(path, f"{moving} moving joints", str(MAX_DOF), why)


def parse_urdf(path: Path) -> UrdfDescription:
    """Read `path` into the description the checks take (syntax errors name their line)."""
    return read_description(path, read_urdf_bytes(path))


def check_one_parent_per_link(path: Path, urdf: UrdfDescription) -> None:
    """Raise `UrdfParseError` for a link that is the child of two joints.

    A URDF is a tree: each link but the root hangs from one joint. urdfdom (pin 4.1) keeps the
    last of the two: Pinocchio then builds a model without the other joint, or fails with an
    error about another link (its tree no longer reaches it).
    """
    parent_joint: dict[str, str] = {}
    for joint in urdf.joints:
        if joint.child in parent_joint:
            raise UrdfParseError(
                path,
                f"link '{joint.child}' is the child of joints '{parent_joint[joint.child]}' and "
                f"'{joint.name}'; a link hangs from one joint: remove one of them (Pinocchio "
                "would drop one without a word, or fail on another link)",
            )
        parent_joint[joint.child] = joint.name


def check_object_joints(path: Path, urdf: UrdfDescription) -> None:
    """Raise `ObjectNotRigid` for a joint of the held object that is not fixed."""
    for joint in urdf.joints:
        if joint.type != "fixed":
            raise ObjectNotRigid(path, joint.name, joint.type)


def check_joint_types(path: Path, urdf: UrdfDescription, locked: Sequence[str] = ()) -> None:
    """Raise `UnsupportedJoint` for a joint the controllers cannot handle (unless it is locked)."""
    for joint in urdf.joints:
        if joint.type not in SUPPORTED_JOINT_TYPES and joint.name not in locked:
            raise UnsupportedJoint(path, joint.name, joint.type)


def check_mimic_joints(path: Path, urdf: UrdfDescription, locked: Sequence[str] = ()) -> None:
    """Raise `MimicJoint` for a joint that mimics another (unless it is locked).

    Pinocchio would read it as an independent joint: the model would have a degree of freedom
    the real mechanism does not. A fixed joint's `<mimic>` moves nothing (example-robot-data's
    TALOS arm has six) and is left alone.
    """
    for joint in urdf.joints:
        if joint.mimic is not None and joint.type != "fixed" and joint.name not in locked:
            raise MimicJoint(path, joint.name, joint.mimic)


def continuous_as_revolute(text: bytes) -> tuple[str, list[str]] | None:
    """The URDF with every `continuous` joint written as an unbounded `revolute` one.

    Pinocchio models a continuous joint with (cos, sin), nq = 2 for nv = 1; the controllers
    need nq == nv. A revolute joint about the same axis with the range +-1e300 rad has the
    same kinematics and dynamics with one angle (its effort and velocity limits are kept; the
    caller makes the range infinite in the model). Returns the text and the joints' names, or
    None when there is no continuous joint.
    """
    root = ET.fromstring(text)
    names = []
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
        limit.set("lower", f"-{_UNBOUNDED}")
        limit.set("upper", _UNBOUNDED)
        limit.set("effort", limit.get("effort", "0"))  # 0: unlimited (RobotModel.effort_limits)
        limit.set("velocity", limit.get("velocity", "0"))
        names.append(str(joint.get("name")))
    if not names:
        return None
    return ET.tostring(root, encoding="unicode"), names


def check_inertials(path: Path, urdf: UrdfDescription) -> None:
    """Raise `NonPhysicalInertia` for a negative mass, a non-PSD inertia or a massless robot."""
    total_mass = 0.0
    for link in urdf.links:
        if link.inertia is None:
            continue
        mass = link.mass
        if not np.isfinite(mass) or mass < 0.0:
            raise NonPhysicalInertia(path, link.name, f"mass {mass} kg must be finite and >= 0")
        eig = np.linalg.eigvalsh(link.inertia)
        if not np.all(np.isfinite(eig)) or eig[0] < -_INERTIA_TOLERANCE:
            raise NonPhysicalInertia(
                path,
                link.name,
                "rotational inertia is not positive semi-definite (eigenvalues "
                f"{', '.join(f'{e:.3g}' for e in eig)} kg m^2)",
            )
        total_mass += mass
    if total_mass <= 0.0:
        raise NonPhysicalInertia(
            path, "(all links)", f"total mass {total_mass} kg must be positive; add <inertial>"
        )


def mesh_filenames(urdf: UrdfDescription) -> Iterator[str]:
    """Yield every mesh filename of the visual and collision geometry, as written in the file."""
    for link in urdf.links:
        yield from link.meshes


def resolve_mesh(filename: str, urdf_dir: Path, package_dirs: Sequence[Path]) -> list[Path]:
    """Return the candidate paths of a mesh, in search order (the first existing one is used)."""
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        return [Path(d) / rest for d in package_dirs]
    if filename.startswith("file://"):
        return [Path(filename[len("file://") :])]
    candidate = Path(filename)
    return [candidate] if candidate.is_absolute() else [urdf_dir / candidate]


def check_meshes(path: Path, urdf: UrdfDescription, package_dirs: Sequence[Path]) -> None:
    """Raise `MeshNotFound` (with the paths searched) for the first mesh that does not exist."""
    for filename in mesh_filenames(urdf):
        candidates = resolve_mesh(filename, path.parent, package_dirs)
        if not any(c.is_file() for c in candidates):
            raise MeshNotFound(path, filename, candidates)


def default_package_dirs(path: Path) -> list[Path]:
    """Folders searched for `package://` meshes when none are given: the URDF's ancestors."""
    return list(path.resolve().parents)


@contextmanager
def captured_c_stderr() -> Iterator[list[str]]:
    """Capture what C/C++ code writes on file descriptor 2; the text is appended to the list."""
    sink: list[str] = []
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield sink
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            sink.append(tmp.read().decode(errors="replace"))


def call_urdf_parser(path: Path, build: Callable[[], T]) -> T:
    """Run Pinocchio's URDF parser `build`; a failure raises `UrdfParseError` (urdfdom's reason)."""
    with captured_c_stderr() as err:
        try:
            result = build()
            failure: Exception | None = None
        except (ValueError, RuntimeError) as e:
            failure = e
    if failure is not None:
        reason = " ".join(line.strip() for line in "".join(err).splitlines() if line.strip())
        raise UrdfParseError(path, reason or str(failure)) from failure
    return result
