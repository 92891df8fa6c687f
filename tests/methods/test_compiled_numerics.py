"""The compiled methods give the iterates of their readable NumPy formulation.

The oracle (``tests/_numpy_oracle.py``) is the code the methods ran before compilation:
Pinocchio's frame calls and ``pin.log3`` for e and J, LAPACK for the damped step, SciPy
for the null-space projections. The compiled kernels compute the same quantities in other
summation orders, and BLAS/LAPACK round differently on different CPUs (Intel and AMD pick
other kernels), so the two agree to rounding, and the tests are built so that rounding
alone can never decide their verdict:

* **Whole solves.** Compiled and oracle run the same problem from q0. Where their final
  configurations agree within 1e-10 rad, iteration count, status and the level-energy trace
  must agree too. Where they do not, the problem must be shown *chaotic for the oracle
  itself*: under rounding-level changes (e and J from the compiled stack instead of
  Pinocchio's frame calls; q0 moved by 1e-13 rad along three fixed directions; for
  ``dls_nullspace`` the projectors' SVDs of the columns in reverse order) the oracle's own
  final q moves by more than 1e-12 rad (a hundredth of the comparison's tolerance), the
  worst of these perturbations counting. Such a solve amplifies a 1e-16 change (a symmetric
  saddle left by rounding, a joint hitting a limit by a hair, a multiplier oscillating for
  hundreds of iterations, a null-space projector of a nearly singular level), so no other
  summation order can reproduce the oracle's q and it leaves the exact comparison, listed
  with its figures in the test output. A compiled solve that differs where the oracle
  reproduces itself fails. The spring methods must have no such case, and every method
  must compare exactly on at least three quarters of the problems.
* **Short solves from every kind of state (the strict test of the kernels).** Along the
  oracle's iterates of every problem, chaotic ones included, both paths run
  ``SHORT_HORIZON`` updates from the same q_k. Over so few updates nothing is amplified
  exponentially, so this holds on any CPU: the finals agree within 1e-11 rad with the same
  iterations and status, or, at a state where the update itself is ill-conditioned (a level
  within ~1e-8 of rank loss, where a 1e-16 change of a singular vector moves the step), the
  difference stays within 100 x the oracle's own worst sensitivity at that state. A wrong
  kernel (a sign, an index, a missing term) moves the step by its own size and fails.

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
from ikbench.problems.robot import ExtraFrame
from ikbench.problems.sampling import frame_poses, random_configuration

TOLERANCE = 1e-10  # rad, whole solves
SHORT_TOLERANCE = 1e-11  # rad, short solves
SHORT_HORIZON = 3  # updates of a short solve
N_STATES = 8  # states per problem the short solves start from
PERTURBATION_DIRECTIONS = (np.cos, np.sin, lambda i: (-1.0) ** i)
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
    """The largest move of the oracle's own final q (rad) under rounding-level changes: e and
    J from the compiled stack, q0 moved by 1e-13 rad along each of three fixed directions,
    and (``dls_nullspace``) the projectors' SVDs of the columns in reverse order."""
    original = _numpy_oracle.OracleStack
    _numpy_oracle.OracleStack = TaskStack
    try:
        finals = [oracle_solve(spec, problem).q]
    finally:
        _numpy_oracle.OracleStack = original
    robot = problem.robot
    x0 = robot.coordinates(problem.q0)
    for direction in PERTURBATION_DIRECTIONS:
        moved = robot.configuration(x0 + 1e-13 * direction(np.arange(robot.nv)))
        finals.append(oracle_solve(spec, dataclasses.replace(problem, q0=moved)).q)
    if spec.startswith("dls_nullspace"):
        _numpy_oracle.PROJECTOR_COLUMN_ORDER = -1
        try:
            finals.append(oracle_solve(spec, problem).q)
        finally:
            _numpy_oracle.PROJECTOR_COLUMN_ORDER = 1
    return float(max(np.abs(q - oracle_q).max() for q in finals))


def max_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max())


def sampled_states(iterates: np.ndarray) -> np.ndarray:
    """Indices of ``N_STATES`` iterates spread over a solve, its first and last included."""
    return np.unique(np.linspace(0, len(iterates) - 1, N_STATES).round().astype(int))


@pytest.mark.slow
@pytest.mark.parametrize("spec", SPECS)
def test_compiled_solves_equal_the_oracle_where_it_reproduces_itself(spec, problems, capsys):
    assert OracleStack is not TaskStack
    chaotic = []
    method = parse_method_spec(spec).create()
    for problem in problems:
        compiled = method.solve(problem)
        oracle = oracle_solve(spec, problem)
        difference = max_difference(compiled.q, oracle.q)
        if difference <= TOLERANCE:
            assert (compiled.iterations, compiled.status) == (oracle.iterations, oracle.status), (
                problem.id
            )
            np.testing.assert_allclose(
                compiled.level_energy_trace, oracle.level_energy_trace, rtol=1e-9, atol=1e-12
            )
            continue
        own = oracle_sensitivity(spec, problem, oracle.q)
        assert own > TOLERANCE / 100, (
            f"{problem.id}: the compiled final q differs from the oracle's by {difference:.1e} "
            f"rad while the oracle reproduces itself to {own:.1e} under rounding changes"
        )
        chaotic.append(f"{problem.id} (|dq| {difference:.1e}, oracle's own {own:.1e})")
    if spec.startswith("spring"):
        assert not chaotic, chaotic
    assert len(chaotic) <= len(problems) // 4, chaotic
    with capsys.disabled():
        print(
            f"\n{spec}: {len(problems) - len(chaotic)} of {len(problems)} within 1e-10; "
            f"chaotic for the oracle itself, left out: {chaotic}"
        )


@pytest.mark.slow
@pytest.mark.parametrize("spec", SPECS)
def test_compiled_short_solves_equal_the_oracle_from_every_state(spec, problems, capsys):
    ill_conditioned = []
    compared = 0
    method = parse_method_spec(spec).create()
    for problem in problems:
        iterates = oracle_solve(spec, problem, record_iterates=True).info["iterates"]
        for k in sampled_states(iterates):
            short = dataclasses.replace(problem, q0=iterates[k], max_iter=SHORT_HORIZON)
            compiled, oracle = method.solve(short), oracle_solve(spec, short)
            compared += 1
            difference = max_difference(compiled.q, oracle.q)
            where = f"{problem.id} from q_{k}"
            if difference <= SHORT_TOLERANCE:
                assert (compiled.iterations, compiled.status) == (
                    oracle.iterations,
                    oracle.status,
                ), where
                continue
            own = oracle_sensitivity(spec, short, oracle.q)
            assert difference <= 100 * own, (where, difference, own)
            ill_conditioned.append(f"{where} (|dq| {difference:.1e}, oracle's own {own:.1e})")
    assert len(ill_conditioned) <= compared // 10, ill_conditioned
    with capsys.disabled():
        print(
            f"\n{spec}: {compared - len(ill_conditioned)} of {compared} short solves within "
            f"{SHORT_TOLERANCE:.0e}; ill-conditioned states: {ill_conditioned}"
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
