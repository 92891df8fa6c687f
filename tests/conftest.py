"""Session set-up shared by the unit tests and the benchmarks.

* Two modes for ``tests/benchmarks`` (see docs/benchmarks.md): a plain ``pytest`` run
  disables pytest-benchmark (``--benchmark-disable``), so every benchmark executes its
  solve once as a smoke test, without calibration or rounds. Any timing option
  (``--benchmark-only``, ``--benchmark-enable``, ``--benchmark-json``, ``--benchmark-save``,
  ``--benchmark-autosave``, ``--benchmark-compare``) turns real timing on.
* Method plugins: entry points of the group ``ikbench.methods``, ``IKBENCH_PLUGINS`` and
  ``--ikbench-plugin MODULE`` are loaded before collection; the methods registered then
  (built-ins and plugins) are the ones the benchmarks parametrize over.
* ``paper_run``: one ``ikbench run --suite paper`` (report included) shared by every test
  of the session that needs it; tests read it, and copy what they change.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from pathlib import Path

import pytest
from _report_data import run_paper

from ikbench.bench.measure.benchmarks import BenchmarkCase, benchmark_problems, speed_goals
from ikbench.bench.measure.speed import SpeedFigure, format_speed_table
from ikbench.methods.framework.plugins import PluginError, load_plugins
from ikbench.methods.framework.registry import MethodVariant, parse_method_spec, registered_methods

TIMING_OPTIONS = (
    "benchmark_only",
    "benchmark_enable",
    "benchmark_json",
    "benchmark_save",
    "benchmark_autosave",
    "benchmark_compare",
)
BENCHMARK_METHODS = pytest.StashKey[dict]()
TIMING = pytest.StashKey[bool]()
SPEED_FIGURES = pytest.StashKey[list]()
VARIANTS = pytest.StashKey[dict]()
CASES = pytest.StashKey[dict]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("ikbench", "ikbench benchmarks and plugins")
    group.addoption(
        "--ikbench-plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="load method plugins (importable name or .py path; repeatable; or IKBENCH_PLUGINS)",
    )
    group.addoption(
        "--ikbench-per-group",
        type=int,
        default=None,
        metavar="N",
        help="benchmarked problems per family and robot (default: 1 in smoke mode, 3 timed)",
    )
    group.addoption(
        "--ikbench-rounds",
        type=int,
        default=5,
        metavar="N",
        help="timed rounds per solve benchmark (after 1 warm-up round); default 5",
    )
    group.addoption(
        "--ikbench-speed-goal-fail",
        action="store_true",
        help="fail a per-iteration benchmark above its goal (MethodInfo.speed_goal, x floor)",
    )


def timing_requested(config: pytest.Config) -> bool:
    """Whether a pytest-benchmark option asks for real timing."""
    return any(config.getoption(name, default=None) for name in TIMING_OPTIONS)


@pytest.hookimpl(tryfirst=True)  # before pytest-benchmark builds its session (trylast)
def pytest_configure(config: pytest.Config) -> None:
    if config.pluginmanager.hasplugin("benchmark") and not timing_requested(config):
        config.option.benchmark_disable = True
    disabled = bool(config.getoption("benchmark_disable", default=True))
    config.stash[TIMING] = not disabled or bool(config.getoption("benchmark_enable", False))
    try:
        load_plugins(config.getoption("ikbench_plugin"))
    except PluginError as exc:
        raise pytest.UsageError(f"ikbench: {exc}") from None
    config.stash[BENCHMARK_METHODS] = registered_methods()
    config.stash[SPEED_FIGURES] = []


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """``ikbench_variant``: every method registered at start-up; ``ikbench_case``: the sample.

    Parameters are the plain ids (method label, problem id), so that a saved JSON has
    readable ``params`` and ``--benchmark-group-by=param:ikbench_case`` works; the
    fixtures below turn them into the objects.
    """
    config = metafunc.config
    if "ikbench_variant" in metafunc.fixturenames:
        variants = [parse_method_spec(name) for name in config.stash[BENCHMARK_METHODS]]
        config.stash[VARIANTS] = {v.label: v for v in variants}
        metafunc.parametrize("ikbench_variant", list(config.stash[VARIANTS]), indirect=True)
    if "ikbench_case" in metafunc.fixturenames:
        if CASES not in config.stash:
            per_group = config.getoption("ikbench_per_group") or (3 if config.stash[TIMING] else 1)
            config.stash[CASES] = {case.id: case for case in benchmark_problems(per_group)}
        metafunc.parametrize("ikbench_case", list(config.stash[CASES]), indirect=True)


@pytest.fixture
def ikbench_variant(request: pytest.FixtureRequest) -> MethodVariant:
    """The benchmarked method variant (default parameters)."""
    return request.config.stash[VARIANTS][request.param]


@pytest.fixture
def ikbench_case(request: pytest.FixtureRequest) -> BenchmarkCase:
    """The benchmarked (suite, problem); the problem is an exception if the suite failed."""
    return request.config.stash[CASES][request.param]


@pytest.fixture
def ikbench_timing(request: pytest.FixtureRequest) -> bool:
    """True when pytest-benchmark times (``--benchmark-only`` ...), False in smoke mode."""
    return request.config.stash[TIMING]


@pytest.fixture
def ikbench_rounds(request: pytest.FixtureRequest) -> int:
    """Timed rounds per solve benchmark (``--ikbench-rounds``)."""
    return max(1, request.config.getoption("ikbench_rounds"))


@pytest.fixture
def speed_figures(request: pytest.FixtureRequest) -> list[SpeedFigure]:
    """Per-iteration figures of this session, printed in the terminal summary."""
    return request.config.stash[SPEED_FIGURES]


@pytest.fixture
def speed_goal_fail(request: pytest.FixtureRequest) -> bool:
    """Whether a per-iteration benchmark above its goal fails (``--ikbench-speed-goal-fail``)."""
    return bool(request.config.getoption("ikbench_speed_goal_fail"))


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter, config: pytest.Config):
    figures = config.stash.get(SPEED_FIGURES, [])
    if not figures or not config.stash[TIMING]:
        return
    write = terminalreporter.write_line
    terminalreporter.section("ikbench: time per iteration vs the Pinocchio floor")
    write(format_speed_table(figures))
    for figure in figures:
        goal = speed_goals().get(figure.method)
        if goal is not None:
            verdict = "met" if figure.ratio <= goal else "NOT met"
            write(
                f"{figure.method} on {figure.problem_id}: {figure.time_per_iter_s * 1e6:.2f} us "
                f"per iteration, floor {figure.floor_per_iter_s * 1e6:.2f} us, ratio "
                f"{figure.ratio:.2f}x (goal <= {goal:g}x: {verdict})"
            )


@pytest.fixture(scope="session", autouse=True)
def _reference_cache_in_a_temporary_directory(tmp_path_factory: pytest.TempPathFactory):
    """Tests never read or write the user's reference cache (hermetic, order-independent)."""
    patch = pytest.MonkeyPatch()
    patch.setenv("IKBENCH_CACHE", str(tmp_path_factory.mktemp("ikbench-cache")))
    yield
    patch.undo()


def _digests(directory: Path) -> dict[str, str]:
    """SHA-256 of every file under ``directory``, by relative path."""
    return {
        str(path.relative_to(directory)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(directory.rglob("*"))
        if path.is_file()
    }


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The directory of one real ``ikbench run --suite paper`` (``_report_data.PAPER_METHODS``,
    report included: results.csv, traces, summary.csv, run.json, report.html).

    Run once per session and shared, so it is read-only: a test that changes a file copies
    it to its own ``tmp_path`` first. The teardown fails if any file was added, removed or
    changed, which would make the other tests depend on the order they run in.
    """
    out = tmp_path_factory.mktemp("paper-run")
    run_paper(out)
    before = _digests(out)
    yield out
    assert _digests(out) == before, "a test changed the shared paper run instead of a copy"
