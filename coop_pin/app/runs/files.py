"""Output files written whole (`atomic_write`), strict JSON, and the file system's refusals.

A file is replaced by a rename from a flushed temporary beside it, so a reader sees the old file
or the new one, never a part; only a regular file (or nothing) is replaced.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import stat
import uuid
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from ...errors import OutputPathError, OutputWriteError

_REASONS = {
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large for the file system",
    errno.EIO: "input/output error",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.ENAMETOOLONG: "the path is too long",
}


def kind_of(mode: int) -> str:
    """What a file of this `st_mode` is, in words (e.g. 'FIFO (named pipe)')."""
    kinds = (
        (stat.S_ISREG, "regular file"),
        (stat.S_ISDIR, "directory"),
        (stat.S_ISLNK, "symbolic link"),
        (stat.S_ISFIFO, "FIFO (named pipe)"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISSOCK, "socket"),
    )
    return next((name for test, name in kinds if test(mode)), "special file")


def write_error(error: OSError, path: Path | str, consequence: str = "") -> OutputWriteError:
    """A one-line `OutputWriteError` for `error` met writing `path`.

    Args:
        error: The operating system's error.
        path: The output being written.
        consequence: What happened to the output (default: nothing was written; pass another
            path).
    """
    name = errno.errorcode.get(error.errno or 0, "error")
    reason = _REASONS.get(error.errno or 0, error.strerror or str(error))
    shown = str(error.filename or "")
    where = f" at {shown}" if os.path.isabs(shown) and shown != str(path) else ""
    then = consequence or "nothing was written there: pass a writable path with free space"
    return OutputWriteError(
        f"cannot write {path}: {reason} ({name}){where}; {then}", path, error.errno
    )


def strict_json(value: Any) -> Any:
    """`value` with numpy values, paths and tuples made plain and non-finite floats None.

    Raises:
        TypeError: A value JSON cannot hold (names its type).
    """
    if isinstance(value, Mapping):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, np.ndarray | np.generic):
        return strict_json(value.tolist())
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str | int | bool):
        return value
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def json_bytes(content: Mapping[str, Any]) -> bytes:
    """Strict JSON text of `content` (RFC 8259: no NaN or Infinity; they become null)."""
    return json.dumps(strict_json(content), indent=2, sort_keys=True, allow_nan=False).encode()


@contextlib.contextmanager
def open_folder(folder: Path | str) -> Iterator[int]:
    """A descriptor of `folder` (closed on exit): files are then named relative to it."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        yield fd
    finally:
        os.close(fd)


def refuse_replacing(name: str, dir_fd: int, shown: Path) -> None:
    """Raise `OutputPathError` when `name` in `dir_fd` exists and is not a regular file."""
    try:
        mode = os.stat(name, dir_fd=dir_fd, follow_symlinks=False).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise OutputPathError(
            f"{shown} is a {kind_of(mode)}; coop-pin replaces only regular files: "
            "pass the path of a new or a regular file"
        )


def temporary_name(name: str) -> str:
    """The temporary file a write of `name` goes through (unique: 12 random hex digits)."""
    return f".{name}.{uuid.uuid4().hex[:12]}.tmp"


def _write_in(dir_fd: int, name: str, write: Callable[[IO[bytes]], Any], shown: Path) -> None:
    """Write `name` inside the folder `dir_fd` through a temporary file and a rename."""
    refuse_replacing(name, dir_fd, shown)
    temporary = temporary_name(name)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    fd = os.open(temporary, flags, 0o666, dir_fd=dir_fd)  # the umask applies, as to any file
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        refuse_replacing(name, dir_fd, shown)  # again: nothing else took the name meanwhile
        os.replace(temporary, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary, dir_fd=dir_fd)
        raise
    os.fsync(dir_fd)  # the rename itself reaches the disk


def atomic_write(
    path: Path | str, write: Callable[[IO[bytes]], Any], dir_fd: int | None = None
) -> None:
    """Write a file whole: the old content or the new one, never a part, and only over a file.

    Args:
        path: The file; with `dir_fd`, its name is taken inside that folder and the path is
            only shown in messages.
        write: Fills the open binary handle.
        dir_fd: A folder descriptor (`open_folder`): the file lands in that folder even if the
            folder is renamed meanwhile.

    Raises:
        OutputPathError: Something other than a regular file is at `path`.
        OutputWriteError: The file system refused (permission, read-only, full disk).
    """
    path = Path(path)
    try:
        if dir_fd is None:
            path.parent.mkdir(parents=True, exist_ok=True)
        with open_folder(path.parent) if dir_fd is None else contextlib.nullcontext(dir_fd) as fd:
            _write_in(fd, path.name, write, path)
    except OutputWriteError:
        raise
    except OSError as e:
        raise write_error(e, path) from e


def probe_folder(folder: Path, target: Path) -> None:
    """Check that files can be created where `target` will be written (before any computation).

    The nearest existing ancestor of `folder` gets an empty probe file, removed at once: a
    read-only file system or a folder without write permission is reported now, not after a run.

    Raises:
        OutputPathError: A part of the path is not a folder.
        OutputWriteError: The folder cannot be written.
    """
    existing = folder
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputPathError(
            f"cannot write {target}: {existing} is a {kind_of(os.lstat(existing).st_mode)}, "
            "not a folder; pass a path inside a folder"
        )
    probe = existing / f".coop-pin-probe-{uuid.uuid4().hex[:12]}"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o600))
        os.unlink(probe)
    except OSError as e:
        where = OSError(e.errno, e.strerror, str(existing))
        raise write_error(where, target, "nothing was computed: pass a writable path") from e


def mode_of(target: Path) -> int | None:
    """`lstat`'s mode of `target` (not following a link), or None when it does not exist."""
    try:
        return os.lstat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):  # absent (a file on the way: probe_folder)
        return None
    except OSError as e:
        raise write_error(e, target) from e
