"""LastStructure: the value last kept, found again only for the same robot object and an
equal structure."""

from __future__ import annotations

import dataclasses
import gc
import weakref

from _factories import two_level_problem

from ikbench.problems import StoppingRule, get_robot
from ikbench.problems.structure_memo import LastStructure


def test_the_last_value_is_found_for_every_problem_of_its_structure_and_robot() -> None:
    memo: LastStructure[str] = LastStructure()
    first, second = two_level_problem(1), two_level_problem(2)
    assert first.structure == second.structure and first.structure is not second.structure
    assert memo.get(first) is None
    assert memo.keep(first, "kept") == "kept"
    assert memo.get(second) == "kept"  # another problem, the same structure


def test_another_structure_or_robot_object_is_not_the_last_one() -> None:
    memo: LastStructure[str] = LastStructure()
    problem = two_level_problem(1)
    memo.keep(problem, "kept")
    other_rule = dataclasses.replace(problem, stopping=StoppingRule(energy_tol=0.1, levels=(0, 1)))
    assert memo.get(other_rule) is None
    built_alike = dataclasses.replace(problem, robot=dataclasses.replace(problem.robot))
    assert built_alike.robot is not problem.robot
    assert built_alike.structure == problem.structure
    assert memo.get(built_alike) is None  # the caches it stands for are per robot object


def test_it_holds_its_robot_weakly() -> None:
    memo: LastStructure[str] = LastStructure()
    robot = dataclasses.replace(get_robot("paper9"))
    problem = dataclasses.replace(two_level_problem(1), robot=robot)
    memo.keep(problem, "kept")
    robot_ref = weakref.ref(robot)
    del problem, robot
    gc.collect()
    assert robot_ref() is None  # the memo did not keep it alive
