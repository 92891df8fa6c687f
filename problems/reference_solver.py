"""Reference solutions: the best attainable spring energy of each level, lexicographically.

A slow, robust SciPy solve, independent of every benchmarked method:

1. Level 0: ``scipy.optimize.least_squares`` (trust-region reflective, joint limits as
   bounds, exact Jacobian) on the level-0 residual ``sqrt(k) e(q)``, from ``n_starts``
   starts: q0 and random configurations drawn within the sampling bounds of
   :mod:`ikbench.problems.sampling` (seeded by the problem's content hash). If the level-0
   optimum is known (0 by construction) and no start attains it, up to 3 more batches of
   starts are tried.
2. Level l >= 1, from the best feasible solutions of level l-1 and from the starts:
   prioritized least squares (levels 0..l, weight ratio 1e2, 1e4, 1e6 between successive
   levels, in stages), and directly, each followed by ``scipy.optimize.minimize(method=
   "SLSQP")`` of V_l subject to ``V_j(q) <= V_j* + slack_j`` for every j < l, with
   ``slack_j = 1e-6 V_j* + 1/2 sum(kf_j) (1 um)^2`` (energy units). Only solutions within
   twice the slack of every higher level count.

Levels whose optimum the problem already knows (``Problem.reference_level_energy``, e.g. 0
for levels satisfiable by construction, or the paper's analytic V1*) are solved for
feasible configurations but keep the known value. The result is the best energy found (an
upper bound on the true optimum; ``None`` below a known optimum that no start attained);
the gap ``energy_l{L} - energy_ref_l{L}`` of a result row may be slightly negative when a
method stops at its tolerance on higher levels and uses that freedom on lower ones, or
does not meet the higher levels at all.

Energies and gradients use :class:`problems.kinematics.TaskStack` (the single definition of
e(q)); the orientation rows of the gradient use the exact derivative of the angle-axis
error, ``d log3(R_d R^T)/dq = -Jlog3(R_d R^T) J_omega``.

Where a problem's reference comes from (the shipped data, the cache, this solver):
:mod:`ikbench.problems.reference_cache`; the best known optima, the SciPy reference improved
by polishing the benchmarked methods' finals: :mod:`ikbench.problems.best_known`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares, minimize

from ikbench.problems.kinematics import TaskStack
from ikbench.problems.problem import Problem
from ikbench.problems.sampling import sampling_bounds

ALGORITHM_VERSION = 2  # 2: higher levels at 0 held by residual equalities
SLACK_MM = 1e-3  # absolute slack on higher levels, as a length: 1 um
SLACK_REL = 1e-6  # relative slack on higher levels
EXTRA_BATCHES = 3  # further batches of starts when a known level-0 optimum is not attained
PRIORITY_STAGES = (1e2, 1e4, 1e6)  # weight ratio between successive levels, per stage


@dataclass(frozen=True)
class ReferenceSettings:
    """Settings of the reference solver (part of the cache key).

    Attributes:
        n_starts: Number of starts (q0 plus random configurations).
        max_iter: Iteration cap of each least-squares / SLSQP solve.
    """

    n_starts: int = 6
    max_iter: int = 300

    @property
    def tag(self) -> str:
        """Short, file-name-safe description, e.g. ``v1-s6-i300``."""
        return f"v{ALGORITHM_VERSION}-s{self.n_starts}-i{self.max_iter}"


@dataclass(frozen=True)
class Reference:
    """Best attainable energy of each level and a configuration attaining it.

    Attributes:
        level_energy: V_l* of each level, energy unit (the problem's spring units);
            ``None`` for levels below a known optimum that no start attained.
        q: A configuration attaining them (best start of the last level), rad.
        wall_time_s: Wall time of the solve, s (as stored, when read from the cache).
        settings_tag: :attr:`ReferenceSettings.tag` of the solve.
    """

    level_energy: tuple[float | None, ...]
    q: np.ndarray
    wall_time_s: float
    settings_tag: str


class LevelEnergies:
    """Level energies and exact gradients of a problem, with one Pinocchio pass per point.

    The solvers work on the chart coordinates x (nv,) of :meth:`Robot.configuration`, which
    are q itself on a vector space; elsewhere the gradients get the chart's Jacobian
    ``pin.dIntegrate(model, neutral, x)``.
    """

    def __init__(self, problem: Problem) -> None:
        self.robot = problem.robot
        self.stack = TaskStack(problem)
        self.sqrt_k = np.sqrt(self.stack.spring)
        self._q: np.ndarray | None = None
        self.jac = np.zeros_like(self.stack.J)

    def update(self, x: np.ndarray) -> None:
        if self._q is not None and np.array_equal(x, self._q):
            return
        stack = self.stack
        stack.update(self.robot.configuration(x))
        self.jac[:] = -stack.J
        for i, target in enumerate(stack.targets):
            if target.rotation is not None:
                s = stack.row_start[i] + 3
                error = target.rotation @ stack.frame_rotations[i].T
                self.jac[s : s + 3] = -pin.Jlog3(error) @ stack.J[s : s + 3]
        if not self.robot.is_vector_space:
            model = self.robot.model
            chart = pin.dIntegrate(model, pin.neutral(model), x, pin.ArgumentPosition.ARG1)
            self.jac[:] = self.jac @ chart
        self._q = np.array(x, dtype=float)

    def rows(self, level: int) -> np.ndarray:
        return self.stack.row_level == level

    def energy(self, q: np.ndarray, level: int) -> float:
        self.update(q)
        return float(self.stack.level_energy()[level])

    def gradient(self, q: np.ndarray, level: int) -> np.ndarray:
        self.update(q)
        rows = self.rows(level)
        return self.jac[rows].T @ (self.stack.spring[rows] * self.stack.e[rows])

    def residual(self, q: np.ndarray, level: int) -> np.ndarray:
        self.update(q)
        rows = self.rows(level)
        return self.sqrt_k[rows] * self.stack.e[rows]

    def residual_jac(self, q: np.ndarray, level: int) -> np.ndarray:
        self.update(q)
        rows = self.rows(level)
        return self.sqrt_k[rows, None] * self.jac[rows]


def _bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    return problem.robot.tangent_bounds


def _starts(
    problem: Problem, settings: ReferenceSettings, rng: np.random.Generator, include_q0: bool
) -> list[np.ndarray]:
    """``n_starts`` starts (chart coordinates): q0 clipped to the limits if asked, then random
    configurations."""
    lower, upper = _bounds(problem)
    low, high = sampling_bounds(problem.robot)
    q0 = problem.robot.coordinates(np.array(problem.q0))
    starts = [np.clip(q0, lower, upper)] if include_q0 else []
    while len(starts) < settings.n_starts:
        starts.append(low + (high - low) * rng.random(problem.robot.nv))
    return starts


def level_slack(problem: Problem, level: int, optimum: float) -> float:
    """The slack of a level with optimum V* (energy unit): 1e-6 V* + 1/2 sum(kf) (1 um)^2."""
    kf = sum(t.kf for t in problem.targets_at(level))
    length = SLACK_MM / problem.robot.mm_per_unit
    return SLACK_REL * optimum + 0.5 * kf * length**2


def solve_level0(
    energies: LevelEnergies, problem: Problem, starts: Sequence[np.ndarray], max_iter: int
) -> list[np.ndarray]:
    """Bounded least squares on the level-0 residual ``sqrt(k) e_0`` from each start
    (chart coordinates, rad); the solutions, one per start."""
    lower, upper = _bounds(problem)
    solutions = []
    for x0 in starts:
        result = least_squares(
            energies.residual,
            x0,
            jac=energies.residual_jac,
            bounds=(lower, upper),
            method="trf",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
            max_nfev=max_iter,
            args=(0,),
        )
        solutions.append(result.x)
    return solutions


def _weighted_residual(q: np.ndarray, energies: LevelEnergies, weights: np.ndarray) -> np.ndarray:
    energies.update(q)
    return weights * energies.sqrt_k * energies.stack.e


def _weighted_jac(q: np.ndarray, energies: LevelEnergies, weights: np.ndarray) -> np.ndarray:
    energies.update(q)
    return (weights * energies.sqrt_k)[:, None] * energies.jac


def _prioritized_least_squares(
    energies: LevelEnergies, problem: Problem, level: int, x0: np.ndarray, max_iter: int
) -> np.ndarray:
    """Levels 0..level with weights PRIORITY_WEIGHT**(level - j), raised in stages."""
    lower, upper = _bounds(problem)
    row_level = energies.stack.row_level
    q = np.clip(x0, lower, upper)
    for stage in PRIORITY_STAGES:
        weights = np.where(
            row_level <= level, np.sqrt(stage) ** np.maximum(level - row_level, 0), 0.0
        )
        q = least_squares(
            _weighted_residual,
            q,
            jac=_weighted_jac,
            bounds=(lower, upper),
            method="trf",
            max_nfev=max_iter,
            args=(energies, weights),
        ).x
    return q


def _moving_rows(energies: LevelEnergies, level: int, x: np.ndarray) -> np.ndarray:
    """The residual rows of ``level`` that some joint moves at x (a planar robot's
    out-of-plane rows do not: as equalities they would make SLSQP's problem singular)."""
    jac = energies.residual_jac(x, level)
    norms = np.abs(jac).max(axis=1)
    return norms > 1e-12 * max(float(norms.max(initial=0.0)), 1e-300)


def _higher_level_constraints(
    energies: LevelEnergies, problem: Problem, level: int, optimum: Sequence[float], x0: np.ndarray
) -> list[dict]:
    """SLSQP constraints holding every level j < ``level`` at its optimum: a level whose
    optimum is within its slack of 0 as equalities on its residual (``sqrt(k) e_j = 0``,
    well posed where an energy bound is not: the energy's gradient vanishes at its zero;
    rows no joint moves at x0 are left out), any other as ``V_j <= V_j* + slack_j``
    (scaled by the slack)."""
    constraints = []
    for j in range(level):
        slack = level_slack(problem, j, optimum[j])
        if optimum[j] <= slack:
            rows = _moving_rows(energies, j, x0)
            constraints.append(
                {
                    "type": "eq",
                    "fun": lambda q, j=j, rows=rows: energies.residual(q, j)[rows],
                    "jac": lambda q, j=j, rows=rows: energies.residual_jac(q, j)[rows],
                }
            )
            continue
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda q, j=j, s=slack: (optimum[j] + s - energies.energy(q, j)) / s,
                "jac": lambda q, j=j, s=slack: -energies.gradient(q, j) / s,
            }
        )
    return constraints


