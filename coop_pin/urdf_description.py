"""The few fields of a URDF file that the load-time checks read, from the XML with the stdlib.

Links (name, mass, rotational inertia, mesh filenames) and joints (name, type, child link, mimicked
joint), read the way urdfdom (inside Pinocchio) reads them: the first `<inertial>`, `<mass>`,
`<inertia>` and `<child>` of their parent, the first child of a `<geometry>`, and numbers in
urdfdom's grammar (decimal, optional exponent; no `nan`, `inf`, hex or trailing text).

Where urdfdom meets an `<inertial>` it cannot read (no `<mass>`, a missing `ixx`, `mass="abc"`,
an origin of two numbers) it logs an error and builds the model anyway, that link's inertia zero;
the reader refuses those with a `UrdfParseError` that names the link, the attribute and the fix.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import UrdfParseError

_NUMBER = re.compile(r"[ \t\n\v\f\r]*[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_INERTIA_ATTRIBUTES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_ZEROED = "Pinocchio would load the link with zero inertia"
# The largest numbers a URDF's links and joints may hold: beyond them a value is a typo (units
# off by thousands), and 1e308 overflowed the kinematics into a LinAlgError
MAX_URDF_LENGTH = 1000.0  # [m]: an origin's coordinates
MAX_URDF_MASS = 1e6  # [kg], and [kg m^2] for an inertia's entries
_LIMITS = {"m": MAX_URDF_LENGTH, "kg": MAX_URDF_MASS, "kg m^2": MAX_URDF_MASS}


@dataclass(frozen=True, eq=False)
class UrdfLink:
    """A link as the checks see it.

    Attributes:
        name: The link's name.
        mass: Mass of its `<inertial>` [kg]; 0 when it has none.
        inertia: Rotational inertia about its centre of mass (symmetric 3x3) [kg m^2]; None when
            the link has no `<inertial>`.
        meshes: Filenames of its visual and collision meshes, as written in the file.
    """

    name: str
    mass: float
    inertia: np.ndarray | None
    meshes: tuple[str, ...]


@dataclass(frozen=True)
class UrdfJoint:
    """A joint as the checks see it: name, type, child link and the joint it mimics (or None)."""

    name: str
    type: str
    child: str
    mimic: str | None


@dataclass(frozen=True)
class UrdfDescription:
    """The links and joints of a URDF file, in file order."""

    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]


def read_description(path: Path, text: bytes) -> UrdfDescription:
    """The description of the URDF `text` (the bytes of `path`, named in errors).

    Raises:
        UrdfParseError: An XML syntax error (with its line), a root that is not `<robot>`, a link
            or joint without a name, a joint without a type or a child link, a `<mimic>` without
            a joint, or an `<inertial>` urdfdom cannot read.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise UrdfParseError(path, f"XML syntax error: {e}") from e
    if root.tag != "robot":
        raise UrdfParseError(
            path, f"its root element is <{root.tag}>; a URDF file holds one <robot name=...>"
        )
    links = tuple(_link(path, element) for element in root.findall("link"))
    joints = tuple(_joint(path, element) for element in root.findall("joint"))
    return UrdfDescription(links, joints)


def _name(path: Path, element: ET.Element) -> str:
    """The element's `name` attribute; a missing or empty one raises `UrdfParseError`."""
    name = element.get("name")
    if not name:
        raise UrdfParseError(path, f'a <{element.tag}> has no name; give it name="..."')
    return name


def _link(path: Path, element: ET.Element) -> UrdfLink:
    """Read a `<link>`: its name, its inertial and its mesh filenames."""
    name = _name(path, element)
    inertial = element.find("inertial")
    mass, inertia = (0.0, None) if inertial is None else _inertial(path, name, inertial)
    meshes = tuple(
        mesh
        for kind in ("visual", "collision")
        for geometry in element.findall(f"{kind}/geometry")
        if (mesh := _mesh_filename(geometry))
    )
    return UrdfLink(name, mass, inertia, meshes)


def _mesh_filename(geometry: ET.Element) -> str | None:
    """The filename of a `<geometry>` whose shape (its first child) is a `<mesh>`, else None."""
    shape = next(iter(geometry), None)
    return shape.get("filename") if shape is not None and shape.tag == "mesh" else None


def _inertial(path: Path, link: str, inertial: ET.Element) -> tuple[float, np.ndarray]:
    """The mass [kg] and the 3x3 rotational inertia [kg m^2] of an `<inertial>`, all required."""
    where = f"link '{link}'"
    origin = inertial.find("origin")
    if origin is not None:
        for attribute in ("xyz", "rpy"):
            _vector(path, where, origin, attribute, "m" if attribute == "xyz" else "rad")
    mass = _number(path, where, _required(path, where, inertial, "mass"), "value", "kg")
    element = _required(path, where, inertial, "inertia")
    ixx, ixy, ixz, iyy, iyz, izz = (
        _number(path, where, element, attribute, "kg m^2") for attribute in _INERTIA_ATTRIBUTES
    )
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    inertia.flags.writeable = False
    return mass, inertia


