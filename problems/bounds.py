"""Configuration-independent distance bounds used to certify unreachable or conflicting targets.

The distance between two points rigidly attached to a kinematic tree is at most the sum of
the lengths of the rigid segments on the tree path between them, whatever the joint angles
(triangle inequality; for prismatic joints the bound holds at the neutral slide only, so the
bounds are used on revolute robots). Both bounds are in the model's length unit.
"""

from __future__ import annotations

import pinocchio as pin

from ikbench.problems.arithmetic import norm3


def _joint_path(model: pin.Model, joint: int) -> list[int]:
    """Joints from ``joint`` up to the universe (0), both included."""
    path = [joint]
    while joint > 0:
        joint = model.parents[joint]
        path.append(joint)
    return path


def _segments(model: pin.Model, joints: list[int]) -> float:
    return sum(norm3(model.jointPlacements[j].translation) for j in joints)


def frame_distance_bound(model: pin.Model, frame_a: str, frame_b: str) -> float:
    """Upper bound on ``|p_a(q) - p_b(q)|`` over all q, for two frame origins.

    Sums the frame placements of both frames and the joint placements on the tree path
    between their parent joints (up to, excluding, the common ancestor joint).
    """
    fa = model.frames[model.getFrameId(frame_a)]
    fb = model.frames[model.getFrameId(frame_b)]
    path_a = _joint_path(model, fa.parentJoint)
    path_b = _joint_path(model, fb.parentJoint)
    common = next(j for j in path_a if j in path_b)
    below_a = path_a[: path_a.index(common)]
    below_b = path_b[: path_b.index(common)]
    return (
        norm3(fa.placement.translation)
        + norm3(fb.placement.translation)
        + _segments(model, below_a)
        + _segments(model, below_b)
    )


def frame_reach_bound(model: pin.Model, frame: str) -> float:
    """Upper bound on the distance of ``frame``'s origin from the world origin, over all q."""
    f = model.frames[model.getFrameId(frame)]
    return norm3(f.placement.translation) + _segments(model, _joint_path(model, f.parentJoint)[:-1])
