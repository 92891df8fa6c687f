"""The shipped reference data: complete for the default suites, used before solving, and
in agreement with a fresh solve of the reference."""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
from fractions import Fraction

import numpy as np
import pandas as pd
import pytest
from _paths import REPO

from ikbench.bench.cli.reference_data import default_problems_needing_reference
from ikbench.problems import DEFAULT_SUITES, build_suite, evaluate, reference_cache
from ikbench.problems.arithmetic import norm3
from ikbench.problems.reference_cache import reference_for
from ikbench.problems.reference_data import (
    DATA_PATH,
    ReferenceDataError,
    shipped_entry,
    shipped_hashes,
    write_reference_data,
)
from ikbench.problems.reference_solver import ReferenceSettings, level_slack


@pytest.fixture(scope="module")
def default_problems():
    return default_problems_needing_reference()


REFERENCE_RUN = REPO / "reports" / "reference" / "results.csv"


@pytest.mark.slow
def test_the_default_suites_are_the_reference_runs_problems_bit_for_bit():
    """Generated on any CPU, every default problem hashes as in the committed reference run
    (made on an Intel Xeon): the hash keys the shipped references and pairs rows across
    machines."""
    committed = pd.read_csv(REFERENCE_RUN, usecols=["problem_id", "problem_hash"])
    expected = dict(zip(committed["problem_id"], committed["problem_hash"], strict=True))
    generated = {p.id: p.content_hash() for s in DEFAULT_SUITES for p in build_suite(s)}
    assert len(generated) > 1000
    differ = sorted(i for i, h in generated.items() if expected.get(i) != h)
    assert not differ, differ[:10]


def _vectors(n: int = 200) -> list[list[float]]:
    rng = np.random.default_rng(0)
    return rng.uniform(-2.0, 2.0, size=(n, 3)).tolist()


def test_the_norm_is_one_fused_multiply_add_chain():
    assert norm3([3.0, 4.0, 12.0]) == 13.0
    x, y, z = 0.1, 0.7, 1e-9
    total = x * x
    for v in (y, z):  # each step y*y + total rounded once
        total = float(Fraction(v) ** 2 + Fraction(total))
    assert norm3([x, y, z]) == math.sqrt(total)
    # the chain is not the unfused sum (which some BLAS kernels compute) on every vector
    assert any(norm3(v) != math.sqrt(sum(t * t for t in v)) for v in _vectors())
    assert norm3(np.array([[1.0], [0.0]])) == 1.0 and norm3([]) == 0.0


@pytest.mark.slow
def test_every_default_problem_needing_a_reference_is_shipped(default_problems):
    tag, hashes = shipped_hashes()
    assert tag == ReferenceSettings().tag, "the data are from another reference algorithm"
    missing = [p.id for p in default_problems if p.content_hash() not in hashes]
    assert not missing, f"run `make reference` (ikbench reference-data): missing {missing[:5]}"
    assert len(default_problems) > 100


@pytest.mark.slow
def test_a_shipped_reference_is_read_without_solving(default_problems, monkeypatch):
    def no_solve(*args, **kwargs):
        raise AssertionError("solved although the reference is shipped")

    monkeypatch.setattr(reference_cache, "solve_reference", no_solve)
    problem = default_problems[0]
    entry = shipped_entry(problem.content_hash(), ReferenceSettings().tag, problem.n_levels)
    assert reference_for(problem, use_cache=False).level_energy == tuple(entry["level_energy"])
    with pytest.raises(AssertionError, match="solved although"):
        reference_for(problem, ReferenceSettings(n_starts=2), use_cache=False)
    changed = dataclasses.replace(problem, max_iter=problem.max_iter + 1)
    with pytest.raises(AssertionError, match="solved although"):
        reference_for(changed, use_cache=False)


def _sample(problems, families=("conflict", "unreachable", "multilevel")):
    """The first problem of each family on the cheapest robots, spread over robots."""
    robots = iter(("paper9-planar", "panda", "ur5"))
    picked = []
    for family in families:
        robot = next(robots)
        picked.append(next(p for p in problems if p.family == family and p.robot.name == robot))
    return picked


