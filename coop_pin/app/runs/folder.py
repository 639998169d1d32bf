"""A run folder: the files of one run, written together and read back only together.

Writing (`RunWriter`): every file goes into a staging folder beside the target,
`.NAME.coop-pin-RUNID`, each flushed to disk, the manifest last. The staging folder is then
renamed onto the target when it is absent or empty; else the previous run folder is renamed
aside (`.NAME.coop-pin-old-RUNID`), checked there to hold only its run's files (a file put in
meanwhile sends it back, and the new run stays in the staging folder), the staging folder is
renamed into place, and the previous one is removed, its manifest first. Whenever the writer
stops, a reader sees one complete run: the previous (at the target or aside) or the new one.

Reading (`RunFolder`, `read_run`): the folder is opened once and every file is checked against
the manifest, then for what readers need (docs/run-folder.md); a folder replaced while it is read
is read once more. Anything else is a one-line `RunFolderError` naming the file and the problem.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import os
import stat
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from ...errors import OutputPathError, OutputWriteError, RunFolderError
from .contract import (
    DATA_FILES,
    FORMAT,
    MANIFEST,
    MAX_JSON_BYTES,
    STATUSES,
    VERSION,
    is_owned,
    is_staging,
    manifest_problem,
    owned_names,
    strict_object,
)
from .files import atomic_write, json_bytes, kind_of, open_folder, write_error
from .targets import check_run_target, json_file, refuse_foreign, robots_in

# What np.load and the zip and zlib modules raise on a damaged or foreign file.
_NPZ_ERRORS = (
    zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError, KeyError, TypeError,
    MemoryError, SyntaxError, NotImplementedError,
)  # fmt: skip
_FOLDER = os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC


def _again(folder: Path) -> str:
    """The fix for a folder that is not a complete run: run again, or delete a leftover."""
    if is_staging(folder.name):
        return (
            f"it is the unfinished staging folder of a stopped run (a run folder is written "
            f"there, then renamed): delete it (rm -r {folder})"
        )
    return f"run the scene again: coop-pin run SCENE --out {folder}"


class RunWriter:
    """Writes one run folder: files into a staging folder beside the target, then renames.

    Used as a context manager: a writer left without `commit` (an error, an interrupt) removes
    its staging folder, and the target keeps its previous state.

    Args:
        target: The run folder (absolute; checked by `check_run_target`).
        run_id: The run's id (32 hexadecimal digits), written in the manifest.
    """

    def __init__(self, target: Path, run_id: str) -> None:
        self.target, self.run_id = target, run_id
        self.staging = target.parent / f".{target.name}.coop-pin-{run_id}"
        self.aside = target.parent / f".{target.name}.coop-pin-old-{run_id}"
        self._files: dict[str, dict[str, Any]] = {}
        self._fd: int | None = None
        self._done = False

    def __enter__(self) -> RunWriter:
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            os.mkdir(self.staging)
            self._fd = os.open(self.staging, _FOLDER)
        except OSError as e:
            raise write_error(e, self.target) from e
        return self

    def __exit__(self, *exc: object) -> None:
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
        self.add_unlisted(name, data)
        self._files[name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}

    def add_npz(self, name: str, arrays: Mapping[str, np.ndarray]) -> None:
        """Write arrays as an npz (no pickled objects), uncompressed.

        Deflating a run's float logs saves about 30 % for 30 times the writing time.
        """
        buffer = io.BytesIO()
        np.savez(buffer, **dict(arrays))  # type: ignore[arg-type]
        self.add(name, buffer.getvalue())

    def add_json(self, name: str, content: Mapping[str, Any]) -> None:
        """Write strict JSON (NaN and inf become null)."""
        self.add(name, json_bytes(content))

    def add_unlisted(self, name: str, data: bytes) -> None:
        """Write a file that arrives with the run but the manifest does not list (`ERROR_FILE`)."""
        atomic_write(self.staging / name, lambda h: h.write(data), dir_fd=self.folder_fd)

    def commit(self, samples: int) -> Path:
        """Write the manifest, then put the staging folder in the target's place.

        Raises:
            OutputPathError: The target became something that must not be replaced while the
                run was computed; the run is kept in the staging folder (named in the message).
            OutputWriteError: The file system refused.
        """
        missing = [name for name in DATA_FILES if name not in self._files]
        assert not missing, f"a run folder needs {missing}"
        manifest = {
            "format": FORMAT, "version": VERSION, "run_id": self.run_id, "samples": samples,
            "files": self._files,
        }  # fmt: skip
        self.add_unlisted(MANIFEST, json_bytes(manifest))
        try:
            check_run_target(self.target)
            self._put_in_place()
        except (OutputPathError, OutputWriteError) as e:
            self._done = True  # keep the finished run where it is
            raise OutputPathError(f"{e}; the finished run is kept in {self.staging}") from None
        except OSError as e:
            raise write_error(e, self.target) from e
        self._done = True
        return self.target

    def _put_in_place(self) -> None:
        """Rename the staging folder to the target; a previous run folder goes aside, then away."""
        try:
            os.rename(self.staging, self.target)  # the target absent or an empty folder
        except OSError as e:
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
            os.rename(self.target, self.aside)
            try:
                refuse_foreign(self.aside, self.target)  # again: nothing was put in meanwhile
                os.rename(self.staging, self.target)
            except BaseException:
                os.rename(self.aside, self.target)
                raise
        with contextlib.suppress(OSError), open_folder(self.target.parent) as fd:
            os.fsync(fd)
        remove_run_folder(self.aside)


def remove_run_folder(folder: Path) -> None:
    """Remove a run folder's own files, its manifest first (a part never reads as a run), then it.

    Only the names a run owns (`contract.owned_names`) are removed: anything else stays, and the
    folder with it. A figure that `plot` writes meanwhile into the folder it read is removed
    too (up to three rounds); once the folder is gone, such a write fails.
    """
    with contextlib.suppress(FileNotFoundError), open_folder(folder) as fd:
        try:
            robots = robots_in(json_file(fd, "metadata.json"))
        except ValueError:  # no readable list: no figures of robots are owned
            robots = []
        owned = owned_names(robots)
        with contextlib.suppress(OSError):
            os.unlink(MANIFEST, dir_fd=fd)
        for _ in range(3):
            for name in os.listdir(fd):
                if is_owned(name, owned):
                    with contextlib.suppress(OSError):
                        os.unlink(name, dir_fd=fd)
            with contextlib.suppress(OSError):
                os.rmdir(folder)
                return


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
    """An open run folder, read whole and checked (`read`); `fd` lets files be written into it.

    The folder is opened once, so that a run folder replaced while it is used is not mixed in.
    A folder that another run is replacing right now (absent between its two renames) is read
    where the previous run waits to be removed, complete.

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
            return os.open(self.path, _FOLDER)
        except FileNotFoundError:
            pass
        except NotADirectoryError:
            raise RunFolderError(
                f"{self.path} is not a folder; make a run folder with: coop-pin run SCENE --out DIR"
            ) from None
        except OSError as e:
            raise RunFolderError(f"cannot open {self.path}: {e.strerror}") from None
        for candidate in (*self._asides(), self.path):  # the previous run, or the new by now
            with contextlib.suppress(OSError):
                return os.open(candidate, _FOLDER)
        raise RunFolderError(
            f"{self.path} does not exist; make a run folder with: coop-pin run SCENE --out DIR"
        )

    def _asides(self) -> list[Path]:
        """Previous runs renamed aside by a run replacing this folder (`RunWriter`)."""
        prefix = f".{self.path.name}.coop-pin-old-"
        parent = self.path.parent
        with contextlib.suppress(OSError):
            return [parent / n for n in sorted(os.listdir(parent)) if n.startswith(prefix)]
        return []

    def __exit__(self, *exc: object) -> None:
        if self.fd >= 0:
            os.close(self.fd)

    def read(self) -> Run:
        """Every data file, checked against the manifest and for what readers need.

        A folder that another run replaced while it was read (its files removed under the
        reader) is opened again and read once more.

        Raises:
            RunFolderError: One line naming the file and the problem, or saying that the folder
                was replaced again during the second reading.
        """
        for again in (True, False):
            try:
                return self._read()
            except RunFolderError:
                if not self._replaced():
                    raise
            if again:
                os.close(self.fd)
                self.fd = -1
                self.fd = self._open_folder()
        raise RunFolderError(
            f"{self.path} changed while it was read (other runs replaced it meanwhile): read it "
            "again once no run is writing it"
        )

    def _replaced(self) -> bool:
        """Whether the path now names another folder than the one open."""
        try:
            now = os.stat(self.path)
        except OSError:
            return False
        return not os.path.samestat(now, os.fstat(self.fd))

    def _read(self) -> Run:
        manifest = self._manifest()
        blobs = {name: self._blob(name, manifest["files"][name]) for name in DATA_FILES}
        run_id, samples, again = manifest["run_id"], manifest["samples"], _again(self.path)
        metadata, metrics = (
            _json_object(blobs[n], self.path / n) for n in ("metadata.json", "metrics.json")
        )
        for name, content in (("metadata.json", metadata), ("metrics.json", metrics)):
            if content.get("run_id") != run_id:
                raise RunFolderError(
                    f"{self.path / name} belongs to run {content.get('run_id')!r}, the manifest "
                    f"to {run_id!r}: the folder mixes runs; {again}"
                )
        problem = _metadata_problem(metadata, metrics, samples)
        if problem:
            raise RunFolderError(f"{self.path / 'metadata.json'}: {problem}; {again}")
        npz = self.path / "trajectory.npz"
        arrays = _load_npz(blobs["trajectory.npz"], npz)
        truth = metadata.get("ground_truth") is not False  # older folders: always
        robots = [r["name"] for r in metadata["robots"]]
        problem = _arrays_problem(arrays, robots, samples, truth)
        if problem:
            raise RunFolderError(f"{npz}: {problem}; {again}")
        return Run(self.path, run_id, arrays, metadata, metrics)

    def _open(self, name: str) -> IO[bytes] | None:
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
        return os.fdopen(fd, "rb")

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
                    if old or is_staging(self.path.name)
                    else "it is not a run folder; make one with: coop-pin run SCENE --out DIR"
                )
            )
        with opened:
            data = opened.read(MAX_JSON_BYTES + 1)
        manifest = _json_object(data, self.path / MANIFEST)
        problem = manifest_problem(manifest)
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
        with opened:
            size = os.fstat(opened.fileno()).st_size
            data = opened.read(size + 1) if size == expected["bytes"] else b""
        if size != expected["bytes"] or len(data) != expected["bytes"]:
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


