"""The MuJoCo model used by ``mink`` has the same kinematics as the Pinocchio model."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from ikbench.methods.adapters.mujoco_model import MujocoConversionError, mujoco_robot
from ikbench.problems import ROBOTS, Robot, build_paper9, example_robot_urdf, get_robot
from ikbench.problems.sampling import random_configuration

TOL = 1e-9
N_CONFIGURATIONS = 5
KINOVA = "kinova_description/robots/kinova.urdf"  # continuous joints: q has (cos, sin) pairs
NAMES = [*sorted(ROBOTS), "kinova"]  # g1-floating: a free-flyer root


def _random_configurations(robot: Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    return np.array([random_configuration(robot, rng) for _ in range(count)])


def _robot(name: str) -> Robot:
    return Robot.from_urdf(example_robot_urdf(KINOVA)) if name == "kinova" else get_robot(name)


def _converted(name: str):
    robot = _robot(name)
    try:
        return robot, mujoco_robot(robot)
    except MujocoConversionError as exc:
        pytest.fail(f"robot {name!r} cannot be converted to MuJoCo: {exc}")


@pytest.mark.parametrize("name", NAMES)
def test_frames_agree_with_pinocchio(name: str) -> None:
    robot, mj = _converted(name)
    model, data = robot.model, robot.model.createData()
    mj_data = mujoco.MjData(mj.model)
    frames = {frame.name: i for i, frame in enumerate(model.frames)}
    sites = {n: mujoco.mj_name2id(mj.model, mujoco.mjtObj.mjOBJ_SITE, n) for n in frames}
    assert min(sites.values()) >= 0, f"{name}: a Pinocchio frame has no MuJoCo site"
    worst_position = worst_rotation = 0.0
    for q in _random_configurations(robot, np.random.default_rng(7), N_CONFIGURATIONS):
        pin.framesForwardKinematics(model, data, q)
        mj_data.qpos[:] = mj.to_mujoco(q)
        mujoco.mj_kinematics(mj.model, mj_data)
        for frame_name, i in frames.items():
            site = sites[frame_name]
            placement = data.oMf[i]
            position_error = np.abs(mj_data.site_xpos[site] - placement.translation).max()
            rotation = mj_data.site_xmat[site].reshape(3, 3)
            worst_position = max(worst_position, position_error)
            worst_rotation = max(worst_rotation, np.abs(rotation - placement.rotation).max())
    assert worst_position < TOL, f"{name}: position mismatch {worst_position:.3g}"
    assert worst_rotation < TOL, f"{name}: rotation mismatch {worst_rotation:.3g}"


@pytest.mark.parametrize("name", NAMES)
def test_site_jacobians_agree_with_pinocchio(name: str) -> None:
    robot, mj = _converted(name)
    model, data = robot.model, robot.model.createData()
    mj_data = mujoco.MjData(mj.model)
    q = _random_configurations(robot, np.random.default_rng(11), 1)[0]
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    mj_data.qpos[:] = mj.to_mujoco(q)
    mujoco.mj_kinematics(mj.model, mj_data)
    mujoco.mj_comPos(mj.model, mj_data)
    jac_p, jac_r = np.zeros((3, mj.model.nv)), np.zeros((3, mj.model.nv))
    scale = max(1.0, robot.reach)
    frames = {frame.name: i for i, frame in enumerate(model.frames)}  # last one wins
    for frame_name, i in frames.items():
        site = mujoco.mj_name2id(mj.model, mujoco.mjtObj.mjOBJ_SITE, frame_name)
        mujoco.mj_jacSite(mj.model, mj_data, jac_p, jac_r, site)
        expected = pin.getFrameJacobian(model, data, i, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        got = np.vstack([jac_p, jac_r]) @ mj.tangent_map(q)
        assert np.abs(got - expected).max() < TOL * scale, f"{name}: Jacobian of {frame_name}"


def test_joint_ranges_are_radians_and_model_is_cached() -> None:
    base = build_paper9()
    model = base.model.copy()
    model.lowerPositionLimit = np.full(model.nq, -0.5)
    model.upperPositionLimit = np.full(model.nq, 1.5)
    robot = Robot("paper9-limited", model, "mm", base.reach, base.frames, "code:test")
    mj = mujoco_robot(robot)
    assert mujoco_robot(robot) is mj
    assert mj.model.jnt_limited.all()
    np.testing.assert_allclose(mj.model.jnt_range, np.tile([-0.5, 1.5], (robot.nq, 1)))
