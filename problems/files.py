"""Reading and writing problem files (format in :mod:`problems.schema`, docs/problems.md).

:func:`load_problems` validates the whole file before returning anything: first the
structure (pydantic), then what needs the robot (robot name or URDF, frames, q0 length).
Every error found is reported at once, each naming the file, the problem and the field;
no problem of a file with an error is returned, so nothing is run from it.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml
from pydantic import ValidationError

from ikbench.problems.catalog import ROBOTS, get_robot
from ikbench.problems.exceptions import ProblemDefinitionError, UnknownRobotError
from ikbench.problems.problem import Problem
from ikbench.problems.robot import ExtraFrame, Robot
from ikbench.problems.schema import FORMAT_NAME, FORMAT_VERSION, ProblemFile, ProblemSpec, RobotSpec
from ikbench.problems.springs import spring_rules
from ikbench.problems.stopping import StoppingRule
from ikbench.problems.target import Target

_FIELD_IN_MESSAGE = re.compile(r"^(?:Value error, )?([A-Za-z_][\w.\[\]]*): (.*)$", re.S)


@dataclass(frozen=True)
class FileIssue:
    """One validation error: which problem (id or ``problems[i]``), which field, what."""

    problem: str
    field: str
    message: str


class ProblemFileError(ProblemDefinitionError):
    """A problem file failed validation; ``issues`` lists every error found.

    Attributes:
        path: The file.
        issues: All errors, each naming problem and field.
    """

    def __init__(self, path: Path | str, issues: Sequence[FileIssue]) -> None:
        self.path = Path(path)
        self.issues = tuple(issues)
        lines = [
            f"{self.path}: problem {i.problem}: field {i.field or '(file)'}: {i.message}"
            for i in self.issues
        ]
        header = f"{len(self.issues)} error(s) in problem file {self.path}"
        ValueError.__init__(self, header + "\n  " + "\n  ".join(lines))
        self.field = self.issues[0].field if self.issues else ""
        self.message = str(self.args[0])

    def __str__(self) -> str:
        return str(self.args[0])

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.issues), self.__dict__)


def _dotted(loc: Sequence[str | int]) -> str:
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _problem_label(raw: Any, index: int) -> str:
    problems = raw.get("problems") if isinstance(raw, dict) else None
    entry = problems[index] if isinstance(problems, list) and index < len(problems) else None
    pid = entry.get("id") if isinstance(entry, dict) else None
    return f"{pid!r} (problems[{index}])" if isinstance(pid, str) else f"problems[{index}]"


def _structure_issues(error: ValidationError, raw: Any) -> list[FileIssue]:
    issues = []
    for item in error.errors():
        loc = list(item["loc"])
        message = item["msg"]
        if len(loc) >= 2 and loc[0] == "problems" and isinstance(loc[1], int):
            problem, field = _problem_label(raw, loc[1]), _dotted(loc[2:])
        else:
            problem, field = "-", _dotted(loc)
        match = _FIELD_IN_MESSAGE.match(message)
        if match:  # model-level validators name the field in the message
            inner, message = match.groups()
            field = f"{field}.{inner}" if field else inner
        elif message.startswith("Value error, "):
            message = message[len("Value error, ") :]
        if item["type"] == "missing":
            message = "required field is missing"
        issues.append(FileIssue(problem, field, message))
    return issues


def read_raw(path: Path) -> Any:
    """The parsed YAML or JSON document (by extension; YAML otherwise)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemFileError(path, [FileIssue("-", "", f"cannot read: {exc}")]) from None
    except UnicodeDecodeError as exc:
        message = f"not a text file in UTF-8 ({exc.reason} at byte {exc.start})"
        raise ProblemFileError(path, [FileIssue("-", "", message)]) from None
    try:
        return json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (ValueError, yaml.YAMLError) as exc:
        raise ProblemFileError(path, [FileIssue("-", "", f"not valid YAML/JSON: {exc}")]) from None


def _wrap_joints(
    spec: RobotSpec, joint_names: Sequence[str], default: Sequence[str] = ()
) -> tuple[str, ...]:
    """The joints that wrap: ``default`` (a built-in robot's), with the file's policy on top
    (``wrap`` adds a joint, ``clamp`` removes one)."""
    unknown = [j for j in spec.limit_policy if j not in joint_names]
    if unknown:
        raise ProblemDefinitionError(
            "robot.limit_policy", f"unknown joints {unknown}; joints: {', '.join(joint_names)}"
        )
    policy = dict.fromkeys(default, "wrap") | dict(spec.limit_policy)
    return tuple(j for j in joint_names if policy.get(j) == "wrap")


