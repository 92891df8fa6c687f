"""Robots pickle once and restore once per process: jobs sent to workers share them."""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

from ikbench.problems import build_suite, get_robot


def test_problems_of_one_robot_restore_to_one_robot_with_identical_content() -> None:
    problems = build_suite("pose", count=3, robots=["panda"])
    restored = [pickle.loads(pickle.dumps(problem)) for problem in problems]
    assert restored[0].robot is restored[1].robot is restored[2].robot
    for before, after in zip(problems, restored, strict=True):
        assert after.content_hash() == before.content_hash()
        np.testing.assert_array_equal(after.robot.upper_limits, before.robot.upper_limits)


@pytest.mark.slow
def test_a_robot_pickled_here_is_restored_in_a_fresh_process() -> None:
    problem = build_suite("pose", count=1, robots=["ur5"])[0]
    script = (
        "import pickle, sys; p = pickle.loads(sys.stdin.buffer.read()); "
        "print(p.content_hash(), p.robot.nq, p.robot.wrap_joints == p.robot.full_turn_joints)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], input=pickle.dumps(problem), capture_output=True, check=True
    )
    assert out.stdout.decode().split() == [problem.content_hash(), "6", "True"]


def test_distinct_robots_stay_distinct() -> None:
    panda, ur5 = get_robot("panda"), get_robot("ur5")
    a, b = pickle.loads(pickle.dumps(panda)), pickle.loads(pickle.dumps(ur5))
    assert a is not b and a.name == "panda" and b.name == "ur5"
