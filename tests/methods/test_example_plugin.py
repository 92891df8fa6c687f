"""The example plugin in examples/: built and installed offline, then found by entry point.

The package is copied to a temporary directory, built with the setuptools of this
environment (no build isolation, no index: no network) and installed with pip into a
temporary ``--target``; a fresh interpreter with that target on ``PYTHONPATH`` must then
discover it through its ``ikbench.methods`` entry point, list it and run it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pandas as pd
import pytest
from _paths import REPO
from _plugin_sources import sandbox_registry

from ikbench.bench.measure.benchmarks import paper_tests
from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job
from ikbench.methods.framework.plugins import load_plugins
from ikbench.methods.framework.registry import method_origin, parse_method_spec
from ikbench.problems import build_suite

__all__ = ("sandbox_registry",)

ROOT = REPO
EXAMPLE = ROOT / "examples" / "ikbench-jacobian-transpose"
MODULE_FILE = EXAMPLE / "src" / "ikbench_jacobian_transpose" / "jacobian_transpose.py"
ENTRY_POINT = "entry point 'jacobian_transpose = ikbench_jacobian_transpose:JacobianTranspose'"


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("IKBENCH_PLUGINS", "PYTHONPATH")}
    return {**env, "PIP_NO_INPUT": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1", **extra}


@pytest.fixture(scope="module")
def installed_target(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example, pip-installed offline into a temporary target directory."""
    work = tmp_path_factory.mktemp("example-plugin")
    source = shutil.copytree(EXAMPLE, work / "src", ignore=shutil.ignore_patterns("build"))
    target = work / "site"
    command = [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps"]
    command += ["--no-index", "--quiet", "--target", str(target), str(source)]
    done = subprocess.run(command, capture_output=True, text=True, env=_clean_env(), check=False)
    assert done.returncode == 0, f"offline install failed:\n{done.stdout}\n{done.stderr}"
    return target


def _ikbench(target: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=_clean_env(PYTHONPATH=str(target)),
        check=False,
        timeout=300,
    )


@pytest.mark.slow
def test_installed_example_is_discovered_listed_and_run(installed_target, tmp_path) -> None:
    entry_points = list(installed_target.glob("*.dist-info/entry_points.txt"))
    assert len(entry_points) == 1 and "[ikbench.methods]" in entry_points[0].read_text()
    listed = _ikbench(installed_target, "list")
    assert listed.returncode == 0, listed.stderr
    line = next(x for x in listed.stdout.splitlines() if x.startswith("  jacobian_transpose:"))
    assert line.endswith(f"  [plugin {ENTRY_POINT} of ikbench-jacobian-transpose 0.1.0]"), line
    out = tmp_path / "run"
    ran = _ikbench(
        installed_target,
        "run",
        "--suite",
        "paper",
        "--method",
        "jacobian_transpose:step_scale=0.9",
        "--out",
        str(out),
        "--quiet",
        "--no-report",
    )
    assert ran.returncode == 0, ran.stderr
    frame = pd.read_csv(out / "results.csv")
    tests = frame[frame["problem_id"].isin([p.id for p in paper_tests()])]
    assert set(frame["method"]) == {"jacobian_transpose"}
    assert len(tests) == len(paper_tests())
    assert (tests["status"] == "converged").all() and tests["verified"].all()
    assert set(frame["param_level_weight"]) == {0.0001} and set(frame["param_step_scale"]) == {0.9}
    versions = json.loads((out / "run.json").read_text())["versions"]
    assert versions["ikbench-jacobian-transpose"] == "0.1.0"  # ships the module: no declaration


def _installed_here() -> bool:
    try:
        metadata.distribution("ikbench-jacobian-transpose")
    except metadata.PackageNotFoundError:
        return False
    return True


@pytest.mark.slow
@pytest.mark.skipif(_installed_here(), reason="the example is installed in this environment")
def test_without_the_install_the_entry_point_is_absent(tmp_path) -> None:
    listed = _ikbench(tmp_path, "list")  # an empty PYTHONPATH entry: the plain environment
    assert listed.returncode == 0 and "jacobian_transpose" not in listed.stdout


@pytest.mark.usefixtures("sandbox_registry")
def test_the_example_module_loads_with_plugin_path_and_converges() -> None:
    assert load_plugins([str(MODULE_FILE)], entry_points=False) == ["jacobian_transpose"]
    assert str(MODULE_FILE) in method_origin("jacobian_transpose")
    variant = parse_method_spec("jacobian_transpose")
    for problem in paper_tests():  # reachable for the top level; verified by the evaluator
        row = solve_job(Job(problem, variant, "paper")).row
        assert row["status"] == "converged" and row["verified"], (problem.id, row["message"])
        assert row["energy_l0"] < 0.1
    weighted_equally = parse_method_spec("jacobian_transpose:level_weight=1.0")
    assert solve_job(Job(paper_tests()[0], weighted_equally)).row["status"] != "error"


@pytest.mark.usefixtures("sandbox_registry")
def test_the_example_steps_on_a_manifold() -> None:
    """Its step has nv entries: on a floating base (nq 36, nv 35) it runs, not errs."""
    load_plugins([str(MODULE_FILE)], entry_points=False)
    variant = parse_method_spec("jacobian_transpose")
    for problem in build_suite("whole-body", count=2):
        assert problem.robot.nq != problem.robot.nv
        row = solve_job(Job(problem, variant, "whole-body")).row
        assert row["status"] not in ("error", "not_applicable"), row["message"]
        assert row["iterations"] > 0
