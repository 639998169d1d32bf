"""A run folder: the files of one run, written together and read back only together.

A run folder holds `trajectory.npz`, `metadata.json`, `metrics.json`, the figures (`*.png`) and
`manifest.json`: the run's id (also in metadata.json and metrics.json), its sample count, and the
size and SHA-256 of each of the three data files. Figures are pictures of the log, drawn again by
`coop-pin plot`; they are not in the manifest (a folder's figures always come from its own log:
a run draws them into the folder it wrote, once the data files are in place, and `plot` draws
from the verified log).

Writing (`RunWriter`): every file goes into a staging folder beside the target,
`.NAME.coop-pin-RUNID`, each flushed to disk; the manifest is written last; then the staging
folder takes the target's place in one step: renamed onto it when the target is absent or an
empty folder, or exchanged with the previous run folder (Linux `renameat2(RENAME_EXCHANGE)`),
which is then removed. What a reader can see at the target, whenever the writer stops:

- before the swap: the previous run folder, complete (or nothing, if there was none); a
  complete staging folder (it has its manifest) beside it is a whole run that can be read or
  moved into place by hand;
- after the swap: the new run folder, complete; the previous one, being removed under the
  staging name (its manifest is removed first, so a part of it never reads as a run).

Where the exchange is not available (another OS, or a file system without it), the previous
folder is first renamed aside to `.NAME.coop-pin-old-RUNID`: between the two renames the target
is absent while both runs are complete beside it.

Reading (`RunFolder`, `read_run`): the folder is opened once (a folder replaced while it is read
is not mixed in: the reader starts again on the new one) and every file is checked against the
manifest, then for what readers need;
anything else is refused with a one-line `RunFolderError` that names the file and the problem.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import io
import json
import os
import re
import shutil
import stat
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from ...errors import OutputPathError, OutputWriteError, RunFolderError
from .files import (
    atomic_write,
    check_run_target,
    json_bytes,
    kind_of,
    open_folder,
    write_error,
)

MANIFEST = "manifest.json"
DATA_FILES = ("trajectory.npz", "metadata.json", "metrics.json")
FORMAT = "coop-pin run folder"
VERSION = 1
# how a run ended (`coop_pin.verdict`: "not_converged" completed without tracking)
STATUSES = ("completed", "not_converged", "interrupted", "diverged", "failed")
MAX_JSON_BYTES = 64 * 2**20  # a metadata or metrics file is kilobytes; more is not one of ours

# What np.load and the zip and zlib modules raise on a damaged or foreign file.
_NPZ_ERRORS = (
    zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError, KeyError, TypeError,
    MemoryError, SyntaxError, NotImplementedError,
)  # fmt: skip


def _is_staging(folder: Path) -> bool:
    """Whether `folder` is named as a run's staging folder (`.NAME.coop-pin-RUNID`)."""
    return folder.name.startswith(".") and ".coop-pin-" in folder.name


def _again(folder: Path) -> str:
    """The fix for a folder that is not a complete run: run again, or delete a leftover."""
    if _is_staging(folder):
        return (
            f"it is the unfinished staging folder of a stopped run (a run folder is written "
            f"there, then renamed): delete it (rm -r {folder})"
        )
    return f"run the scene again: coop-pin run SCENE --out {folder}"


def _digest(data: bytes) -> dict[str, Any]:
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


