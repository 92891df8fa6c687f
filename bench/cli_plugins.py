"""``--plugin MODULE`` on the ``ikbench`` sub-commands that run or list methods."""

from __future__ import annotations

import argparse

from methods.plugins import ENTRY_POINT_GROUP, ENV_VAR, load_plugins


def add_plugin_argument(parser: argparse.ArgumentParser) -> None:
    """Add the repeatable ``--plugin MODULE`` option to a sub-command's parser."""
    parser.add_argument(
        "--plugin",
        action="append",
        default=None,
        metavar="MODULE",
        help=(
            "load methods from a plugin module: an importable name or a path to a .py file "
            f"(repeatable; also {ENV_VAR}, and entry points in the group {ENTRY_POINT_GROUP})"
        ),
    )


def load_cli_plugins(args: argparse.Namespace) -> list[str]:
    """Load entry points, ``IKBENCH_PLUGINS`` and ``--plugin`` for commands that take it."""
    if not hasattr(args, "plugin"):
        return []
    return load_plugins(args.plugin or ())
