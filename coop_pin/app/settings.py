"""The settings a point or `--set` may give: their names, kinds and checks (one schema).

A point is a dict of settings: the scene file's by their names (`run.duration`,
`uncertainty.parameter_scale`, ...), short names for some (`duration`, `seed`), `gains.NAME`
(`gains.ROBOT.NAME`) and `internal_force`. Every name and kind comes from the scene's declared
settings (`coop_pin.schema`); `parse_value` and `parse_setting` read the command line's text,
`check_point` turns a point into the run's `ExperimentConfig`. `coop-pin run --set` and the
sweep's points (`coop_pin.app.sweep`) share them.
"""

from __future__ import annotations

import difflib
import functools
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .. import validation
from ..control.gains import GAIN_NAMES, GAIN_SCALES
from ..errors import CoopPinError, InvalidValue, SweepError
from ..scene import SceneSpec
from ..scene.spec import SETTING_NAMES, MotionSpec, gain_problem, setting_named
from ..schema import Setting

MAX_POINTS = 100_000  # the most points one sweep runs


# What a point may set: the scene file's settings by their names (`run.duration`, `sensors.seed`,
# `uncertainty.parameter_scale`, ...: `OVERRIDES`, `[sensors]`), the short names below for some,
# ExperimentConfig's own `internal_force`, `gains.NAME` (`gains.ROBOT.NAME`) and `seed`.
def _names() -> dict[str, str]:
    from ..experiments.config import OVERRIDES

    names = {n: n for n in SETTING_NAMES if n in OVERRIDES or n.startswith("sensors.")}
    names |= {field: n for n, field in OVERRIDES.items() if "." not in field}  # duration, ...
    return names | {"seed": "sensors.seed", "torque_limits": "plant.torque_limits"}


def target_of(name: str) -> str:
    """The scene-file setting a point's name sets (`duration`: "run.duration"), or the name."""
    return _names().get(name, name)


@functools.cache
def parameters() -> dict[str, str]:
    """Every name a point may set, and the kind of value it takes ("number", "integer", ...)."""
    kinds = {name: _kind_of(setting_named(target)) for name, target in _names().items()}
    gains = {f"gains.{g}": "gain" for g in GAIN_NAMES + GAIN_SCALES}
    return kinds | gains | {"internal_force": "optional number"}


def _kind_of(setting: Setting) -> str:
    """A declared setting's kind as the command line parses it."""
    kind = setting.kind if setting.kind in _PARSE or setting.kind == "numbers" else "text"
    return f"optional {kind}" if setting.optional else kind


def _closest(name: str, known: list[str]) -> str:
    """`did you mean 'NAME'? ` of the closest known name (a robot's gain keeps its robot), or ""."""
    *robot, last = name.split(".")
    if len(robot) >= 2 and robot[0] == "gains":
        close = difflib.get_close_matches(last, list(GAIN_NAMES + GAIN_SCALES), n=1)
        close = [".".join([*robot, c]) for c in close]
    else:
        close = difflib.get_close_matches(name, known, n=1)
    return f"did you mean '{close[0]}'? " if close else ""


def _kind(name: str) -> str:
    """The kind of value `name` takes; raises `SweepError` for a name a point cannot set."""
    known = parameters()
    if name in known:
        return known[name]
    parts = name.split(".")  # gains.ROBOT.NAME: the robot is checked when the scene is built
    if len(parts) >= 3 and parts[0] == "gains" and parts[-1] in GAIN_NAMES + GAIN_SCALES:
        return "gain"
    tables = sorted({n.split(".")[0] for n in known if "." in n})
    if name in tables:
        keys = ", ".join(n for n in known if n.startswith(f"{name}."))
        raise SweepError(f"setting '{name}' is a table; set its keys: {keys}")
    gains = ", ".join(f"gains.{g}" for g in GAIN_NAMES + GAIN_SCALES)
    short = ", ".join(n for n in known if "." not in n)
    raise SweepError(
        f"setting '{name}' unknown; {_closest(name, list(known))}use gains.NAME "
        f"({gains}; gains.ROBOT.NAME for one robot), TABLE.KEY of the scene file's "
        f"{', '.join(f'[{t}]' for t in tables if t != 'gains')} (docs/scene.md lists them), or "
        f"one of {short}"
    )


_FLAGS = {"true": True, "false": False, "1": True, "0": False}
# text -> value by kind; a text that does not convert is kept, for the check to name it
_PARSE: dict[str, Callable[[str], Any]] = {
    "number": float, "gain": float, "integer": int, "boolean": lambda t: _FLAGS[t.lower()],
}  # fmt: skip


