"""A method declares everything about itself in its own module (``MethodInfo``), and built-in
methods and plugins are found by one discovery: a method module written outside the
repository, with nothing else edited, is listed, runs by default on the suite it names,
draws in its own style and records its distribution's version in run.json."""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import sys
import textwrap
from importlib import metadata
from pathlib import Path

import pytest
from _plugin_sources import sandbox_registry, write_plugin

import ikbench
from ikbench.bench.cli import main
from ikbench.bench.run.plan import default_method_specs
from ikbench.methods import (
    EVERY_SUITE,
    MethodInfo,
    MethodParameterError,
    PluginError,
    method_info,
    registered_methods,
)
from ikbench.methods.framework import registry, warmup
from ikbench.methods.framework.compiled import CompiledMethod
from ikbench.methods.framework.plugins import load_plugins
from ikbench.methods.framework.warmup import compiled_method_names

__all__ = ("sandbox_registry",)

STYLE = ("#123456", "h", "--")
DISTRIBUTION = "tqdm"  # installed with ikbench, declared by no built-in method
DECLARED = textwrap.dedent(
    f"""
    from ikbench import FigureStyle, MethodInfo
    from ikbench.methods.spring_zeta import SpringZeta


    class Declared:
        name = "plugin_declared"
        parameters = {{}}
        distributions = ({DISTRIBUTION!r},)
        info = MethodInfo(role="peer", suites=("paper",), style=FigureStyle(*{STYLE!r}))

        def solve(self, problem):
            return SpringZeta().solve(problem)
    """
)

# The default methods of each suite before they were declared in the method modules.
ALPHAS = tuple(round(0.1 * k, 1) for k in range(2, 13))
BASELINES = ("dls_nullspace", "mink", "hqp")
PEERS = (
    "pink",
    "rtb_lm",
    "rtb_lm:method=sugihara",
    "rtb_lm:method=wampler",
    "rtb_nr",
    "rtb_gn",
    "tracik",
    "optik",  # pybullet runs only where --method names it
    "placo",  # in its own environment: not_applicable rows where it is not created
    "oink",
    "simple_ik",
)
PAPER = ("spring", "spring_zeta", *(f"multiplier:alpha={a}" for a in ALPHAS), *BASELINES, *PEERS)
GENERAL = ("spring_zeta", "multiplier", *BASELINES, *PEERS)


def _output(args: list[str]) -> str:
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(args) == 0
    return buffer.getvalue()


def test_every_module_of_the_methods_package_registers_its_methods():
    modules = {cls.__module__ for cls in registry.builtin_methods().values()}
    assert modules == set(registry.builtin_module_names())
    assert list(registry.builtin_methods())[:3] == ["spring", "spring_zeta", "multiplier"]


def test_the_built_in_defaults_per_suite_are_unchanged():
    assert default_method_specs("paper") == PAPER
    for suite in ("reachable", "conflict", "pose", "file:problems.yaml"):
        assert default_method_specs(suite) == GENERAL, suite
    assert default_method_specs("pose", role="peer") == PEERS


def test_the_compiled_methods_and_their_goals_are_declared_where_they_are_defined():
    assert compiled_method_names() == ("spring_zeta", "spring", "multiplier", "dls_nullspace")
    for name, cls in registry.builtin_methods().items():
        assert method_info(cls).compiled == issubclass(cls, CompiledMethod), name
    goals = {n: method_info(c).speed_goal for n, c in registry.builtin_methods().items()}
    assert {n: g for n, g in goals.items() if g} == {
        "spring": 4.0,
        "spring_zeta": 3.0,
        "multiplier": 4.0,
        "dls_nullspace": 5.0,
    }


def test_the_old_names_of_the_built_in_classes_still_resolve():
    methods = importlib.import_module("ikbench.methods")
    assert methods.SpringZeta is registered_methods()["spring_zeta"]
    assert callable(methods.next_zeta)
    with pytest.raises(AttributeError):
        _ = methods.NoSuchMethod


