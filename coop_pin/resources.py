"""Where the package's own URDF files live, in a source tree and after a plain `pip install .`."""

from __future__ import annotations

from pathlib import Path

from .errors import CoopPinError

_PACKAGE_DIR = Path(__file__).resolve().parent


def urdf_dir() -> Path:
    """Return the folder holding the shipped URDF files.

    A wheel ships them as `coop_pin/_urdf`; a source checkout (or an editable install) has them in
    the top-level `urdf/` folder beside the package.
    """
    for candidate in (_PACKAGE_DIR / "_urdf", _PACKAGE_DIR.parent / "urdf"):
        if candidate.is_dir():
            return candidate
    raise CoopPinError(f"the shipped URDF folder is missing (looked in {_PACKAGE_DIR})")


def shipped_urdf(name: str) -> Path:
    """Return the path of a shipped URDF file, e.g. `shipped_urdf("planar_3r")`."""
    path = urdf_dir() / (name if name.endswith(".urdf") else f"{name}.urdf")
    if not path.is_file():
        names = sorted(p.stem for p in urdf_dir().glob("*.urdf"))
        raise CoopPinError(f"no shipped URDF '{name}'; shipped: {', '.join(names)}")
    return path


def shipped_urdfs() -> list[Path]:
    """Return every shipped URDF file."""
    return sorted(urdf_dir().glob("*.urdf"))