class RunWriter:
    """Writes one run folder: files into a staging folder beside the target, then one swap.

    Used as a context manager: a writer left without `commit` (an error, an interrupt) removes
    its staging folder, and the target keeps its previous state.

    Args:
        target: The run folder (absolute; checked by `check_run_target`).
        run_id: The run's id (32 hexadecimal digits), written in the manifest.
    """

    def __init__(self, target: Path, run_id: str) -> None:
        self.target, self.run_id = target, run_id
        self.staging = target.parent / f".{target.name}.coop-pin-{run_id}"
        self._files: dict[str, dict[str, Any]] = {}
        self._fd: int | None = None
        self._done = False

    def __enter__(self) -> RunWriter:
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            os.mkdir(self.staging)
            self._fd = os.open(self.staging, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as e:
            raise write_error(e, self.target) from e
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if not self._done:
            remove_run_folder(self.staging)

    @property
    def folder_fd(self) -> int:
        """A descriptor of the staging folder; after `commit`, of the run folder it became.

        Files written through it (`atomic_write(..., dir_fd=...)`) land in this run's folder,
        even if another run replaces it meanwhile. Open inside the `with` block only.
        """
        assert self._fd is not None, "use RunWriter as a context manager"
        return self._fd

    def add(self, name: str, data: bytes) -> None:
        """Write one data file of the manifest (`DATA_FILES`)."""
        assert self._fd is not None, "use RunWriter as a context manager"
        atomic_write(self.staging / name, lambda h: h.write(data), dir_fd=self._fd)
        self._files[name] = _digest(data)

    def add_npz(self, name: str, arrays: Mapping[str, np.ndarray]) -> None:
        """Write arrays as an npz (no pickled objects), stored uncompressed.

        A run's float logs deflate by about 30 % for 30 times the writing time (0.18 s against
        0.005 s for a 6 s paper run): a run is written as it is; `np.load` reads either.
        """
        buffer = io.BytesIO()
        np.savez(buffer, **dict(arrays))  # type: ignore[arg-type]
        self.add(name, buffer.getvalue())

    def add_json(self, name: str, content: Mapping[str, Any]) -> None:
        """Write strict JSON (NaN and inf become null)."""
        self.add(name, json_bytes(content))

    def commit(self, samples: int) -> Path:
        """Write the manifest, then put the staging folder in the target's place.

        Raises:
            OutputPathError: The target became something that must not be replaced while the
                run was computed; the run is kept in the staging folder (named in the message).
            OutputWriteError: The file system refused.
        """
        assert self._fd is not None, "use RunWriter as a context manager"
        missing = [name for name in DATA_FILES if name not in self._files]
        assert not missing, f"a run folder needs {missing}"
        manifest = {
            "format": FORMAT, "version": VERSION, "run_id": self.run_id, "samples": samples,
            "files": self._files,
        }  # fmt: skip
        atomic_write(self.staging / MANIFEST, lambda h: h.write(json_bytes(manifest)), self._fd)
        try:
            check_run_target(self.target)
        except (OutputPathError, OutputWriteError) as e:
            self._done = True  # keep the finished run where it is
            raise OutputPathError(f"{e}; the finished run is kept in {self.staging}") from None
        try:
            _swap_into_place(self.staging, self.target, self.run_id)
        except OSError as e:
            raise write_error(e, self.target) from e
        self._done = True
        return self.target


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux `renameat2` with RENAME_EXCHANGE).

    Returns False, having changed nothing, where the call or the file system lacks it.
    """
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    renameat2.argtypes = [
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_uint,
    ]
    here, exchange = -100, 2  # AT_FDCWD, RENAME_EXCHANGE
    if renameat2(here, os.fsencode(a), here, os.fsencode(b), exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _swap_into_place(staging: Path, target: Path, run_id: str) -> None:
    """Move the finished `staging` folder to `target`, replacing what is there as a whole."""
    try:
        os.rename(staging, target)  # target absent or an empty folder: one step
    except OSError as e:
        if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
            raise
        if _exchange(staging, target):
            remove_run_folder(staging)  # the previous run, now under the staging name
        else:
            aside = target.parent / f".{target.name}.coop-pin-old-{run_id}"
            os.rename(target, aside)
            try:
                os.rename(staging, target)
            except OSError:
                os.rename(aside, target)
                raise
            remove_run_folder(aside)
    with contextlib.suppress(OSError), open_folder(target.parent) as fd:
        os.fsync(fd)


def remove_run_folder(folder: Path) -> None:
    """Remove a run folder, its manifest first (a part left behind never reads as a run)."""
    with contextlib.suppress(OSError):
        os.unlink(folder / MANIFEST)
    shutil.rmtree(folder, ignore_errors=True)


@dataclass(frozen=True)
class Run:
    """A run folder's checked content.

    Attributes:
        folder: Where it was read.
        run_id: The run's id (manifest, metadata and metrics agree on it).
        arrays: The log (`trajectory.npz`): every array has `samples` rows.
        metadata: `metadata.json` (the scene and settings as run, status, samples).
        metrics: `metrics.json` (null for undefined values).
    """

    folder: Path
    run_id: str
    arrays: dict[str, np.ndarray]
    metadata: dict[str, Any]
    metrics: dict[str, Any]

    @property
    def robots(self) -> list[str]:
        """The robots' names, in the scene's order."""
        return [r["name"] for r in self.metadata["robots"]]

    @property
    def samples(self) -> int:
        """The number of logged samples."""
        return int(self.arrays["t"].size)


class RunFolder:
    """An open run folder: read it whole and checked (`read`), write files into it (`write`).

    The folder is opened once, so that a run folder replaced while it is used is not mixed in.

    Raises:
        RunFolderError: The folder does not exist or is not a folder (on entry).
    """

    def __init__(self, folder: Path | str) -> None:
        self.path = Path(folder)
        self.fd = -1

    def __enter__(self) -> RunFolder:
        self.fd = self._open_folder()
        return self

    def _open_folder(self) -> int:
        try:
            return os.open(self.path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except FileNotFoundError:
            raise RunFolderError(
                f"{self.path} does not exist; make a run folder with: coop-pin run SCENE --out DIR"
            ) from None
        except NotADirectoryError:
            raise RunFolderError(
                f"{self.path} is not a folder; make a run folder with: coop-pin run SCENE --out DIR"
            ) from None
        except OSError as e:
            raise RunFolderError(f"cannot open {self.path}: {e.strerror}") from None

    def __exit__(self, *exc: object) -> None:
        os.close(self.fd)

    def write(self, name: str, write: Any) -> None:
        """Write one file (a figure) into this folder, whole (`atomic_write`)."""
        atomic_write(self.path / name, write, dir_fd=self.fd)

    def read(self) -> Run:
        """Every data file, checked against the manifest and for what readers need.

        A folder that another run replaced while it was read (its files removed under the
        reader) is opened again and read from the start, up to three times.

        Raises:
            RunFolderError: One line naming the file and the problem.
        """
        for attempt in range(3):
            try:
                return self._read()
            except RunFolderError:
                if attempt == 2 or not self._replaced():
                    raise
                os.close(self.fd)
                self.fd = self._open_folder()
        raise AssertionError("unreachable")

    def _replaced(self) -> bool:
        """Whether the path now names another folder than the one open."""
        try:
            now = os.stat(self.path)
        except OSError:
            return False
        opened = os.fstat(self.fd)
        return (now.st_dev, now.st_ino) != (opened.st_dev, opened.st_ino)

    def _read(self) -> Run:
        manifest = self._manifest()
        blobs = {name: self._blob(name, manifest["files"][name]) for name in DATA_FILES}
        metadata = _json_object(blobs["metadata.json"], self.path / "metadata.json")
        metrics = _json_object(blobs["metrics.json"], self.path / "metrics.json")
        _check_metadata(metadata, metrics, manifest, self.path)
        robots = [r["name"] for r in metadata["robots"]]
        arrays = _load_npz(blobs["trajectory.npz"], self.path / "trajectory.npz")
        _check_arrays(arrays, robots, manifest["samples"], self.path / "trajectory.npz")
        return Run(self.path, manifest["run_id"], arrays, metadata, metrics)

    def _open(self, name: str) -> tuple[IO[bytes], os.stat_result] | None:
        """A regular file of the folder, open for reading (None when absent)."""
        flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
        try:
            fd = os.open(name, flags, dir_fd=self.fd)
        except FileNotFoundError:
            return None
        except OSError as e:
            if e.errno == errno.ELOOP:
                raise RunFolderError(
                    f"{self.path / name} is a symbolic link; a run folder holds its own files: "
                    f"{_again(self.path)}"
                ) from None
            raise RunFolderError(f"cannot read {self.path / name}: {e.strerror}") from None
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            os.close(fd)
            raise RunFolderError(
                f"{self.path / name} is a {kind_of(info.st_mode)}, not a file: {_again(self.path)}"
            )
        return os.fdopen(fd, "rb"), info

    def _manifest(self) -> dict[str, Any]:
        opened = self._open(MANIFEST)
        if opened is None:
            names = os.listdir(self.fd)
            old = "trajectory.npz" in names and "metadata.json" in names
            raise RunFolderError(
                f"{self.path} has no manifest.json: "
                + (
                    "it was written by an older coop-pin or not completely, so its files cannot "
                    f"be checked to belong together; {_again(self.path)}"
                    if old or _is_staging(self.path)
                    else "it is not a run folder; make one with: coop-pin run SCENE --out DIR"
                )
            )
        handle, info = opened
        with handle:
            data = handle.read(MAX_JSON_BYTES + 1)
        manifest = _json_object(data, self.path / MANIFEST)
        problem = _manifest_problem(manifest)
        if problem:
            raise RunFolderError(
                f"{self.path / MANIFEST} is not a run manifest ({problem}): {_again(self.path)}"
            )
        return manifest

    def _blob(self, name: str, expected: dict[str, Any]) -> bytes:
        """The bytes of a data file, which must be the ones the manifest describes."""
        opened = self._open(name)
        if opened is None:
            raise RunFolderError(
                f"{self.path / name} is missing (the manifest lists it): the folder is "
                f"incomplete; {_again(self.path)}"
            )
        handle, info = opened
        with handle:
            data = handle.read(expected["bytes"] + 1) if info.st_size == expected["bytes"] else b""
        if info.st_size != expected["bytes"] or len(data) != expected["bytes"]:
            size = info.st_size
            raise RunFolderError(
                f"{self.path / name} does not belong to this run: {size} bytes where its "
                f"manifest says {expected['bytes']}; the folder mixes runs or the file was "
                f"changed: {_again(self.path)}"
            )
        if hashlib.sha256(data).hexdigest() != expected["sha256"]:
            raise RunFolderError(
                f"{self.path / name} does not belong to this run: its SHA-256 is not the "
                f"manifest's; the folder mixes runs or the file was changed: {_again(self.path)}"
            )
        return data


def _manifest_problem(manifest: dict[str, Any]) -> str:
    """What is wrong with a manifest's fields ('' when nothing)."""
    if manifest.get("format") != FORMAT:
        return f"format is {manifest.get('format')!r}, not {FORMAT!r}"
    if manifest.get("version") != VERSION or not _is_int(manifest.get("version")):
        return f"version {manifest.get('version')!r}; this coop-pin reads version {VERSION}"
    if not isinstance(manifest.get("run_id"), str) or not re.fullmatch(
        "[0-9a-f]{32}", manifest["run_id"]
    ):
        return "run_id is not 32 hexadecimal digits"
    if not _is_int(manifest.get("samples")) or manifest["samples"] < 1:
        return f"samples is {manifest.get('samples')!r}, not a count of at least 1"
    files = manifest.get("files")
    if not isinstance(files, dict) or sorted(files) != sorted(DATA_FILES):
        return f"files must list exactly {', '.join(DATA_FILES)}"
    for name, entry in files.items():
        if not isinstance(entry, dict) or not _is_int(entry.get("bytes")) or entry["bytes"] < 0:
            return f"{name}: bytes is not a size"
        if not isinstance(entry.get("sha256"), str) or not re.fullmatch(
            "[0-9a-f]{64}", entry["sha256"]
        ):
            return f"{name}: sha256 is not 64 hexadecimal digits"
    return ""


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _not_json(name: str) -> None:
    """Reject the constants Python's json accepts and RFC 8259 does not."""
    raise ValueError(f"{name} is not JSON")


