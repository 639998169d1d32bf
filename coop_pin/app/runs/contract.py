"""What a run folder is: its files, its manifest, and the names a run owns in it.

A run folder holds the three data files (`DATA_FILES`), `manifest.json`, the figures drawn from
the log (`RUN_FIGURES`, `ROBOT_FIGURES`), a failed run's traceback (`ERROR_FILE`) and, while a
file is written, its temporary (`.NAME.HEX.tmp`, `files.atomic_write`). Those are the names a
run owns: it replaces a folder holding only them, and removes only them.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Sequence
from typing import Any

MANIFEST = "manifest.json"
DATA_FILES = ("trajectory.npz", "metadata.json", "metrics.json")
ERROR_FILE = "error.txt"  # a failed run's traceback, for a developer (not in the manifest)
FORMAT = "coop-pin run folder"
VERSION = 1
# how a run ended (`coop_pin.verdict`: "not_converged" completed without tracking)
STATUSES = ("completed", "not_converged", "interrupted", "diverged", "failed")
MAX_JSON_BYTES = 64 * 2**20  # a metadata or metrics file is kilobytes; more is not one of ours

RUN_FIGURES = ("fig1_object.png", "lyapunov.png", "parameters.png", "constraint_residual.png")
ROBOT_FIGURES = ("fig2_force{}.png", "fig3_residual_s{}.png", "fig4_torque{}.png")
_TEMPORARY = re.compile(r"\.(?P<name>.+)\.[0-9a-f]{12}\.tmp")  # files.atomic_write's


def file_labels(names: Sequence[str]) -> list[str]:
    """Robot names as parts of file names: other characters than [A-Za-z0-9_.-] become "_"."""
    labels = [re.sub(r"[^A-Za-z0-9_.-]+", "_", name) for name in names]
    if len(set(labels)) < len(labels):  # two names alike once cleaned: number them
        labels = [f"{k + 1}_{label}" for k, label in enumerate(labels)]
    return labels


def robot_suffixes(robots: Sequence[str]) -> list[str]:
    """The part of each robot's figure names after the figure's (the first robot's: none)."""
    return ["" if k == 0 else f"_{label}" for k, label in enumerate(file_labels(robots))]


def owned_names(robots: Sequence[str]) -> set[str]:
    """The files a run folder of these robots holds: data files, manifest, error, figures.

    The figures are every one a run may draw (`coop_pin.app.plots.write.run_jobs`).
    """
    per_robot = {f.format(s) for f in ROBOT_FIGURES for s in robot_suffixes(robots)}
    return {*DATA_FILES, MANIFEST, ERROR_FILE, *RUN_FIGURES} | per_robot


def is_owned(name: str, owned: Iterable[str]) -> bool:
    """Whether `name` is one of `owned`, or the temporary file of one being written."""
    temporary = _TEMPORARY.fullmatch(name)
    return name in owned or (temporary is not None and temporary["name"] in owned)


def is_staging(name: str) -> bool:
    """Whether `name` is a run's staging folder's, or a replaced run's (`.NAME.coop-pin-...`)."""
    return name.startswith(".") and ".coop-pin-" in name


def _not_json(name: str) -> None:
    """Reject the constants Python's json accepts and RFC 8259 does not."""
    raise ValueError(f"{name} is not JSON")


def strict_object(data: bytes) -> dict[str, Any]:
    """Strict JSON (UTF-8, no NaN or Infinity) holding an object.

    Raises:
        ValueError: Not UTF-8, not JSON, too large or not an object (the reason, one line).
    """
    if len(data) > MAX_JSON_BYTES:
        raise ValueError(f"larger than {MAX_JSON_BYTES} bytes: not a run file")
    try:
        value = json.loads(data.decode("utf-8"), parse_constant=_not_json)
    except (ValueError, RecursionError) as e:  # UnicodeDecodeError and JSONDecodeError included
        raise ValueError(f"not valid JSON ({' '.join(str(e).split())[:160]})") from None
    if not isinstance(value, dict):
        raise ValueError(f"a JSON {type(value).__name__}, not an object")
    return value


def is_int(value: Any) -> bool:
    """Whether `value` is an integer (not a bool, which Python counts as one)."""
    return isinstance(value, int) and not isinstance(value, bool)


def manifest_problem(manifest: dict[str, Any]) -> str:
    """What is wrong with a manifest's fields ('' when nothing)."""
    if manifest.get("format") != FORMAT:
        return f"format is {manifest.get('format')!r}, not {FORMAT!r}"
    if manifest.get("version") != VERSION or not is_int(manifest.get("version")):
        return f"version {manifest.get('version')!r}; this coop-pin reads version {VERSION}"
    if not isinstance(manifest.get("run_id"), str) or not re.fullmatch(
        "[0-9a-f]{32}", manifest["run_id"]
    ):
        return "run_id is not 32 hexadecimal digits"
    if not is_int(manifest.get("samples")) or manifest["samples"] < 1:
        return f"samples is {manifest.get('samples')!r}, not a count of at least 1"
    files = manifest.get("files")
    if not isinstance(files, dict) or sorted(files) != sorted(DATA_FILES):
        return f"files must list exactly {', '.join(DATA_FILES)}"
    for name, entry in files.items():
        if not isinstance(entry, dict) or not is_int(entry.get("bytes")) or entry["bytes"] < 0:
            return f"{name}: bytes is not a size"
        if not isinstance(entry.get("sha256"), str) or not re.fullmatch(
            "[0-9a-f]{64}", entry["sha256"]
        ):
            return f"{name}: sha256 is not 64 hexadecimal digits"
    return ""
