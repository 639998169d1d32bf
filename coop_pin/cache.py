"""Results kept on disk by the content of everything they were computed from.

A key is the SHA-256 of the inputs' content (`digest`), of coop-pin's own source (`source_digest`)
and of the versions of the libraries that compute (pin, coal, numpy, Python):
an entry is found only for the same inputs computed by the same code, and any changed input is
another key, never a stale entry. Inputs that cannot be digested by content (a user's function,
an object of a class coop-pin does not define) raise `Uncacheable`: the caller computes.

Entries are `.npz` files (read without pickle), written to a temporary file and renamed. The
folder is `$COOP_PIN_CACHE`, else `$XDG_CACHE_HOME/coop-pin`, else `~/.cache/coop-pin`;
`COOP_PIN_CACHE=off` keeps nothing. Each kind keeps its `KEEP` most recently used entries, up
to `KEEP_BYTES`. An entry that does not read is computed again and replaced; a folder that
cannot be written costs the computation only.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import sys
import tempfile
from pathlib import Path
from types import FunctionType
from typing import Any

import numpy as np

KEEP = 64  # entries of each kind
KEEP_BYTES = 2**30  # of each kind (a 6 s run's plan is 4-6 MB)
_OFF = ("off", "0", "no", "false")
_PACKAGE = Path(__file__).resolve().parent
_SOURCES = ("*.py", "*.cpp", "*.so")


class Uncacheable(Exception):
    """An input whose content cannot be digested (the result is computed, not kept)."""


def folder() -> Path | None:
    """The cache folder (module docstring); None when `COOP_PIN_CACHE` is off."""
    chosen = os.environ.get("COOP_PIN_CACHE")
    if chosen is not None:
        return None if chosen.strip().lower() in _OFF else Path(chosen).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "coop-pin"


@functools.cache
def source_digest() -> str:
    """SHA-256 of coop-pin's source and compiled files and the computing libraries' versions.

    (A model's files are digested by content where they are read: the URDFs' models, the
    meshes' bytes; example-robot-data's version is not needed.)
    """
    h = hashlib.sha256()
    for path in sorted(p for pattern in _SOURCES for p in _PACKAGE.rglob(pattern)):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    import coal
    import pinocchio as pin

    for library in (pin, coal, np):
        h.update(f"{library.__name__}={library.__version__};".encode())
    h.update(sys.version.encode())
    return h.hexdigest()


def file_digest(path: Path | str) -> str:
    """SHA-256 of a file's bytes (of its name when it is not a file: a missing mesh stays so)."""
    path = Path(path)
    if not path.is_file():
        return "no file " + str(path)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def digest(*parts: Any) -> str:
    """The key of `parts`: SHA-256 of their content and of `source_digest()`.

    Raises:
        Uncacheable: A part (or a member of one) whose content is not known (`_feed`).
    """
    h = hashlib.sha256(source_digest().encode())
    for part in parts:
        _feed(h, part, set())
    return h.hexdigest()


def _feed(h: Any, value: Any, seen: set[int]) -> None:
    """Add `value`'s type and content to the hash `h` (recursively)."""
    import pinocchio as pin

    if value is None or isinstance(value, bool | int | float | str | bytes):
        text = value.hex() if isinstance(value, float) else repr(value)  # float: every bit
        h.update(f"{type(value).__name__}:{text};".encode())
    elif isinstance(value, np.ndarray | np.generic):
        array = np.ascontiguousarray(value)
        if array.dtype == object:
            raise Uncacheable("an array of Python objects")
        h.update(f"array:{array.dtype.str}:{array.shape};".encode())
        h.update(array.tobytes())
    elif isinstance(value, pin.Model):
        h.update(b"pin.Model:")
        h.update(value.saveToString().encode())
    elif isinstance(value, pin.SE3):
        _feed(h, value.homogeneous, seen)
    elif isinstance(value, Path):
        h.update(f"path:{value};".encode())  # a name: callers digest a file's bytes themselves
    else:
        _feed_container(h, value, seen)


def _feed_container(h: Any, value: Any, seen: set[int]) -> None:
    """`_feed` for sequences, mappings, functions and coop-pin's own objects."""
    if id(value) in seen:
        raise Uncacheable("a cycle of references")
    seen = seen | {id(value)}
    if isinstance(value, list | tuple) and not hasattr(value, "_fields"):
        h.update(f"{type(value).__name__}[{len(value)}];".encode())
        for item in value:
            _feed(h, item, seen)
    elif isinstance(value, dict):
        h.update(f"dict[{len(value)}];".encode())
        for key in sorted(value, key=repr):
            _feed(h, key, seen)
            _feed(h, value[key], seen)
    elif isinstance(value, functools.partial):
        h.update(b"partial;")
        for part in (value.func, value.args, value.keywords):
            _feed(h, part, seen)
    elif isinstance(value, FunctionType):
        _own(value)
        code = value.__code__  # two lambdas of a module share a name, not their code
        name = f"{value.__module__}.{value.__qualname__}:{code.co_firstlineno}"
        h.update(f"function:{name};".encode())
        h.update(code.co_code)
        cells = tuple(c.cell_contents for c in value.__closure__ or ())
        _feed(h, (cells, value.__defaults__, value.__kwdefaults__), seen)
    else:
        _own(value)
        h.update(f"object:{type(value).__module__}.{type(value).__qualname__};".encode())
        if dataclasses.is_dataclass(value):
            fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
        elif hasattr(value, "_fields"):
            fields = value._asdict()
        elif hasattr(value, "__dict__"):
            fields = vars(value)
        else:
            raise Uncacheable(f"{type(value).__qualname__} keeps no __dict__")
        _feed(h, fields, seen)


def _own(value: Any) -> None:
    """Raise `Uncacheable` unless `value` (a function or an object) is defined in coop-pin."""
    module = getattr(value, "__module__", None) if isinstance(value, FunctionType) else None
    module = module or type(value).__module__
    if module != "coop_pin" and not module.startswith("coop_pin."):
        raise Uncacheable(f"{type(value).__qualname__} from {module}: its content is not known")
    if "<locals>" in getattr(value, "__qualname__", "") and not isinstance(value, FunctionType):
        raise Uncacheable("a class defined inside a function")


def load(kind: str, key: str) -> dict[str, np.ndarray] | None:
    """The entry `key` of `kind`, or None (none kept, off, or one that does not read)."""
    where = folder()
    if where is None:
        return None
    path = where / kind / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as stored:
            arrays = {name: stored[name] for name in stored.files}
        os.utime(path)  # used now: the last to be pruned
    except (OSError, ValueError, KeyError, EOFError):
        return None
    return arrays


def store(kind: str, key: str, arrays: dict[str, np.ndarray]) -> None:
    """Keep `arrays` as the entry `key` of `kind` (atomically); an unwritable folder is skipped."""
    where = folder()
    if where is None:
        return
    kept = where / kind
    try:
        kept.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=kept, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(handle, "wb") as f:
                np.savez(f, **arrays)  # type: ignore[arg-type]
            os.replace(temporary, kept / f"{key}.npz")
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise
        _prune(kept)
    except OSError:
        return


def _prune(kept: Path) -> None:
    """Keep the `KEEP` most recently used entries of a kind's folder, `KEEP_BYTES` at most."""
    entries = sorted(kept.glob("*.npz"), key=lambda p: p.stat().st_mtime, reverse=True)
    total = 0
    for k, entry in enumerate(entries):
        total += entry.stat().st_size
        if k >= KEEP or (k and total > KEEP_BYTES):  # (the newest stays, whatever its size)
            entry.unlink(missing_ok=True)