def _json_object(data: bytes, path: Path) -> dict[str, Any]:
    """Strict JSON (UTF-8, no NaN or Infinity) holding an object."""
    if len(data) > MAX_JSON_BYTES:
        raise RunFolderError(f"{path} is larger than {MAX_JSON_BYTES} bytes: not a run file")
    try:
        value = json.loads(data.decode("utf-8"), parse_constant=_not_json)
    except (ValueError, RecursionError) as e:  # UnicodeDecodeError and JSONDecodeError included
        reason = " ".join(str(e).split())[:160]
        raise RunFolderError(
            f"{path} is not valid JSON ({reason}): {_again(path.parent)}"
        ) from None
    if not isinstance(value, dict):
        raise RunFolderError(
            f"{path} holds a JSON {type(value).__name__}, not an object: {_again(path.parent)}"
        )
    return value


def _check_metadata(
    metadata: dict[str, Any], metrics: dict[str, Any], manifest: dict[str, Any], folder: Path
) -> None:
    """The metadata and metrics belong to the manifest's run and have what readers use."""
    run_id, samples = manifest["run_id"], manifest["samples"]
    for name, content in (("metadata.json", metadata), ("metrics.json", metrics)):
        if content.get("run_id") != run_id:
            raise RunFolderError(
                f"{folder / name} belongs to run {content.get('run_id')!r}, the manifest to "
                f"{run_id!r}: the folder mixes runs; {_again(folder)}"
            )
    problem = _metadata_problem(metadata, samples)
    if not problem and metrics.get("status") != metadata["status"]:
        problem = f"metrics.json says status {metrics.get('status')!r}"
    if problem:
        raise RunFolderError(f"{folder / 'metadata.json'}: {problem}; {_again(folder)}")


