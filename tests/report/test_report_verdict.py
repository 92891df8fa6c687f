"""The report's verdict, ``ikbench compare``, the traces file, styles and plain progress."""

from __future__ import annotations

import gzip
import io
import math
import re
from contextlib import redirect_stderr

import numpy as np
import pandas as pd
import pytest

from ikbench.bench.cli import main
from ikbench.bench.report import styles as report_styles
from ikbench.bench.report.compare import IMPROVEMENT, REGRESSION, compare_runs
from ikbench.bench.report.method_kinds import attach_method_kinds
from ikbench.bench.report.paper_tables import table2, table2_compact
from ikbench.bench.report.verdict import hard_groups, native_qp_table, paper_verdict, verdict_table
from ikbench.bench.results import TRACES_NAME, read_results
from ikbench.bench.run.batch import LineProgress
from ikbench.bench.run.metadata import METHOD_STYLES, declared_styles


def _rows(success: dict[str, list[bool]], times: dict[str, list[float]]) -> pd.DataFrame:
    """A typed frame of one family and robot: per method, its success and time per problem."""
    records = []
    for label, verified in success.items():
        for i, ok in enumerate(verified):
            records.append(
                {
                    "problem_id": f"fam/r/{i:03d}",
                    "problem_hash": f"h{i}",
                    "family": "fam",
                    "robot": "r",
                    "method": label,
                    "method_label": label,
                    "non_default_params": (),
                    "status": "converged" if ok else "max_iter",
                    "verified": ok,
                    "wall_time_s": times[label][i],
                    "n_levels": 1,
                    "energy_ref_l0": 0.0,
                    "energy_gap_l0": 0.0,
                    "tags": (),
                }
            )
    return pd.DataFrame(records)


N = 30


def test_verdict_states_a_winner_only_when_the_paired_test_supports_it():
    rng = np.random.default_rng(1)
    clear = _rows(
        {"good": [True] * N, "bad": [i < 10 for i in range(N)]},
        {"good": list(rng.uniform(1e-3, 2e-3, N)), "bad": list(rng.uniform(3e-3, 4e-3, N))},
    )
    row = verdict_table(clear).iloc[0]
    assert row["most successful (95 % CI)"].startswith("good: 100 %")
    assert "more than bad" in row["most successful (95 % CI)"]
    assert "not significantly" not in row["most successful (95 % CI)"]
    assert "faster than bad" in row["fastest among verified solves"]
    tied = _rows(
        {"a": [i < 20 for i in range(N)], "b": [0 < i < 20 for i in range(N)]},
        {"a": [1e-3] * N, "b": [1e-3] * N},
    )
    row = verdict_table(tied).iloc[0]
    assert "not significantly more" in row["most successful (95 % CI)"]
    assert "not significantly faster" in row["fastest among verified solves"]


def test_hard_groups_list_families_where_everyone_fails_but_not_unreachable_ones():
    rows = _rows(
        {"a": [False] * 6, "b": [i == 0 for i in range(6)]}, {"a": [1.0] * 6, "b": [1.0] * 6}
    )
    hard = hard_groups(rows)
    assert list(hard["family"]) == ["fam"] and "b 17 %" in hard.iloc[0]["success per method"]
    rows["tags"] = [("unreachable",)] * len(rows)
    assert hard_groups(rows).empty


@pytest.mark.slow
def test_report_opens_with_the_verdict_and_the_paper_line_comes_from_table2(paper_run):
    html = (paper_run / "report.html").read_text()
    sections = re.findall(r'<section id="([^"]+)"', html)
    assert sections[0] == "verdict" and html.index('id="verdict"') < html.index("<nav>")
    results = read_results(paper_run / "results.csv")
    line = paper_verdict(results)
    ours = table2(results)[("proposed", "ours")]["average"]
    assert f"averages {ours:.2f} iterations" in line
    assert "singular test" in line and "V1/V1*" in line


