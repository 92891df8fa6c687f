"""Configurations drawn for problems and starts, and the frame poses they give.

A random configuration is drawn uniformly within the joint limits, intersected with
[-pi, pi] rad; joints without limits (paper9, continuous joints) are drawn in [-pi/2, pi/2]
rad, and joints of several degrees of freedom (a free flyer) stay at neutral. The draw is
made in the chart coordinates (:meth:`Robot.configuration`), which are q itself on a vector
space.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ikbench.problems.robot import Robot

UNLIMITED_HALF_RANGE_RAD = math.pi / 2  # sampling range of joints without limits
SAMPLE_CLIP_RAD = math.pi  # limits wider than +-pi are sampled in +-pi


def sampling_bounds(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper sampling bounds of each degree of freedom, rad (module docstring)."""
    lower = np.full(robot.nv, -UNLIMITED_HALF_RANGE_RAD)
    upper = np.full(robot.nv, UNLIMITED_HALF_RANGE_RAD)
    for joint in robot.model.joints[1:]:
        if joint.nv > 1:
            lower[joint.idx_v : joint.idx_v + joint.nv] = upper[
                joint.idx_v : joint.idx_v + joint.nv
            ] = 0
    b = robot.bounds
    lower[b.v_index] = np.where(np.isfinite(b.lower), b.lower, -UNLIMITED_HALF_RANGE_RAD)
    upper[b.v_index] = np.where(np.isfinite(b.upper), b.upper, UNLIMITED_HALF_RANGE_RAD)
    return np.maximum(lower, -SAMPLE_CLIP_RAD), np.minimum(upper, SAMPLE_CLIP_RAD)


def random_configuration(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A configuration drawn uniformly within :func:`sampling_bounds`, rad."""
    lower, upper = sampling_bounds(robot)
    return robot.configuration(lower + (upper - lower) * rng.random(robot.nv))


def mid_configuration(robot: Robot) -> np.ndarray:
    """The middle of every joint's range (0 where a joint has no finite range): TRAC-IK's
    seed."""
    x = np.zeros(robot.nv)
    b = robot.bounds
    bounded = np.isfinite(b.lower) & np.isfinite(b.upper)
    x[b.v_index[bounded]] = 0.5 * (b.lower[bounded] + b.upper[bounded])
    return robot.configuration(x)


def frame_poses(robot: Robot, q: np.ndarray) -> dict[str, pin.SE3]:
    """World placement of every frame at ``q`` (Pinocchio FK), keyed by frame name."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {f.name: data.oMf[i].copy() for i, f in enumerate(robot.model.frames)}