def _assert_attained(problem, reference) -> None:
    """The reference's configuration attains its level energies, by the common evaluator:
    the deepest level with a value that was solved for (not known by construction) to
    rounding, every level above it within twice its slack (a feasible configuration). The
    deepest level of a reference cut short (a known optimum no start attained, the levels
    below it unknown) is the known value, not attained."""
    values = reference.level_energy
    known = problem.reference_level_energy or (None,) * problem.n_levels
    attained = evaluate(problem, reference.q).level_energy
    deepest = max(level for level, value in enumerate(values) if value is not None)
    complete = all(value is not None for value in values)
    for level, value in enumerate(values[: deepest + 1]):
        margin = 2 * level_slack(problem, level, value) + 1e-9 * abs(value)
        if level < deepest or (complete and known[level] is not None):
            assert attained[level] <= value + margin, (problem.id, level, attained[level], value)
        elif known[level] is None:
            assert attained[level] == pytest.approx(value, rel=1e-9, abs=1e-12), (problem.id, level)


@pytest.mark.slow
def test_every_shipped_reference_is_attained_by_its_configuration(default_problems):
    for problem in default_problems:
        _assert_attained(problem, reference_for(problem, use_cache=False))


@pytest.mark.slow
def test_a_fresh_solve_of_the_shipped_references_is_attained_and_keeps_their_known_levels(
    default_problems,
):
    """A fresh SciPy solve of a sample of the shipped problems, on this CPU: its references
    are attained by its own configuration, the levels known by construction keep their
    value, and it leaves unknown the same levels as the shipped data. Its solved levels are
    not compared with the shipped ones: the multi-start is chaotic, and where BLAS rounds
    differently it lands in another local optimum, better or worse (on an AMD EPYC Zen 4
    with AVX-512, level 2 of ``multilevel/ur5/000`` came out 0.2017 against the shipped
    0.1795, built on an AMD EPYC without it). Stale data are caught by the content hash and
    the settings tag (``test_every_default_problem_needing_a_reference_is_shipped``), the
    shipped values by ``test_every_shipped_reference_is_attained_by_its_configuration``."""
    for problem in _sample(default_problems):
        shipped = reference_for(problem, use_cache=False)
        fresh = reference_for(problem, use_cache=False, use_shipped=False)
        _assert_attained(problem, fresh)
        known = problem.reference_level_energy or (None,) * problem.n_levels
        for level, (a, b) in enumerate(zip(shipped.level_energy, fresh.level_energy, strict=True)):
            assert (a is None) == (b is None), (problem.id, level)
            if known[level] is not None and a is not None:
                assert a == b == known[level], (problem.id, level)


def test_a_data_file_of_another_format_is_refused_with_its_path(tmp_path):
    path = tmp_path / "data.json.gz"
    path.write_bytes(gzip.compress(json.dumps({"format": 99}).encode()))
    with pytest.raises(ReferenceDataError, match="format 99"):
        shipped_entry("0" * 16, "v2-s6-i300", 1, path)
    path.write_bytes(b"not gzip")
    with pytest.raises(ReferenceDataError, match=str(path)):
        shipped_entry("0" * 16, "v2-s6-i300", 1, path)


def test_the_data_file_is_written_deterministically(tmp_path):
    entry = {"problem_id": "p", "level_energy": [1.0, None], "q_rad": [0.0], "wall_time_s": 1}
    first = write_reference_data({"b": entry, "a": entry}, "v2-s6-i300", "cpu", tmp_path / "1")
    second = write_reference_data({"a": entry, "b": entry}, "v2-s6-i300", "cpu", tmp_path / "2")
    assert first.read_bytes() == second.read_bytes()
    assert shipped_entry("a", "v2-s6-i300", 2, first) == entry
    assert shipped_entry("a", "v2-s6-i300", 3, first) is None  # another level count
    assert shipped_entry("a", "v1-s6-i300", 2, first) is None  # another algorithm
    assert DATA_PATH.name.endswith(".json.gz")
