"""The SciPy reference solver: exact gradients, known optima, certified bounds, the cache."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job
from ikbench.methods.framework.registry import parse_method_spec
from ikbench.problems import ReferenceSettings, evaluate, generate, paper_problems, reference_cache
from ikbench.problems import best_known as best_known_module
from ikbench.problems.bounds import frame_distance_bound, frame_reach_bound
from ikbench.problems.reference_cache import reference_for, with_reference
from ikbench.problems.reference_solver import LevelEnergies, level_slack, solve_reference

CHEAP = ReferenceSettings(n_starts=2, max_iter=200)


def test_energy_gradients_match_finite_differences():
    problem = generate("multilevel", 3, seed=4)[2]  # panda: position and full-pose targets
    energies = LevelEnergies(problem)
    q = np.array(problem.q0) + 0.05
    h = 1e-7
    for level in range(problem.n_levels):
        analytic = energies.gradient(q, level)
        numeric = np.array(
            [
                (energies.energy(q + h * e, level) - energies.energy(q - h * e, level)) / (2 * h)
                for e in np.eye(len(q))
            ]
        )
        assert np.max(np.abs(analytic - numeric)) <= 1e-5 * np.max(np.abs(numeric))


def test_reference_finds_the_analytic_optimum_of_the_singular_test():
    singular = paper_problems()[-1]
    analytic = singular.reference_level_energy[0]
    unknown = dataclasses.replace(singular, reference_level_energy=None)
    found = solve_reference(unknown, CHEAP)
    assert found.level_energy[0] == pytest.approx(analytic, rel=1e-6)
    assert found.level_energy[1] > 0
    at_q = evaluate(unknown, found.q).level_energy
    assert at_q[0] <= analytic * (1 + 1e-5)
    assert at_q[1] == pytest.approx(found.level_energy[1], rel=1e-9)


def test_conflict_reference_respects_the_certified_lower_bound():
    problems = generate("conflict", 4, seed=0)  # paper9, paper9-planar, panda, ur5
    for problem in (problems[0], problems[3]):
        reference = solve_reference(problem, CHEAP)
        assert reference.level_energy[0] == 0.0  # known by construction
        anchor, low = problem.targets[0], problem.targets[1]
        bound = frame_distance_bound(problem.robot.model, low.frame, anchor.frame)
        excess = np.linalg.norm(low.position - anchor.position) - bound
        lower_bound = 0.5 * low.kf * excess**2
        assert reference.level_energy[1] >= 0.99 * lower_bound > 0
        level0 = evaluate(problem, reference.q).target_position_error[0]
        assert level0 * problem.robot.mm_per_unit < 1e-2  # level 0 kept at its optimum


def test_unreachable_reference_is_at_least_the_reach_gap():
    problem = generate("unreachable", 4, seed=1)[3]  # ur5
    reference = solve_reference(problem, CHEAP)
    target = problem.targets[0]
    gap = np.linalg.norm(target.position) - frame_reach_bound(problem.robot.model, target.frame)
    assert reference.level_energy[0] >= 0.5 * target.kf * gap**2


def test_references_are_cached_and_known_entries_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path))
    singular = paper_problems()[-1]
    first = reference_for(singular, CHEAP)
    files = list((tmp_path / "references").glob(f"{singular.content_hash()}-*.json"))
    assert len(files) == 1

    def fail(*args, **kwargs):
        raise AssertionError("the cache was not used")

    monkeypatch.setattr(reference_cache, "solve_reference", fail)
    assert reference_for(singular, CHEAP).level_energy == first.level_energy
    attached = with_reference(singular, CHEAP)
    assert attached.reference_level_energy[0] == singular.reference_level_energy[0]
    assert attached.reference_level_energy[1] == first.level_energy[1]
    assert attached.content_hash() == singular.content_hash()


def test_rows_carry_the_per_level_optimality_gap(tmp_path, monkeypatch):
    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path))
    problem = with_reference(generate("conflict", 1, seed=0)[0], CHEAP)
    row = solve_job(Job(problem, parse_method_spec("spring_zeta"))).row
    for level in range(problem.n_levels):
        reference = problem.reference_level_energy[level]
        assert row[f"energy_ref_l{level}"] == reference
        assert row[f"energy_gap_l{level}"] == pytest.approx(row[f"energy_l{level}"] - reference)


def _verified_final(problem, spec: str) -> np.ndarray:
    row = solve_job(Job(problem, parse_method_spec(spec))).row
    assert row["verified"], (problem.id, spec)
    return np.asarray(row["q_final_rad"])


def test_best_known_keeps_a_polished_final_below_a_weak_reference(tmp_path, monkeypatch):
    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path))
    problem = generate("conflict", 1, seed=0)[0]  # paper9: level 0 known (0), level 1 not
    honest = reference_for(problem, CHEAP)
    weak = dataclasses.replace(
        honest, level_energy=(0.0, 10 * honest.level_energy[1])
    )  # as if the SciPy solve had missed the optimum by a factor of 10
    monkeypatch.setattr(best_known_module, "reference_for", lambda *a, **k: weak)
    final = _verified_final(problem, "hqp")
    best = best_known_module.best_known(problem, [("hqp", final), ("copy", final)], CHEAP)
    assert best.source == ("known", "polished:hqp") and best.polished == 1  # copies once
    assert best.level_energy[0] == 0.0
    assert best.level_energy[1] < weak.level_energy[1]
    anchor, low = problem.targets[0], problem.targets[1]  # certified: none does better
    reach = frame_distance_bound(problem.robot.model, low.frame, anchor.frame)
    excess = np.linalg.norm(low.position - anchor.position) - reach
    assert best.level_energy[1] >= 0.99 * 0.5 * low.kf * excess**2


def test_best_known_never_above_the_reference_and_free_where_known(monkeypatch):
    problem = generate("reachable", 1, seed=0)[0]

    def fail(*args, **kwargs):
        raise AssertionError("a reference was solved where the optimum is known")

    monkeypatch.setattr(best_known_module, "reference_for", fail)
    best = best_known_module.best_known(problem, [("x", np.array(problem.q0))])
    assert best.source == ("known",) * problem.n_levels and best.polished == 0


def test_reference_holds_satisfiable_levels_exactly_on_a_planar_robot():
    problem = next(p for p in generate("multilevel", 10, seed=0) if p.robot.name == "paper9-planar")
    assert problem.reference_level_energy[:2] == (0.0, 0.0)  # levels 0 and 1 by construction
    reference = solve_reference(problem, CHEAP)
    energies = LevelEnergies(problem)
    x = problem.robot.coordinates(reference.q)
    for level in (0, 1):  # residual equalities, with the out-of-plane rows left out
        slack = level_slack(problem, level, 0.0)
        assert energies.energy(x, level) <= 2 * slack
    assert energies.energy(x, 2) == pytest.approx(reference.level_energy[2], rel=1e-9)


@pytest.mark.slow
def test_a_run_fills_the_best_known_reference_and_flags_negative_gaps(tmp_path, monkeypatch):
    from ikbench.bench.cli import main
    from ikbench.bench.results import read_results

    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "run"
    args = ["run", "--suite", "conflict", "--robot", "paper9", "--count", "2", "--quiet"]
    assert main([*args, "--method", "hqp", "--method", "spring_zeta", "--out", str(out)]) == 0
    rows = read_results(out / "results.csv")
    problems = {p.id: p for p in generate("conflict", 10, seed=0) if p.robot.name == "paper9"}
    assert (rows["energy_ref_source_l0"] == "known").all()
    sources = set(rows["energy_ref_source_l1"])
    assert sources <= {"scipy", "polished:hqp", "polished:spring_zeta"} and sources
    for _, row in rows.iterrows():
        gap = row["energy_l1"] - row["energy_ref_l1"]
        assert row["energy_gap_l1"] == pytest.approx(gap)
        slack = level_slack(problems[row["problem_id"]], 1, row["energy_ref_l1"])
        assert row["negative_gap"] == (bool(row["verified"]) and gap < -2 * slack)
    meta = json.loads((out / "run.json").read_text())
    assert meta["reference_problems"] == 2 and 0 < meta["reference_share_of_wall"] < 1
    assert meta["reference_negative_gaps"] == int(rows["negative_gap"].sum())
    # without references: the level-1 columns stay empty, the known level stays
    bare = tmp_path / "bare"
    assert main([*args, "--method", "hqp", "--no-reference", "--out", str(bare)]) == 0
    rows = read_results(bare / "results.csv")
    assert rows["energy_ref_l1"].isna().all() and (rows["energy_ref_l0"] == 0).all()
    assert (rows["energy_ref_source_l1"] == "").all()


@pytest.mark.slow
def test_best_known_takes_a_final_a_hair_outside_the_limits(tmp_path, monkeypatch):
    """The evaluator accepts up to LIMIT_TOLERANCE outside a limit (TRAC-IK's float32
    bounds gave 5e-12 on the Z1); SciPy's bounded solvers refused such a start."""
    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path))
    problem = next(p for p in generate("conflict", 10, seed=0) if p.robot.name == "panda")
    final = np.array(problem.robot.upper_limits, dtype=float)
    final[0] += 1e-9
    assert evaluate(problem, final).limit_violation == pytest.approx(1e-9)
    best = best_known_module.best_known(problem, [("edge", final)], CHEAP)
    assert best.polished == 1 and best.level_energy[1] is not None


