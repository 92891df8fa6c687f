"""summary.csv, performance profiles and the self-contained HTML report."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _plugin_sources import MISBEHAVING, write_plugin
from _report_data import (
    PAPER_METHODS,
    SYNTHETIC_FAMILIES,
    synthetic_results,
)

from ikbench.bench.cli import main
from ikbench.bench.report.blocks import NO_DATA
from ikbench.bench.report.page import SECTION_TITLES, rebuild_report
from ikbench.bench.report.paper_sections import posture
from ikbench.bench.report.profiles import cost_matrix, performance_profile, performance_ratios
from ikbench.bench.report.summary import SGM_SHIFT_S, shifted_geometric_mean, summary_table
from ikbench.bench.results import read_results
from ikbench.methods import parse_method_spec
from ikbench.methods.framework import registry
from ikbench.problems import get_robot, paper_problems

PAPER_SECTIONS = ("table2", "alpha", "convergence", "postures")


@pytest.fixture(scope="module")
def synthetic_report(tmp_path_factory) -> Path:
    """report.html of a synthetic CSV with several families and robots, no run.json."""
    out = tmp_path_factory.mktemp("synthetic")
    synthetic_results().to_csv(out / "results.csv", index=False)
    assert main(["report", str(out / "results.csv")]) == 0
    return out


class _Page(HTMLParser):
    """Sections, figures and every attribute of a report page."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.sections: dict[str, str] = {}
        self.figures: list[dict[str, int]] = []
        self._section = ""
        self._text: list[str] = []

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        self.tags.append((tag, attributes))
        if tag == "section":
            self._section = attributes.get("id") or ""
            self.sections[self._section] = ""
        if tag == "figure" and "plot" in (attributes.get("class") or ""):
            self.figures.append({"svg": 0})
        if tag == "svg" and self.figures:
            self.figures[-1]["svg"] += 1

    def handle_data(self, data):
        if self._section:
            self.sections[self._section] += data


def parse(html: str) -> _Page:
    page = _Page()
    page.feed(html)
    return page


@pytest.mark.slow
def test_run_writes_csv_summary_and_report(paper_run):
    for name in ("results.csv", "run.json", "summary.csv", "report.html"):
        assert (paper_run / name).is_file(), name
    summary = pd.read_csv(paper_run / "summary.csv")
    assert set(summary["method_label"]) == set(PAPER_METHODS)