def parse_value(name: str, text: str) -> Any:
    """A command-line value of `name` in its kind: a number, an integer, true/false, a text.

    Raises:
        SweepError: An unknown name, an empty item, a value of the wrong kind (names both).
    """
    kind = _kind(name)
    item = text.strip()
    if not item:
        raise SweepError(f"{name}: an empty value; remove the extra comma")
    if kind.startswith("optional ") and item.lower() == "none":
        return None
    kind = kind.removeprefix("optional ")
    if kind == "numbers":
        raise SweepError(
            f"{name} takes a list of values, which the command line does not sweep; give the "
            "points to coop_pin.app.sweep.run_sweep in Python"
        )
    try:
        value = _PARSE.get(kind, str)(item)
    except (ValueError, KeyError):
        value = item
    return _checked(name, value)


def parse_setting(name: str, text: str) -> Any:
    """One `--set NAME=VALUE`: `parse_value`, or "A,B,..." for numbers or a gain's diagonal.

    ("[A, B, ...]" as in the scene file is read the same.)

    Raises:
        SweepError: An unknown name, or a value of the wrong kind (names both).
    """
    kind = _kind(name).removeprefix("optional ")
    items = text.strip().removeprefix("[").removesuffix("]")
    if kind != "numbers" and not (kind == "gain" and "," in items):
        return parse_value(name, text)
    try:
        value = tuple(float(item) for item in items.split(","))
    except ValueError:
        raise SweepError(f"{name} takes numbers separated by commas, got '{text}'") from None
    return _checked(name, value)


def _checked(name: str, value: Any) -> Any:
    """`value` once `check_value` passes it; its problem raised as `SweepError`."""
    with validation.reported_as(SweepError, ""):
        check_value(name, value)
    return value


def check_value(name: str, value: Any) -> None:
    """Raise `InvalidValue` (key: `name`) when `value` is not what `name`'s declaration takes."""
    kind = _kind(name)
    if kind == "gain":
        problem = gain_problem(name.rsplit(".", 1)[-1], value)
        if problem:
            raise InvalidValue(name, problem)
    elif name == "internal_force":  # the motion's, over the scene's [motion] (None: its)
        if value is not None:
            MotionSpec.__dataclass_fields__[name].metadata["setting"].convert(value, name)
    else:
        if isinstance(value, np.bool_ | np.integer | np.floating):
            value = value.item()  # a numpy grid's values
        setting_named(_names()[name]).convert(value, name)


def check_point(point: Mapping[str, Any], base: Any, spec: SceneSpec) -> Any:
    """The point's ExperimentConfig over `base` for the scene `spec`; every value checked first.

    Raises:
        SweepError: An unknown name, a value of the wrong kind, a setting given twice (`seed` and
            `sensors.seed`), or a config the values make invalid (its own message).
    """
    targets: dict[str, str] = {}
    for name in point:
        target = target_of(name)
        if target in targets:
            raise SweepError(f"{targets[target]} and {name} set the same thing; give one of them")
        targets[target] = name
    for name, value in point.items():
        _checked(name, value)
    try:
        return _config(point, base, spec)
    except CoopPinError as e:
        raise SweepError(_in_its_words(point, base, spec, e)) from None
    except (TypeError, ValueError) as e:  # a value the config's own checks could not compare
        raise SweepError(f"{type(e).__name__}: {e}") from None


def _in_its_words(point: Mapping[str, Any], base: Any, spec: SceneSpec, error: CoopPinError) -> str:
    """A config's refusal (`ExperimentConfig.FIELD: ...`) said with the point's name causing it.

    The name is found by trying each setting alone (none alone: the message as is).
    """
    internal = r"^(ExperimentConfig|PlantConfig|SensorConfig)\.\w+: "
    if not re.match(internal, str(error)):
        return str(error)
    for name, value in point.items():
        try:
            _config({name: value}, base, spec)
        except CoopPinError as own:
            return f"{name}: {re.sub(internal, '', str(own))}"
    return str(error)


def check_points(points: Sequence[Mapping[str, Any]], base: Any, spec: SceneSpec) -> None:
    """`check_point` on every point; the first bad one raises `SweepError` naming it."""
    if not points:
        raise SweepError("the sweep has no point; give --grid NAME=V1,V2 or --random NAME=LOW,HIGH")
    if len(points) > MAX_POINTS:
        raise SweepError(f"{len(points)} points, more than {MAX_POINTS}; sweep fewer at a time")
    for index, point in enumerate(points):
        try:
            check_point(point, base, spec)
        except SweepError as e:
            raise SweepError(f"sweep point {index} ({describe_point(point)}): {e}") from None


def describe_point(point: Mapping[str, Any]) -> str:
    """`name=value, ...`: a point on one line."""
    return ", ".join(f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}" for k, v in point.items())


def _config(point: Mapping[str, Any], base: Any, spec: SceneSpec) -> Any:
    """The point's settings over `base` (`ExperimentConfig.with_settings`), gains over its gains."""
    gains, settings, own = dict(base.gains), {}, {}
    for key, value in point.items():
        if key.startswith("gains."):
            gains[key[len("gains.") :]] = value
        elif key == "internal_force":
            own[key] = value
        else:
            settings[_names()[key]] = value
    return replace(base, gains=gains, **own).with_settings(spec, settings)
