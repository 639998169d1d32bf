"""MkDocs hooks (`hooks:` in mkdocs.yml): the pages that are generated from the code at build time.

A page holds a marker comment where its generated part goes:

- `<!-- generated: cli -->` (docs/cli.md): every command of `coop-pin`, its usage and options,
  from the argparse parser that `coop-pin` itself runs;
- `<!-- generated: scene -->` (docs/scene.md): every table and key of a scene file, its type,
  whether it is required, its default and its meaning, from the scene reader's declarations
  (`coop_pin.scene.toml`) and the spec dataclasses they fill (`coop_pin.scene.spec`);
- `<!-- generated: scene-paper -->` (docs/scene.md): the built-in paper scene as a file;
- `<!-- generated: front-door -->` (docs/api/index.md): the names `import coop_pin` offers.

Nothing is fetched and nothing is simulated: the build imports coop_pin and reads its objects.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import os
from collections.abc import Callable
from typing import Any

# ---------------------------------------------------------------------------------------------
# The parser of the `coop-pin` command. When the CLI module moves, change this one line.
from coop_pin.app.cli import _parser as build_parser  # the function that builds it

# ---------------------------------------------------------------------------------------------

MARKER = "<!-- generated: {} -->"


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Fill each page's generated part (MkDocs calls this for every page)."""
    for name, generate in GENERATORS.items():
        marker = MARKER.format(name)
        if marker in markdown:
            markdown = markdown.replace(marker, generate())
    return markdown


# --- the command line ------------------------------------------------------------------------


def _cell(text: str) -> str:
    """Text fit for one cell of a markdown table."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """(name, one-line help, parser) of every sub-command, in the order `--help` lists them."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            return [(name, helps.get(name, ""), sub) for name, sub in action.choices.items()]
    return []


def _expanded_help(action: argparse.Action, prog: str) -> str:
    """An option's help with argparse's `%(...)s` filled in, as `--help` prints it."""
    text = action.help or ""
    if "%" in text:
        text = text % {**vars(action), "prog": prog}
    return text


def _option_row(action: argparse.Action, prog: str) -> str:
    """One row of a command's options table: option, value, default, meaning."""
    if action.option_strings:
        names = ", ".join(f"`{s}`" for s in action.option_strings)
    else:
        names = f"`{action.metavar or action.dest}`" + (
            " (optional)" if action.nargs == "?" else ""
        )
    if action.choices is not None:
        value = " \\| ".join(f"`{c}`" for c in action.choices)
    elif action.nargs == 0:
        value = "flag"
    elif action.option_strings:
        value = f"`{action.metavar or action.dest.upper()}`"
    else:
        value = ""
    if isinstance(action, argparse._AppendAction):
        value += " (repeatable)"
    default = action.default
    shown = (
        ""
        if default is None or default is False or default == argparse.SUPPRESS
        else f"`{default}`"
    )
    return f"| {names} | {value} | {shown} | {_cell(_expanded_help(action, prog))} |"


def cli_reference() -> str:
    """Every command's usage (as `--help` prints it) and a table of its options."""
    os.environ["COLUMNS"] = "80"  # argparse wraps at the terminal's width: the page's code width
    parser = build_parser()
    lines = ["```text", parser.format_help().rstrip(), "```", ""]
    for name, summary, sub in _subcommands(parser):
        lines += [f"### `coop-pin {name}`", "", f"{summary[:1].upper()}{summary[1:]}.", ""]
        lines += ["```text", sub.format_usage().strip(), "```", ""]
        actions = [a for a in sub._actions if not isinstance(a, argparse._HelpAction)]
        if actions:
            lines += ["| option | value | default | meaning |", "|---|---|---|---|"]
            lines += [_option_row(a, sub.prog) for a in actions]
            lines.append("")
    return "\n".join(lines)


# --- the scene file --------------------------------------------------------------------------


def _scene_tables() -> list[tuple[str, str, dict, Any]]:
    """(header, table name, key declarations, spec dataclass) of every table of a scene file.

    The keys and their checkers are the reader's own declarations (`coop_pin.scene.toml`); which
    dataclass each table fills is read from `parse_scene_toml` here, and checked below against
    the reader's list of tables, so a new table fails the build until it is added here.
    """
    from coop_pin.scene import spec, toml

    tables = [
        ("top level", "", toml._TOP, spec.SceneSpec),
        ("[object]", "object", toml._OBJECT, spec.ObjectSpec),
        ("[[robots]]", "robots", toml._ROBOT, spec.RobotSpec),
        ("[[grasps]]", "grasps", toml._GRASP, spec.GraspSpec),
        ("[motion]", "motion", toml._MOTION, spec.MotionSpec),
        ("[gains]", "gains", toml._GAINS, None),
        ("[uncertainty]", "uncertainty", toml._UNCERTAINTY, spec.UncertaintySpec),
        ("[plant]", "plant", toml._PLANT, spec.PlantSpec),
        ("[control]", "control", toml._CONTROL, spec.ControlSpec),
        ("[tracking]", "tracking", toml._TRACKING, spec.TrackingSpec),
    ]
    documented = {name for _, name, _, _ in tables if name}
    if documented != set(toml._TABLES):
        raise RuntimeError(
            f"docs/hooks.py: the scene reader's tables {sorted(toml._TABLES)} are not the ones "
            f"documented {sorted(documented)}: update _scene_tables"
        )
    return tables


def _expected(checker: Callable[[Any], Any]) -> str:
    """What a key's checker takes, in its own words (the message of the TypeError it raises)."""
    for probe in ([], object()):
        try:
            checker(probe)
        except TypeError as e:
            return str(e)
    return "any value"


