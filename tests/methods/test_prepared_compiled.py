"""The compiled methods prepared once per structure answer every query as solve(problem) does."""

from __future__ import annotations

import numpy as np
import pytest

from ikbench.methods import parse_method_spec
from ikbench.methods.framework.prepared import PREPARED, prepare_solver
from ikbench.problems import Problem, Result, build_suite, paper_problems

SPECS = ("spring", "spring_zeta", "multiplier", "dls_nullspace", "dls_nullspace:variant=chiaverini")


def _same(a: Result, b: Result) -> None:
    assert (a.status, a.iterations) == (b.status, b.iterations)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.level_energy_trace, b.level_energy_trace)
    assert a.info.keys() == b.info.keys()
    for key in a.info:
        np.testing.assert_array_equal(a.info[key], b.info[key])


def _in_sequence(spec: str, problems: list[Problem]) -> None:
    """One prepared solver per structure, asked the problems in order (then in reverse, so
    that each query follows another one), against a fresh solve of each."""
    method = parse_method_spec(spec).create()
    solver = prepare_solver(method, problems[0])
    assert solver.split == PREPARED
    fresh = [method.solve(p) for p in problems]
    for index in [*range(len(problems)), *reversed(range(len(problems)))]:
        _same(solver.solve(problems[index]), fresh[index])


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_pose_queries_in_sequence_equal_fresh_solves(spec: str, robot: str) -> None:
    _in_sequence(spec, build_suite("pose", count=8, robots=[robot]))


@pytest.mark.parametrize("spec", SPECS)
def test_paper_problems_each_answered_by_a_reused_solver(spec: str) -> None:
    method = parse_method_spec(spec).create()
    for problem in paper_problems():
        solver = method.prepare_structure(problem)
        first = solver.solve(problem)
        _same(solver.solve(problem), first)  # a second query after the first: no stale state
        _same(first, method.solve(problem))


def test_solver_without_traces_keeps_one_row_and_the_same_answer() -> None:
    method = parse_method_spec("spring_zeta").create()
    problems = build_suite("pose", count=4, robots=["panda"])
    solver = method.prepare_structure(problems[0], traces=False)
    assert solver.buffers.view(2).shape[0] == 1  # TRACE: one row, whatever the cap
    for problem in problems:
        lean, full = solver.solve(problem), method.solve(problem)
        assert lean.level_energy_trace.shape == (0, problem.n_levels)
        assert "zeta_trace" not in lean.info
        np.testing.assert_array_equal(lean.q, full.q)
        assert (lean.iterations, lean.status) == (full.iterations, full.status)


def test_a_larger_cap_than_prepared_keeps_the_whole_trace() -> None:
    import dataclasses

    method = parse_method_spec("spring").create()
    problem = paper_problems()[0]
    solver = method.prepare_structure(dataclasses.replace(problem, max_iter=2))
    _same(solver.solve(problem), method.solve(problem))


def test_a_query_with_another_number_of_targets_is_refused() -> None:
    method = parse_method_spec("spring_zeta").create()
    pose = build_suite("pose", count=1, robots=["panda"])[0]
    two = next(p for p in paper_problems() if len(p.targets) != 1)
    with pytest.raises(ValueError, match="targets"):
        method.prepare_structure(two).solve(pose)


@pytest.mark.parametrize("spec", SPECS)
def test_a_query_with_zero_springs_is_answered_as_a_fresh_solve(spec: str) -> None:
    """dls_nullspace's layout depends on which springs are zero: it is rebuilt, and back."""
    import dataclasses

    method = parse_method_spec(spec).create()
    problems = build_suite("pose", count=3, robots=["panda"])
    limp = [dataclasses.replace(t, km=0.0) for t in problems[1].targets]
    queries = [problems[0], dataclasses.replace(problems[1], targets=tuple(limp)), problems[2]]
    solver = method.prepare_structure(problems[0])
    for problem in queries:
        _same(solver.solve(problem), method.solve(problem))


def test_a_compiled_subclass_with_only_its_own_solve_is_prepared_per_solve() -> None:
    from ikbench.methods.framework.compiled import CompiledMethod
    from ikbench.methods.framework.prepared import PER_SOLVE

    class OwnSolve(CompiledMethod):
        name = "own_solve"

        def solve(self, problem: Problem) -> Result:
            return Result(q=np.array(problem.q0), status="max_iter", iterations=0)  # type: ignore[arg-type]

    problem = paper_problems()[0]
    solver = OwnSolve().prepare_structure(problem)
    assert solver.split == PER_SOLVE
    assert solver.solve(problem).iterations == 0
