"""The `coop-pin` command: `main(argv=None)`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .exceptions import CoopPinError
from .scene import BUILTIN_SCENES, SceneSpec, build_scene, builtin_scene, load_scene_toml
from .scene.summary import describe_scene


def load_scene_spec(name_or_path: str) -> SceneSpec:
    """A built-in scene by name, or a scene TOML file by path."""
    if name_or_path in BUILTIN_SCENES:
        return builtin_scene(name_or_path)
    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        return load_scene_toml(name_or_path)
    return builtin_scene(name_or_path)


def _cmd_scenes(_: argparse.Namespace) -> int:
    for name in sorted(BUILTIN_SCENES):
        print(f"{name:12s} {BUILTIN_SCENES[name]().description}")
    return 0


def _cmd_robots(_: argparse.Namespace) -> int:
    from .robots import example_robot_names

    print("\n".join(example_robot_names()))
    return 0


def _cmd_describe(args: argparse.Namespace) -> int:
    print(describe_scene(build_scene(load_scene_spec(args.scene))))
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="coop-pin", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("scenes", help="list the built-in scenes").set_defaults(run=_cmd_scenes)
    sub.add_parser("robots", help="list the example-robot-data names").set_defaults(run=_cmd_robots)
    for name, text in (("describe", "load a scene and print its models"), ("demo", "the main job")):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument("scene", nargs="?", default="paper", help="built-in name or TOML path")
        cmd.set_defaults(run=_cmd_describe)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; errors of the package exit 2 with a one-line message."""
    args = _parser().parse_args(argv)
    try:
        return int(args.run(args))
    except CoopPinError as e:
        print(f"coop-pin: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
