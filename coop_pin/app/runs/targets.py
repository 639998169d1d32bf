"""Output paths checked before anything is computed: outputs touch only what they own.

A run folder replaces nothing, an empty folder, or a verified run folder holding only its run's
files (`check_run_target`); an output file replaces nothing or a regular file outside any run
folder, and only one coop-pin wrote (`check_file_target`, its `Written` recognizer: a playback,
a sweep's table). Neither may be, or hold, one of the command's inputs, and each
place is probed for write permission. Refusals are one-line `OutputPathError`s that say the fix.
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

from ...errors import OutputPathError
from .contract import (
    FORMAT,
    MANIFEST,
    MAX_JSON_BYTES,
    is_owned,
    manifest_problem,
    owned_names,
    strict_object,
)
from .files import kind_of, mode_of, open_folder, probe_folder

_MOVE = "pass a new folder, or move your files"


def _listing(names: list[str]) -> str:
    return ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")


def json_file(dir_fd: int, name: str) -> dict[str, Any]:
    """The JSON object in the regular file `name` of the folder `dir_fd`.

    Raises:
        ValueError: Absent, not a regular file, or not a strict JSON object (why, one line).
    """
    flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(name, flags, dir_fd=dir_fd)
    except FileNotFoundError:
        raise ValueError(f"no {name}") from None
    except OSError as e:
        raise ValueError(f"its {name} cannot be read ({e.strerror})") from None
    with os.fdopen(fd, "rb") as handle:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise ValueError(f"its {name} is a {kind_of(mode)}")
        data = handle.read(MAX_JSON_BYTES + 1)
    try:
        return strict_object(data)
    except ValueError as e:
        raise ValueError(f"its {name} is {e}") from None


def run_robots(dir_fd: int) -> list[str]:
    """The robots of the run folder open at `dir_fd`, verified to be a run folder.

    Its manifest is a run manifest, and metadata.json and metrics.json carry its run id (the data
    files are not hashed: a damaged run folder is still a run's, and a new run may replace it).

    Raises:
        ValueError: Why it is not a run folder (one line).
    """
    manifest = json_file(dir_fd, MANIFEST)
    problem = manifest_problem(manifest)
    if problem:
        raise ValueError(f"its {MANIFEST} is not a run manifest ({problem})")
    metadata, metrics = json_file(dir_fd, "metadata.json"), json_file(dir_fd, "metrics.json")
    for name, content in (("metadata.json", metadata), ("metrics.json", metrics)):
        if content.get("run_id") != manifest["run_id"]:
            raise ValueError(f"its {name} is not of the run its {MANIFEST} names")
    return robots_in(metadata)


def robots_in(metadata: dict[str, Any]) -> list[str]:
    """The robots' names a metadata.json lists (those it lists well; none if no list)."""
    robots = metadata.get("robots")
    listed = robots if isinstance(robots, list) else []
    return [r["name"] for r in listed if isinstance(r, dict) and isinstance(r.get("name"), str)]


def _owned_file(dir_fd: int, name: str, owned: set[str]) -> bool:
    """Whether `name` is a regular file of the folder that its run owns."""
    if not is_owned(name, owned):
        return False
    with contextlib.suppress(OSError):
        return stat.S_ISREG(os.stat(name, dir_fd=dir_fd, follow_symlinks=False).st_mode)
    return True  # gone meanwhile: nothing of anyone's to keep


def refuse_foreign(folder: Path, shown: Path) -> None:
    """Raise `OutputPathError` unless `folder` is empty or a run folder of only its run's files.

    Args:
        folder: The folder to be replaced (the target, or the target renamed aside).
        shown: Its name in messages (the target).
    """
    with open_folder(folder) as fd:
        names = sorted(os.listdir(fd))
        if not names:
            return
        try:
            robots = run_robots(fd)
        except ValueError as e:
            raise OutputPathError(
                f"the folder {shown} is neither empty nor a run folder (it holds "
                f"{_listing(names)}; {e}): a run replaces its whole folder; {_MOVE}"
            ) from None
        owned = owned_names(robots)
        foreign = [n for n in names if not _owned_file(fd, n, owned)]
    if foreign:
        raise OutputPathError(
            f"the run folder {shown} also holds files that are not its run's "
            f"({_listing(foreign)}): a run replaces its whole folder; {_MOVE}"
        )


def refuse_inputs(target: Path, inputs: Iterable[Path | str], folder: bool = False) -> None:
    """Raise `OutputPathError` when `target` is one of `inputs` (or, a `folder`, holds one).

    Paths are compared resolved (`os.path.realpath`): `./x/../S.toml` and links are caught.
    """
    real = Path(os.path.realpath(target))
    for given in inputs:
        source = Path(os.path.realpath(given))
        if source == real:
            raise OutputPathError(
                f"the output {target} is the input {given}: writing it would replace what the "
                "command reads; pass another path for the output"
            )
        if folder and real in source.parents:
            raise OutputPathError(
                f"the run folder {target} holds the input {given}: a run replaces its whole "
                "folder, which would delete it; pass another folder, or move the input out of it"
            )


def holds_a_run(folder: Path) -> bool:
    """Whether `folder` holds a coop-pin manifest (it is a run folder, even a damaged one)."""
    try:
        with open_folder(folder) as fd:
            return json_file(fd, MANIFEST).get("format") == FORMAT
    except (OSError, ValueError):
        return False


class Written(NamedTuple):
    """What coop-pin writes to a file: its name ("playback") and a test of the file's start."""

    what: str
    starts_so: Callable[[bytes], bool]


HEAD_BYTES = 65536  # of an existing output file, read to see whether coop-pin wrote it


def check_file_target(
    path: Path | str, inputs: Iterable[Path | str] = (), written: Written | None = None
) -> Path:
    """The absolute path of an output file, refused now if it must not be replaced.

    Absent or a regular file, in a folder that can be written and is not a run folder (whose
    files are one run's), and none of `inputs`: anything else (a FIFO, a device node, a
    directory, a symbolic link) is refused before any computation. With `written`, an existing
    file that is not empty must be one coop-pin wrote (`written.starts_so` its first bytes).

    Raises:
        OutputPathError: The path must not be replaced.
        OutputWriteError: The folder cannot be written.
    """
    target = Path(os.path.abspath(path))
    mode = mode_of(target)
    if mode is not None and stat.S_ISLNK(mode):
        raise OutputPathError(
            f"{target} is a symbolic link (to {os.readlink(target)}); coop-pin does not write "
            "through links: pass the file's own path or another one"
        )
    if mode is not None and not stat.S_ISREG(mode):
        raise OutputPathError(
            f"{target} is a {kind_of(mode)}; coop-pin replaces only regular files: "
            "pass the path of a new or a regular file"
        )
    refuse_inputs(target, inputs)
    folder = Path(os.path.realpath(target)).parent
    if holds_a_run(folder):
        beside = folder.parent / f"{folder.name}-{target.name}"
        raise OutputPathError(
            f"{target} is in the run folder {folder}, whose files are its run's (replaced "
            f"together by the next run); write it beside the folder, e.g. {beside}"
        )
    if written is not None:
        refuse_foreign_file(target, written)
    probe_folder(target.parent, target)
    return target


def refuse_foreign_file(
    name: Path | str, written: Written, dir_fd: int | None = None, shown: Path | None = None
) -> None:
    """`OutputPathError` unless `name` (in the folder `dir_fd`) is absent, empty or `written`'s.

    Checked before the computation (`check_file_target`) and again just before the rename.
    """
    shown = shown or Path(name)
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dir_fd)
    except FileNotFoundError:
        return
    except OSError as e:
        raise OutputPathError(
            f"{shown} exists and cannot be read ({e.strerror}) to see whether coop-pin wrote "
            "it; pass a new name"
        ) from None
    with os.fdopen(fd, "rb") as handle:
        head = handle.read(HEAD_BYTES)
    if head and not written.starts_so(head):
        raise OutputPathError(
            f"{shown} exists and is not recognized as a {written.what} coop-pin wrote; "
            "coop-pin replaces only its own files: pass a new name, or move that file away first"
        )


