"""``ikbench list``: methods with every parameter (default, description), and suites."""

from __future__ import annotations

import argparse

from ikbench.bench.cli.options import add_plugin_argument
from ikbench.methods import Parameter, method_origin, registered_methods
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.problems import SUITES


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``list`` subcommand."""
    parser = sub.add_parser("list", help="list methods with their parameters, and suites")
    add_plugin_argument(parser)
    parser.set_defaults(handler=main)


def _first_line(text: str | None) -> str:
    return (text or "").strip().splitlines()[0] if (text or "").strip() else ""


def main(args: argparse.Namespace) -> int:
    print("Methods:")
    for name, cls in registered_methods().items():
        origin = method_origin(name)
        description = getattr(cls, "description", "") or _first_line(cls.__doc__)
        print(f"  {name}: {description}" + (f"  [plugin {origin}]" if origin else ""))
        print(f"      capabilities: {capabilities_of(cls).summary()}")
        for key, spec in dict(getattr(cls, "parameters", {}) or {}).items():
            if isinstance(spec, Parameter):
                choices = f" (one of {', '.join(map(str, spec.choices))})" if spec.choices else ""
                print(f"      {key} = {spec.default!r}: {spec.description}{choices}")
            else:
                print(f"      {key} = {spec!r}")
    print("Suites:")
    for name, suite in SUITES.items():
        print(f"  {name}: {suite.description}")
    return 0
