"""ikbench.prepare: a method prepared for a robot's frames, called with target poses and q0."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ikbench
from ikbench.methods import parse_method_spec
from ikbench.problems import ProblemDefinitionError, build_suite


@pytest.fixture(scope="module")
def pose_problems() -> list:
    return build_suite("pose", count=6, robots=["panda"])


def _prepared(spec: str, problem) -> ikbench.Solver:
    frames = [t.frame for t in problem.targets]
    return ikbench.prepare(spec, "panda", frames=frames, stopping=problem.stopping, max_iter=100)


@pytest.mark.parametrize("spec", ["spring_zeta", "multiplier:alpha=0.4", "dls_nullspace"])
def test_prepare_answers_as_the_method_solves_the_problem(spec: str, pose_problems) -> None:
    solver, method = _prepared(spec, pose_problems[0]), parse_method_spec(spec).create()
    for problem in pose_problems:
        target = problem.targets[0]
        result = solver.solve([(target.position, target.rotation)], problem.q0)
        expected = method.solve(problem)
        np.testing.assert_array_equal(result.q, expected.q)
        assert (result.iterations, result.status) == (expected.iterations, expected.status)
        assert result.level_energy_trace.shape == (0, 1)  # traces off by default


def test_a_per_solve_method_is_prepared_through_the_same_api(pose_problems) -> None:
    problem = pose_problems[0]
    solver = _prepared("spring_zeta", problem)
    solver.prepared = ikbench.methods.framework.prepared.PerSolve(
        parse_method_spec("spring_zeta").create()
    )
    target = problem.targets[0]
    result = solver.solve([(target.position, target.rotation)], problem.q0)
    expected = parse_method_spec("spring_zeta").create().solve(problem)
    np.testing.assert_array_equal(result.q, expected.q)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda s, p: s.solve([], p.q0), "targets"),
        (lambda s, p: s.solve([(np.zeros(3), np.eye(3))], np.zeros(3)), "q0"),
        (lambda s, p: s.solve([(np.zeros(2), np.eye(3))], p.q0), r"targets\[0\] position"),
        (lambda s, p: s.solve([np.zeros(3)], p.q0), r"targets\[0\] rotation"),
        (lambda s, p: s.solve([(np.zeros(3), np.eye(2))], p.q0), r"targets\[0\] rotation"),
        (
            lambda s, p: s.solve([(np.array([np.nan, 0, 0]), np.eye(3))], p.q0),
            "position: must be fin",
        ),
        (lambda s, p: s.solve([(np.zeros(3), np.ones((3, 3)))], p.q0), "rotation: must be a rot"),
        (lambda s, p: s.solve([(np.zeros(3), -np.eye(3))], p.q0), r"rotation: .*det = -1"),
        (
            lambda s, p: s.solve([(np.zeros(3), np.full((3, 3), np.inf))], p.q0),
            "rotation: must be f",
        ),
        (lambda s, p: s.solve([(np.zeros(3), np.eye(3))], p.q0 + np.inf), "q0: must be finite"),
        (lambda s, p: s.solve([(np.zeros(3), np.eye(3))], p.q0, max_iter=-1), "max_iter: must be"),
        (lambda s, p: s.solve([(np.zeros(3), np.eye(3))], p.q0, max_iter=2.5), "max_iter: must be"),
        (lambda s, p: s.solve(None, p.q0), "targets: must be a list of poses"),
        (lambda s, p: s.solve([(np.zeros(3), np.eye(3))], "abc"), "q0: must be numeric"),
        (lambda s, p: s.solve([(["x", 0, 0], np.eye(3))], p.q0), r"\] position: must be numeric"),
        (lambda s, p: s.solve(list(p.targets), p.q0), r"targets\[0\]: is a Target; give its"),
    ],
)
@pytest.mark.parametrize("spec", ["spring_zeta", "mink"])  # compiled, and through a Problem
def test_bad_queries_name_the_field(call, field: str, spec: str, pose_problems) -> None:
    solver = _prepared(spec, pose_problems[0])
    with pytest.raises(ProblemDefinitionError, match=field):
        call(solver, pose_problems[0])


@pytest.mark.parametrize("spec", ["spring_zeta", "mink"])
def test_a_pose_given_as_a_list_answers_as_the_pair(spec: str, pose_problems) -> None:
    problem = pose_problems[1]
    solver, target = _prepared(spec, problem), problem.targets[0]
    as_pair = solver.solve([(target.position, target.rotation)], problem.q0)
    as_list = solver.solve([[target.position.tolist(), target.rotation.tolist()]], problem.q0)
    np.testing.assert_array_equal(as_list.q, as_pair.q)


def test_a_q0_off_the_manifold_is_refused_before_the_compiled_loop() -> None:
    robot = ikbench.problems.get_robot("g1-floating")
    solver = ikbench.prepare("spring_zeta", robot, frames=[robot.frames[0]], position_only=[True])
    q0 = pin.neutral(robot.model)
    assert solver.solve([np.zeros(3)], q0, max_iter=2).iterations <= 2  # a configuration
    q0[3:7] = [0.0, 0.0, 0.0, 2.0]  # the floating base's quaternion, not of unit norm
    with pytest.raises(ProblemDefinitionError, match="q0: must be a configuration"):
        solver.solve([np.zeros(3)], q0)


def test_bad_preparations_name_what_is_wrong() -> None:
    with pytest.raises(ProblemDefinitionError, match="frame"):
        ikbench.prepare("spring_zeta", "panda", frames=["no_such_frame"])
    with pytest.raises(ProblemDefinitionError, match="levels"):
        ikbench.prepare("spring_zeta", "panda", frames=["panda_hand_tcp"], levels=[0, 1])
    with pytest.raises(KeyError, match="no_such_method"):
        ikbench.prepare("no_such_method", "panda", frames=["panda_hand_tcp"])


def test_a_structure_outside_the_methods_capabilities_is_refused_when_prepared() -> None:
    frames = ["panda_hand_tcp", "panda_link4"]
    with pytest.raises(ikbench.MethodNotApplicableError, match=r"rtb_lm.*frame"):
        ikbench.prepare("rtb_lm", "panda", frames=frames)
    assert ikbench.prepare("spring_zeta", "panda", frames=frames).split == "prepared"
    assert ikbench.prepare("rtb_lm", "panda", frames=frames[:1]).split == "prepared"


def test_a_method_without_prepare_structure_is_prepared_per_solve(pose_problems) -> None:
    import prepared_methods

    prepared_methods.register()
    target = pose_problems[0].targets[0]
    solver = ikbench.prepare("test_counts_begins", "panda", frames=[target.frame])
    assert solver.split == "per-solve"
    result = solver.solve([(target.position, target.rotation)], pose_problems[0].q0)
    np.testing.assert_array_equal(result.q, pose_problems[0].q0)


def test_traces_asked_for_when_prepared_are_kept(pose_problems) -> None:
    problem = pose_problems[0]
    target = problem.targets[0]
    solver = ikbench.prepare("spring_zeta", "panda", frames=[target.frame], traces=True)
    result = solver.solve([(target.position, target.rotation)], problem.q0)
    assert result.level_energy_trace.shape == (result.iterations + 1, 1)


def test_a_batch_is_checked_before_any_query_is_solved(pose_problems, monkeypatch) -> None:
    solver = _prepared("spring_zeta", pose_problems[0])
    good = [([(p.targets[0].position, p.targets[0].rotation)], p.q0) for p in pose_problems]
    answered = []
    answer = solver._answer
    monkeypatch.setattr(solver, "_answer", lambda query: answered.append(1) or answer(query))
    bad = [*good[:3], ([(np.zeros(3), np.ones((3, 3)))], pose_problems[0].q0), *good[3:]]
    with pytest.raises(ProblemDefinitionError, match=r"queries\[3\] targets\[0\] rotation"):
        solver.solve_many(bad)
    with pytest.raises(ProblemDefinitionError, match=r"queries\[1\]: must be a pair"):
        solver.solve_many([good[0], 5])
    with pytest.raises(ProblemDefinitionError, match=r"queries\[0\] q0: must be numeric"):
        solver.solve_many([(good[0][0], "abc")])
    assert answered == []  # nothing was solved, so no answer was thrown away
    assert [r.q.tolist() for r in solver.solve_many(good)] == [
        solver.solve(*query).q.tolist() for query in good
    ]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"robot": 5}, "robot: must be a Robot"),
        ({"frames": "panda_hand_tcp"}, "frames: must be a list of frame names"),
    ],
)
def test_a_robot_or_frames_of_the_wrong_kind_are_named(kwargs, field: str) -> None:
    arguments = {"method": "spring_zeta", "robot": "panda", "frames": ["panda_hand_tcp"]}
    with pytest.raises(ProblemDefinitionError, match=field):
        ikbench.prepare(**{**arguments, **kwargs})


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"levels": [0.5]}, r"levels\[0\]: must be an integer >= 0"),  # was truncated to 0
        ({"levels": ["1"]}, r"levels\[0\]: must be an integer >= 0"),
        ({"levels": [True]}, r"levels\[0\]: must be an integer >= 0"),
        ({"levels": [-1]}, r"levels\[0\]: must be an integer >= 0"),
        ({"levels": "0"}, "levels: must be a list with one entry per frame"),
        ({"position_only": ["no"]}, r"position_only\[0\]: must be a bool"),  # was truthy
        ({"position_only": [1]}, r"position_only\[0\]: must be a bool"),
        ({"position_only": "yes"}, "position_only: must be a list with one entry per frame"),
        ({"position_only": {"panda_hand_tcp": True}}, "position_only: must be a list"),
    ],
)
def test_levels_and_position_only_are_checked_entry_by_entry(kwargs, field: str) -> None:
    with pytest.raises(ProblemDefinitionError, match=field):
        ikbench.prepare("spring_zeta", "panda", frames=["panda_hand_tcp"], **kwargs)


def test_numpy_levels_and_flags_are_taken_as_python_ones() -> None:
    solver = ikbench.prepare(
        "spring_zeta",
        "panda",
        frames=["panda_hand_tcp", "panda_link4"],
        levels=np.array([0, 1]),
        position_only=np.array([False, True]),
    )
    assert [t.level for t in solver.problem.targets] == [0, 1]
    assert [t.rotation is None for t in solver.problem.targets] == [False, True]


def test_poses_given_as_a_mapping_are_refused_with_the_frame_order() -> None:
    solver = ikbench.prepare("spring_zeta", "panda", frames=["panda_hand_tcp"])
    q0 = solver.problem.q0
    with pytest.raises(ProblemDefinitionError, match=r"targets: .*\['panda_hand_tcp'\].*dict"):
        solver.solve({"panda_hand_tcp": (np.zeros(3), np.eye(3))}, q0)  # type: ignore[arg-type]


@pytest.mark.parametrize("spec", ["spring_zeta", "mink"])
def test_a_q0_outside_the_joint_limits_is_refused_for_every_method(spec: str) -> None:
    solver = ikbench.prepare(spec, "panda", frames=["panda_hand_tcp"])  # its zero is outside
    q0 = np.array(solver.problem.q0)
    assert not solver.problem.robot.limit_fault(q0)  # prepared from within the limits
    q0[1] = -3.0
    with pytest.raises(ProblemDefinitionError, match=r"q0: entry 1 \(joint 'panda_joint2'\)"):
        solver.solve([(np.array([0.4, 0.1, 0.5]), np.eye(3))], q0)