def check_run_target(folder: Path | str, inputs: Iterable[Path | str] = ()) -> Path:
    """The absolute path of a run folder to write, refused now if it must not be replaced.

    A run folder is written whole and then replaces what is there: nothing, an empty folder or
    a run folder of only its run's files (`refuse_foreign`). A regular file, a FIFO, a device, a
    symbolic link, a mount point, a folder of other files, the working directory (or one that
    holds it), or a folder holding one of `inputs` is refused before any computation, and the
    parent is probed for write permission.

    Raises:
        OutputPathError: The path must not be replaced.
        OutputWriteError: Its folder cannot be written.
    """
    target = Path(os.path.abspath(folder))
    if target == target.parent:
        raise OutputPathError(f"{folder} cannot be a run folder; pass a folder path, e.g. runs/x")
    refuse_inputs(target, inputs, folder=True)
    mode = mode_of(target)
    if mode is not None:
        _refuse_run_target(target, mode)
    probe_folder(target.parent, target)
    return target


def _refuse_run_target(target: Path, mode: int) -> None:
    """Raise `OutputPathError` unless the existing `target` may be replaced by a run folder."""
    fix = "pass a new or an empty folder, or a run folder to replace"
    if stat.S_ISLNK(mode):
        raise OutputPathError(
            f"the run folder {target} is a symbolic link (to {os.readlink(target)}); a run "
            f"folder is replaced as a whole and links are not followed: {fix}"
        )
    if not stat.S_ISDIR(mode):
        raise OutputPathError(f"the run folder {target} is a {kind_of(mode)}, not a folder; {fix}")
    if os.path.ismount(target):
        raise OutputPathError(
            f"the run folder {target} is a mount point, which cannot be replaced by renaming; "
            "pass a folder inside it"
        )
    here = Path(os.path.realpath(os.getcwd()))
    real = Path(os.path.realpath(target))
    if here == real or real in here.parents:
        raise OutputPathError(
            f"the run folder {target} is (or holds) the working directory, and a run folder is "
            "replaced as a whole; run from another directory or pass another folder"
        )
    refuse_foreign(target, target)