@pytest.mark.slow
def test_table2_on_the_page_is_compact_and_consistently_formatted(paper_run):
    compact = table2_compact(table2(read_results(paper_run / "results.csv")))
    assert compact.shape[1] == 5  # four tests and the average
    averages = compact[compact.columns[-1]]
    for cell in averages:
        paper, ours = cell.split(" (")[0].split(" / ")
        for value in (paper, ours):
            assert value in ("-", "n/c", "not run") or re.fullmatch(r"\d+\.\d\d", value), cell
    assert all(re.fullmatch(r"alpha=\d\.\d+", i) for i in compact.index[1:])


@pytest.mark.slow
def test_traces_live_in_their_own_file_and_the_report_still_draws_them(paper_run, tmp_path):
    header = (paper_run / "results.csv").read_text().splitlines()[0]
    assert "trace_energy" not in header
    traces = paper_run / TRACES_NAME
    with gzip.open(traces, "rt") as handle:
        assert "trace_energy_l0" in handle.readline()
    rows = read_results(paper_run / "results.csv")
    assert rows["trace_energy_l0"].map(lambda v: isinstance(v, np.ndarray) and v.size > 1).all()
    assert main(["report", str(paper_run / "results.csv"), "--out", str(tmp_path)]) == 0
    drawn = (tmp_path / "report.html").read_text()
    assert drawn.count("spring energies V1 (level 0)") == 5  # one figure per paper problem
    copy = tmp_path / "alone"
    copy.mkdir()
    (copy / "results.csv").write_text(
        (paper_run / "results.csv").read_text()
    )  # without traces.csv.gz
    assert "trace_energy_l0" not in read_results(copy / "results.csv")


def _changed(rows: pd.DataFrame, label: str, **columns) -> pd.DataFrame:
    out = rows.copy()
    mask = out["method_label"] == label
    for name, change in columns.items():
        out.loc[mask, name] = change(out.loc[mask, name])
    return out


@pytest.mark.slow
def test_compare_flags_a_deliberate_regression_and_nothing_between_identical_runs(tmp_path):
    run = tmp_path / "a"
    args = ["run", "--suite", "reachable", "--robot", "panda", "--robot", "ur5", "--count", "8"]
    args += ["--method", "spring_zeta", "--method", "dls_nullspace", "--quiet", "--no-report"]
    assert main([*args, "--out", str(run)]) == 0
    a = read_results(run / "results.csv")
    same = compare_runs(a, a.copy())
    assert not same["verdict"].isin([REGRESSION, IMPROVEMENT]).any()
    slower = _changed(a, "dls_nullspace", wall_time_s=lambda t: 3 * t)
    if a[a["method_label"] == "dls_nullspace"]["verified"].sum() >= 6:
        pooled = compare_runs(a, slower).set_index(["method_label", "robot"])
        assert pooled.loc[("dls_nullspace", "all robots"), "verdict"] == REGRESSION
        assert pooled.loc[("spring_zeta", "all robots"), "verdict"] == ""
    failing = _changed(a, "spring_zeta", verified=lambda v: v & False)
    solved = int(a[a["method_label"] == "spring_zeta"]["verified"].sum())
    changes = compare_runs(a, failing).set_index(["method_label", "robot"])
    expected = REGRESSION if solved >= 6 else ""  # McNemar needs enough discordant pairs
    assert changes.loc[("spring_zeta", "all robots"), "verdict"] == expected
    assert changes.loc[("spring_zeta", "all robots"), "success B"] == 0.0
    # the command: a table, compare.html and, with --fail-on-regression, exit status 1
    b = tmp_path / "b"
    b.mkdir()
    raw = pd.read_csv(run / "results.csv", dtype=str, keep_default_na=False)
    raw.loc[raw["method_label"] == "spring_zeta", "verified"] = "False"
    raw.to_csv(b / "results.csv", index=False)
    out = tmp_path / "cmp"
    code = main(["compare", str(run), str(b / "results.csv"), "--out", str(out)])
    assert code == 0 and (out / "compare.html").is_file() and (out / "compare.csv").is_file()
    flagged = main(["compare", str(run), str(b), "--out", str(out), "--fail-on-regression"])
    assert flagged == (1 if solved >= 6 else 0)
    assert main(["compare", str(run), str(run), "--fail-on-regression", "--out", str(out)]) == 0
    assert main(["compare", str(run), str(tmp_path / "missing")]) == 2