def test_method_info_refuses_what_it_cannot_mean():
    with pytest.raises(MethodParameterError, match="role"):
        MethodInfo(role="favourite")
    with pytest.raises(MethodParameterError, match="sequence"):
        MethodInfo(suites="paper")
    with pytest.raises(MethodParameterError, match="speed_goal"):
        MethodInfo(speed_goal=0.0)
    info = MethodInfo(suites={"paper": ("m:a=1",), EVERY_SUITE: ()})
    assert info.default_specs("paper", "m") == ("m:a=1",)
    assert info.default_specs("pose", "m") == ("m",)
    assert MethodInfo(suites=("paper",)).default_specs("pose", "m") == ()


@pytest.mark.usefixtures("sandbox_registry")
def test_a_plugin_whose_info_is_not_method_info_is_refused(tmp_path):
    source = DECLARED.replace("info = MethodInfo(", "info = dict(")
    with pytest.raises(PluginError, match=r"'info' must be an ikbench\.MethodInfo"):
        load_plugins([str(write_plugin(tmp_path, "bad_info", source))], entry_points=False)


@pytest.mark.usefixtures("sandbox_registry")
def test_ikbench_list_shows_the_plugin_api_version_and_what_a_plugin_declares(tmp_path):
    plugin = write_plugin(tmp_path, "declared", DECLARED)
    listing = _output(["list", "--plugin", str(plugin)])
    assert listing.startswith(f"Plugin API {ikbench.PLUGIN_API_VERSION}\n")
    entry = listing[listing.index("  plugin_declared:") :].splitlines()
    assert "[plugin file" in entry[0]
    assert entry[1].strip() == "role peer; default on paper"