@pytest.mark.slow
def test_report_rebuilds_identically_from_the_csv(paper_run, tmp_path):
    assert main(["report", str(paper_run / "results.csv"), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "report.html").read_text() == (paper_run / "report.html").read_text()
    assert (tmp_path / "summary.csv").read_text() == (paper_run / "summary.csv").read_text()


@pytest.mark.slow
def test_parallel_rendering_gives_the_same_page(synthetic_report, tmp_path):
    csv = synthetic_report / "results.csv"
    assert main(["report", str(csv), "--out", str(tmp_path), "--workers", "2"]) == 0
    assert (tmp_path / "report.html").read_text() == (synthetic_report / "report.html").read_text()


@pytest.mark.slow
def test_every_section_title_is_present(paper_run, synthetic_report):
    for directory in (paper_run, synthetic_report):
        html = (directory / "report.html").read_text()
        for title in SECTION_TITLES:
            assert f"<h2>{title}</h2>" in html, (directory, title)


@pytest.mark.slow
def test_paper_sections_have_data_and_missing_families_say_so(paper_run):
    page = parse((paper_run / "report.html").read_text())
    for key in PAPER_SECTIONS:
        assert NO_DATA not in page.sections[key], key
    assert NO_DATA in page.sections["priority-gap"]  # the paper run has no conflict rows


def test_synthetic_families_fill_the_family_sections(synthetic_report):
    page = parse((synthetic_report / "report.html").read_text())
    for key in PAPER_SECTIONS:
        assert NO_DATA in page.sections[key], key
    for key in ("summary", "profiles", "tolerance"):
        for family in SYNTHETIC_FAMILIES:
            assert f"Family: {family}" in page.sections[key], (key, family)
    assert NO_DATA not in page.sections["priority-gap"]
    assert "run.json was not found" in page.sections["run-metadata"]


@pytest.mark.slow
@pytest.mark.parametrize("which", ["paper_run", "synthetic_report"])
def test_figures_are_inline_svg_and_nothing_is_external(which, request):
    html = (request.getfixturevalue(which) / "report.html").read_text()
    page = parse(html)
    assert page.figures, "the report has no figure"
    assert all(f["svg"] == 1 for f in page.figures)
    tags = {tag for tag, _ in page.tags}
    assert not tags & {"img", "script", "link", "iframe", "object", "embed"}
    for tag, attributes in page.tags:
        for name in ("src", "href", "xlink:href"):
            value = attributes.get(name)
            assert value is None or value.startswith("#"), (tag, name, value)
    assert "url(http" not in html and "@import" not in html
    ids = [a["id"] for _, a in page.tags if a.get("id")]
    assert len(ids) == len(set(ids)), "element ids repeat across figures"


@pytest.mark.slow
def test_report_without_run_json_degrades(paper_run, tmp_path):
    shutil.copy(paper_run / "results.csv", tmp_path / "results.csv")
    _, html = rebuild_report(tmp_path / "results.csv", tmp_path)
    page = parse(html.read_text())
    assert "run.json was not found" in page.sections["run-metadata"]
    assert "date_utc" not in page.sections["run-metadata"]
    with_metadata = parse((paper_run / "report.html").read_text()).sections["run-metadata"]
    assert json.loads((paper_run / "run.json").read_text())["date_utc"] in with_metadata


@pytest.mark.slow
def test_summary_matches_the_rows(paper_run):
    results = read_results(paper_run / "results.csv")
    summary = summary_table(results)
    assert len(summary) == results.groupby(["family", "robot", "method_label"]).ngroups
    for _, row in summary.iterrows():
        rows = results[results["method_label"] == row["method_label"]]
        assert row["problems"] == rows["problem_id"].nunique()
        assert row["success_rate"] == pytest.approx(rows["verified"].mean())
        assert row["iterations_median"] == rows["iterations"].median()
        assert row["iterations_max"] == rows["iterations"].max()
        expected = math.exp(np.log(rows["wall_time_s"] + SGM_SHIFT_S).mean()) - SGM_SHIFT_S
        assert row["wall_time_shifted_geomean_s"] == pytest.approx(expected)
        assert row["pos_err_mm_l0_median"] == pytest.approx(rows["pos_err_mm_l0"].median())
    assert summary["wall_time_geomean_vs_fastest"].min() == pytest.approx(1.0)
    assert (summary["geomean_shift_s"] == SGM_SHIFT_S).all()


def test_shifted_geometric_mean():
    assert shifted_geometric_mean(np.array([1.0, 4.0]), 0.0) == pytest.approx(2.0)
    assert shifted_geometric_mean(np.array([1.0, 4.0]), 1.0) == pytest.approx(math.sqrt(10) - 1)
    assert math.isnan(shifted_geometric_mean(np.array([np.nan]), 1.0))


def test_performance_profile_counts_failures_as_never_solved():
    results = pd.DataFrame(
        {
            "problem_id": ["p1", "p1", "p2", "p2", "p3", "p3"],
            "method_label": ["a", "b"] * 3,
            "wall_time_s": [1.0, 2.0, 3.0, 1.0, 1.0, 1.0],
            "iterations": [1, 2, 3, 1, 1, 1],
            "verified": [True, True, True, True, False, False],
        }
    )
    ratios = performance_ratios(cost_matrix(results, "wall_time_s"))
    assert ratios.loc["p1", "b"] == pytest.approx(2.0) and ratios.loc["p2", "a"] == 3.0
    assert np.isinf(ratios.loc["p3"]).all()
    profile = performance_profile(ratios, np.array([1.0, 2.0, 3.0, 1e9]))
    assert profile["a"].tolist() == pytest.approx([1 / 3, 1 / 3, 2 / 3, 2 / 3])
    assert profile["b"].tolist() == pytest.approx([1 / 3, 2 / 3, 2 / 3, 2 / 3])


@pytest.mark.slow
def test_csv_holds_targets_and_the_posture_matches_the_evaluator(paper_run):
    results = read_results(paper_run / "results.csv")
    problems = {p.id: p for p in paper_problems()}
    joints = get_robot("paper9").model.njoints
    for _, row in results.iterrows():
        problem = problems[row["problem_id"]]
        for i, target in enumerate(problem.targets):
            np.testing.assert_allclose(row[f"t{i}_target_mm"], target.position)
        pose = posture(row)
        assert pose is not None
        errors = np.linalg.norm(pose.frames_mm - pose.targets_mm, axis=1)
        expected = [row[f"t{i}_pos_err_mm"] for i in range(len(problem.targets))]
        np.testing.assert_allclose(errors, expected, rtol=1e-6, atol=1e-6)
        assert len(pose.points_mm) == len(pose.parents) == joints + len(problem.targets)
        assert pose.parents[0] == -1 and all(0 <= p < joints for p in pose.parents[1:])
        np.testing.assert_allclose(posture(row, "q0").points_mm[joints], [0, 0, 2000])  # ee


@pytest.fixture(scope="module")
def plugin_run(tmp_path_factory) -> Path:
    """A paper run with a plugin method's rows (the plugin registered only for the run)."""
    tmp = tmp_path_factory.mktemp("plugin-run")
    plugin = write_plugin(tmp, "misbehaving", MISBEHAVING)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(registry, "_registry", dict(registry._registry))
        patch.setattr(registry, "_origins", dict(registry._origins))
        methods = ["plugin_fine:gain=2.0", "spring_zeta", "multiplier:alpha=0.4"]
        args = ["run", "--suite", "paper", "--plugin", str(plugin), "--out", str(tmp / "run")]
        assert main([*args, *(a for m in methods for a in ("--method", m)), "--quiet"]) == 0
    return tmp / "run"


@pytest.mark.slow
def test_rows_of_a_method_that_is_not_installed_render_as_in_the_run(plugin_run, tmp_path):
    """``ikbench report`` in a fresh interpreter that has never heard of the plugin."""
    command = [sys.executable, "-m", "ikbench.bench.cli", "report", "--out", str(tmp_path)]
    ran = subprocess.run([*command, str(plugin_run / "results.csv")], capture_output=True)
    assert ran.returncode == 0, ran.stderr
    html = (tmp_path / "report.html").read_bytes()
    assert html == (plugin_run / "report.html").read_bytes()
    assert b"plugin_fine:gain=2.0" in html
    assert (tmp_path / "summary.csv").read_bytes() == (plugin_run / "summary.csv").read_bytes()


@pytest.mark.slow
def test_a_registry_change_does_not_change_the_report_of_an_old_csv(
    plugin_run, monkeypatch, tmp_path
):
    """The report reads defaults and variants from the rows, never from today's registry."""
    for method, key, value in (("multiplier", "alpha", 0.7), ("spring_zeta", "ratio", 0.5)):
        cls = registry.get_method_class(method)
        parameters = dict(cls.parameters)
        parameters[key] = dataclasses.replace(parameters[key], default=value)
        monkeypatch.setattr(cls, "parameters", parameters)
    assert parse_method_spec("multiplier").params["alpha"] == 0.7  # the patch took effect
    rebuild_report(plugin_run / "results.csv", tmp_path)
    assert (tmp_path / "report.html").read_bytes() == (plugin_run / "report.html").read_bytes()
    page = parse((tmp_path / "report.html").read_text())
    assert NO_DATA not in page.sections["table2"]


def test_a_csv_that_is_not_a_results_file_is_refused_naming_its_columns(tmp_path, capsys):
    foreign = tmp_path / "foreign.csv"
    foreign.write_text("a,b\n1,2\n")
    for command in (["report", str(foreign)], ["compare", str(foreign), str(foreign)]):
        assert main(command) == 2
        error = capsys.readouterr().err
        assert "not a results file ikbench can read: no column problem_id, family" in error
        assert "Traceback" not in error
    assert not (tmp_path / "report.html").exists()


@pytest.mark.slow
def test_a_results_file_without_a_column_a_section_reads_is_refused_naming_it(
    paper_run, tmp_path, capsys
):
    frame = pd.read_csv(paper_run / "results.csv", dtype=str, keep_default_na=False)
    edited = tmp_path / "results.csv"
    frame.drop(columns=["t0_frame", "stop_levels"]).to_csv(edited, index=False)
    assert main(["report", str(edited), "--out", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert f"{edited}: the report needs column " in error
    assert "t0_frame" in error or "stop_levels" in error
    assert "Traceback" not in error
