"""The compiled methods give the iterates of their readable NumPy formulation (issue 15).

The oracle (``tests/_numpy_oracle.py``) is the code the methods ran before compilation:
Pinocchio's frame calls and ``pin.log3`` for e and J, LAPACK for the damped step, SciPy
for the null-space projections. The compiled kernels compute the same quantities with
other summation orders, so they agree to rounding; along a whole solve:

* the spring methods (``spring``, ``spring_zeta``) on every problem, and the others wherever
  their iterates are stable: max |dq| <= 1e-10, the same iteration count and status, the
  same level energies in the trace;
* where they are not (a solve that amplifies a 1e-16 change: a symmetric saddle left by
  rounding, a joint hitting a limit by a hair, a multiplier oscillating for hundreds of
  iterations, a null-space projector of a nearly singular level), no other summation order
  can reproduce the oracle's q; there the compiled path must stay within 100 x the oracle's
  own sensitivity (the largest move of its final q when its e and J are rounded
  differently, q0 moves by 1e-13 rad, or, for ``dls_nullspace``, its projectors' SVDs take
  the columns in reverse order), and such cases are listed in the test output and must not
  include the spring methods.

The oracle's projector update leaves out X's exactly-zero columns (clamped joints), as the
compiled QR/Jacobi path does exactly: with them, LAPACK's ~1e-17 in a clamped joint's row of
the projector decides by its sign whether the joint is clamped again, and the compiled path
could not follow the oracle on problems whose joints reach their limits.
"""

from __future__ import annotations

import dataclasses

import _numpy_oracle
import numpy as np
import pytest
from _numpy_oracle import OracleStack, oracle_solve

from ikbench import Problem, Robot, Target, spring_rules
from ikbench.bench.measure.benchmarks import suite_sample
from ikbench.methods import parse_method_spec
from ikbench.problems import FAMILIES, TaskStack, example_robot_urdf, paper_problems
from ikbench.problems.generation import frame_poses, random_configuration
from ikbench.problems.robot import ExtraFrame

TOLERANCE = 1e-10
SPECS = (
    "spring",
    "spring_zeta",
    "spring_zeta:level_scaling=uniform",
    "multiplier",
    "multiplier:alpha=0.7",
    "dls_nullspace",
    "dls_nullspace:variant=chiaverini",
)


def kinova_problems() -> list[Problem]:
    """Two-level problems on a Kinova arm with continuous joints (a manifold, nq 9, nv 6)."""
    tcp = ExtraFrame("tcp", "j2s6s200_end_effector", (0.0, 0.0, 0.1))
    urdf = example_robot_urdf("kinova_description/robots/kinova.urdf")
    kinova = Robot.from_urdf(urdf, name="kinova", frames=["tcp"], extra_frames=[tcp])
    rng = np.random.default_rng(11)
    rules = spring_rules(kinova.reach)
    problems = []
    for i in range(2):
        pose = frame_poses(kinova, random_configuration(kinova, rng))["tcp"]
        elbow = frame_poses(kinova, random_configuration(kinova, rng))["j2s6s200_link_4"]
        targets = (
            Target("tcp", pose.translation, pose.rotation, rules.kf, rules.km, 0),
            Target("j2s6s200_link_4", elbow.translation, None, rules.kf, 0.0, 1),
        )
        q0 = random_configuration(kinova, rng)
        problems.append(Problem(f"kinova/{i}", kinova, targets, q0, max_iter=300))
    return problems


@pytest.fixture(scope="module")
def problems() -> list[Problem]:
    """The paper suite, the first problem of every family on every robot, two Kinova."""
    sample = [p for family in FAMILIES for p in suite_sample(family, 1, seed=6)]
    return [*paper_problems(), *sample, *kinova_problems()]


def oracle_sensitivity(spec: str, problem: Problem, oracle_q: np.ndarray) -> float:
    """How far the oracle's own final q moves under rounding-level changes: the rounding of
    e and J (the compiled TaskStack in place of Pinocchio's frame calls), q0 moved by
    1e-13 rad along a fixed direction, or (``dls_nullspace``) the rounding of its projectors
    (their SVDs of the columns in reverse order)."""
    original = _numpy_oracle.OracleStack
    _numpy_oracle.OracleStack = TaskStack
    try:
        restacked = oracle_solve(spec, problem).q
    finally:
        _numpy_oracle.OracleStack = original
    robot = problem.robot
    x0 = robot.coordinates(problem.q0) + 1e-13 * np.cos(np.arange(robot.nv))
    moved = oracle_solve(spec, dataclasses.replace(problem, q0=robot.configuration(x0))).q
    finals = [restacked, moved]
    if spec.startswith("dls_nullspace"):
        _numpy_oracle.PROJECTOR_COLUMN_ORDER = -1
        try:
            finals.append(oracle_solve(spec, problem).q)
        finally:
            _numpy_oracle.PROJECTOR_COLUMN_ORDER = 1
    return float(max(np.abs(q - oracle_q).max() for q in finals))


@pytest.mark.parametrize("spec", SPECS)
def test_compiled_iterates_equal_the_numpy_oracle(spec, problems, capsys):
    assert OracleStack is not TaskStack
    sensitive = []
    for problem in problems:
        compiled = parse_method_spec(spec).create().solve(problem)
        oracle = oracle_solve(spec, problem)
        difference = float(np.abs(compiled.q - oracle.q).max())
        if difference <= TOLERANCE:
            assert (compiled.iterations, compiled.status) == (oracle.iterations, oracle.status), (
                problem.id
            )
            np.testing.assert_allclose(
                compiled.level_energy_trace, oracle.level_energy_trace, rtol=1e-9, atol=1e-12
            )
            continue
        own = oracle_sensitivity(spec, problem, oracle.q)
        assert difference <= 100 * own, (problem.id, difference, own)
        sensitive.append(f"{problem.id} (|dq| {difference:.1e}, oracle's own {own:.1e})")
    if spec.startswith("spring"):
        assert not sensitive, sensitive
    with capsys.disabled():
        print(
            f"\n{spec}: {len(problems) - len(sensitive)} of {len(problems)} within 1e-10; "
            f"sensitive: {sensitive}"
        )


def test_the_zeta_trace_and_final_zeta_equal_the_oracle(problems):
    for problem in problems[:5]:
        compiled = parse_method_spec("spring_zeta").create().solve(problem)
        oracle = oracle_solve("spring_zeta", problem)
        np.testing.assert_array_equal(compiled.info["zeta_trace"], oracle.info["zeta_trace"])
        assert compiled.info["final_zeta"] == oracle.info["final_zeta"]


def test_the_compiled_stack_equals_pinocchio_frame_calls(problems):
    rng = np.random.default_rng(0)
    for problem in problems:
        compiled, oracle = TaskStack(problem), OracleStack(problem)
        for _ in range(3):
            x = rng.normal(size=problem.robot.nv)
            q = problem.robot.configuration(problem.robot.coordinates(problem.q0) + x)
            compiled.update(q)
            oracle.update(q)
            scale = max(1.0, float(np.abs(oracle.e).max()))
            np.testing.assert_allclose(compiled.e, oracle.e, rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(compiled.J, oracle.J, rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(compiled.level_energy(), oracle.level_energy(), rtol=1e-12)
            for got, expected in zip(compiled.target_errors(), oracle.target_errors(), strict=True):
                np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
            energy = oracle.level_energy()
            assert compiled.stopping_met(energy) == oracle.stopping_met(energy)
