"""The practitioners' protocol: pose problems, restarts and budgets in the harness, methods'
capabilities, intervals and paired tests, sizes, and the report's budget section."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pinocchio as pin
import protocol_methods
import pytest
from statsmodels.stats.proportion import proportion_confint

from ikbench.bench.cli import main
from ikbench.bench.report.stats import mcnemar_p, paired_comparison, rate
from ikbench.bench.results import TIMING_COLUMNS, read_results
from ikbench.bench.run.job import Attempts, Job
from ikbench.bench.run.rows import tolerance_checks
from ikbench.bench.run.solve import MAX_STARTS, restart_configuration, solve_job
from ikbench.methods import parse_method_spec
from ikbench.problems import ROBOTS, Status, build_suite, evaluate, get_family
from ikbench.problems.sampling import mid_configuration
from ikbench.problems.stopping import TRACIK_AXIS_TOL, StoppingRule
from ikbench.problems.suites import SIZES

protocol_methods.register()


def _pose(robot: str = "ur5", count: int = 2, family: str = "pose") -> list:
    return build_suite(family, count, 0, [robot])


ONE_START = Attempts()


def _row(problem, spec: str, attempts: Attempts = ONE_START, suite: str = "pose") -> dict:
    return solve_job(Job(problem, parse_method_spec(spec), suite, attempts=attempts)).row


def _within_limits(robot, q) -> bool:
    b = robot.bounds
    values = np.asarray(q)[b.q_index]
    return robot.is_configuration(q) and bool(np.all(values >= b.lower) & np.all(values <= b.upper))


@pytest.mark.parametrize("name", ["panda", "ur5", "g1"])
def test_pose_targets_are_the_tool_pose_of_a_configuration_within_limits(name):
    family = get_family("pose")
    for problem in _pose(name, 3):
        (target,) = problem.targets
        assert target.frame == ROBOTS[name].roles.tool and target.rotation is not None
        np.testing.assert_allclose(problem.q0, mid_configuration(problem.robot))
        rule = StoppingRule.tracik(problem.robot.mm_per_unit)
        assert problem.stopping.describe() == rule.describe()
        index = int(problem.id.rsplit("/", 1)[1])
        witness = family.witness(name, index, problem.seed)
        assert _within_limits(problem.robot, witness)
        evaluation = evaluate(problem, witness)
        assert evaluation.converged, problem.id
        assert evaluation.target_position_error.max() * problem.robot.mm_per_unit < 1e-9


def test_pose_random_start_differs_only_in_its_start():
    fixed, random = _pose("panda", 2), _pose("panda", 2, "pose-random-start")
    for a, b in zip(fixed, random, strict=True):
        assert not np.allclose(a.q0, b.q0)
        assert _within_limits(b.robot, b.q0)
        assert a.stopping.describe() == b.stopping.describe()


def test_tolerance_columns_are_per_axis_for_tracik_and_per_norm_for_ikbench():
    problem = _pose("ur5", 1)[0]
    witness = get_family("pose").witness("ur5", 0, problem.seed)
    target = problem.targets[0]

    def checks(offset_m):
        moved = dataclasses.replace(target, position=np.asarray(target.position) + offset_m)
        shifted = dataclasses.replace(problem, targets=(moved,))
        return tolerance_checks(shifted, evaluate(shifted, witness))

    per_axis = np.full(3, 0.9 * TRACIK_AXIS_TOL)  # norm above 1e-5, every axis below
    assert checks(per_axis) == {"meets_ikbench_tol": True, "meets_tracik_tol": True}
    assert checks(np.array([2e-5, 0, 0])) == {"meets_ikbench_tol": True, "meets_tracik_tol": False}
    assert checks(np.array([2e-4, 0, 0])) == {"meets_ikbench_tol": False, "meets_tracik_tol": False}


def test_restart_configurations_are_seeded_by_the_problem_and_within_limits():
    problem, other = _pose("panda", 2)
    first = [restart_configuration(problem, k) for k in (1, 2, 3)]
    again = [restart_configuration(problem, k) for k in (1, 2, 3)]
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not np.allclose(first[0], first[1])
    assert not np.allclose(first[0], restart_configuration(other, 1))
    assert all(_within_limits(problem.robot, q) for q in first)
    floating = build_suite("whole-body", 1, 0)[0]
    assert floating.robot.is_configuration(restart_configuration(floating, 1))


def _untimed(row: dict) -> dict:
    """The row without its timing columns, vectors as lists (comparable with ``==``)."""
    return {
        k: v.tolist() if isinstance(v, np.ndarray) else v
        for k, v in row.items()
        if k not in TIMING_COLUMNS
    }


def test_a_restart_rescues_a_method_and_the_row_says_so():
    problem = _pose("ur5", 1)[0]
    single = _row(problem, "test_fails_from_mid")
    assert not single["verified"] and single["restarts"] == 0
    row = _row(problem, "test_fails_from_mid", Attempts(restarts=3))
    assert row["verified"] and row["restarts"] == 1 and row["max_restarts"] == 3
    np.testing.assert_allclose(row["q0_rad"], restart_configuration(problem, 1), atol=1e-11)
    assert 0 < row["time_to_success_s"] <= row["wall_time_s"]
    assert row["iterations"] > 1  # the failed start's iteration counts too
    again = _row(problem, "test_fails_from_mid", Attempts(restarts=3))
    assert _untimed(row) == _untimed(again)


def test_every_method_starts_from_the_same_restart_configurations():
    problem = _pose("panda", 1)[0]
    rows = [_row(problem, spec, Attempts(restarts=2)) for spec in ("test_never_solves", "spring")]
    never = rows[0]
    assert never["restarts"] == 2 and not never["verified"]
    assert math.isnan(never["time_to_success_s"])
    starts = [np.array(problem.q0)] + [restart_configuration(problem, k) for k in (1, 2)]
    # the row of a failed query is its best start's: one of the three, for both methods
    q0 = np.asarray(never["q0_rad"])
    assert any(np.allclose(q0, s, atol=1e-11) for s in starts)
    if not rows[1]["verified"]:
        q0 = np.asarray(rows[1]["q0_rad"])
        assert any(np.allclose(q0, s, atol=1e-11) for s in starts)


def test_a_budget_is_spent_before_a_query_is_given_up():
    problem = _pose("ur5", 1)[0]
    row = _row(problem, "test_never_solves", Attempts(budget_s=0.003))
    assert not row["verified"] and row["budget_ms"] == pytest.approx(3.0)
    assert row["restarts"] >= 1
    assert row["wall_time_s"] >= 0.003 or row["restarts"] == MAX_STARTS - 1


def test_a_method_outside_its_capabilities_gets_a_not_applicable_row():
    problem = build_suite("whole-body", 1, 0)[0]
    assert problem.robot.has_floating_base
    row = _row(problem, "test_fixed_base_only", suite="whole-body")
    assert row["status"] == Status.NOT_APPLICABLE and row["wall_time_s"] == 0
    assert "floating base" in row["message"] and not row["verified"]
    budgeted = _row(problem, "test_fixed_base_only", Attempts(budget_s=0.05), "whole-body")
    assert budgeted["status"] == Status.NOT_APPLICABLE and budgeted["restarts"] == 0


@pytest.mark.parametrize("spec", ["spring_zeta", "dls_nullspace", "hqp", "mink"])
def test_methods_take_the_floating_base_and_keep_unit_quaternions(spec):
    problem = build_suite("whole-body", 1, 0)[0]
    row = _row(problem, spec, suite="whole-body")
    assert row["status"] not in (Status.ERROR, Status.NOT_APPLICABLE), row["message"]
    q = np.asarray(row["q_final_rad"])
    assert problem.robot.is_configuration(q)
    assert row["iterations"] > 0 and np.isfinite(row["energy_l0"])


def test_wilson_intervals_are_statsmodels_and_contain_the_rate():
    none = rate(np.zeros(10, dtype=bool))
    z2 = 1.959963984540054**2
    assert none.low == 0 and none.high == pytest.approx(z2 / (10 + z2))
    some = rate(np.r_[np.ones(17, dtype=bool), np.zeros(3, dtype=bool)])
    assert (some.low, some.high) == pytest.approx(proportion_confint(17, 20, method="wilson"))
    assert some.low < some.value == 0.85 < some.high
    wide, narrow = rate(np.arange(20) < 10), rate(np.arange(2000) < 1000)
    assert narrow.high - narrow.low < wide.high - wide.low
    assert rate([]).n == 0 and math.isnan(rate([]).value)


@pytest.mark.slow
def test_paired_tests_back_a_claim_only_when_they_hold():
    ids = [f"p{i}" for i in range(12)]
    a = np.ones(12, dtype=bool)
    b = np.r_[np.ones(2, dtype=bool), np.zeros(10, dtype=bool)]
    assert mcnemar_p(a, b) == pytest.approx(2 * 0.5**10)
    assert mcnemar_p(a, a) == 1.0
    rows = pd.DataFrame(
        {
            "problem_id": ids * 2,
            "method_label": ["a"] * 12 + ["b"] * 12,
            "verified": np.r_[a, b],
            "wall_time_s": np.r_[np.full(12, 1.0), np.full(12, 2.0)],
        }
    )
    clear = paired_comparison(rows, "a", "b")
    assert clear.a_only == 10 and clear.b_only == 0 and clear.both == 2
    assert any("a solves more than b" in s for s in clear.statements())
    even = rows.assign(verified=True, wall_time_s=np.r_[np.arange(12.0), np.arange(12.0)[::-1]])
    assert paired_comparison(even, "a", "b").statements() == []


@pytest.mark.slow
def test_sizes_set_the_counts_per_robot():
    assert set(SIZES) == {"quick", "standard", "full"}
    standard = build_suite("pose", None, 0, ["panda"], "standard")
    assert len(standard) == 200
    assert len(build_suite("conflict", None, 0, ["ur5"], "standard")) >= 25
    assert len(build_suite("pose", None, 0, ["ur5"], "full")) >= 1000
    assert len(build_suite("conflict", None, 0, ["ur5"], "full")) >= 200
    assert len(build_suite("pose", 7, 0, ["ur5"], "full")) == 7  # --count wins
    quick = build_suite("pose", None, 0, ["panda"], "quick")
    assert [p.content_hash() for p in quick] == [p.content_hash() for p in standard[: len(quick)]]


def test_robot_selection_is_checked_before_anything_runs(tmp_path, capsys):
    code = main(["run", "--suite", "pose", "--robot", "nosuch", "--out", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err
    assert "--robot" in err and "nosuch" in err and "panda" in err
    assert not (tmp_path / "x" / "results.csv").exists()
    code = main(["run", "--suite", "whole-body", "--robot", "panda", "--out", str(tmp_path / "y")])
    assert code == 2 and "g1-floating" in capsys.readouterr().err


@pytest.mark.slow
def test_pose_run_with_a_budget_reports_rates_against_the_budget(tmp_path):
    out = tmp_path / "pose"
    args = ["run", "--suite", "pose", "--robot", "ur5", "--robot", "panda", "--count", "3"]
    args += ["--budget-ms", "20", "--method", "spring_zeta", "--method", "test_fails_from_mid"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    rows = read_results(out / "results.csv")
    assert set(rows["robot"]) == {"ur5", "panda"} and len(rows) == 12
    assert (rows["budget_ms"] == 20).all()
    solved = rows[rows["verified"]]
    assert (solved["time_to_success_s"] <= solved["wall_time_s"] + 1e-12).all()
    assert rows[~rows["verified"]]["time_to_success_s"].isna().all()
    rescued = rows[rows["method"] == "test_fails_from_mid"]
    assert (rescued[rescued["verified"]]["restarts"] >= 1).all()
    html = (out / "report.html").read_text()
    assert "Success rate against the time budget" in html
    assert "TRAC-IK: published" in html and "99.55 %" in html and "99.70 %" in html
    assert "Wilson" in html and "Paired comparisons" in html
    summary = pd.read_csv(out / "summary.csv")
    assert (summary["success_rate_ci95_low"] <= summary["success_rate"]).all()
    assert (summary["success_rate"] <= summary["success_rate_ci95_high"]).all()


def test_tangent_map_and_step_match_mujoco_on_the_floating_base():
    import mujoco

    from ikbench.methods.adapters.mujoco_model import mujoco_robot

    robot = build_suite("whole-body", 1, 0)[0].robot
    mj = mujoco_robot(robot)
    rng = np.random.default_rng(3)
    q = restart_configuration(build_suite("whole-body", 1, 0)[0], 1)
    q[:3] = rng.normal(size=3)
    qvel = 0.1 * rng.normal(size=mj.model.nv)
    qpos = mj.to_mujoco(q)
    mujoco.mj_integratePos(mj.model, qpos, qvel, 1.0)
    step = mj.step_to_pinocchio(q, qvel)
    reached = pin.integrate(robot.model, q, step)
    np.testing.assert_allclose(mj.to_mujoco(reached), qpos, atol=1e-12)
    small = 1e-7 * qvel
    np.testing.assert_allclose(
        mj.tangent_map(q) @ mj.step_to_pinocchio(q, small), small, atol=1e-13
    )


def test_the_timing_median_is_numpys_to_the_bit() -> None:
    import numpy as np

    from ikbench.bench.run.solve import _median

    rng = np.random.default_rng(5)
    for size in range(1, 8):
        for _ in range(500):
            values = (rng.random(size) * 10.0 ** rng.integers(-8, 1, size)).tolist()
            assert _median(values) == float(np.median(values)), values
    assert math.isnan(_median([math.nan])) and math.isnan(_median([1.0, math.nan, 2.0]))
