"""An object pose time series read from a file, for a `[motion]` of kind "file" (theory §4.3.1).

- CSV: one sample per line, `t, x, y, theta` (planar object) or `t, x, y, z, roll, pitch, yaw`
  (free object) [s, m, rad]; an optional first line naming those columns; blank lines and lines
  starting with `#` are skipped.
- NPZ: arrays `t`, shape (n,), and `poses`, shape (n, 3) or (n, 6), read without pickle.

Every sample is checked before anything uses it: at least 2, finite numbers, times >= 0 and
increasing by MIN_INTERVAL or more; `MotionFileError` names the file, the line (or array entry)
and the fix.
"""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import MotionFileError
from .spec import MIN_INTERVAL

MAX_SAMPLES = 200_000  # a pose file's most samples (200 s at 1 kHz); refused before it is read
COLUMNS: dict[str, tuple[str, ...]] = {
    "planar": ("t", "x", "y", "theta"),
    "free": ("t", "x", "y", "z", "roll", "pitch", "yaw"),
}


class PoseSeries(NamedTuple):
    """Sample times [s] (n,) and poses (n, 3 or 6) [m, rad], checked."""

    times: np.ndarray
    poses: np.ndarray


def read_pose_file(path: Path | str, root_joint: str) -> PoseSeries:
    """The checked samples of a .csv or .npz pose file for an object on `root_joint`."""
    path = Path(path)
    columns = COLUMNS["planar" if root_joint == "planar" else "free"]
    if path.suffix.lower() not in (".csv", ".npz"):
        raise MotionFileError(path, "", "must be a .csv or .npz file (see `file` of [motion])")
    if not path.is_file():
        problem = "not found (or not a file); give a path relative to the scene file, or absolute"
        raise MotionFileError(path, "", problem)
    if path.suffix.lower() == ".csv":
        table, places = _read_csv(path, columns)
    else:
        table, places = _read_npz(path, len(columns) - 1)
    return _checked(path, table, columns, places)


def _read_csv(path: Path, columns: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
    """The numbers of a CSV pose file, one row per sample, and each row's 'line N'."""
    rows: list[list[float]] = []
    places: list[str] = []
    with path.open(newline="", encoding="utf-8", errors="replace") as handle:
        for number, cells in enumerate(csv.reader(handle), start=1):
            cells = [c.strip() for c in cells]
            if not any(cells) or cells[0].startswith("#"):
                continue
            if not places and _is_header(cells):
                _check_header(path, number, cells, columns)
                places.append("header")
                continue
            rows.append(_numbers(path, number, cells, columns))
            places.append(f"line {number}")
            if len(rows) > MAX_SAMPLES:
                raise MotionFileError(path, f"line {number}", _too_many(f"more than {MAX_SAMPLES}"))
    samples = [p for p in places if p != "header"]
    return np.array(rows, dtype=float).reshape(-1, len(columns)), samples


def _is_header(cells: list[str]) -> bool:
    """A line whose first cell is not a number."""
    try:
        float(cells[0])
    except ValueError:
        return True
    return False


def _check_header(path: Path, number: int, cells: list[str], columns: tuple[str, ...]) -> None:
    """The header must name the columns in order."""
    if [c.lower() for c in cells] != list(columns):
        raise MotionFileError(
            path,
            f"line {number}",
            f"the header {', '.join(cells)} is not {', '.join(columns)}; name these columns in "
            "this order, or start with the first sample",
        )


def _numbers(path: Path, number: int, cells: list[str], columns: tuple[str, ...]) -> list[float]:
    """One CSV line's numbers; the line and column of a missing column or a non-number."""
    if len(cells) != len(columns):
        raise MotionFileError(
            path,
            f"line {number}",
            f"has {len(cells)} columns, expected {len(columns)} ({', '.join(columns)}); write one "
            "sample per line",
        )
    values = []
    for name, cell in zip(columns, cells, strict=True):
        try:
            values.append(float(cell))
        except ValueError:
            where = f"line {number}, column '{name}'"
            problem = (
                f"{cell!r} is not a number; write numbers only (a header may name the columns "
                "on the first line)"
            )
            raise MotionFileError(path, where, problem) from None
    return values


def _read_npz(path: Path, size: int) -> tuple[np.ndarray, list[str]]:
    """[t, poses] of an NPZ pose file as one table, and each row's 'poses[i]'."""
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):  # a .npy (one array) named .npz
            raise ValueError("it holds one array, not named arrays (a .npy file?)")
        with archive:
            for key in ("t", "poses"):
                if key in archive.files and _rows_of(archive, key) > MAX_SAMPLES:
                    raise MotionFileError(path, key, _too_many(f"{_rows_of(archive, key)}"))
            arrays = {key: archive[key] for key in ("t", "poses") if key in archive.files}
    except MotionFileError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        problem = (
            f"cannot be read as NPZ without pickle ({e}); save it with np.savez(path, t=, poses=)"
        )
        raise MotionFileError(path, "", problem) from None
    for key in ("t", "poses"):
        if key not in arrays:
            raise MotionFileError(
                path, "", f"has no array '{key}'; save np.savez(path, t=, poses=)"
            )
    times, poses = arrays["t"], arrays["poses"]
    if times.ndim != 1 or poses.shape != (times.size, size) or poses.dtype.kind not in "iuf":
        raise MotionFileError(
            path,
            "",
            f"t has shape {times.shape} and poses {poses.shape} ({poses.dtype}); need t of shape "
            f"(n,) and poses of numbers of shape (n, {size}), one pose per time",
        )
    if times.dtype.kind not in "iuf":
        raise MotionFileError(path, "t", f"holds {times.dtype} values; save the times as numbers")
    return np.column_stack([times, poses]).astype(float), [
        f"sample {i} (t[{i}], poses[{i}])" for i in range(times.size)
    ]