def _style_rows() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "method": ["spring_zeta", "multiplier", "multiplier", "dls_nullspace", "hqp", "x"],
            "method_label": [
                "spring_zeta",
                "multiplier:alpha=0.2",
                "multiplier:alpha=0.4",
                "dls_nullspace",
                "hqp",
                "x",
            ],
            "non_default_params": [(), ("alpha",), (), (), (), ()],
        }
    )


def test_every_method_keeps_its_declared_style_and_sweeps_are_shades_of_it():
    metadata = {METHOD_STYLES: declared_styles()}  # as run.json records them
    declared = report_styles.declared_styles(metadata)
    rows = report_styles.attach_declared_styles(_style_rows(), metadata)
    styles = report_styles.method_styles(rows)
    assert styles["spring_zeta"] == declared["spring_zeta"] == ("#D55E00", "o", "-")
    assert declared["spring"] == ("#000000", "X", ":")  # the values the report always used
    assert styles["multiplier:alpha=0.4"] == declared["multiplier"]  # the default
    assert styles["multiplier:alpha=0.2"].marker == declared["multiplier"].marker
    assert styles["multiplier:alpha=0.2"].color != declared["multiplier"].color
    same_look = {(s.color, s.marker, s.linestyle) for s in styles.values()}
    assert len(same_look) == len(styles)  # dls_nullspace and hqp never look alike
    assert styles == report_styles.method_styles(rows.iloc[::-1])  # independent of row order
    assert styles["x"].color not in {s.color for s in declared.values()}


def test_without_declared_styles_every_method_takes_a_distinct_palette_style():
    styles = report_styles.method_styles(_style_rows())  # a CSV without run.json
    defaults = [styles[label] for label in ("spring_zeta", "multiplier:alpha=0.4", "hqp", "x")]
    assert len({(s.color, s.marker) for s in defaults}) == len(defaults)
    assert all(s.color in report_styles.OKABE_ITO for s in defaults)


def test_a_dash_pattern_survives_run_json():
    metadata = {METHOD_STYLES: {"m": {"color": "#123456", "linestyle": [0, [5, 1, 1, 1]]}}}
    assert report_styles.declared_styles(metadata)["m"] == ("#123456", "o", (0, (5, 1, 1, 1)))
    assert report_styles.declared_styles({METHOD_STYLES: {"m": "red"}}) == {}


def test_plain_progress_prints_lines_with_an_eta():
    buffer = io.StringIO()
    with redirect_stderr(buffer), LineProgress(4, "solves", every_s=0.0) as bar:
        for _ in range(4):
            bar.set_postfix(failed=0)
            bar.update()
    lines = buffer.getvalue().splitlines()
    assert lines[0].startswith("solves: 1/4 (25 %)") and "ETA" in lines[0]
    assert lines[-1].startswith("solves: 4/4 (100 %)") and "failed=0" in lines[-1]
    assert not math.isnan(len(lines))


def test_a_method_that_takes_part_of_a_family_is_not_ranked_on_its_easier_share():
    full = _rows({"wide": [i % 3 > 0 for i in range(N)]}, {"wide": [1e-3] * N})
    partial = _rows({"narrow": [True] * 10}, {"narrow": [1e-4] * 10})
    table = verdict_table(pd.concat([full, partial], ignore_index=True))
    row = table.iloc[0]
    success = row["most successful (95 % CI)"]
    assert success.startswith("wide: 67 %")  # ranked among the methods that ran every problem
    assert "narrow 100 %" in success and f"of the 10 it takes (of {N})" in success
    assert row["fastest among verified solves"].startswith("wide")


def _leveled(success: dict[str, list[bool]], times: dict[str, list[float]]) -> pd.DataFrame:
    """Two-level rows (level 1 conflicting, best known energy 1) with gaps per method."""
    rows = _rows(success, times)
    rows["n_levels"] = 2
    rows["energy_ref_l1"] = 1.0
    rows["energy_gap_l1"] = rows["method"].map({"ours": 0.01, "native": 0.5, "slow": 0.0})
    return rows