def _extra_frame(spec: Any) -> ExtraFrame:
    rotation = _rotation(spec)
    return ExtraFrame(
        spec.name,
        spec.parent,
        tuple(spec.translation),
        None if rotation is None else tuple(map(tuple, rotation.tolist())),
    )


def _urdf_robot(spec: RobotSpec, base: Path, cache: dict[tuple[str, str], Robot]) -> Robot:
    assert spec.urdf is not None  # the caller checked: a file robot, not a built-in one
    path = (base / spec.urdf).resolve()
    key = (str(path), spec.model_dump_json(exclude={"urdf"}))
    if key not in cache:
        robot = Robot.from_urdf(
            path,
            name=spec.name,
            frames=spec.frames,
            length_unit=spec.length_unit or "m",
            reach=spec.reach,
            locked_joints=spec.locked_joints,
            extra_frames=[_extra_frame(f) for f in spec.extra_frames],
        )
        cache[key] = dataclasses.replace(robot, wrap_joints=_wrap_joints(spec, robot.joint_names))
    return cache[key]


def _robot(spec: RobotSpec, base: Path, cache: dict) -> Robot:
    if spec.urdf is not None:
        try:
            return _urdf_robot(spec, base, cache)
        except ProblemDefinitionError:
            raise
        except Exception as exc:  # Pinocchio raises plain exceptions
            raise ProblemDefinitionError("robot.urdf", f"cannot load {spec.urdf}: {exc}") from None
    try:
        robot = get_robot(spec.name)
    except UnknownRobotError as exc:
        raise ProblemDefinitionError("robot.name", str(exc)) from None
    if not spec.limit_policy:
        return robot
    key = (spec.name, tuple(sorted(spec.limit_policy.items())))
    if key not in cache:
        wrap = _wrap_joints(spec, robot.joint_names, robot.wrap_joints)
        cache[key] = (
            robot if wrap == robot.wrap_joints else dataclasses.replace(robot, wrap_joints=wrap)
        )
    return cache[key]


def _rotation(target: Any) -> np.ndarray | None:
    if target.rotation is not None:
        return np.array(target.rotation, dtype=float)
    if target.quaternion is not None:
        x, y, z, w = target.quaternion
        return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return None


class _Faults(Exception):
    """Every error :func:`_build` found in one problem once its robot was known."""

    def __init__(self, faults: list[ProblemDefinitionError]) -> None:
        super().__init__(faults)
        self.faults = faults


def _robot_faults(spec: ProblemSpec, robot: Robot) -> list[ProblemDefinitionError]:
    """What the problem gets wrong about its robot: the unit, each target's frame, q0's
    length (all of them, not the first alone)."""
    faults = []
    unit = spec.robot.length_unit
    if spec.robot.urdf is None and unit is not None and unit != robot.length_unit:
        faults.append(
            ProblemDefinitionError(
                "robot.length_unit",
                f"robot {robot.name!r} is in {robot.length_unit}, the file says {unit}",
            )
        )
    for i, target in enumerate(spec.targets):
        try:
            robot.frame_id(target.frame, f"targets[{i}].frame")
        except ProblemDefinitionError as exc:
            faults.append(exc)
    if len(spec.q0) != robot.nq:
        faults.append(
            ProblemDefinitionError(
                "q0", f"robot {robot.name!r} has {robot.nq} joints, got {len(spec.q0)} values"
            )
        )
    return faults


def _build(spec: ProblemSpec, base: Path, cache: dict) -> Problem:
    """The problem of ``spec``. Raises ProblemDefinitionError when its robot cannot be had,
    else :class:`_Faults` with every error found before the problem is made."""
    robot = _robot(spec.robot, base, cache)
    faults = _robot_faults(spec, robot)
    rules = spring_rules(robot.reach)
    targets = []
    for i, t in enumerate(spec.targets):
        rotation = _rotation(t)
        paper = spec.springs == "paper"
        kf = rules.kf if paper else t.kf
        assert kf is not None  # the schema requires kf unless springs is 'paper'
        km = (rules.km if rotation is not None else 0.0) if paper else (t.km or 0.0)
        try:
            targets.append(Target(t.frame, np.array(t.position), rotation, kf, km, t.level, t.name))
        except ProblemDefinitionError as exc:
            field = f"targets[{i}].{exc.field.split('.')[-1]}"
            faults.append(ProblemDefinitionError(field, exc.message))
    if faults:
        raise _Faults(faults)
    s = spec.stopping
    return Problem(
        id=spec.id,
        robot=robot,
        targets=tuple(targets),
        q0=np.array(spec.q0, dtype=float),
        stopping=StoppingRule(s.energy_tol, s.position_tol, s.orientation_tol_deg, tuple(s.levels)),
        max_iter=spec.max_iter,
        damping=spec.damping if spec.damping is not None else rules.delta,
        family=spec.family,
        tags=tuple(spec.tags),
        seed=spec.seed,
        reference_level_energy=(
            tuple(spec.reference_level_energy) if spec.reference_level_energy is not None else None
        ),
        description=spec.description,
    )


