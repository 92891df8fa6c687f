"""Time per iteration of a method against the floor set by Pinocchio itself.

The floor is what any method must pay per iteration on a problem: forward kinematics and
joint Jacobians (``computeJointJacobians``), then the placement and the world-aligned
Jacobian of every target frame, for the same robot and q, in the same process.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ikbench.bench.run.floor import floor_time_per_iteration
from ikbench.bench.run.job import Job
from ikbench.bench.run.plan import default_method_specs
from ikbench.bench.run.solve import solve_job
from ikbench.methods import MethodVariant, UnknownMethodError, get_method_class, parse_method_spec
from ikbench.methods.framework.capabilities import capabilities_of
from ikbench.methods.framework.warmup import compiled_method_names
from ikbench.problems import ROBOTS, SUITES, Problem, Status, build_suite, paper_problems

SPEED_PROBLEM_ID = "paper/singular"  # runs the full 1000 iterations: setup is amortized
# The Panda problem: the first of the unreachable family on the Panda (seed 6), which runs
# its full 300 iterations for the spring methods.
PANDA_FAMILY, PANDA_SEED = "unreachable", 6


@dataclass(frozen=True)
class SpeedFigure:
    """Per-iteration timing of one method on one problem (best of the repeats)."""

    method: str
    problem_id: str
    iterations: int
    time_per_iter_s: float
    floor_per_iter_s: float

    @property
    def ratio(self) -> float:
        """Time per iteration / floor."""
        return self.time_per_iter_s / self.floor_per_iter_s


def method_time_per_iteration(
    problem: Problem, variant: MethodVariant, repeat: int = 5
) -> tuple[float, int, np.ndarray]:
    """Best solve time / evaluated iterates, the iteration count and the final q."""
    best, iterations, q = np.inf, 0, problem.q0
    for _ in range(repeat):
        method = variant.create()
        start = time.perf_counter()
        result = method.solve(problem)
        elapsed = time.perf_counter() - start
        iterations, q = result.iterations, result.q
        best = min(best, elapsed / (result.iterations + 1))
    return best, iterations, q


def refusal(variant: MethodVariant, problem: Problem) -> str:
    """Why the variant's method cannot take ``problem`` ("" if it can)."""
    return capabilities_of(get_method_class(variant.name)).refusal(problem)


def speed_problems() -> list[Problem]:
    """paper9's singular test and an unreachable Panda problem (both run long)."""
    paper = next(p for p in paper_problems() if p.id == SPEED_PROBLEM_ID)
    panda = next(
        p for p in build_suite(PANDA_FAMILY, len(ROBOTS), PANDA_SEED) if p.robot.name == "panda"
    )
    return [paper, panda]


def measure_speed(
    variants: Sequence[MethodVariant],
    problem: Problem | Sequence[Problem] | None = None,
    repeat: int = 5,
) -> list[SpeedFigure]:
    """Per-iteration time of each variant and the floor, on the same problems and q (a
    variant whose method cannot take a problem is left out there)."""
    if problem is None:
        problems = speed_problems()
    else:
        problems = [problem] if isinstance(problem, Problem) else list(problem)
    figures = []
    for item in problems:
        for variant in variants:
            if refusal(variant, item):  # e.g. a single-frame peer on a two-frame problem
                continue
            per_iter, iterations, q = method_time_per_iteration(item, variant, repeat)
            floor = floor_time_per_iteration(item, q)
            figures.append(SpeedFigure(variant.label, item.id, iterations, per_iter, floor))
    return figures


def format_speed_table(figures: Sequence[SpeedFigure]) -> str:
    """One line per method: time per iteration, floor and their ratio."""
    frame = pd.DataFrame(
        {
            "method": [f.method for f in figures],
            "problem": [f.problem_id for f in figures],
            "iterations": [f.iterations for f in figures],
            "time_per_iter_us": [f.time_per_iter_s * 1e6 for f in figures],
            "floor_per_iter_us": [f.floor_per_iter_s * 1e6 for f in figures],
            "ratio": [f.ratio for f in figures],
        }
    )
    return frame.to_string(index=False, float_format=lambda v: f"{v:.2f}")


# spring_zeta and mink (daqp) against the floor, and their solve times.
SPRING_ZETA_SPEC = "spring_zeta"
MINK_SPEC = "mink:solver=daqp"
PINK_SPEC = "pink:solver=daqp"
RATIO_SUITES: tuple[str, ...] = ("paper", "reachable")
PEER_SUITE, PEER_ROBOTS, PEER_COUNT = "pose", ("panda", "ur5"), 10


def compiled_specs() -> tuple[str, ...]:
    """The methods that declare compiled kernels, tightest speed goal first."""
    return compiled_method_names()


def peer_specs() -> tuple[str, ...]:
    """spring_zeta, then the peers' default variants on TRAC-IK's protocol (one pose, Panda
    and UR5), pink with daqp."""
    peers = default_method_specs(PEER_SUITE, role="peer")
    return (SPRING_ZETA_SPEC, *(spec for spec in peers if spec != "pink"), PINK_SPEC)


