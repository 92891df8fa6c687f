"""Problem files: exact round trip of built-in suites, and a named error for every bad input."""

from __future__ import annotations

import copy
import json

import numpy as np
import pinocchio as pin
import pytest
import yaml

from ikbench.bench.cli import main
from ikbench.problems import (
    DEFAULT_SUITES,
    ROBOTS,
    build_suite,
    dump_problems,
    example_robot_urdf,
    load_problems,
)
from ikbench.problems.files import ProblemFileError
from ikbench.problems.springs import spring_rules


def _same(a, b):
    assert a.id == b.id and a.content_hash() == b.content_hash()
    assert a.robot is b.robot
    assert np.array_equal(a.q0, b.q0)
    assert (a.family, a.tags, a.seed, a.description) == (b.family, b.tags, b.seed, b.description)
    assert a.reference_level_energy == b.reference_level_energy
    assert (a.stopping, a.max_iter, a.damping) == (b.stopping, b.max_iter, b.damping)
    for ta, tb in zip(a.targets, b.targets, strict=True):
        assert (ta.frame, ta.level, ta.kf, ta.km, ta.name) == (
            tb.frame,
            tb.level,
            tb.kf,
            tb.km,
            tb.name,
        )
        assert np.array_equal(ta.position, tb.position)
        assert (ta.rotation is None) == (tb.rotation is None)
        if ta.rotation is not None:
            assert np.array_equal(ta.rotation, tb.rotation)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_default_suites_round_trip_exactly(tmp_path, suffix):
    problems = [p for suite in DEFAULT_SUITES for p in build_suite(suite, 1, 3)]
    back = load_problems(dump_problems(problems, tmp_path / f"set{suffix}"))
    assert len(back) == len(problems)
    for a, b in zip(problems, back, strict=True):
        _same(a, b)


def test_cli_export_then_load_gives_identical_problems(tmp_path):
    out = tmp_path / "conflict.yaml"
    assert (
        main(["export", "--suite", "conflict", "--count", "4", "--seed", "9", "--out", str(out)])
        == 0
    )
    for a, b in zip(build_suite("conflict", 4, 9), load_problems(out), strict=True):
        _same(a, b)


def _base(tmp_path):
    robots = ("paper9", "paper9-planar")
    path = dump_problems(build_suite("multilevel", 1, 0, robots), tmp_path / "base.yaml")
    return yaml.safe_load(path.read_text())


def _target(d, i=0):
    return d["problems"][1]["targets"][i]


BAD_CASES = {
    "unknown robot": (lambda d: d["problems"][1]["robot"].update(name="r2d2"), "robot.name"),
    "unknown frame": (lambda d: _target(d).update(frame="nose"), "targets[0].frame"),
    "missing field": (lambda d: d["problems"][1].pop("stopping"), "stopping"),
    "wrong vector length": (
        lambda d: _target(d).update(position=[1.0, 2.0]),
        "targets[0].position",
    ),
    "wrong q0 length": (lambda d: d["problems"][1].update(q0=[0.0, 0.0]), "q0"),
    "NaN": (
        lambda d: _target(d)["position"].__setitem__(1, float("nan")),
        "targets[0].position[1]",
    ),
    "inf": (lambda d: d["problems"][1]["q0"].__setitem__(0, float("inf")), "q0[0]"),
    "non-orthonormal rotation": (
        lambda d: _target(d, 2).__setitem__("rotation", [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]),
        "targets[2].rotation",
    ),
    "non-unit quaternion": (
        lambda d: (
            _target(d, 2).pop("rotation"),
            _target(d, 2).update(quaternion=[0, 0, 0.5, 0.5]),
        ),
        "targets[2].quaternion",
    ),
    "negative spring": (lambda d: _target(d, 1).update(kf=-2.0), "targets[1].kf"),
    "non-contiguous levels": (lambda d: _target(d, 2).update(level=5), "targets"),
    "stopping level beyond": (
        lambda d: d["problems"][1]["stopping"].update(levels=[4]),
        "stopping.levels",
    ),
    "unknown field": (lambda d: _target(d).update(colour="red"), "targets[0].colour"),
    "wrong unit": (
        lambda d: d["problems"][1]["robot"].update(length_unit="m"),
        "robot.length_unit",
    ),
    "missing urdf": (lambda d: d["problems"][1].update(robot={"urdf": "nope.urdf"}), "robot.urdf"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_file_error_names_file_problem_and_field(tmp_path, case):
    document = _base(tmp_path)
    mutate, field = BAD_CASES[case]
    mutate(document)
    pid = document["problems"][1]["id"]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ProblemFileError) as info:
        load_problems(path)
    error = info.value
    assert error.field == field
    assert [i.field for i in error.issues] == [field]
    text = str(error)
    assert str(path) in text and repr(pid) in text and f"field {field}:" in text


def test_every_error_of_a_file_is_reported(tmp_path):
    document = _base(tmp_path)
    document["problems"][0]["targets"][0]["frame"] = "nose"
    document["problems"][1]["q0"] = [0.0]
    path = tmp_path / "two.json"
    path.write_text(json.dumps(document))
    with pytest.raises(ProblemFileError) as info:
        load_problems(path)
    assert [(i.problem.split()[0], i.field) for i in info.value.issues] == [
        (repr(document["problems"][0]["id"]), "targets[0].frame"),
        (repr(document["problems"][1]["id"]), "q0"),
    ]


def test_every_error_of_one_problem_is_reported(tmp_path):
    """Once its robot is known, a problem's unit, frames and q0 are all checked (a file
    is not mended one error at a time)."""
    document = _base(tmp_path)
    problem = document["problems"][1]
    problem["robot"]["length_unit"] = "m"  # paper9-planar is in mm
    problem["targets"][0]["frame"] = "nose"
    problem["targets"][2]["frame"] = "ear"
    problem["q0"] = [0.0]
    path = tmp_path / "many.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ProblemFileError) as info:
        load_problems(path)
    assert [i.field for i in info.value.issues] == [
        "robot.length_unit",
        "targets[0].frame",
        "targets[2].frame",
        "q0",
    ]


def test_nothing_runs_from_a_file_that_failed_validation(tmp_path, capsys):
    document = _base(tmp_path)
    document["problems"][1]["targets"][0]["kf"] = -1.0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(document))
    out = tmp_path / "out"
    code = main(["run", "--problems", str(path), "--out", str(out), "--quiet", "--no-reference"])
    assert code == 2
    assert "targets[0].kf" in capsys.readouterr().err
    assert not (out / "results.csv").exists()