def _json_object(data: bytes, path: Path) -> dict[str, Any]:
    """Strict JSON (UTF-8, no NaN or Infinity) holding an object (`contract.strict_object`)."""
    try:
        return strict_object(data)
    except ValueError as e:
        raise RunFolderError(f"{path} is {e}: {_again(path.parent)}") from None


def _metadata_problem(metadata: dict[str, Any], metrics: dict[str, Any], samples: int) -> str:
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
    if not isinstance(metadata.get("ground_truth", True), bool):
        return f"ground_truth is {metadata['ground_truth']!r}, not true or false"
    if metrics.get("status") != metadata["status"]:
        return f"metrics.json says status {metrics.get('status')!r}"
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


def _arrays_problem(
    arrays: dict[str, np.ndarray], robots: list[str], samples: int, truth: bool
) -> str:
    """What is wrong with the log's arrays ('' when nothing; `truth`: `object.pose` required)."""
    required = ["t", "object.pose", "object.pose_d"] if truth else ["t", "object.pose_d"]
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
    # times and desired poses finite; actual poses too but for the last sample (a divergence)
    t = arrays["t"]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        return "t is not finite and increasing"
    if not np.all(np.isfinite(arrays["object.pose_d"])):
        return "object.pose_d is not finite"
    if "object.pose" in arrays and not np.all(np.isfinite(arrays["object.pose"][:-1])):
        return "object.pose is not finite before its last sample"
    return ""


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


def read_run(folder: Path | str) -> tuple[dict[str, np.ndarray], dict[str, Any], dict[str, Any]]:
    """Read a run folder, checked: (trajectory arrays, metadata, metrics).

    Raises:
        RunFolderError: Missing, damaged or mismatched files (one line: which, and the problem).
    """
    with RunFolder(folder) as run_folder:
        run = run_folder.read()
    return run.arrays, run.metadata, run.metrics
