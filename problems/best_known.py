"""The best known optimum of each level: the problem's own where it knows it, else the lower
of the SciPy reference and the benchmarked methods' final configurations polished by the
reference solver (:func:`best_known`), cached beside the SciPy references."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ikbench.problems.problem import Problem
from ikbench.problems.reference_cache import cache_dir, reference_for, write_json
from ikbench.problems.reference_solver import (
    LevelEnergies,
    ReferenceSettings,
    feasible,
    level_slack,
    needs_reference,
    polish,
    solve_level0,
)

KNOWN_SOURCE = "known"
SCIPY_SOURCE = "scipy"
POLISHED_PREFIX = "polished:"


@dataclass(frozen=True)
class BestKnown:
    """The best known energy of each level: the problem's own optimum where it has one,
    else the lower of the SciPy reference and the polished finals of the benchmarked
    methods.

    Attributes:
        level_energy: V_l* of each level, energy unit; None where unknown.
        source: Where each came from: ``known`` (by construction or analytic), ``scipy``
            (:func:`solve_reference`), ``polished:LABEL`` (LABEL's final configuration,
            polished by the reference solver), or ``""`` where unknown.
        polished: Number of final configurations polished.
    """

    level_energy: tuple[float | None, ...]
    source: tuple[str, ...]
    polished: int
    cached: bool = False  # read from the cache: nothing was polished this time


def _best_known_path(
    problem: Problem, finals: Sequence[tuple[str, np.ndarray]], settings: ReferenceSettings
) -> Path:
    """Cache file of the best known optima of ``problem`` given exactly these finals."""
    digest = hashlib.sha256()
    for label, q in finals:
        digest.update(label.encode())
        digest.update(np.asarray(q, dtype=float).tobytes())
    name = f"best-{problem.content_hash()}-{settings.tag}-{digest.hexdigest()[:16]}.json"
    return cache_dir() / name


def _read_best_known(path: Path, n_levels: int) -> BestKnown | None:
    try:
        data = json.loads(path.read_text())
        energy = tuple(None if v is None else float(v) for v in data["level_energy"])
        source = tuple(str(v) for v in data["source"])
        polished = int(data["polished"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if len(energy) != n_levels or len(source) != n_levels:
        return None
    return BestKnown(energy, source, polished, cached=True)


def _write_best_known(path: Path, best: BestKnown) -> None:
    record = {"level_energy": list(best.level_energy), "source": list(best.source)}
    write_json(path, {**record, "polished": best.polished})


def _distinct(finals: Sequence[tuple[str, np.ndarray]]) -> list[tuple[str, np.ndarray]]:
    """Finals without repeats (the first label of configurations equal to 1e-9 rad)."""
    kept: list[tuple[str, np.ndarray]] = []
    for label, x in finals:
        if np.all(np.isfinite(x)) and not any(np.allclose(x, y, atol=1e-9) for _, y in kept):
            kept.append((label, x))
    return kept


def _attain(
    energies: LevelEnergies,
    problem: Problem,
    level: int,
    optimum: Sequence[float],
    x: np.ndarray,
    max_iter: int,
) -> np.ndarray:
    """``x`` polished on ``level`` under the higher levels' optima (level 0: least squares)."""
    if level == 0:
        return solve_level0(energies, problem, [x], max_iter)[0]
    return polish(energies, problem, level, optimum, x, max_iter)


def best_known(
    problem: Problem,
    finals: Sequence[tuple[str, np.ndarray]],
    settings: ReferenceSettings | None = None,
    *,
    use_cache: bool = True,
) -> BestKnown:
    """The best known optimum of each level of ``problem`` (see :class:`BestKnown`), from
    the cache when the same finals (labels and bits) were polished before: a repeated run
    on one machine polishes nothing again.

    Level by level, each final configuration (label, q) is polished by the reference solver
    on that level under the optima found so far (SLSQP; least squares on level 0), and
    kept while it stays within twice the slack of every higher level; a level's best known
    energy is the lowest of the SciPy reference's (valid while no polished final improved a
    higher level by more than its slack) and the kept finals'. Known optima are kept as
    they are. Only the levels the problem does not know cost a solve.

    Args:
        problem: The problem (``reference_level_energy``: the optima known by construction).
        finals: Labelled final configurations (q, rad) of verified solves.
        settings: Reference solver settings (the SciPy part is cached, as
            :func:`reference_for`).
        use_cache: Read and write the SciPy reference's cache and this result's.
    """
    settings = settings or ReferenceSettings()
    known = problem.reference_level_energy or (None,) * problem.n_levels
    if not needs_reference(problem):
        return BestKnown(tuple(known), (KNOWN_SOURCE,) * problem.n_levels, 0)
    if not use_cache:
        return _polished_best_known(problem, finals, settings, use_cache=False)
    path = _best_known_path(problem, finals, settings)
    if (cached := _read_best_known(path, problem.n_levels)) is not None:
        return cached
    best = _polished_best_known(problem, finals, settings, use_cache=True)
    _write_best_known(path, best)
    return best


def _polished_best_known(
    problem: Problem,
    finals: Sequence[tuple[str, np.ndarray]],
    settings: ReferenceSettings,
    *,
    use_cache: bool,
) -> BestKnown:
    """:func:`best_known` computed: the SciPy reference and every final polished."""
    known = problem.reference_level_energy or (None,) * problem.n_levels
    scipy = reference_for(problem, settings, use_cache=use_cache).level_energy
    energies = LevelEnergies(problem)
    robot = problem.robot
    lower, upper = problem.robot.tangent_bounds
    # a verified final may sit up to the evaluator's LIMIT_TOLERANCE outside a limit (e.g.
    # TRAC-IK's float32 bounds); the bounded solvers take starts inside their bounds only
    pool = _distinct(
        [(label, np.clip(robot.coordinates(np.asarray(q)), lower, upper)) for label, q in finals]
    )
    polished = len(pool)
    optimum: list[float] = []
    source: list[str] = []
    scipy_valid = True
    last_unknown = max(level for level, value in enumerate(known) if value is None)
    for level in range(problem.n_levels):
        known_value, scipy_value = known[level], scipy[level]
        if level > last_unknown and known_value is not None:  # known from here on: no polish
            optimum.append(float(known_value))
            source.append(KNOWN_SOURCE)
            continue
        pool = [(label, _attain(energies, problem, level, optimum, x, settings.max_iter))
                for label, x in pool]  # fmt: skip
        pool = [(label, x) for label, x in pool if feasible(energies, problem, x, optimum)]
        values = [energies.energy(x, level) for _, x in pool]
        if known_value is not None:
            best, origin = float(known_value), KNOWN_SOURCE
        elif scipy_valid and scipy_value is not None:
            best, origin = float(scipy_value), SCIPY_SOURCE
        else:
            best, origin = math.inf, ""
        if known[level] is None and values and min(values) < best:
            i = int(np.argmin(values))
            if best < math.inf and min(values) < best - level_slack(problem, level, best):
                scipy_valid = False  # SciPy's lower levels were solved under a looser bound
            best, origin = values[i], POLISHED_PREFIX + pool[i][0]
        if best == math.inf:
            break
        optimum.append(best)
        source.append(origin)
    found = tuple(optimum) + (None,) * (problem.n_levels - len(optimum))
    return BestKnown(found, tuple(source) + ("",) * (problem.n_levels - len(source)), polished)
