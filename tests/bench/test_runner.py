"""The harness never trusts a method: the common evaluator decides, errors are recorded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ikbench.bench.run.batch import run, run_jobs
from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job
from ikbench.methods import (
    Method,
    MethodParameterError,
    Parameter,
    parse_method_spec,
    register_method,
)
from ikbench.methods.framework.registry import MethodVariant, UnknownMethodError
from ikbench.problems import Problem, Result, Status, paper_problems


class ClaimsSuccess(Method):
    """Returns q0 and claims convergence."""

    name = "test_claims_success"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        return Result(q=np.array(problem.q0), status=Status.CONVERGED, iterations=1)


class Raises(Method):
    name = "test_raises"
    parameters = {"message": Parameter("boom", "text of the exception")}

    def solve(self, problem: Problem) -> Result:
        raise RuntimeError(self.params["message"])


class WrongSize(Method):
    name = "test_wrong_size"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        return Result(q=np.zeros(3), status=Status.CONVERGED, iterations=1)


class NotFinite(Method):
    name = "test_not_finite"
    parameters = {}

    def solve(self, problem: Problem) -> Result:
        return Result(q=np.full(problem.robot.nq, np.nan), status=Status.MAX_ITER, iterations=2)


for cls in (ClaimsSuccess, Raises, WrongSize, NotFinite):
    register_method(cls, origin="tests/test_runner.py")


@pytest.fixture(scope="module")
def test1() -> Problem:
    return paper_problems()[0]


def test_a_false_claim_of_convergence_is_not_believed(test1: Problem) -> None:
    solve = solve_job(Job(test1, parse_method_spec("test_claims_success")))
    assert solve.row["status"] == "unverified"
    assert solve.row["method_status"] == "converged"
    assert solve.row["verified"] is False
    assert solve.row["energy_l0"] > 1e6


def test_a_raising_method_is_an_error_row_and_the_run_goes_on(test1: Problem) -> None:
    variants = [parse_method_spec("test_raises:message=kaput"), parse_method_spec("spring_zeta")]
    solves = run([test1], variants, quiet=True)
    assert [s.row["status"] for s in solves] == ["error", "converged"]
    assert "RuntimeError: kaput" in solves[0].row["message"]
    assert "test_runner.py" in solves[0].row["message"]


def test_wrong_size_and_non_finite_results(test1: Problem) -> None:
    wrong = solve_job(Job(test1, parse_method_spec("test_wrong_size"))).row
    assert wrong["status"] == "error"
    assert "shape (3,), expected (9,)" in wrong["message"]
    nan = solve_job(Job(test1, parse_method_spec("test_not_finite"))).row
    assert nan["status"] == "diverged"
    assert math.isnan(nan["energy_l0"])


def test_rows_carry_parameters_units_and_per_target_errors(test1: Problem) -> None:
    row = solve_job(Job(test1, parse_method_spec("multiplier:alpha=0.3"))).row
    assert (row["param_alpha"], row["param_delta"]) == (0.3, "problem")
    assert row["non_default_params"] == ("alpha",)
    assert row["method_label"] == "multiplier:alpha=0.3"
    for column in ("wall_time_s", "t0_pos_err_mm", "t0_rot_err_deg", "t1_pos_err_mm"):
        assert column in row
    km = test1.targets[0].km  # Eq. 20 from the reported errors: 1/2 Kf |p|^2 + 1/2 Km theta^2
    energy = 0.5 * row["t0_pos_err_mm"] ** 2 + 0.5 * km * math.radians(row["t0_rot_err_deg"]) ** 2
    assert energy == pytest.approx(row["energy_l0"], rel=1e-9)
    assert row["wall_time_s"] > 0
    assert row["q_final_rad"].shape == (9,)


def test_result_carries_the_evaluators_errors(test1: Problem) -> None:
    solve = solve_job(Job(test1, parse_method_spec("spring_zeta")))
    evaluation = solve.result.evaluation
    assert evaluation is not None and evaluation.converged
    assert evaluation.target_position_error[0] * 1.0 == pytest.approx(solve.row["t0_pos_err_mm"])
    assert evaluation.target_orientation_error_deg[0] == pytest.approx(solve.row["t0_rot_err_deg"])


def test_method_spec_parsing() -> None:
    variant = parse_method_spec("spring_zeta:zeta0=0.5,level_scaling=geometric")
    assert variant.params["zeta0"] == 0.5
    assert variant.params["level_scaling"] == "geometric"
    assert variant.params["decrement"] == 0.25
    assert variant.label == "spring_zeta:level_scaling=geometric,zeta0=0.5"
    assert parse_method_spec("spring:delta=2.5").params["delta"] == 2.5
    with pytest.raises(MethodParameterError, match="no parameter 'gamma'"):
        parse_method_spec("spring:gamma=1")
    with pytest.raises(MethodParameterError, match="is not one of"):
        parse_method_spec("spring_zeta:level_scaling=cubic")
    with pytest.raises(MethodParameterError, match="alpha"):
        parse_method_spec("multiplier:alpha=fast")
    with pytest.raises(UnknownMethodError, match="unknown method 'newton'"):
        parse_method_spec("newton")
    assert isinstance(parse_method_spec("spring"), MethodVariant)


def test_duplicate_method_names_are_refused() -> None:
    class Impostor(ClaimsSuccess):
        name = "spring_zeta"

    with pytest.raises(MethodParameterError, match="already exists"):
        register_method(Impostor, origin="impostor")


def test_the_progress_line_ends_with_every_solve_counted(capsys, monkeypatch):
    # the counts on the bar are refreshed at most every POSTFIX_EVERY_S, and at the end
    monkeypatch.setattr("sys.stderr.isatty", lambda: False)  # a log: LineProgress
    problems = paper_problems()[:2]
    # rtb_lm takes one frame: the paper's two-frame problems are outside its capabilities
    specs = ("test_claims_success", "spring_zeta", "rtb_lm")
    variants = [parse_method_spec(s) for s in specs]
    solves = run_jobs([Job(p, v) for p in problems for v in variants], description="solves")
    statuses = [s.row["status"] for s in solves]
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith(f"solves: {len(solves)}/{len(solves)} (100 %)")
    outside = statuses.count(Status.NOT_APPLICABLE)
    unconverged = sum(s not in (Status.CONVERGED, Status.NOT_APPLICABLE) for s in statuses)
    assert outside == len(problems)
    assert unconverged >= 2  # the claims are not believed
    assert last.endswith(f"not_converged={unconverged}, not_applicable={outside}, failed=0")
