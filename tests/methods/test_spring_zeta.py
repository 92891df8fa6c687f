"""The zeta schedule of Eq. 34 and the prioritization of Eq. 33."""

from __future__ import annotations

import numpy as np
import pytest
from _factories import two_level_problem

from ikbench.bench.run.job import Job
from ikbench.bench.run.solve import solve_job
from ikbench.methods import SpringZeta, next_zeta, parse_method_spec
from ikbench.methods.spring_zeta import initial_zeta, level_scales
from ikbench.problems import build_suite, paper_problems


def schedule(energies: list[float], zeta0: float = 1.0, decrement: float = 0.25) -> list[float]:
    zetas, zeta, previous = [], zeta0, None
    for energy in energies:
        zetas.append(zeta)
        zeta = next_zeta(zeta, energy, previous, zeta0, decrement, 0.99)
        previous = energy
    return zetas


def test_zeta_schedule_on_a_constructed_energy_sequence() -> None:
    #          k:   0     1     2      3      4     5     6     7     8
    energies = [100.0, 50.0, 49.8, 49.99, 10.0, 9.95, 9.0, 8.92, 8.9]
    # k=2: 49.8 >= 0.99*50 -> stall; k=3: 49.99 >= 0.99*49.8 -> stall; k=4: big drop;
    # k=5: 9.95 >= 9.9 -> stall; k=6: 9.0 < 0.99*9.95 -> none; k=7: 8.92 >= 8.91 -> stall.
    assert schedule(energies) == [1.0, 1.0, 1.0, 0.75, 0.5, 0.5, 0.25, 0.25, 0.0]


def test_zeta_never_goes_negative_and_uses_zeta0() -> None:
    assert schedule([1.0] * 8) == [1.0, 1.0, 0.75, 0.5, 0.25, 0.0, 0.0, 0.0]
    assert schedule([1.0] * 4, zeta0=2.0) == [2.0, 2.0, 1.5, 1.0]
    assert next_zeta(0.1, 5.0, 5.0, 1.0, 0.25, 0.99) == 0.0


def test_level_scales_for_three_levels() -> None:
    out = np.zeros(3)
    np.testing.assert_array_equal(level_scales(0.5, 3, "uniform", out), [1.0, 0.5, 0.5])
    np.testing.assert_array_equal(level_scales(0.5, 3, "geometric", out), [1.0, 0.5, 0.25])
    assert initial_zeta(1.0, 3, "sequential") == 2.0
    sequential = [level_scales(z, 3, "sequential", out).tolist() for z in (2.0, 1.25, 1.0, 0.5)]
    assert sequential == [[1, 1, 1], [1, 1, 0.25], [1, 1, 0], [1, 0.5, 0]]


@pytest.mark.parametrize("scaling", ["geometric", "sequential"])
def test_every_scaling_is_eq33_for_two_levels(scaling: str) -> None:
    for problem in paper_problems()[:4]:
        uniform = SpringZeta(level_scaling="uniform").solve(problem)
        other = SpringZeta(level_scaling=scaling).solve(problem)
        assert other.iterations == uniform.iterations
        np.testing.assert_array_equal(other.q, uniform.q)


def test_sequential_scaling_keeps_level_1_on_three_level_problems() -> None:
    """Level 1 must not be given up with level 2: sequential meets levels 0 and 1 where the
    uniform reading of Eq. 33 cannot (it fades levels 1 and 2 together)."""
    problems = build_suite("multilevel", 2, 3, robots=("paper9", "paper9-planar"))
    assert problems and all(p.n_levels == 3 for p in problems)
    sequential = [solve_job(Job(p, parse_method_spec("spring_zeta"))).row for p in problems]
    uniform = [
        solve_job(Job(p, parse_method_spec("spring_zeta:level_scaling=uniform"))).row
        for p in problems
    ]
    assert all(row["status"] == "converged" for row in sequential)
    assert sum(row["status"] == "converged" for row in uniform) < len(problems)


@pytest.mark.parametrize("seed", range(4))
def test_solver_follows_eq34_on_its_own_energies(seed: int) -> None:
    """Replay: the zeta the solver used at each k follows Eq. 34 applied to V_k = V1 + zeta V2."""
    problem = two_level_problem(seed, conflict=True, q0_scale=0.3, max_iter=200)
    result = SpringZeta().solve(problem)
    zetas = result.info["zeta_trace"]
    trace = result.level_energy_trace
    scaled = trace[: len(zetas), 0] + zetas * trace[: len(zetas), 1]
    assert schedule(list(scaled)) == pytest.approx(list(zetas))
    assert zetas[0] == 1.0


@pytest.mark.parametrize("seed", range(6))
def test_spring_zeta_meets_the_high_priority_target_despite_conflict(seed: int) -> None:
    problem = two_level_problem(seed, conflict=True, q0_scale=0.3)
    result = SpringZeta().solve(problem)
    assert result.status == "converged"
    assert result.level_energy_trace[-1, 0] < problem.stopping.energy_tol
