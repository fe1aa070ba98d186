"""The ``morphoarms`` command. Each subcommand lives in ``morphoarms_ros.commands.<name>``
and exposes ``register(subparsers)``; heavy imports stay inside the command functions."""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from morphoarms_ros import __version__, commands
from morphoarms_ros.commands._arguments import Parser


def command_modules() -> list[str]:
    """The modules of morphoarms_ros.commands that are commands, by name (a command's
    name is its module's with ``-`` for ``_``)."""
    return sorted(info.name for info in pkgutil.iter_modules(commands.__path__)
                  if not info.name.startswith("_"))


def build_parser(command: str | None = None) -> argparse.ArgumentParser | None:
    """The parser of every command, or with ``command`` (a command's name) of that one
    only: a run of one command then imports and registers its module alone (registering
    them all takes about 0.1 s). None if no module is named after ``command``."""
    parser = Parser(
        prog="morphoarms", description="MorphoArms ROS 2 suite: tools for the robot and its sessions.")
    parser.add_argument("--version", action="version", version=f"morphoarms {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    names = command_modules()
    if command is not None:
        module_name = command.replace("-", "_")
        if module_name not in names:
            return None
        names = [module_name]
    for name in names:
        module = importlib.import_module(f"{commands.__name__}.{name}")
        module.register(subparsers)
    if command is not None and command not in subparsers.choices:
        return None
    return parser


def main(argv: list[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else argv
    # A command's own parser when the first word names one (as in a run of it), else the
    # parser of them all (the top-level help, the version, a word that is no command).
    parser = (build_parser(words[0]) if words and not words[0].startswith("-") else None) \
        or build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