def _required(path: Path, where: str, inertial: ET.Element, tag: str) -> ET.Element:
    """The `<inertial>`'s first `<tag>`; a missing one raises `UrdfParseError`."""
    element = inertial.find(tag)
    if element is None:
        example = '<mass value="..."/> [kg]' if tag == "mass" else "<inertia ixx=... izz=.../>"
        raise UrdfParseError(
            path,
            f"{where}: its <inertial> has no <{tag}>; add {example}, or remove the <inertial> "
            f"({_ZEROED})",
        )
    return element


def _number(path: Path, where: str, element: ET.Element, attribute: str, unit: str) -> float:
    """A required number attribute in urdfdom's grammar, finite, as a float."""
    text = element.get(attribute)
    if text is None:
        problem = "has no"
    elif not _NUMBER.fullmatch(text) or not math.isfinite(float(text)):
        problem = f"has a malformed ({text!r})"
    else:
        return _within(path, where, element, attribute, float(text), unit)
    raise UrdfParseError(
        path,
        f"{where}: <{element.tag}> {problem} {attribute}; write it as a finite decimal number "
        f"such as 0.5 or 2e-3 [{unit}] ({_ZEROED})",
    )


def _within(
    path: Path, where: str, element: ET.Element, attribute: str, value: float, unit: str
) -> float:
    """`value` when it is within the limit of its unit (`_LIMITS`), else `UrdfParseError`."""
    limit = _LIMITS.get(unit)
    if limit is not None and abs(value) > limit:
        raise UrdfParseError(
            path,
            f"{where}: <{element.tag} {attribute}=...> holds {value:g}, beyond {limit:g} [{unit}] "
            f"in size; write it in {unit} (a larger value is a typo)",
        )
    return value


def _vector(path: Path, where: str, element: ET.Element, attribute: str, unit: str) -> None:
    """Check an optional attribute of three numbers (a missing one means zeros, as in urdfdom)."""
    text = element.get(attribute)
    if text is None:
        return
    parts = text.split()
    if len(parts) != 3 or not all(_NUMBER.fullmatch(p) and math.isfinite(float(p)) for p in parts):
        raise UrdfParseError(
            path,
            f"{where}: <{element.tag} {attribute}={text!r}> must be three finite decimal numbers "
            f'separated by spaces, such as "0 0.1 0" [{unit}] ({_ZEROED})',
        )
    for part in parts:
        _within(path, where, element, attribute, float(part), unit)


def _joint_origin(path: Path, name: str, joint: ET.Element) -> None:
    """A joint's origin within `MAX_URDF_LENGTH` (a malformed one is urdfdom's to report)."""
    origin = joint.find("origin")
    text = origin.get("xyz") if origin is not None else None
    if origin is None or text is None:
        return
    for part in text.split():
        if _NUMBER.fullmatch(part):
            _within(path, f"joint '{name}'", origin, "xyz", float(part), "m")


def _joint_axis(path: Path, name: str, joint: ET.Element) -> None:
    """A moving joint's axis: a direction whose length a parser can normalize.

    1e308 overflowed the normalization. A fixed joint's axis is not read (example-robot-data's
    fixed joints carry "0 0 0").
    """
    if joint.get("type") not in ("revolute", "continuous", "prismatic"):
        return
    axis = joint.find("axis")
    text = axis.get("xyz") if axis is not None else None
    parts = text.split() if text is not None else []
    if len(parts) != 3 or not all(_NUMBER.fullmatch(p) for p in parts):
        return  # absent (the default x axis) or malformed: urdfdom's to report
    length = math.hypot(*(float(p) for p in parts))
    if not 1e-9 < length <= MAX_URDF_LENGTH:
        raise UrdfParseError(
            path,
            f"joint '{name}': <axis xyz={text!r}> must be a direction of length between 1e-9 "
            f'and {MAX_URDF_LENGTH:g}, such as "0 0 1" (it is normalized), got length {length:g}',
        )


def _joint(path: Path, element: ET.Element) -> UrdfJoint:
    """Read a `<joint>`: its name, type, child link and mimicked joint."""
    name = _name(path, element)
    joint_type = element.get("type")
    if not joint_type:
        raise UrdfParseError(
            path, f"joint '{name}' has no type; give it type=\"revolute\" (or another type)"
        )
    child = element.find("child")
    child_link = child.get("link") if child is not None else None
    if not child_link:
        raise UrdfParseError(
            path, f"joint '{name}' has no <child link=\"...\"/>; name the link it moves"
        )
    _joint_origin(path, name, element)
    _joint_axis(path, name, element)
    mimic = element.find("mimic")
    if mimic is not None and not mimic.get("joint"):
        raise UrdfParseError(
            path,
            f"joint '{name}': its <mimic> has no joint=\"...\"; name the joint it follows, or "
            "remove the <mimic>",
        )
    return UrdfJoint(name, joint_type, child_link, None if mimic is None else mimic.get("joint"))
