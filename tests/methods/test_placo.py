"""placo in its own environment: forward kinematics against Pinocchio's, the paper tests,
the versions its rows record, a missing environment and a killed process as rows.

The tests that run placo skip, saying why, where its environment is not created
(``ikbench env create placo``); ``.ci/run`` creates it.
"""

from __future__ import annotations

import os
import signal

import numpy as np
import pinocchio as pin
import pytest

from ikbench.bench.run.batch import run
from ikbench.bench.run.job import Job
from ikbench.bench.run.rows import environment_columns
from ikbench.bench.run.solve import SOLVERS, solve_start
from ikbench.methods import parse_method_spec
from ikbench.methods.placo_ik import PLACO_ENV, Placo, PlacoSolver
from ikbench.problems import (
    ROBOTS,
    Problem,
    Status,
    StoppingRule,
    Target,
    get_robot,
    paper_problems,
)
from ikbench.problems.sampling import mid_configuration, random_configuration

FK_TOL = 1e-9  # m and rad
needs_env = pytest.mark.skipif(
    not PLACO_ENV.exists(), reason=f"placo environment not created ({PLACO_ENV.create_command})"
)


def _frames(name: str) -> list[str]:
    return list(ROBOTS[name].roles.frames)


def _structure_problem(robot_name: str, frames: list[str]) -> Problem:
    """A problem with one full-pose target on each of ``frames`` (for a prepared structure)."""
    robot = get_robot(robot_name)
    targets = tuple(
        Target(frame=f, position=np.zeros(3), rotation=np.eye(3), km=1.0) for f in frames
    )
    return Problem(
        id=f"fk/{robot_name}",
        robot=robot,
        targets=targets,
        q0=mid_configuration(robot),  # within the limits (the Panda's zero is not)
        stopping=StoppingRule(energy_tol=0.1),
        max_iter=10,
    )


@needs_env
@pytest.mark.parametrize("robot_name", sorted(ROBOTS))
def test_placo_forward_kinematics_agrees_with_pinocchio(robot_name) -> None:
    robot = get_robot(robot_name)
    frames = _frames(robot_name)
    solver = PlacoSolver(_structure_problem(robot_name, frames), Placo().params)
    data = robot.model.createData()
    rng = np.random.default_rng(5)
    metres = robot.mm_per_unit / 1000.0
    for _ in range(4):
        q = random_configuration(robot, rng)
        got = solver.structure.call("forward_kinematics", q)
        pin.framesForwardKinematics(robot.model, data, q)
        for frame, pose in zip(frames, got, strict=True):
            expected = data.oMf[robot.frame_id(frame)]
            np.testing.assert_allclose(
                pose[:3, 3], expected.translation * metres, atol=FK_TOL, rtol=0
            )
            np.testing.assert_allclose(pose[:3, :3], expected.rotation, atol=FK_TOL, rtol=0)


@needs_env
def test_paper_tests_verified_with_strict_levels_and_iterations() -> None:
    solves = run(paper_problems()[:4], [parse_method_spec("placo")], quiet=True)
    assert [s.row["problem_id"] for s in solves] == [f"paper/test{i}" for i in range(1, 5)]
    for solve in solves:
        assert solve.row["verified"], solve.row["message"]
        assert solve.row["iterations"] > 0
        assert solve.row["solver_split"] == "prepared"


@needs_env
def test_rows_record_the_placo_environment_versions() -> None:
    versions = environment_columns(parse_method_spec("placo"))
    recorded = next(v for v in versions.values() if isinstance(v, dict))
    for distribution in PLACO_ENV.pinned:
        assert recorded[f"placo-env:{distribution}"] == PLACO_ENV.version(distribution)
        assert recorded[f"placo-env:{distribution}"] != "not installed"
    assert recorded["placo-env:python"] == PLACO_ENV.python_version()


@needs_env
def test_killed_placo_process_gives_an_error_row_and_the_run_goes_on() -> None:
    SOLVERS.clear()
    problems = paper_problems()[:2]
    variant = parse_method_spec("placo")
    first = solve_start(Job(problems[0], variant))
    assert first.row["verified"]
    from ikbench.methods.framework.foreign_env import foreign_process

    os.kill(foreign_process(PLACO_ENV).pid, signal.SIGKILL)
    killed = solve_start(Job(problems[1], variant))
    assert killed.row["status"] == Status.ERROR
    assert "process died" in killed.row["message"] and "placo" in killed.row["message"]
    again = solve_start(Job(problems[1], variant))
    assert again.row["verified"], again.row["message"]


def test_missing_environment_gives_not_applicable_rows_naming_the_command(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.setenv("IKBENCH_ENVIRONMENTS", str(tmp_path))
    solves = run(paper_problems()[:2], [parse_method_spec("placo")], quiet=True)
    for solve in solves:
        assert solve.row["status"] == Status.NOT_APPLICABLE
        assert "ikbench env create placo" in solve.row["message"]