def polish(
    energies: LevelEnergies,
    problem: Problem,
    level: int,
    optimum: Sequence[float],
    x0: np.ndarray,
    max_iter: int,
) -> np.ndarray:
    """SLSQP: min V_level with every higher level held at its optimum, from ``x0``.

    Args:
        energies: The problem's level energies.
        problem: The problem.
        level: The level minimised.
        optimum: V_j* of every level j < ``level``, energy unit.
        x0: Start, chart coordinates (rad), clipped to the limits first.
        max_iter: SLSQP's iteration cap.
    """
    lower, upper = _bounds(problem)
    x0 = np.clip(x0, lower, upper)
    # SLSQP's ftol is absolute: scale the objective to about 1 at the start
    scale = max(energies.energy(x0, level), level_slack(problem, level, 0.0), 1e-300)
    result = minimize(
        lambda q: energies.energy(q, level) / scale,
        x0,
        jac=lambda q: energies.gradient(q, level) / scale,
        method="SLSQP",
        bounds=list(zip(lower, upper, strict=True)),
        constraints=_higher_level_constraints(energies, problem, level, optimum, x0),
        options={"maxiter": max_iter, "ftol": 1e-12},
    )
    return result.x


def _solve_lower(
    energies: LevelEnergies,
    problem: Problem,
    level: int,
    optimum: Sequence[float],
    starts: Sequence[np.ndarray],
    max_iter: int,
) -> list[np.ndarray]:
    """From each start: an SLSQP polish directly, and after prioritized least squares."""
    solutions = []
    for x0 in starts:
        solutions.append(polish(energies, problem, level, optimum, x0, max_iter))
        q = _prioritized_least_squares(energies, problem, level, x0, max_iter)
        solutions.append(polish(energies, problem, level, optimum, q, max_iter))
    return solutions


