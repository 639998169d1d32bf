"""The checks every number and name of the package's inputs passes, at the edge, once.

Scene specs, scene files, `ExperimentConfig`, sweep points and the command line call these small
helpers; each returns the value converted (a float, an int, a tuple) or raises `InvalidValue`
naming the key, the problem and what a valid value is. Callers add where the key lives (the
robot, the file and line, the sweep point, the option). Nothing here runs per sample.
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from .errors import CoopPinError, InvalidValue


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def number(value: Any, key: str, unit: str = "", *, within: str = "") -> float:
    """A finite real number (not a bool, a string, NaN or inf), as a float.

    Args:
        value: What was given.
        key: Its name in the input, for the message.
        unit: Its unit, for the message (e.g. "m", "rad", "s").
        within: The range it must lie in, for the message (e.g. "> 0").
    """
    finite = (
        not isinstance(value, bool)
        and isinstance(value, numbers.Real)
        and math.isfinite(float(value))
    )
    if not finite:
        range_ = f" {within}" if within else ""
        raise InvalidValue(key, f"must be a finite number{range_}{_unit(unit)}, got {value!r}")
    return float(value)


def bounded(
    value: Any,
    key: str,
    *,
    above: float | None = None,
    at_least: float | None = None,
    at_most: float | None = None,
    unit: str = "",
) -> float:
    """A finite number in a range: `> above`, `>= at_least`, `<= at_most` (each optional)."""
    parts = []
    if above is not None:
        parts.append(f"> {above:g}")
    if at_least is not None:
        parts.append(f">= {at_least:g}")
    if at_most is not None:
        parts.append(f"<= {at_most:g}")
    within = " and ".join(parts)
    result = number(value, key, unit, within=within)
    inside = (
        (above is None or result > above)
        and (at_least is None or result >= at_least)
        and (at_most is None or result <= at_most)
    )
    if not inside:
        raise InvalidValue(key, f"must be {within}{_unit(unit)}, got {value!r}")
    return result


def integer(
    value: Any, key: str, *, at_least: int | None = None, at_most: int | None = None
) -> int:
    """An integer (not a bool, not a float) within the optional bounds."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidValue(key, f"must be an integer{_range(at_least, at_most)}, got {value!r}")
    result = int(value)
    if (at_least is not None and result < at_least) or (at_most is not None and result > at_most):
        raise InvalidValue(key, f"must be an integer{_range(at_least, at_most)}, got {value!r}")
    return result


def _range(low: int | None, high: int | None) -> str:
    if low is not None and high is not None:
        return f" from {low} to {high}"
    if low is not None:
        return f" >= {low}"
    return f" <= {high}" if high is not None else ""


def vector(value: Any, key: str, length: int | None = None, unit: str = "") -> tuple[float, ...]:
    """A sequence of finite numbers (of `length` numbers when given), as a tuple of floats."""
    count = f"{length} " if length is not None else ""
    expected = f"a list of {count}finite numbers{_unit(unit)}"
    if not is_list(value):
        raise InvalidValue(key, f"must be {expected}, got {value!r}")
    if length is not None and len(value) != length:
        raise InvalidValue(key, f"must be {expected}, got {len(value)}: {_short(value)}")
    result = []
    for i, item in enumerate(value):
        try:
            result.append(number(item, f"{key}[{i}]", unit))
        except InvalidValue:
            raise InvalidValue(key, f"must be {expected}, got {_short(value)}") from None
    return tuple(result)


def is_list(value: Any) -> bool:
    """A list, a tuple or a 1-D array (not a string, a mapping or a set)."""
    return isinstance(value, list | tuple) or getattr(value, "ndim", None) == 1


def increasing(values: Sequence[float], key: str, unit: str = "") -> tuple[float, ...]:
    """Finite numbers >= 0, each strictly above the one before (e.g. waypoint times)."""
    result = vector(values, key, unit=unit)
    if any(v < 0 for v in result) or any(b <= a for a, b in itertools.pairwise(result)):
        raise InvalidValue(
            key, f"must be strictly increasing and >= 0{_unit(unit)}, got {_short(values)}"
        )
    return result


def text(value: Any, key: str) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value.strip():
        raise InvalidValue(key, f"must be a non-empty string, got {value!r}")
    return value


def texts(value: Any, key: str, unique: bool = True) -> tuple[str, ...]:
    """A list of non-empty strings (each once, when `unique`)."""
    if not is_list(value):
        raise InvalidValue(key, f"must be a list of strings, got {value!r}")
    result = tuple(text(v, key) for v in value)
    for item in result:
        if unique and result.count(item) > 1:
            raise InvalidValue(key, f"lists '{item}' twice; list each once")
    return result


def choice(value: Any, key: str, choices: Sequence[str]) -> str:
    """One of `choices`."""
    if value not in choices:
        raise InvalidValue(key, f"must be one of {', '.join(choices)}; got {value!r}")
    return str(value)


def _short(value: Any, limit: int = 80) -> str:
    """The value's repr, lists as tuples, cut at `limit` characters."""
    shown = repr(tuple(value)) if is_list(value) else repr(value)
    return shown if len(shown) <= limit else shown[: limit - 3] + "..."


def one_line(text: str) -> str:
    r"""`text` as one printable line: line breaks and other control characters escaped (\n)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


@contextmanager
def reported_as(error: type[CoopPinError], prefix: str) -> Iterator[None]:
    """Re-raise an `InvalidValue` of the block as `error(prefix + its message)`.

    `error` takes the message alone (e.g. `SceneError`); `prefix` says where the key lives,
    e.g. "ExperimentConfig." or "robot 'left': ".
    """
    try:
        yield
    except InvalidValue as e:
        raise error(f"{prefix}{e}") from None