def _field_of(exc: ProblemDefinitionError) -> str:
    field = exc.field
    return field.split(": ", 1)[1] if field.startswith("problem ") and ": " in field else field


def load_problems(path: str | Path) -> list[Problem]:
    """Every problem of the file, or :class:`ProblemFileError` listing every error."""
    path = Path(path)
    raw = read_raw(path)
    try:
        document = ProblemFile.model_validate(raw)
    except ValidationError as exc:
        raise ProblemFileError(path, _structure_issues(exc, raw)) from None
    issues: list[FileIssue] = []
    problems: list[Problem] = []
    cache: dict[tuple[str, str], Robot] = {}
    ids: set[str] = set()
    for index, spec in enumerate(document.problems):
        label = f"{spec.id!r} (problems[{index}])"
        if spec.id in ids:
            issues.append(FileIssue(label, "id", "duplicate problem id"))
        ids.add(spec.id)
        try:
            problems.append(_build(spec, path.parent, cache))
        except _Faults as found:
            issues += [FileIssue(label, _field_of(exc), exc.message) for exc in found.faults]
        except ProblemDefinitionError as exc:
            issues.append(FileIssue(label, _field_of(exc), exc.message))
    if issues:
        raise ProblemFileError(path, issues)
    return problems


def _limit_policy(robot: Robot, default: Sequence[str] = ()) -> dict[str, Any]:
    """The ``limit_policy`` entry of the joints whose policy differs from ``default``."""
    differs = {j: "wrap" for j in robot.wrap_joints if j not in default}
    differs |= {j: "clamp" for j in default if j not in robot.wrap_joints}
    return {"limit_policy": differs} if differs else {}


def _robot_entry(robot: Robot) -> dict[str, Any]:
    if robot.name in ROBOTS and get_robot(robot.name).source == robot.source:
        policy = _limit_policy(robot, get_robot(robot.name).wrap_joints)
        return {"name": robot.name, "length_unit": robot.length_unit, **policy}
    policy = _limit_policy(robot)
    if not Path(robot.source).is_file():
        raise ProblemDefinitionError(
            "robot", f"robot {robot.name!r} is neither built in nor a URDF"
        )
    locked = dict(robot.locked_joints)
    entry: dict[str, Any] = {
        "urdf": str(Path(robot.source).resolve()),
        "name": robot.name,
        "length_unit": robot.length_unit,
        "frames": list(robot.frames),
        "reach": robot.reach,
    }
    if locked:
        entry["locked_joints"] = (
            locked if any(v is not None for v in locked.values()) else [*locked]
        )
    if robot.extra_frames:
        entry["extra_frames"] = [
            {"name": f.name, "parent": f.parent, "translation": list(f.translation)}
            | ({} if f.rotation is None else {"rotation": [list(r) for r in f.rotation]})
            for f in robot.extra_frames
        ]
    return entry | policy


def problem_entry(problem: Problem) -> dict[str, Any]:
    """The file entry of ``problem``: explicit springs and damping, rotations as matrices."""
    targets = []
    for t in problem.targets:
        entry: dict[str, Any] = {
            "frame": t.frame,
            "level": t.level,
            "position": t.position.tolist(),
        }
        if t.rotation is not None:
            entry["rotation"] = t.rotation.tolist()
        entry |= {"kf": t.kf, "km": t.km, "name": t.name}
        targets.append(entry)
    s = problem.stopping
    entry = {
        "id": problem.id,
        "family": problem.family,
        "tags": list(problem.tags),
        "seed": problem.seed,
        "description": problem.description,
        "robot": _robot_entry(problem.robot),
        "q0": np.asarray(problem.q0, dtype=float).tolist(),
        "springs": "explicit",
        "targets": targets,
        "stopping": {
            "energy_tol": s.energy_tol,
            "position_tol": s.position_tol,
            "orientation_tol_deg": s.orientation_tol_deg,
            "levels": list(s.levels),
        },
        "max_iter": problem.max_iter,
        "damping": problem.damping,
    }
    if problem.reference_level_energy is not None:
        entry["reference_level_energy"] = [
            None if v is None else float(v) for v in problem.reference_level_energy
        ]
    return entry


def dump_problems(problems: Sequence[Problem], path: str | Path) -> Path:
    """Write ``problems`` to ``path`` (JSON if it ends in .json, YAML otherwise)."""
    path = Path(path)
    document = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "problems": [problem_entry(p) for p in problems],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(document, indent=1) + "\n")
    else:
        path.write_text(yaml.safe_dump(document, sort_keys=False, default_flow_style=None))
    return path