def available_variants(specs: Sequence[str]) -> tuple[list[MethodVariant], list[str]]:
    """The variants of the specs whose method is registered, and a note for each missing one."""
    variants, missing = [], []
    for spec in specs:
        try:
            variants.append(parse_method_spec(spec))
        except UnknownMethodError:
            missing.append(f"{spec}: method not registered; skipped")
    return variants, missing


def median_solve_time(
    problems: Sequence[Problem], variant: MethodVariant, repeat: int = 3
) -> float:
    """Median over problems of the best of ``repeat`` wall times of ``solve`` alone, s."""
    best = [
        min(solve_job(Job(p, variant)).row["wall_time_s"] for _ in range(repeat)) for p in problems
    ]
    return float(np.median(best))


def solve_time_ratios(
    numerator: MethodVariant, denominator: MethodVariant, suites: Sequence[str], repeat: int = 3
) -> str:
    """One line per suite: the median solve times (ms) of both variants and their ratio."""
    records = []
    for suite in suites:
        problems = build_suite(suite, size="quick")
        top, bottom = (median_solve_time(problems, v, repeat) for v in (numerator, denominator))
        records.append(
            {
                "suite": suite,
                "problems": len(problems),
                "ratio": f"{numerator.label} / {denominator.label}",
                "numerator_median_ms": top * 1e3,
                "denominator_median_ms": bottom * 1e3,
                "value": top / bottom,
            }
        )
    return pd.DataFrame(records).to_string(index=False, float_format=lambda v: f"{v:.3f}")


def peer_speed_table(
    variants: Sequence[MethodVariant], problems: Sequence[Problem], repeat: int = 3
) -> str:
    """One line per variant on the same problems: verified successes of the problems it can
    take, median solve time (best of ``repeat`` per problem, harness timer), median
    iterations, median time per iteration (solve time / iterations, where a method reports
    iterations), the median solve time relative to the first variant's, and the problems it
    cannot take (``not_applicable``: no solve, left out of the other columns)."""
    records = []
    for variant in variants:
        best, iterations, verified, refused = [], [], 0, 0
        for problem in problems:
            rows = [solve_job(Job(problem, variant)).row for _ in range(repeat)]
            if rows[0]["status"] == Status.NOT_APPLICABLE:
                refused += 1
                continue
            fastest = min(rows, key=lambda r: r["wall_time_s"])
            best.append(fastest["wall_time_s"])
            iterations.append(fastest["iterations"])
            verified += bool(fastest["verified"])
        per_iter = [t / i for t, i in zip(best, iterations, strict=True) if i > 0]
        records.append(
            {
                "method": variant.label,
                "verified": f"{verified}/{len(problems) - refused}",
                "solve_median_ms": float(np.median(best)) * 1e3 if best else np.nan,
                "iterations_median": float(np.median(iterations)) if iterations else np.nan,
                "per_iter_us": float(np.median(per_iter)) * 1e6 if per_iter else np.nan,
                "not_applicable": refused,
            }
        )
    frame = pd.DataFrame(records)
    frame["solve_vs_first"] = frame["solve_median_ms"] / frame["solve_median_ms"].iloc[0]
    return frame.to_string(index=False, float_format=lambda v: f"{v:.3f}")


def peer_problems(count: int = PEER_COUNT) -> list[Problem]:
    """``count`` problems of the pose family on each of the Panda and the UR5."""
    return build_suite(PEER_SUITE, count, robots=PEER_ROBOTS)


def speed_report(repeat: int = 5) -> str:
    """The compiled methods, mink and pink (daqp) per iteration vs the floor on paper9 and
    the Panda, the mink / spring_zeta median solve times, and the peers (the Robotics
    Toolbox's solvers, TRAC-IK, pink) beside spring_zeta on the pose family.

    A method or suite that is not registered is skipped with a note.
    """
    variants, notes = available_variants([SPRING_ZETA_SPEC, MINK_SPEC])
    compiled, more = available_variants(compiled_specs())
    pink, missing_pink = available_variants([PINK_SPEC])
    per_iteration = [*compiled, *variants[1:], *pink]
    parts = [format_speed_table(measure_speed(per_iteration, repeat=repeat))]
    notes += more + missing_pink
    suites = [suite for suite in RATIO_SUITES if suite in SUITES]
    notes += [
        f"suite {suite!r} not registered; skipped" for suite in RATIO_SUITES if suite not in SUITES
    ]
    if len(variants) == 2 and suites:
        parts += ["\nMedian solve time ratios (best of 3 per problem)"]
        parts += [solve_time_ratios(variants[1], variants[0], suites, repeat=min(repeat, 3))]
    peers, missing = available_variants(peer_specs())
    notes += missing
    if PEER_SUITE in SUITES and len(peers) > 1:
        parts += [
            f"\nPeers beside spring_zeta: {PEER_SUITE!r}, {PEER_COUNT} problems on each of "
            f"{', '.join(PEER_ROBOTS)} (best of {min(repeat, 3)} per problem)"
        ]
        parts += [peer_speed_table(peers, peer_problems(), repeat=min(repeat, 3))]
    return "\n".join([*parts, *notes])