def test_a_failed_reference_keeps_the_rows_names_the_cause_and_fails_the_run(tmp_path, monkeypatch):
    from ikbench.bench.cli import main
    from ikbench.bench.results import read_results
    from ikbench.bench.run import reference_pass

    def broken(problem, finals):
        raise ValueError("solver exploded")

    monkeypatch.setenv("IKBENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(reference_pass, "best_known", broken)
    out = tmp_path / "run"
    args = ["run", "--suite", "conflict", "--robot", "paper9", "--count", "1", "--quiet"]
    assert main([*args, "--method", "spring_zeta", "--out", str(out)]) == 1
    rows = read_results(out / "results.csv")
    assert len(rows) == 1 and rows["energy_ref_l1"].isna().all()
    assert rows["energy_ref_source_l1"].iloc[0] == "failed: ValueError: solver exploded"
    meta = json.loads((out / "run.json").read_text())
    assert meta["reference_failures"] == ["conflict/paper9/000: ValueError: solver exploded"]


def test_best_known_of_the_same_finals_is_read_from_the_cache(monkeypatch):
    problem = generate("conflict", 4, seed=0)[1]  # paper9-planar
    finals = [("a", np.array(problem.q0)), ("b", np.array(problem.q0) + 0.1)]
    first = best_known_module.best_known(problem, finals, CHEAP)
    assert not first.cached and first.polished == 2

    def no_polish(*args, **kwargs):
        raise AssertionError("polished again")

    monkeypatch.setattr(best_known_module, "_polished_best_known", no_polish)
    again = best_known_module.best_known(problem, finals, CHEAP)
    assert again.cached and again.level_energy == first.level_energy
    assert again.source == first.source
    moved = [("a", finals[0][1]), ("b", finals[1][1] + 1e-12)]  # other bits: polished anew
    with pytest.raises(AssertionError, match="polished again"):
        best_known_module.best_known(problem, moved, CHEAP)
    with pytest.raises(AssertionError, match="polished again"):
        best_known_module.best_known(problem, finals, CHEAP, use_cache=False)
