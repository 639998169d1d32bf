"""yourdfpy as an independent second reader of a URDF, for `coop-pin check` only.

The run path reads URDFs with urdfdom (Pinocchio) and `urdf_description` (the stdlib); this
module asks yourdfpy too and reports what it says, without failing the check: a file that
urdfdom reads but yourdfpy cannot load, or a finding of `yourdfpy.URDF.validate()`. Of its
validations, those urdfdom does not already refuse are a revolute or prismatic `<limit>` without
`lower` or `upper` (urdfdom, as the URDF format says, reads 0: a range the author may not mean).
Importing yourdfpy imports trimesh (0.5 s or more), which is why a run never calls this.
"""

from __future__ import annotations

import logging
from collections import Counter
from pathlib import Path

from .interrupts import signals_wait


def second_parser_findings(path: Path) -> list[str]:
    """What yourdfpy says of the URDF at `path` (no meshes loaded); empty when it finds nothing."""
    with signals_wait():  # trimesh (under yourdfpy) catches BaseException around its imports: a
        import yourdfpy  # Ctrl-C then would be lost; it waits for the import and acts after it
    logger = logging.getLogger("yourdfpy")
    disabled, logger.disabled = logger.disabled, True  # it logs what it then raises or returns
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        urdf.validate()
    except Exception as e:  # yourdfpy raises bare exceptions of several kinds
        return [f"it cannot load the file ({type(e).__name__}: {e})"]
    finally:
        logger.disabled = disabled
    counts = Counter(str(error) for error in urdf.errors)
    return [message if n == 1 else f"{message} ({n} times)" for message, n in counts.items()]


def second_parser_lines(paths: list[Path]) -> list[str]:
    """The report's lines: one per distinct file, with yourdfpy's findings or "no finding"."""
    lines = []
    for path in dict.fromkeys(paths):
        findings = second_parser_findings(path)
        verdict = "; ".join(findings) if findings else "no finding"
        lines.append(f"  second parser (yourdfpy) on {path.name}: {verdict}")
    return lines