def _attribute_docs(cls: Any) -> dict[str, str]:
    """The `Attributes:` section of a class's docstring: name -> description."""
    from griffe import Docstring, DocstringSectionKind

    text = inspect.getdoc(cls) or ""
    sections = Docstring(text).parse("google")
    docs: dict[str, str] = {}
    for section in sections:
        if section.kind is DocstringSectionKind.attributes:
            for item in section.value:
                docs[item.name] = " ".join(item.description.split())
    return docs


# What no docstring of the code says yet (a later schema will hold these with the keys).
_WRITTEN_HERE = {
    ("", "name"): "The scene's name, as `describe` prints it and a run's metadata.json records it.",
    ("", "gravity"): "Gravity in the world [m/s^2].",
    ("", "description"): "One line that `describe` prints after the name.",
    ("", "gain_policy"): '"inertia_scaled" (any robot) or "paper" (Section V\'s gains): how the '
    "controllers' gains are chosen before `[gains]` overrides them.",
    ("gains", "K_scale"): "Multiplies the policy's K (after the overrides).",
    ("gains", "Gamma_scale"): "Multiplies the policy's Gamma (after the overrides).",
}


def _default(spec_class: Any, field_name: str) -> str:
    """A spec field's default as a cell, or "" for a required field."""
    for f in dataclasses.fields(spec_class):
        if f.name == field_name:
            if f.default is not dataclasses.MISSING:
                value = f.default
            elif f.default_factory is not dataclasses.MISSING:
                value = f.default_factory()
            else:
                return ""
            if isinstance(value, tuple):
                value = list(value)
            if value in ("", [], {}) or value is None:
                return "(none)"
            return f"`{value!r}`" if isinstance(value, str) else f"`{value}`"
    raise RuntimeError(f"docs/hooks.py: {spec_class.__name__} has no field {field_name!r}")


def scene_reference() -> str:
    """One table per scene-file table: key, type, required, default, meaning."""
    from coop_pin.control.gains import Gains
    from coop_pin.scene import toml
    from coop_pin.scene.spec import GAIN_SCALES

    file_field = {v: k for k, v in toml._TOML_KEYS.items()}  # key in the file -> spec field
    gain_docs = _attribute_docs(Gains)
    lines: list[str] = []
    for header, name, keys, spec_class in _scene_tables():
        lines += [f"### {header}" if name else "### Top-level keys", ""]
        if spec_class is not None and spec_class.__doc__:
            lines += [inspect.getdoc(spec_class).split("\n\n")[0], ""]
        docs = _attribute_docs(spec_class) if spec_class is not None else gain_docs
        lines += ["| key | type | required | default | meaning |", "|---|---|---|---|---|"]
        for key, (checker, required) in keys.items():
            field_name = file_field.get(key, key)
            if spec_class is None:  # [gains]: over the policy's values; the scales multiply them
                default = "`1.0`" if key in GAIN_SCALES else "the policy's"
            else:
                default = "" if required else _default(spec_class, field_name)
            meaning = _WRITTEN_HERE.get((name, key)) or docs.get(field_name, "")
            if not meaning:
                raise RuntimeError(f"docs/hooks.py: no description of {header} {key}")
            lines.append(
                f"| `{key}` | {_cell(_expected(checker))} | {'yes' if required else ''} "
                f"| {default} | {_cell(meaning)} |"
            )
        lines.append("")
    return "\n".join(lines)


# --- the front door --------------------------------------------------------------------------


def _rendered_modules() -> list[str]:
    """The modules the API pages render (their `::: MODULE` lines, docs/api/*.md)."""
    folder = os.path.join(os.path.dirname(os.path.abspath(__file__)), "api")
    modules = []
    for page in sorted(os.listdir(folder)):
        with open(os.path.join(folder, page), encoding="utf-8") as handle:
            modules += [line[4:].strip() for line in handle if line.startswith("::: ")]
    return [m for m in modules if m != "coop_pin"]


def front_door() -> str:
    """The names of `import coop_pin`: where each is documented, and its first docstring line.

    A name is linked to the API page that renders it (a cross-reference that the strict build
    checks); the others are listed plain.
    """
    import importlib

    import coop_pin

    rendered = [importlib.import_module(m) for m in _rendered_modules()]
    lines = ["| name | defined in | what it is |", "|---|---|---|"]
    for name in coop_pin.__all__:
        if name.startswith("__"):
            continue
        value = getattr(coop_pin, name)
        module = getattr(value, "__module__", "coop_pin")
        # the module that defines it, or a package of the pages that imports it from inside
        where = [
            m.__name__
            for m in rendered
            if getattr(m, name, None) is value
            and (m.__name__ == module or (hasattr(m, "__path__") and module.startswith(m.__name__)))
        ]
        target = where[0] if where else None
        summary = (inspect.getdoc(value) or "").split("\n\n")[0]
        shown = f"[`{name}`][{target}.{name}]" if target else f"`{name}`"
        lines.append(f"| {shown} | `{module}` | {_cell(summary)} |")
    return "\n".join(lines) + "\n"


def paper_scene_file() -> str:
    """The built-in paper scene as a scene file, every value written out."""
    from coop_pin.scene import paper_scene
    from coop_pin.scene.toml import scene_toml

    return "```toml\n" + scene_toml(paper_scene()).strip() + "\n```\n"


GENERATORS: dict[str, Callable[[], str]] = {
    "cli": cli_reference,
    "scene": scene_reference,
    "scene-paper": paper_scene_file,
    "front-door": front_door,
}
