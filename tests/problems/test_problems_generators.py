"""Problem families: determinism, reachability by construction, certified conflicts."""

from __future__ import annotations

import numpy as np
import pytest

from ikbench.problems import (
    FAMILIES,
    ROBOTS,
    SHIPPED_ROBOTS,
    build_suite,
    evaluate,
    generate,
    get_family,
    get_robot,
)
from ikbench.problems.bounds import frame_distance_bound, frame_reach_bound
from ikbench.problems.family import CONFLICT_MARGIN
from ikbench.problems.sampling import random_configuration, sampling_bounds
from ikbench.problems.springs import spring_rules
from ikbench.problems.stopping import POSITION_TOL_MM

N = 2 * len(SHIPPED_ROBOTS)  # two problems per robot


def _arrays(problem):
    parts = [problem.q0]
    for t in problem.targets:
        parts.append(t.position)
        if t.rotation is not None:
            parts.append(t.rotation.ravel())
    return np.concatenate(parts)


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_gives_identical_problems(family):
    first, second = generate(family, N, seed=7), generate(family, N, seed=7)
    assert [p.id for p in first] == [p.id for p in second]
    assert [p.content_hash() for p in first] == [p.content_hash() for p in second]
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(_arrays(a), _arrays(b))


@pytest.mark.parametrize("family", FAMILIES)
def test_other_seed_gives_other_problems_and_count_does_not_matter(family):
    base = generate(family, N, seed=7)
    other = generate(family, N, seed=8)
    assert all(a.content_hash() != b.content_hash() for a, b in zip(base, other, strict=True))
    longer = generate(family, N + 3, seed=7)
    assert [p.content_hash() for p in longer[:N]] == [p.content_hash() for p in base]


def test_ids_are_unique_and_spread_over_every_robot():
    problems = [p for family in FAMILIES for p in generate(family, N, seed=0)]
    assert len({p.id for p in problems}) == len(problems)
    for family in FAMILIES:
        robots = {p.robot.name for p in problems if p.family == family}
        assert robots == set(get_family(family).robots)
        assert robots <= set(SHIPPED_ROBOTS)
    assert all(p.seed == 0 and p.family in p.tags for p in problems)


def test_suites_registered_with_default_counts():
    for family in FAMILIES:
        problems = build_suite(family, 3, 1)
        assert [p.family for p in problems] == [family] * 3 * len(get_family(family).robots)


def test_random_configurations_stay_within_limits():
    rng = np.random.default_rng(0)
    for name in SHIPPED_ROBOTS:
        robot = get_robot(name)
        lower, upper = sampling_bounds(robot)  # per degree of freedom (nv)
        bounds = robot.bounds
        lower, upper = lower[bounds.v_index], upper[bounds.v_index]
        assert np.all(lower >= bounds.lower) and np.all(upper <= bounds.upper)
        q = np.array([random_configuration(robot, rng) for _ in range(50)])
        assert all(robot.is_configuration(x) for x in q)
        values = q[:, bounds.q_index]
        assert np.all(values >= lower) and np.all(values <= upper), name


def _satisfiable_levels(problem):
    """Levels whose optimum the generator declares 0 (all their targets from q_a)."""
    return [lvl for lvl, v in enumerate(problem.reference_level_energy) if v == 0.0]


@pytest.mark.parametrize("family", FAMILIES)
def test_targets_from_the_witness_configuration_have_zero_error(family):
    checked = 0
    for problem in generate(family, N, seed=3):
        robot, index = problem.robot.name, int(problem.id.rsplit("/", 1)[1])
        q = get_family(family).witness(robot, index, problem.seed)
        evaluation = evaluate(problem, q)
        for i, target in enumerate(problem.targets):
            if target.level in _satisfiable_levels(problem):
                checked += 1
                assert evaluation.target_position_error[i] < 1e-9 * problem.robot.reach
                assert evaluation.target_orientation_error_deg[i] < 1e-8
        assert evaluation.limit_violation == 0.0
    if family in ("reachable", "singular-start"):
        assert checked == sum(len(p.targets) for p in generate(family, N, seed=3))