def _metadata_problem(metadata: dict[str, Any], samples: int) -> str:
    """What is wrong with the metadata readers need ('' when nothing)."""
    if metadata.get("status") not in STATUSES:
        return f"status {metadata.get('status')!r} is not one of {', '.join(STATUSES)}"
    if metadata.get("samples") != samples:
        return f"samples is {metadata.get('samples')!r}, the manifest says {samples}"
    robots = metadata.get("robots")
    if not isinstance(robots, list) or not robots:
        return "robots is not a list of robots"
    names = [r.get("name") if isinstance(r, dict) else None for r in robots]
    if not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        return "every robot needs a distinct name"
    if not isinstance(metadata.get("scene_spec"), dict):
        return "scene_spec is not an object"
    return ""


def _load_npz(data: bytes, path: Path) -> dict[str, np.ndarray]:
    """The arrays of an npz file, without unpickling anything."""
    try:
        loaded = np.load(io.BytesIO(data), allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise ValueError(f"a single {type(loaded).__name__}, not an npz archive")
        with loaded:
            return {name: loaded[name] for name in loaded.files}
    except _NPZ_ERRORS as e:
        reason = " ".join(str(e).split())[:160]
        raise RunFolderError(
            f"{path} is not a readable npz ({type(e).__name__}: {reason}): {_again(path.parent)}"
        ) from None


def _check_arrays(
    arrays: dict[str, np.ndarray], robots: list[str], samples: int, path: Path
) -> None:
    """Required arrays present, numbers, one row per sample, the shapes readers index."""
    problem = _arrays_problem(arrays, robots, samples)
    if problem:
        raise RunFolderError(f"{path}: {problem}; {_again(path.parent)}")


def _arrays_problem(arrays: dict[str, np.ndarray], robots: list[str], samples: int) -> str:
    """What is wrong with the log's arrays ('' when nothing)."""
    required = ["t", "object.pose", "object.pose_d"]
    required += [f"{r}.{k}" for r in robots for k in ("q", "tau", "wrench", "wrench_d")]
    missing = [name for name in required if name not in arrays]
    if missing:
        return f"no array {', '.join(missing)}"
    for name, values in arrays.items():
        if values.dtype.kind not in "fiub":
            return f"array {name} holds {values.dtype}, not numbers"
        if values.ndim == 0 or values.shape[0] != samples:
            rows = values.shape[0] if values.ndim else "no"
            return f"array {name} has {rows} rows where the run has {samples} samples"
    for r in robots:
        q = arrays[f"{r}.q"]
        if q.ndim != 2 or q.shape[1] < 1:
            return f"array {r}.q has shape {q.shape}, not (samples, joints)"
    for name, shape in _expected_shapes(arrays, robots).items():
        if name in arrays and not _fits(arrays[name].shape[1:], shape):
            expected = ", ".join(["samples", *("any" if n is None else str(n) for n in shape)])
            return f"array {name} has shape {arrays[name].shape}, not ({expected})"
    return _finiteness_problem(arrays)


def _expected_shapes(
    arrays: dict[str, np.ndarray], robots: list[str]
) -> dict[str, tuple[int | None, ...]]:
    """The shape of one sample of each array readers index (None: any size)."""
    shapes: dict[str, tuple[int | None, ...]] = {
        "t": (), "object.pose": (7,), "object.pose_d": (7,), "residual.position": (len(robots),),
    }  # fmt: skip
    for r in robots:
        n = arrays[f"{r}.q"].shape[1]
        shapes |= {f"{r}.{k}": (n,) for k in ("tau", "s", "r")}
        shapes |= {f"{r}.wrench": (6,), f"{r}.wrench_d": (6,), f"{r}.V": ()}
        shapes[f"{r}.theta_hat"] = (None,)
    return shapes


def _fits(shape: tuple[int, ...], expected: tuple[int | None, ...]) -> bool:
    return len(shape) == len(expected) and all(
        e is None or s == e for s, e in zip(shape, expected, strict=True)
    )


def _finiteness_problem(arrays: dict[str, np.ndarray]) -> str:
    """Times and desired poses finite; actual poses too but for the last sample (a divergence)."""
    t = arrays["t"]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        return "t is not finite and increasing"
    if not np.all(np.isfinite(arrays["object.pose_d"])):
        return "object.pose_d is not finite"
    if not np.all(np.isfinite(arrays["object.pose"][:-1])):
        return "object.pose is not finite before its last sample"
    return ""


def read_run(folder: Path | str) -> tuple[dict[str, np.ndarray], dict[str, Any], dict[str, Any]]:
    """Read a run folder, checked: (trajectory arrays, metadata, metrics).

    Raises:
        RunFolderError: Missing, damaged or mismatched files (one line: which, and the problem).
    """
    with RunFolder(folder) as run_folder:
        run = run_folder.read()
    return run.arrays, run.metadata, run.metrics