KINDS = {
    "ours": {"role": "proposed", "qp": None, "priorities": "weighted"},
    "native": {"role": "peer", "qp": "native", "priorities": "strict"},
    "slow": {"role": "peer", "qp": "native", "priorities": "strict"},
    "python": {"role": "baseline", "qp": "python", "priorities": "strict"},
}


def test_the_proposed_method_meets_the_fastest_native_strict_qp_method():
    rng = np.random.default_rng(2)
    rows = _leveled(
        {
            "ours": [True] * N,
            "native": [i < 12 for i in range(N)],
            "slow": [True] * N,
            "python": [True] * N,  # fastest of all, but its QP loops in Python
        },
        {
            "ours": list(rng.uniform(1e-4, 2e-4, N)),
            "native": list(rng.uniform(1e-3, 2e-3, N)),
            "slow": list(rng.uniform(5e-3, 6e-3, N)),
            "python": list(rng.uniform(1e-5, 2e-5, N)),
        },
    )
    table, ours, theirs = native_qp_table(attach_method_kinds(rows, {"method_kinds": KINDS}))
    assert (ours, theirs) == ("ours", "native")
    record = table.iloc[0]
    assert record["paired n"] == N
    assert record["ours verified"].startswith("100 %")
    assert record["native verified"].startswith("40 %")
    assert float(record["McNemar p"]) < 0.001
    assert float(record["time ratio (theirs / ours)"].rstrip("×")) > 4
    assert record["conflicting-level gap (median, both verified)"].startswith("1 % vs 50 %")
    assert float(record["Wilcoxon p (gap)"]) < 0.01
    # one-level problems are not where priorities decide: no table
    flat = rows.assign(n_levels=1)
    assert native_qp_table(attach_method_kinds(flat, {"method_kinds": KINDS}))[0].empty
    # a CSV without run.json's kinds: no comparison by kind
    assert native_qp_table(rows)[0].empty


def test_run_json_declares_every_methods_kind_from_its_module():
    from ikbench.bench.run.metadata import declared_kinds
    from ikbench.methods import MethodInfo, MethodParameterError

    kinds = declared_kinds()
    assert kinds["spring_zeta"]["role"] == "proposed"
    assert kinds["oink"] == {"role": "peer", "qp": "native", "priorities": "strict"}
    assert kinds["mink"]["qp"] == "python" and kinds["rtb_lm"]["qp"] is None
    with pytest.raises(MethodParameterError, match="qp must be one of"):
        MethodInfo(qp="cuda")


def test_a_family_the_native_method_cannot_take_has_no_row_but_a_note():
    rows = _leveled(
        {"ours": [True] * 6, "native": [True] * 6}, {"ours": [1e-4] * 6, "native": [1e-3] * 6}
    )
    other = rows[rows["method"] == "ours"].assign(family="whole-body")
    other["problem_id"] = other["problem_id"].str.replace("fam/", "whole-body/")
    both = pd.concat([rows, other], ignore_index=True)
    table, _, _ = native_qp_table(attach_method_kinds(both, {"method_kinds": KINDS}))
    assert list(table["problems"]) == ["fam"]  # one family with a pair: no pooled row either
    assert table.attrs["unpaired"] == ["whole-body"]


def test_problems_without_a_family_are_named_so_in_the_verdict_too():
    from ikbench.bench.report.summary import NO_FAMILY, with_family_labels

    rows = _rows(
        {"a": [True] * N, "b": [i < 20 for i in range(N)]}, {"a": [1e-3] * N, "b": [2e-3] * N}
    )
    rows.loc[rows.index[: len(rows) // 2], "family"] = ""  # empty in the file's rows ...
    rows.loc[rows.index[len(rows) // 2 :], "family"] = np.nan  # ... or NaN once read back
    labelled = with_family_labels(rows)
    assert set(labelled["family"]) == {NO_FAMILY} == {"(no family)"}
    assert set(rows["family"].fillna("NaN")) == {"", "NaN"}  # the frame given is unchanged
    assert verdict_table(labelled).iloc[0]["family"] == NO_FAMILY  # was an empty cell
    named = rows.assign(family="fam")
    assert with_family_labels(named) is named  # nothing to label: the same frame