def feasible(
    energies: LevelEnergies, problem: Problem, q: np.ndarray, optimum: Sequence[float]
) -> bool:
    """Whether every level j < len(optimum) is within twice its slack of V_j*."""
    return all(
        energies.energy(q, j) <= value + 2 * level_slack(problem, j, value)
        for j, value in enumerate(optimum)
    )


def _level0_candidates(
    energies: LevelEnergies, problem: Problem, settings: ReferenceSettings, known: float | None
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Level-0 solutions from batches of starts, until one attains a known optimum.

    Returns (starts used, solutions). Without a known optimum a single batch is used.
    """
    rng = np.random.default_rng(int(problem.content_hash(), 16))
    starts: list[np.ndarray] = []
    solved: list[np.ndarray] = []
    for batch in range(EXTRA_BATCHES + 1):
        new = _starts(problem, settings, rng, include_q0=batch == 0)
        starts += new
        solved += solve_level0(energies, problem, new, settings.max_iter)
        if known is None or any(feasible(energies, problem, q, [known]) for q in solved):
            break
    return starts, solved


def solve_reference(problem: Problem, settings: ReferenceSettings | None = None) -> Reference:
    """Lexicographic multi-start minimisation of the level energies (module docstring).

    If no start attains a level's known optimum (``Problem.reference_level_energy``), the
    levels below it are left unknown (``None``): their reference would be meaningless.
    """
    settings = settings or ReferenceSettings()
    start_time = time.perf_counter()
    energies = LevelEnergies(problem)
    known = problem.reference_level_energy or (None,) * problem.n_levels
    starts, solved = _level0_candidates(energies, problem, settings, known[0])
    candidates: list[np.ndarray] = []
    optimum: list[float] = []
    for level in range(problem.n_levels):
        if level > 0:
            pool = [*candidates, *starts[: settings.n_starts]]
            polished = _solve_lower(energies, problem, level, optimum, pool, settings.max_iter)
            solved = [
                *candidates,
                *(q for q in polished if feasible(energies, problem, q, optimum)),
            ]
        values = [energies.energy(q, level) for q in solved]
        known_value = known[level]
        optimum.append(known_value if known_value is not None else min(values))
        order = np.argsort(values, kind="stable")
        keep = [solved[i] for i in order if feasible(energies, problem, solved[i], optimum)]
        if not keep:  # a known optimum was not attained: stop, lower levels unknown
            candidates = [solved[int(order[0])]]
            break
        candidates = keep[: settings.n_starts]
    found: list[float | None] = [float(v) for v in optimum]
    found += [None] * (problem.n_levels - len(found))
    best = min(candidates, key=lambda q: energies.energy(q, len(optimum) - 1))
    return Reference(
        level_energy=tuple(found),
        q=np.array(problem.robot.configuration(best)),
        wall_time_s=time.perf_counter() - start_time,
        settings_tag=settings.tag,
    )


def needs_reference(problem: Problem) -> bool:
    """Whether some level's best attainable energy is still unknown."""
    known = problem.reference_level_energy
    return known is None or any(v is None for v in known)