def test_reachable_rules_cover_all_levels_and_state_tolerances():
    for problem in generate("reachable", N, seed=0):
        rule = problem.stopping
        assert rule.levels == tuple(range(problem.n_levels))
        assert rule.energy_tol is None and rule.orientation_tol_deg == 0.01
        assert rule.position_tol * problem.robot.mm_per_unit == pytest.approx(POSITION_TOL_MM)
        assert problem.reference_level_energy == (0.0,) * problem.n_levels
        rules = spring_rules(problem.robot.reach)
        assert problem.damping == rules.delta
        for t in problem.targets:
            assert t.kf == rules.kf and t.km == (rules.km if t.rotation is not None else 0.0)


def test_conflicts_are_certified_by_the_distance_bound():
    for problem in generate("conflict", 3 * len(SHIPPED_ROBOTS), seed=11):
        assert problem.stopping.levels == (0,)
        model = problem.robot.model
        layout = get_family("conflict").layout(ROBOTS[problem.robot.name], problem.robot)
        for spec, target in zip(layout, problem.targets, strict=True):
            if spec.far_from is None:
                continue
            anchor = next(t for t in problem.targets if t.frame == spec.far_from and t.level == 0)
            gap = np.linalg.norm(target.position - anchor.position)
            bound = frame_distance_bound(model, spec.frame, spec.far_from)
            assert gap > bound + CONFLICT_MARGIN * problem.robot.reach


def test_distance_bound_holds_on_random_configurations():
    rng = np.random.default_rng(5)
    for name in SHIPPED_ROBOTS:
        robot = get_robot(name)
        frames = list(robot.frames)
        data = robot.model.createData()
        import pinocchio as pin

        for _ in range(30):
            q = random_configuration(robot, rng)
            pin.framesForwardKinematics(robot.model, data, q)
            for a in frames:
                pa = data.oMf[robot.frame_id(a)].translation
                assert np.linalg.norm(pa) <= frame_reach_bound(robot.model, a) + 1e-12
                for b in frames:
                    pb = data.oMf[robot.frame_id(b)].translation
                    bound = frame_distance_bound(robot.model, a, b)
                    assert np.linalg.norm(pa - pb) <= bound + 1e-12


def test_unreachable_targets_lie_beyond_the_reach_bound():
    for problem in generate("unreachable", N, seed=2):
        target = problem.targets[0]
        bound = frame_reach_bound(problem.robot.model, target.frame)
        assert np.linalg.norm(target.position) >= 1.1 * bound * (1 - 1e-12)
        assert problem.reference_level_energy == (None,) * problem.n_levels


def _smallest_singular_value(problem, q):
    """Singular values of the 6-D Jacobian of the robot's tool (position rows / L)."""
    import pinocchio as pin

    robot = problem.robot
    frame = robot.frame_id(ROBOTS[robot.name].roles.tool)
    J = pin.computeFrameJacobian(
        robot.model, robot.model.createData(), q, frame, pin.LOCAL_WORLD_ALIGNED
    )
    J = np.array(J)
    J[:3] /= robot.reach
    return np.linalg.svd(J, compute_uv=False)


def test_singular_start_is_singular():
    rng = np.random.default_rng(0)
    for problem in generate("singular-start", len(SHIPPED_ROBOTS), seed=0):
        assert np.array_equal(problem.q0, ROBOTS[problem.robot.name].singular_q0_rad)
        random_svs = [
            _smallest_singular_value(problem, random_configuration(problem.robot, rng))
            for _ in range(20)
        ]
        rank = max(int(np.sum(s > 1e-9 * s[0])) for s in random_svs)
        at_q0 = _smallest_singular_value(problem, problem.q0)[rank - 1]
        assert at_q0 < 1e-5, problem.id
        assert at_q0 < 1e-3 * min(s[rank - 1] for s in random_svs)
        assert evaluate(problem, problem.q0).limit_violation == 0.0


def test_multilevel_has_three_levels_mixing_target_kinds():
    for problem in generate("multilevel", N, seed=0):
        assert problem.n_levels == 3
        kinds = {t.rotation is None for t in problem.targets}
        assert kinds == {True, False}
        assert problem.stopping.levels == (0, 1)
        assert problem.reference_level_energy[:2] == (0.0, 0.0)
