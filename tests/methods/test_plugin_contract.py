"""The plugin contract's version and its previous forms: a plugin written against the plugin
API 1.0 either still runs (with a deprecation warning) or is refused with a message naming
what changed; never a TypeError on every solve."""

from __future__ import annotations

import json
import re
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
from _plugin_sources import sandbox_registry, write_plugin

import ikbench
from ikbench.bench.cli import main
from ikbench.methods import PluginDeprecationWarning, iterate, parse_method_spec
from ikbench.methods.framework.driver import StepSignatureError, step_caller
from ikbench.methods.framework.plugins import PluginError, load_plugins
from ikbench.problems import paper_problems

__all__ = ("sandbox_registry",)


pytestmark = pytest.mark.usefixtures("sandbox_registry")

# A 1.0 plugin updated for the ikbench namespace only: its step has the 1.0 signature.
OLD_STEP = textwrap.dedent(
    """
    import numpy as np

    from ikbench.methods import iterate


    class OldStep:
        name = "plugin_old_step"
        parameters = {"gain": 0.5}

        def __init__(self, gain=0.5):
            self.gain = gain

        def solve(self, problem):
            def step(stack, level_energy, k):
                return self.gain * np.linalg.lstsq(stack.J, stack.e, rcond=None)[0]

            return iterate(problem, step)
    """
)
# A 1.0 plugin as it was written: the packages at the top level.
OLD_NAMESPACE = textwrap.dedent(
    """
    from methods import iterate
    from problems import Result


    class OldNamespace:
        name = "plugin_old_namespace"
        parameters = {}

        def solve(self, problem):
            raise AssertionError("never loaded")
    """
)


def _solve_twice(name: str) -> tuple[list, list[warnings.WarningMessage]]:
    problem = paper_problems()[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = [parse_method_spec(name).create().solve(problem) for _ in range(2)]
    return results, [w for w in caught if issubclass(w.category, PluginDeprecationWarning)]


def test_the_version_is_a_major_minor_string():
    assert re.fullmatch(r"\d+\.\d+", ikbench.PLUGIN_API_VERSION)
    assert ikbench.PLUGIN_API_VERSION == ikbench.methods.PLUGIN_API_VERSION


def test_a_step_with_the_previous_signature_runs_and_warns_once(tmp_path):
    load_plugins([str(write_plugin(tmp_path, "old_step", OLD_STEP))], entry_points=False)
    results, deprecations = _solve_twice("plugin_old_step")
    assert len(deprecations) == 1  # the signature is read once, not per solve
    message = str(deprecations[0].message)
    assert "step(q, stack, level_energy, k)" in message and "2.1" in message
    assert deprecations[0].filename.endswith("old_step.py")  # points at the plugin's code

    def current_form(q, stack, level_energy, k):  # the same step, with the 2.0 signature
        return 0.5 * np.linalg.lstsq(stack.J, stack.e, rcond=None)[0]

    expected = iterate(paper_problems()[0], current_form)
    assert expected.iterations > 0
    for result in results:
        assert (result.status, result.iterations) == (expected.status, expected.iterations)
        np.testing.assert_array_equal(result.q, expected.q)


@pytest.mark.slow  # a paper run
def test_ikbench_run_with_an_old_step_plugin_writes_solved_rows(tmp_path):
    plugin = write_plugin(tmp_path, "old_step_cli", OLD_STEP.replace("old_step", "old_cli"))
    out = tmp_path / "run"
    args = ["run", "--suite", "paper", "--plugin", str(plugin), "--method", "plugin_old_cli"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginDeprecationWarning)
        assert main([*args, "--out", str(out), "--quiet", "--no-reference", "--no-report"]) == 0
    text = (out / "results.csv").read_text()
    assert "TypeError" not in text and ",error," not in text
    assert json.loads((out / "run.json").read_text())["plugin_api_version"] == "2.0"


def test_a_step_of_neither_form_is_refused_naming_the_new_signature():
    problem = paper_problems()[0]

    def two_arguments(stack, k):
        return np.zeros(problem.robot.nv)

    with pytest.raises(StepSignatureError, match=r"step\(q, stack, level_energy, k\)"):
        iterate(problem, two_arguments)


def test_steps_of_the_current_form_are_called_as_they_are():
    def new(q, stack, level_energy, k):
        return q

    def variadic(*args):
        return args

    class Callable:
        def __call__(self, q, stack, level_energy, k):
            return q

    instance = Callable()
    for step in (new, variadic, instance):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert step_caller(step) is step


def test_a_plugin_importing_the_old_top_level_packages_is_told_where_they_went(
    tmp_path, monkeypatch
):
    # From the repository's root, 'methods' is its folder; an installed ikbench has none.
    # the checkout and tests/ (which has a methods/ folder of tests) would shadow the name
    outside = [p for p in sys.path if not (Path(p or ".").resolve() / "methods").is_dir()]
    monkeypatch.setattr(sys, "path", outside)
    monkeypatch.delitem(sys.modules, "methods", raising=False)
    plugin = write_plugin(tmp_path, "old_namespace", OLD_NAMESPACE)
    with pytest.raises(PluginError) as caught:
        load_plugins([str(plugin)], entry_points=False)
    message = str(caught.value)
    assert "No module named 'methods'" in message
    assert "'ikbench.methods' since plugin API 2.0" in message
    assert str(Path(plugin).resolve()) in message


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("optik:tol_f=abc", r"tol_f='abc' is not a number \(nor 'problem'\)"),
        ("tracik:eps=fast", r"eps='fast' is not a number"),
        ("spring_zeta:zeta0=abc", r"zeta0='abc' is not a number"),
        ("rtb_lm:k=x", r"k='x' is not a number \(nor 'measured'\)"),
        ("dls_nullspace:gain=1e400", r"gain=inf is not a finite number in \(0.0, inf\)"),
        ("dls_nullspace:gain=nan", r"gain=nan is not a finite number in \(0.0, inf\)"),
        ("dls_nullspace:gain=0", r"gain=0.0 is not in \(0.0, inf\)"),
        ("multiplier:alpha=0.4,alpha=0.5", r"parameter 'alpha' is given twice"),
    ],
)
def test_a_bad_parameter_value_is_refused_saying_what_is_wrong(spec, message):
    """A word where a number is declared, a value outside its range (or not finite), and
    a parameter given twice in one spec (the last would win without a word)."""
    from ikbench.methods import MethodParameterError, parse_method_spec

    with pytest.raises(MethodParameterError, match=message):
        parse_method_spec(spec)


def test_declared_words_are_taken_besides_numbers():
    from ikbench.methods import parse_method_spec

    assert parse_method_spec("oink:regularization=problem").params["regularization"] == "problem"
    assert parse_method_spec("oink:regularization=1e-9").params["regularization"] == 1e-9
    assert parse_method_spec("optik:tol_f=problem").params["tol_f"] == "problem"