def test_handwritten_file_with_quaternion_paper_springs_and_urdf(tmp_path):
    spec = ROBOTS["ur5"]
    quaternion = [
        0.0,
        0.0,
        float(np.sin(np.pi / 8)),
        float(np.cos(np.pi / 8)),
    ]  # [x, y, z, w]: 45 deg about z
    document = {
        "format": "ikbench-problems",
        "version": 1,
        "problems": [
            {
                "id": "mine/ur5-quat",
                "robot": {"urdf": str(example_robot_urdf(spec.urdf)), "name": "my-ur5"},
                "q0": [0.1] * 6,
                "springs": "paper",
                "targets": [
                    {
                        "frame": "tool0",
                        "level": 0,
                        "position": [0.4, 0.1, 0.3],
                        "quaternion": quaternion,
                    },
                    {"frame": "forearm_link", "level": 1, "position": [0.0, 0.1, 0.5]},
                ],
                "stopping": {"position_tol": 1e-4, "orientation_tol_deg": 0.01, "levels": [0]},
                "max_iter": 50,
            }
        ],
    }
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(document))
    (problem,) = load_problems(path)
    expected = pin.Quaternion(quaternion[3], *quaternion[:3]).toRotationMatrix()
    assert np.allclose(problem.targets[0].rotation, expected)
    assert np.allclose(
        expected[:2, :2], [[np.sqrt(0.5), -np.sqrt(0.5)], [np.sqrt(0.5), np.sqrt(0.5)]]
    )
    rules = spring_rules(problem.robot.reach)
    assert (problem.targets[0].kf, problem.targets[0].km) == (rules.kf, rules.km)
    assert (problem.targets[1].kf, problem.targets[1].km) == (rules.kf, 0.0)
    assert problem.damping == rules.delta and problem.robot.nq == 6
    again = load_problems(dump_problems([problem], tmp_path / "again.json"))[0]
    assert again.content_hash() == problem.content_hash()
    out = tmp_path / "out"
    assert (
        main(
            [
                "run",
                "--problems",
                str(path),
                "--out",
                str(out),
                "--quiet",
                "--no-reference",
                "--method",
                "spring_zeta",
                "--no-report",
            ]
        )
        == 0
    )
    assert (out / "results.csv").exists()


def test_base_document_is_valid(tmp_path):
    document = copy.deepcopy(_base(tmp_path))
    path = tmp_path / "ok.yaml"
    path.write_text(yaml.safe_dump(document))
    assert len(load_problems(path)) == 2


def test_a_file_error_survives_pickling_for_worker_processes(tmp_path):
    import pickle

    document = _base(tmp_path)
    document["problems"][1]["q0"] = [0.0]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ProblemFileError) as info:
        load_problems(path)
    again = pickle.loads(pickle.dumps(info.value))
    assert (str(again), again.field, again.issues) == (
        str(info.value),
        info.value.field,
        info.value.issues,
    )


def test_a_start_outside_the_joint_limits_is_named_in_the_file(tmp_path):
    path = dump_problems(build_suite("pose", 1, 0, ("panda",)), tmp_path / "panda.yaml")
    document = yaml.safe_load(path.read_text())
    document["problems"][0]["q0"][3] = 0.0  # the Panda's joint 4 lies in [-3.07, -0.07]
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ProblemFileError) as info:
        load_problems(path)
    assert [issue.field for issue in info.value.issues] == ["q0"]
    assert "entry 3 (joint 'panda_joint4') = 0 is outside its limits" in str(info.value)