@pytest.fixture(scope="module")
def declared_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``ikbench run --suite paper --plugin declared.py`` without ``--method``, with the
    built-ins reduced to spring_zeta (so that the suite's defaults are two methods)."""
    tmp = tmp_path_factory.mktemp("declared")
    plugin = write_plugin(tmp, "declared", DECLARED)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(registry, "_registry", {"spring_zeta": registered_methods()["spring_zeta"]})
        patch.setattr(registry, "_origins", {"spring_zeta": ""})
        patch.delenv("IKBENCH_PLUGINS", raising=False)
        args = ["run", "--suite", "paper", "--plugin", str(plugin), "--out", str(tmp / "run")]
        assert main([*args, "--quiet", "--no-reference"]) == 0
    return tmp / "run"


@pytest.mark.slow  # a paper run
def test_a_run_of_the_suite_it_names_includes_the_plugin(declared_run):
    rows = (declared_run / "results.csv").read_text().splitlines()
    header = rows[0].split(",")
    methods = [row.split(",")[header.index("method")] for row in rows[1:]]
    assert methods.count("plugin_declared") == methods.count("spring_zeta") == 5


@pytest.mark.slow  # a paper run
def test_run_json_has_the_plugins_style_its_distribution_and_the_api_version(declared_run):
    meta = json.loads((declared_run / "run.json").read_text())
    assert meta["plugin_api_version"] == ikbench.PLUGIN_API_VERSION
    assert meta["method_styles"]["plugin_declared"] == dict(
        zip(("color", "marker", "linestyle"), STYLE, strict=True)
    )
    assert meta["versions"][DISTRIBUTION] == metadata.version(DISTRIBUTION)


@pytest.mark.slow  # a paper run
def test_the_report_draws_the_plugin_in_its_declared_colour(declared_run, tmp_path):
    html = (declared_run / "report.html").read_text()
    assert STYLE[0] in html
    assert "method_styles" not in html  # not a fact of the metadata table
    (tmp_path / "results.csv").write_bytes((declared_run / "results.csv").read_bytes())
    assert main(["report", str(tmp_path / "results.csv"), "--out", str(tmp_path)]) == 0
    assert STYLE[0] not in (tmp_path / "report.html").read_text()  # no run.json: the palette


@pytest.mark.usefixtures("sandbox_registry")
def test_a_warm_up_covers_each_compiled_method_once_and_those_registered_later(monkeypatch):
    # a process forked after a warm-up inherits it; a method registered since is loaded
    warmed: list[tuple[str, ...]] = []
    monkeypatch.setattr(warmup, "warm_up", lambda names: warmed.append(tuple(names)))
    monkeypatch.setattr(warmup, "_WARMED", set())
    monkeypatch.setattr(warmup, "_CHECKED", [None])
    warmup.ensure_warm()
    warmup.ensure_warm()  # the same registry: nothing to load again
    assert warmed == [(name,) for name in compiled_method_names()]
    before = len(warmed)

    class LaterCompiled(registered_methods()["spring_zeta"]):  # type: ignore[misc, valid-type]
        name = "plugin_later_compiled"

    registry.register_method(LaterCompiled, origin="a test")

    def fails_the_first_time(names):
        warmed.append(tuple(names))
        if len(warmed) == before + 1:
            raise RuntimeError("broken kernel")

    monkeypatch.setattr(warmup, "warm_up", fails_the_first_time)
    with pytest.raises(RuntimeError, match="broken kernel"):
        warmup.ensure_warm()
    warmup.ensure_warm()  # a failed warm-up is tried again, then holds
    warmup.ensure_warm()
    assert "plugin_later_compiled" in compiled_method_names()
    assert warmed[before:] == [("plugin_later_compiled",)] * 2


def test_a_warm_up_from_a_fresh_process_state_loads_every_compiled_method(monkeypatch):
    # for real: each warm-up solve's prepare calls ensure_warm again, which must return
    monkeypatch.setattr(warmup, "_WARMED", set())
    monkeypatch.setattr(warmup, "_CHECKED", [None])
    warmup.ensure_warm()
    assert warmup._WARMED == set(compiled_method_names())
    assert warmup._CHECKED == [registry.registry_signature()] and not warmup._WARMING[0]


@pytest.mark.parametrize(
    ("imports", "message"),
    [
        ("roboticstoolbox", "a sequence of module names, not the str"),
        (("roboticstoolbox", 3), "3 is not a dotted module name"),
        (("robotics toolbox",), "'robotics toolbox' is not a dotted module name"),
        (("roboticstoolbox.",), "is not a dotted module name"),
    ],
)
def test_declared_imports_must_be_module_names(imports, message):
    with pytest.raises(MethodParameterError, match=f"imports: .*{message}"):
        MethodInfo(imports=imports)


@pytest.mark.usefixtures("sandbox_registry")
def test_preload_imports_the_declared_modules_and_skips_what_it_cannot(tmp_path, monkeypatch):
    (tmp_path / "slow_peer_module.py").write_text("LOADED = True\n")
    (tmp_path / "broken_peer_module.py").write_text("raise RuntimeError('broken at import')\n")
    monkeypatch.syspath_prepend(str(tmp_path))

    class Declares:
        name = "plugin_declares_imports"
        parameters: dict = {}
        info = MethodInfo(imports=("broken_peer_module", "absent_peer_module", "slow_peer_module"))

    registry.register_method(Declares, origin="a test")
    warmup.preload_imports(["plugin_declares_imports", "no_such_method", "spring_zeta"])
    assert "slow_peer_module" in sys.modules  # after the two that fail
    assert "broken_peer_module" not in sys.modules and "absent_peer_module" not in sys.modules
    monkeypatch.delitem(sys.modules, "slow_peer_module")


def test_the_toolbox_methods_declare_the_toolbox_slow_to_import(capsys):
    for name in ("rtb_lm", "rtb_nr", "rtb_gn"):
        assert "roboticstoolbox" in method_info(registered_methods()[name]).imports
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    entry = listing[listing.index("  rtb_lm:") :].splitlines()[1]
    assert "imported before workers fork: roboticstoolbox," in entry
    spring = listing[listing.index("  spring_zeta:") :].splitlines()[1]
    assert "imported before" not in spring
