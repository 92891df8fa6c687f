"""Section 6's qualitative claims, asserted on our own runs (no expected counts)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize

from ikbench.bench.report.paper_tables import (
    PAPER_TESTS,
    alpha_sweep,
    methods_on_paper_tests,
    table2,
)
from ikbench.bench.results import results_frame
from ikbench.bench.run.batch import run
from ikbench.bench.run.plan import default_method_specs
from ikbench.methods import parse_method_spec
from ikbench.problems import evaluate, paper_problems, singular_test_optimum_v1


@pytest.fixture(scope="module")
def paper_results() -> pd.DataFrame:
    variants = [parse_method_spec(spec) for spec in default_method_specs("paper")]
    return results_frame(s.row for s in run(paper_problems(), variants, quiet=True))


def test_every_paper_test_converges_for_spring_zeta(paper_results: pd.DataFrame) -> None:
    rows = paper_results[(paper_results.method == "spring_zeta")]
    rows = rows[rows.problem_id.isin([f"paper/{t}" for t in PAPER_TESTS])]
    assert len(rows) == 4
    assert (rows.status == "converged").all()
    assert (rows.verified).all()
    assert (rows.energy_l0 < 0.1).all()


def test_spring_zeta_beats_the_multiplier_methods_best_average(paper_results: pd.DataFrame) -> None:
    table = table2(paper_results)
    ours = table[("proposed", "ours")]["average"]
    best_multiplier = min(
        table[(f"alpha={a:g}", "ours")]["average"] for a in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
    )
    assert not math.isnan(ours)
    assert ours < best_multiplier  # NaN (a non-converged alpha) never wins a comparison


def test_multiplier_fails_within_the_cap_for_a_large_alpha(paper_results: pd.DataFrame) -> None:
    sweep = alpha_sweep(paper_results)
    large = sweep[[c for c in sweep.columns if float(c.split("=")[1]) >= 0.9]]
    assert large.loc[list(PAPER_TESTS)].isna().to_numpy().any()


def test_multiplier_converges_for_moderate_alpha(paper_results: pd.DataFrame) -> None:
    sweep = alpha_sweep(paper_results)
    assert not sweep.loc[list(PAPER_TESTS), "alpha=0.4"].isna().any()


def test_plain_spring_does_not_meet_the_high_priority_target(paper_results: pd.DataFrame) -> None:
    rows = paper_results[(paper_results.method == "spring") & (paper_results.family == "paper")]
    assert (rows.status != "converged").all()


@pytest.mark.slow
def test_singular_test_optimum_is_the_stretched_arm() -> None:
    """V1* = 20000 mm^2 is attained by the horizontal stretched arm and not beaten by a
    multi-start local optimizer."""
    problem = next(p for p in paper_problems() if p.id == "paper/singular")
    v1_star = singular_test_optimum_v1()
    assert v1_star == pytest.approx(20000.0)
    stretched = np.zeros(9)
    stretched[1] = math.pi / 2  # joint 2 pitches the whole arm to horizontal along +x
    assert evaluate(problem, stretched).level_energy[0] == pytest.approx(v1_star, rel=1e-12)
    rng = np.random.default_rng(0)

    def v1(q: np.ndarray) -> float:
        return float(evaluate(problem, q).level_energy[0])

    best = min(minimize(v1, rng.uniform(-2, 2, 9), method="BFGS").fun for _ in range(6))
    assert best >= v1_star * (1 - 1e-6)


def test_singular_rows_report_v1_against_v1_star(paper_results: pd.DataFrame) -> None:
    rows = paper_results[paper_results.problem_id == "paper/singular"]
    np.testing.assert_allclose(rows.energy_ref_l0, singular_test_optimum_v1())
    assert (rows.energy_l0 >= rows.energy_ref_l0 * (1 - 1e-9)).all()
    np.testing.assert_allclose(rows.energy_gap_l0, rows.energy_l0 - rows.energy_ref_l0)


def test_methods_table_agrees_with_table2(paper_results: pd.DataFrame) -> None:
    methods = methods_on_paper_tests(paper_results)
    proposed = table2(paper_results)[("proposed", "ours")]
    for test in (*PAPER_TESTS, "average"):
        assert methods.loc["spring_zeta", test] == proposed[test]
    assert "multiplier:alpha=0.2" not in methods.index  # only the default alpha
    assert (methods["median wall time [ms]"] > 0).all()
