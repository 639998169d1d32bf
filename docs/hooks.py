"""MkDocs hooks (`hooks:` in mkdocs.yml): the pages that are generated from the code at build time.

A page holds a marker comment where its generated part goes:

- `<!-- generated: cli -->` (docs/cli.md): every command of `coop-pin`, its usage and options,
  from the argparse parser that `coop-pin` itself runs;
- `<!-- generated: scene -->` (docs/scene.md): every table and key of a scene file, its type,
  whether it is required, its default and its meaning, from the declarations the reader reads
  (each field's `setting` on the spec dataclasses, `coop_pin.scene.spec`, `coop_pin.schema`);
- `<!-- generated: scene-paper -->` (docs/scene.md): the built-in paper scene as a file;
- `<!-- generated: front-door -->` (docs/api/index.md): the names `import coop_pin` offers.

Nothing is fetched and nothing is simulated: the build imports coop_pin and reads its objects.
"""

from __future__ import annotations

import argparse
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


def _table_rows(cls: Any, leave_out: tuple[str, ...] = ()) -> list[str]:
    """A reference table from a spec dataclass's declared settings (`coop_pin.schema`)."""
    from coop_pin.schema import reference_rows

    lines = ["| key | takes | default | meaning |", "|---|---|---|---|"]
    for key, takes, default, doc in reference_rows(cls):
        if key not in leave_out:
            shown = default if default in ("required", "none") else f"`{default}`"
            lines.append(f"| `{key}` | {_cell(takes)} | {_cell(shown)} | {_cell(doc)} |")
    return [*lines, ""]


def _gain_rows() -> list[str]:
    """`[gains]`: the law's gains (`Gains`' docs) and the policy's two multipliers."""
    from coop_pin.control.gains import Gains
    from coop_pin.scene.spec import GAIN_NAMES, GAIN_SCALES

    docs = _attribute_docs(Gains)
    lines = ["| key | takes | default | meaning |", "|---|---|---|---|"]
    for name in GAIN_NAMES:
        meaning = docs[name]
        lines.append(
            f"| `{name}` | a number, a diagonal or a matrix | the policy's | {_cell(meaning)} |"
        )
    for name in GAIN_SCALES:
        lines.append(f"| `{name}` | number, >= 0 | `1.0` | Multiplies the policy's {name[:-6]}. |")
    return [*lines, ""]


def scene_reference() -> str:
    """One table per scene-file table, from the declarations the reader itself reads."""
    from coop_pin.scene import spec

    lines = ["### Top-level keys", "", *_table_rows(spec.SceneSpec, ("gains",))]
    tables = {"[object]": spec.ObjectSpec, "[[robots]]": spec.RobotSpec}
    tables |= {"[[grasps]]": spec.GraspSpec, "[motion]": spec.MotionSpec}
    tables |= {f"[{name}]": cls for name, cls in spec.SETTING_TABLES.items()}
    for header, cls in tables.items():
        lines += [f"### {header}", "", inspect.getdoc(cls).split("\n\n")[0], ""]
        lines += _table_rows(cls)
    lines += [
        "### [gains]",
        "",
        spec.SceneSpec.__dataclass_fields__["gains"].metadata["setting"].doc,
        "",
    ]
    return "\n".join(lines + _gain_rows())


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
