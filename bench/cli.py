"""The ``ikbench`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from bench.cli_plugins import add_plugin_argument, load_cli_plugins
from bench.cli_problems import (
    add_export_parser,
    add_problem_arguments,
    attach_references,
    cmd_export,
    file_problems,
)
from bench.cli_report import add_no_report_argument, add_report_parser, cmd_report, write_run_report
from bench.defaults import default_method_specs
from bench.from_benchmark import add_from_benchmark_parser, cmd_from_benchmark
from bench.metadata import run_metadata, write_metadata
from bench.overhead import add_overhead_parser, cmd_overhead
from bench.runner import Solve, results_frame, write_results
from bench.sweep import add_execution_arguments, run_sweep, sweep_options
from bench.table2 import (
    alpha_sweep,
    format_iterations,
    format_table2,
    methods_on_paper_tests,
    table2,
)
from methods.base import Parameter
from methods.registry import MethodVariant, method_origin, parse_method_spec, registered_methods
from problems import DEFAULT_SUITES, SUITES, Problem, build_suite
from problems.exceptions import IkBenchError

DEFAULT_OUT = Path("reports/latest")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ikbench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=False)

    run_p = sub.add_parser("run", help="run methods on problem suites and write results.csv")
    run_p.add_argument(
        "--suite",
        action="append",
        default=None,
        help=f"suite to run (repeatable); default: {', '.join(DEFAULT_SUITES)}",
    )
    run_p.add_argument(
        "--method",
        action="append",
        default=None,
        metavar="SPEC",
        help="method variant 'name' or 'name:key=value,...' (repeatable); default: per suite",
    )
    run_p.add_argument("--count", type=int, default=None, help="problems per generated suite")
    run_p.add_argument("--seed", type=int, default=None, help="seed of generated suites")
    run_p.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})"
    )
    run_p.add_argument("--quiet", action="store_true", help="no progress bar, no tables")
    add_execution_arguments(run_p)
    add_plugin_argument(run_p)
    add_no_report_argument(run_p)
    add_problem_arguments(run_p)

    list_p = sub.add_parser("list", help="list methods with their parameters, and suites")
    add_plugin_argument(list_p)
    speed_p = sub.add_parser("speed", help="time per iteration against the Pinocchio floor")
    speed_p.add_argument("--method", action="append", default=None, metavar="SPEC")
    speed_p.add_argument("--repeat", type=int, default=5)
    add_plugin_argument(speed_p)
    add_from_benchmark_parser(sub)
    add_overhead_parser(sub)
    add_report_parser(sub)
    add_export_parser(sub)
    return parser


Job = tuple[str, Problem, MethodVariant]


def collect_problems(args: argparse.Namespace) -> list[tuple[str, Problem]]:
    """(suite, problem) pairs named on the command line."""
    problems: list[tuple[str, Problem]] = file_problems(args)  # validated before anything runs
    suites = args.suite or ([] if problems else list(DEFAULT_SUITES))
    for suite in suites:
        problems += [(suite, p) for p in build_suite(suite, args.count, args.seed)]
    return attach_references(args, problems)


def collect_jobs(args: argparse.Namespace, problems: list[tuple[str, Problem]]) -> list[Job]:
    """(suite, problem, variant) triples: ``--method`` specs, or each suite's defaults."""
    jobs: list[Job] = []
    variants_by_suite: dict[str, list[MethodVariant]] = {}
    for suite, problem in problems:
        if suite not in variants_by_suite:
            specs = args.method or list(default_method_specs(suite))
            variants_by_suite[suite] = [parse_method_spec(spec) for spec in specs]
        jobs += [(suite, problem, variant) for variant in variants_by_suite[suite]]
    return jobs


def execute(args: argparse.Namespace, jobs: list[Job]) -> list[Solve]:
    """Run the jobs (serial, --workers or --dask; --resume, --time-limit); every solve.

    Sets ``args.execution`` (executor, workers, cores...) for run.json.
    """
    solves, args.execution = run_sweep(jobs, sweep_options(args))
    if "timing_warning" in args.execution:
        print(f"ikbench: warning: {args.execution['timing_warning']}", file=sys.stderr)
    return solves


def write_outputs(args: argparse.Namespace, frame: pd.DataFrame, suites: list[str]) -> None:
    """results.csv, run.json, the terminal tables, then summary.csv and report.html."""
    path = write_results(frame, args.out)
    write_metadata(
        args.out,
        run_metadata(
            suites=suites, seed=args.seed, count=args.count, **getattr(args, "execution", {})
        ),
    )
    if not args.quiet:
        print(f"wrote {path} ({len(frame)} solves)")
        if "paper" in suites:
            print_paper_tables(frame)
    write_run_report(args)


def cmd_run(args: argparse.Namespace) -> int:
    problems = collect_problems(args)
    jobs = collect_jobs(args, problems)
    solves = execute(args, jobs)
    suites = list(dict.fromkeys(suite for suite, _ in problems))
    write_outputs(args, results_frame(solves), suites)
    return 0


def print_paper_tables(frame) -> None:
    """Table 2 side by side with the paper, the alpha sweep, and the singular test."""
    print("\nTable 2: iterations until V1 < 0.1 (paper vs ours; n/c = not converged in the cap)")
    print(format_table2(table2(frame)))
    print("\nAll methods on Tests 1-4: iterations until V1 < 0.1 (n/c = not converged in the cap)")
    methods = methods_on_paper_tests(frame)
    shown = methods.drop(columns="median wall time [ms]").map(format_iterations)
    shown["median wall time [ms]"] = methods["median wall time [ms]"].map("{:.3f}".format)
    print(shown.to_string())
    print("\nMultiplier method, iterations vs alpha (n/c = not converged within the cap)")
    print(alpha_sweep(frame).map(format_iterations).to_string())
    singular = frame[frame["problem_id"] == "paper/singular"]
    if not singular.empty:
        print("\nSingular test (Eq. 42-43): final V1 vs the true minimum V1* (mm^2)")
        shown = singular[["method_label", "iterations", "energy_l0", "energy_ref_l0"]].copy()
        shown["V1/V1*"] = shown["energy_l0"] / shown["energy_ref_l0"]
        print(
            shown.rename(columns={"energy_l0": "V1", "energy_ref_l0": "V1*"}).to_string(index=False)
        )


def _first_line(text: str | None) -> str:
    return (text or "").strip().splitlines()[0] if (text or "").strip() else ""


def cmd_list(args: argparse.Namespace) -> int:
    print("Methods:")
    for name, cls in registered_methods().items():
        origin = method_origin(name)
        description = getattr(cls, "description", "") or _first_line(cls.__doc__)
        print(f"  {name}: {description}" + (f"  [plugin {origin}]" if origin else ""))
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


def cmd_speed(args: argparse.Namespace) -> int:
    from bench.speed import format_speed_table, issue_speed_report, measure_speed

    if args.method is None:  # spring_zeta and mink vs the floor, mink / spring_zeta medians
        print(issue_speed_report(repeat=args.repeat))
        return 0
    specs = args.method
    print(
        format_speed_table(measure_speed([parse_method_spec(s) for s in specs], repeat=args.repeat))
    )
    return 0


COMMANDS = {
    "run": cmd_run,
    "list": cmd_list,
    "speed": cmd_speed,
    "from-benchmark": cmd_from_benchmark,
    "overhead": cmd_overhead,
    "report": cmd_report,
    "export": cmd_export,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv or [])])
    try:
        load_cli_plugins(args)
        return COMMANDS[args.command](args)
    except IkBenchError as exc:
        print(f"ikbench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
