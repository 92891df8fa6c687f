"""Pinocchio models from URDF files, kinematics only: parsing (a refused file's error names
the parser's reasons), freezing joints, and adding fixed frames such as a tool centre point.
:meth:`ikbench.problems.robot.Robot.from_urdf` builds a robot with them."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ikbench.problems.exceptions import ProblemDefinitionError, UnknownFrameError
from ikbench.problems.stderr_capture import captured_stderr


def parse_urdf(path: Path, floating_base: bool = False) -> pin.Model:
    """The kinematic model of a URDF file, rooted on a free flyer if ``floating_base``.

    Raises:
        ProblemDefinitionError: the parser refused the file (the message quotes the reasons
            it wrote to standard error).
    """
    with captured_stderr() as messages:
        try:
            if floating_base:
                return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
            return pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            failure = exc
    reasons = [m.split("Error:", 1)[1].strip() for m in messages if "Error:" in m]
    reason = "; ".join(reasons) or str(failure)
    raise ProblemDefinitionError("robot.urdf", f"{path} is not a valid URDF: {reason}")


def lock_joints(model: pin.Model, locked: Mapping[str, float | None]) -> pin.Model:
    """``model`` with the ``locked`` joints frozen (a reduced model).

    Args:
        model: The model.
        locked: Joint name -> the value it is frozen at (rad or length unit; None: neutral).

    Raises:
        ProblemDefinitionError: a joint is unknown, or has several degrees of freedom and a
            value other than neutral.
    """
    if not locked:
        return model
    missing = [j for j in locked if not model.existJointName(j)]
    if missing:
        joints = ", ".join(model.names[1:])
        raise ProblemDefinitionError(
            "robot.locked_joints", f"unknown joints {missing}; joints: {joints}"
        )
    q = pin.neutral(model)
    step = np.zeros(model.nv)
    for joint, value in locked.items():
        if value is not None:
            jmodel = model.joints[model.getJointId(joint)]
            if jmodel.nv != 1:
                raise ProblemDefinitionError(
                    "robot.locked_joints",
                    f"{joint!r} has {jmodel.nv} degrees of freedom; lock it at neutral",
                )
            step[jmodel.idx_v] = value
    q = pin.integrate(model, q, step)
    return pin.buildReducedModel(model, [model.getJointId(j) for j in locked], q)


def add_frame(
    model: pin.Model,
    name: str,
    parent: str,
    translation: Sequence[float],
    rotation: Sequence[Sequence[float]] | None,
) -> None:
    """Add frame ``name`` to ``model``, fixed to frame ``parent``.

    Args:
        model: The model (changed in place).
        name: The new frame's name.
        parent: The existing frame it is fixed to.
        translation: Its origin in the parent frame, length unit, shape (3,).
        rotation: Its orientation in the parent frame (3x3, new frame to parent), or None
            for the parent's orientation.

    Raises:
        ProblemDefinitionError: a frame ``name`` exists.
        UnknownFrameError: there is no frame ``parent``.
    """
    if model.existFrame(name):
        raise ProblemDefinitionError("robot.extra_frames", f"a frame {name!r} exists")
    if not model.existFrame(parent):
        raise UnknownFrameError("robot.extra_frames", f"{name!r}: no parent frame {parent!r}")
    parent_id = model.getFrameId(parent)
    parent_frame = model.frames[parent_id]
    rotation_matrix = np.eye(3) if rotation is None else np.array(rotation, dtype=float)
    offset = pin.SE3(rotation_matrix, np.array(translation, dtype=float))
    frame = pin.Frame(
        name,
        parent_frame.parentJoint,
        parent_id,
        parent_frame.placement * offset,
        pin.FrameType.OP_FRAME,
    )
    model.addFrame(frame)
