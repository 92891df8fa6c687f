"""Where a problem's SciPy reference comes from: the shipped data, the cache, or a solve.

The references of the default suites' problems ship with the package as a data file
(:mod:`ikbench.problems.reference_data`, rebuilt by ``make reference``), read first; the
others are solved by :func:`ikbench.problems.reference_solver.solve_reference` and cached as
JSON under ``$IKBENCH_CACHE/references``, by default the user's cache directory
(``platformdirs``: ``$XDG_CACHE_HOME/ikbench`` or ``~/.cache/ikbench`` on Linux), whatever
the working directory; one file per content hash and solver settings.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np
from platformdirs import user_cache_dir

from ikbench.problems.problem import Problem
from ikbench.problems.reference_data import shipped_entry
from ikbench.problems.reference_solver import (
    Reference,
    ReferenceSettings,
    needs_reference,
    solve_reference,
)

CACHE_ENV = "IKBENCH_CACHE"


def cache_root() -> Path:
    """ikbench's cache: ``$IKBENCH_CACHE``, by default the user cache directory."""
    return Path(os.environ.get(CACHE_ENV) or user_cache_dir("ikbench"))


def cache_dir() -> Path:
    """Directory of cached references: ``$IKBENCH_CACHE/references`` or the user cache's."""
    return cache_root() / "references"


def _cache_path(problem: Problem, settings: ReferenceSettings) -> Path:
    return cache_dir() / f"{problem.content_hash()}-{settings.tag}.json"


def _read_cache(path: Path, n_levels: int) -> Reference | None:
    try:
        data = json.loads(path.read_text())
        energy = tuple(None if v is None else float(v) for v in data["level_energy"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if len(energy) != n_levels or not all(v is None or math.isfinite(v) for v in energy):
        return None
    return Reference(
        energy, np.array(data["q_rad"], dtype=float), data["wall_time_s"], data["settings"]
    )


def write_json(path: Path, record: dict) -> None:
    """Write ``record`` to ``path`` atomically: concurrent runs never read half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(path)


def _write_cache(path: Path, problem: Problem, reference: Reference) -> None:
    write_json(path, reference_entry(problem, reference))


def _shipped(problem: Problem, settings: ReferenceSettings) -> Reference | None:
    entry = shipped_entry(problem.content_hash(), settings.tag, problem.n_levels)
    if entry is None:
        return None
    energy = tuple(None if v is None else float(v) for v in entry["level_energy"])
    return Reference(
        energy, np.array(entry["q_rad"], dtype=float), entry["wall_time_s"], settings.tag
    )


def reference_entry(problem: Problem, reference: Reference) -> dict:
    """The JSON record of a problem's reference (the cache's and the shipped data's)."""
    return {
        "problem_id": problem.id,
        "content_hash": problem.content_hash(),
        "settings": reference.settings_tag,
        "level_energy": list(reference.level_energy),
        "q_rad": reference.q.tolist(),
        "wall_time_s": reference.wall_time_s,
    }


def reference_for(
    problem: Problem,
    settings: ReferenceSettings | None = None,
    *,
    use_cache: bool = True,
    use_shipped: bool = True,
) -> Reference:
    """The reference of ``problem``: from the shipped data of the default suites
    (:mod:`ikbench.problems.reference_data`), else from the on-disk cache, else solved (and
    cached)."""
    settings = settings or ReferenceSettings()
    if use_shipped and (shipped := _shipped(problem, settings)) is not None:
        return shipped
    path = _cache_path(problem, settings)
    if use_cache and (cached := _read_cache(path, problem.n_levels)) is not None:
        return cached
    reference = solve_reference(problem, settings)
    if use_cache:
        _write_cache(path, problem, reference)
    return reference


def with_reference(
    problem: Problem, settings: ReferenceSettings | None = None, *, use_cache: bool = True
) -> Problem:
    """``problem`` with every unknown ``reference_level_energy`` entry filled in.

    Entries the problem already knows (analytic values) are kept.
    """
    if not needs_reference(problem):
        return problem
    computed = reference_for(problem, settings, use_cache=use_cache).level_energy
    known = problem.reference_level_energy or (None,) * problem.n_levels
    merged = tuple(k if k is not None else c for k, c in zip(known, computed, strict=True))
    if merged == known:
        return problem
    return dataclasses.replace(problem, reference_level_energy=merged)
