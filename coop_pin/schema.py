"""A setting declared once, on its dataclass field: kind, default, range, unit and doc.

The scene's tables (`coop_pin.scene.spec`) declare every field with `setting`. From these
declarations alone come the scene file's reader and writer (`coop_pin.scene.toml`), the checks
of a spec built in Python (`check_fields`), the `--set` and sweep names with their kinds
(`coop_pin.app.settings`) and the scene reference page (docs/hooks.py): a setting added here is
read, checked, written, settable and documented everywhere.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from . import validation
from .errors import InvalidValue

REQUIRED = dataclasses.MISSING


@dataclass(frozen=True)
class Setting:
    """What one field takes.

    Attributes:
        kind: One of `KINDS` (a kind not there is refused when the field is declared).
        doc: One sentence for the reference page and `describe --toml`.
        unit: Its unit ("m", "rad", "s", ...), or "".
        above: The value (each number of a list) must be > this.
        at_least: ... >= this.
        at_most: ... <= this.
        choices: A "choice"'s values.
        size: The numbers a list must hold (None: any count).
        optional: None (or "" for a text, () for a list) is allowed: the field's "not given".
        key: The name in the scene file, where it differs from the field's (`source`: "urdf").
        check: A further check of the converted value, `check(value, key)`, raising
            `InvalidValue` (a gain table's names, a name without "/").
    """

    kind: str
    doc: str
    unit: str = ""
    above: float | None = None
    at_least: float | None = None
    at_most: float | None = None
    choices: tuple[str, ...] = ()
    size: int | None = None
    optional: bool = False
    key: str = ""
    check: Callable[[Any, str], Any] | None = None

    def __post_init__(self) -> None:
        if self.kind not in _CONVERT:
            raise ValueError(f"setting kind {self.kind!r} unknown; the kinds are {KINDS}")

    def convert(self, value: Any, key: str) -> Any:
        """The value in its kind (tuples, floats); `InvalidValue(key, ...)` names a problem."""
        if self.optional and (value is None or (isinstance(value, str) and not value)):
            return value
        if self.optional and validation.is_list(value) and not len(value):
            return ()
        converted = _CONVERT[self.kind](self, value, key)
        if self.check is not None:
            self.check(converted, key)
        return converted

    def range_text(self) -> str:
        """The range as the reference page says it ("> 0 and <= 10"), or ""."""
        parts = [f"> {self.above:g}" if self.above is not None else ""]
        parts += [f">= {self.at_least:g}" if self.at_least is not None else ""]
        parts += [f"<= {self.at_most:g}" if self.at_most is not None else ""]
        return " and ".join(p for p in parts if p)


def declared(**declaration: Any) -> dict[str, Setting]:
    """A field's metadata holding its `Setting`, for a required field (no default).

    `field(metadata=declared(...))`: type checkers see that the field has no default.
    """
    return {"setting": Setting(**declaration)}


def setting(default: Any, *, compare: bool = True, **declaration: Any) -> Any:
    """A dataclass field with a default, declared with its `Setting`; a dict default is copied."""
    metadata = declared(**declaration)
    if isinstance(default, dict):
        factory = lambda: dict(default)  # noqa: E731
        return dataclasses.field(default_factory=factory, compare=compare, metadata=metadata)
    return dataclasses.field(default=default, compare=compare, metadata=metadata)


def settings_of(cls: Any) -> Iterator[tuple[dataclasses.Field, Setting]]:
    """The declared fields of a dataclass (or of an instance's class), in order."""
    for f in dataclasses.fields(cls):
        if "setting" in f.metadata:
            yield f, f.metadata["setting"]


def file_key(f: dataclasses.Field) -> str:
    """A field's name in the scene file."""
    return f.metadata["setting"].key or f.name


def required(f: dataclasses.Field) -> bool:
    """Whether a field has no default (the file must give it)."""
    return f.default is REQUIRED and f.default_factory is REQUIRED


def default_of(f: dataclasses.Field) -> Any:
    """A field's default (None for a required one)."""
    if f.default is not REQUIRED:
        return f.default
    return None if f.default_factory is REQUIRED else f.default_factory()


def check_fields(value: Any, prefix: str = "") -> None:
    """Raise `InvalidValue` (key: `prefix` + the field) for a declared field that is wrong."""
    for f, s in settings_of(value):
        s.convert(getattr(value, f.name), prefix + f.name)


def read_fields(cls: Any, data: Mapping[str, Any], extra: tuple[str, ...] = ()) -> dict:
    """A file's table as the keywords of `cls`: known keys, required ones, each converted.

    Raises:
        InvalidValue: key: the file's name of the first unknown, missing or wrong key.
    """
    declared = {file_key(f): (f, s) for f, s in settings_of(cls)}
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key in extra:
            continue
        if key not in declared:
            known = ", ".join(sorted((*declared, *extra)))
            raise InvalidValue(key, f"unknown key; known keys: {known}")
        f, s = declared[key]
        values[f.name] = s.convert(value, key)
    for key, (f, _) in declared.items():
        if required(f) and f.name not in values:
            raise InvalidValue(key, "missing (required)")
    return values


def from_dict(cls: Any, data: Mapping[str, Any]) -> Any:
    """`cls` from `dataclasses.asdict` output (e.g. JSON): lists back to the kinds' tuples."""
    values = dict(data)
    for f, s in settings_of(cls):
        if f.name in values and validation.is_list(values[f.name]):
            rows = s.kind == "rows"
            values[f.name] = tuple(tuple(r) if rows else r for r in values[f.name])
    return cls(**values)


_TAKES = {
    "text": "a text", "number": "a number", "integer": "an integer", "boolean": "true or false",
    "numbers": "numbers", "number_or_numbers": "a number, or one per joint", "texts": "texts",
    "rows": "rows of numbers", "table": "a table", "urdf": "a URDF path or name",
    "file": "a file path", "folders": "folder paths",
}  # fmt: skip


def reference_rows(cls: Any) -> list[tuple[str, str, str, str]]:
    """(key, what it takes, default as TOML or "required", doc) per declared field."""
    rows = []
    for f, s in settings_of(cls):
        takes = " or ".join(f'"{c}"' for c in s.choices) if s.choices else _TAKES[s.kind]
        takes = f"{s.size} {takes}" if s.size else takes
        takes += f", {s.range_text()}" if s.range_text() else ""
        takes += f" [{s.unit}]" if s.unit else ""
        default = default_of(f)
        shown = "none" if empty(default) else json.dumps(default)
        rows.append((file_key(f), takes, "required" if required(f) else shown, s.doc))
    return rows


def empty(value: Any) -> bool:
    """None, "", () or {}: a setting not given."""
    return value is None or (not isinstance(value, int | float) and not len(value))


def _text(s: Setting, value: Any, key: str) -> str:
    return validation.text(value, key)


def _choice(s: Setting, value: Any, key: str) -> str:
    return validation.choice(value, key, s.choices)


def _number(s: Setting, value: Any, key: str) -> float:
    return validation.bounded(
        value, key, above=s.above, at_least=s.at_least, at_most=s.at_most, unit=s.unit
    )


def _integer(s: Setting, value: Any, key: str) -> int:
    low = None if s.at_least is None else int(s.at_least)
    high = None if s.at_most is None else int(s.at_most)
    return validation.integer(value, key, at_least=low, at_most=high)


def _boolean(s: Setting, value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise InvalidValue(key, f"must be true or false, got {value!r}")
    return value


def _numbers(s: Setting, value: Any, key: str) -> tuple[float, ...]:
    numbers = validation.vector(value, key, s.size, s.unit)
    for number in numbers:
        try:
            _number(s, number, key)
        except InvalidValue as e:
            raise InvalidValue(key, f"{e.problem} (each of {list(numbers)})") from None
    return numbers


def _number_or_numbers(s: Setting, value: Any, key: str) -> float | tuple[float, ...]:
    if validation.is_list(value):
        return _numbers(s, value, key)
    try:
        return _number(s, value, key)
    except InvalidValue as e:
        raise InvalidValue(key, f"{e.problem} (one value, or one per joint)") from None


def _texts(s: Setting, value: Any, key: str) -> tuple[str, ...]:
    return validation.texts(value, key, unique=s.kind == "texts")


def _rows(s: Setting, value: Any, key: str) -> tuple[tuple[Any, ...], ...]:
    """Rows as tuples; their numbers are checked by the table's own check (sizes differ)."""
    if not validation.is_list(value) or not all(validation.is_list(row) for row in value):
        raise InvalidValue(key, f"must be a list of lists of numbers, got {value!r}")
    return tuple(tuple(row) for row in value)


def _table(s: Setting, value: Any, key: str) -> dict:
    if not isinstance(value, Mapping):
        raise InvalidValue(key, f"must be a table, e.g. {{ K_scale = 2.0 }}, got {value!r}")
    return dict(value)


def _path(s: Setting, value: Any, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InvalidValue(key, f"must be a path (a non-empty string), got {value!r}")
    return value


_CONVERT: dict[str, Callable[[Setting, Any, str], Any]] = {
    "text": _text, "choice": _choice, "number": _number, "integer": _integer,
    "boolean": _boolean, "numbers": _numbers, "number_or_numbers": _number_or_numbers,
    "texts": _texts, "rows": _rows, "table": _table, "urdf": _path, "file": _path,
    "folders": _texts,
}  # fmt: skip
# What a setting takes. "urdf", "file" and "folders" are texts a scene file gives relative to its
# own folder; "rows" a list of lists of numbers (poses); "number_or_numbers" one or one per joint.
KINDS = tuple(_CONVERT)
