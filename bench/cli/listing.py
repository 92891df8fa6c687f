"""``ikbench list``: the plugin API version, the methods with their role, default suites,
split (prepared once per structure, or set up per solve) and every parameter (default,
description), and the suites."""

from __future__ import annotations

import argparse

from ikbench.bench.cli.options import add_plugin_argument
from ikbench.methods import (
    EVERY_SUITE,
    PLUGIN_API_VERSION,
    MethodInfo,
    Parameter,
    method_info,
    method_origin,
    registered_methods,
)
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.framework.prepared import PER_SOLVE, PREPARED, solver_split
from ikbench.problems import SUITES

SPLIT_MEANING = {
    PREPARED: "prepared once per structure, each solve a query",
    PER_SOLVE: "prepare(problem) and solve(problem) for every solve",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``list`` subcommand."""
    parser = sub.add_parser("list", help="list methods with their parameters, and suites")
    add_plugin_argument(parser)
    parser.set_defaults(handler=main)


def _first_line(text: str | None) -> str:
    return (text or "").strip().splitlines()[0] if (text or "").strip() else ""


def _declared(info: MethodInfo) -> str:
    """``role peer; default on every suite; compiled; speed goal 3x floor``."""
    suites = ", ".join("every suite" if s == EVERY_SUITE else s for s in info.suite_specs)
    parts = [f"role {info.role}", f"default on {suites}" if suites else "no default suite"]
    parts += ["compiled"] if info.compiled else []
    parts += [f"speed goal {info.speed_goal:g}x floor"] if info.speed_goal else []
    parts += [f"{info.threads} threads per solve (own phase)"] if info.threads > 1 else []
    parts += [f"imported before workers fork: {', '.join(info.imports)}"] if info.imports else []
    return "; ".join(parts)


def main(args: argparse.Namespace) -> int:
    print(f"Plugin API {PLUGIN_API_VERSION}")
    print("Methods:")
    for name, cls in registered_methods().items():
        origin = method_origin(name)
        description = getattr(cls, "description", "") or _first_line(cls.__doc__)
        print(f"  {name}: {description}" + (f"  [plugin {origin}]" if origin else ""))
        print(f"      {_declared(method_info(cls))}")
        split = solver_split(cls)
        print(f"      split: {split} ({SPLIT_MEANING.get(split, split)})")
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