def _checked(
    path: Path, table: np.ndarray, columns: tuple[str, ...], places: list[str]
) -> PoseSeries:
    """The samples as a `PoseSeries` once at least 2, finite, and at times >= 0 increasing."""
    if len(table) < 2:
        raise MotionFileError(
            path,
            "",
            f"has {len(table)} sample(s); a motion needs at least 2 ({', '.join(columns)})",
        )
    bad = np.argwhere(~np.isfinite(table))
    if bad.size:
        row, column = bad[0]
        where = f"{places[row]}, column '{columns[column]}'"
        raise MotionFileError(
            path, where, f"{table[row, column]} is not finite; give every sample finite numbers"
        )
    times = table[:, 0]
    if times[0] < 0:
        raise MotionFileError(
            path,
            f"{places[0]}, column 't'",
            f"time {times[0]:g} s is < 0; the run starts at t = 0 s, so give times >= 0",
        )
    late = np.flatnonzero(np.diff(times) < MIN_INTERVAL)
    if late.size:
        i = late[0] + 1
        raise MotionFileError(
            path,
            f"{places[i]}, column 't'",
            f"time {times[i]:g} s is less than {MIN_INTERVAL:g} s after the previous "
            f"{times[i - 1]:g} s; times must increase (sort the samples and drop repeated times)",
        )
    return PoseSeries(times.copy(), table[:, 1:].copy())


def _rows_of(archive: np.lib.npyio.NpzFile, key: str) -> int:
    """The first dimension of an NPZ array, from its header (the array is not read)."""
    if archive.zip is None:  # (closed)
        raise ValueError("the archive is closed")
    with archive.zip.open(f"{key}.npy") as stored:
        major, _ = np.lib.format.read_magic(stored)
        read = (
            np.lib.format.read_array_header_1_0
            if major == 1
            else np.lib.format.read_array_header_2_0
        )
        shape, _, _ = read(stored)
    return int(shape[0]) if shape else 1


def _too_many(count: str) -> str:
    """The problem of a pose file with too many samples."""
    return (
        f"has {count} samples; a motion takes at most {MAX_SAMPLES}: resample it (the motion is "
        "a spline through the samples: one every 1-10 ms is plenty)"
    )
