"""Robot postures from a results row: Pinocchio forward kinematics of ``q_final_rad``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pinocchio as pin

from bench.rows import parse_vector
from problems import get_robot
from problems.exceptions import IkBenchError


@dataclass(frozen=True)
class Posture:
    """Where a robot is at one configuration, in mm in the world frame.

    Attributes:
        chain_mm: Base origin, every joint origin and the end-effector frame, shape (n, 3).
        frames_mm: Position of each target's frame (``t{i}_frame``), shape (n_targets, 3).
        targets_mm: Desired position of each target (``t{i}_target_mm``), shape
            (n_targets, 3); NaN rows where the CSV does not hold it.
        target_levels: Priority level of each target (0 = highest).
    """

    chain_mm: np.ndarray
    frames_mm: np.ndarray
    targets_mm: np.ndarray
    target_levels: np.ndarray


def _target_indices(row: pd.Series) -> list[int]:
    n = int(row.get("n_targets", 0) or 0)
    return [i for i in range(n) if f"t{i}_frame" in row.index]


def posture(row: pd.Series, q_column: str = "q_final_rad") -> Posture | None:
    """The posture of ``row`` at ``q_column``; None if the robot is not built in or q is bad.

    Args:
        row: One row of results.csv (built-in robot name in ``robot``).
        q_column: Column holding the configuration, space-separated, rad.
    """
    try:
        robot = get_robot(str(row["robot"]))
    except IkBenchError:
        return None
    q = parse_vector(row.get(q_column))
    if q.shape != (robot.nq,) or not np.all(np.isfinite(q)):
        return None
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    mm = robot.mm_per_unit
    chain = [np.zeros(3)] + [data.oMi[j].translation.copy() for j in range(1, model.njoints)]
    if model.existFrame("ee"):
        chain.append(data.oMf[model.getFrameId("ee")].translation.copy())
    indices = _target_indices(row)
    frames, targets = [], []
    for i in indices:
        name = str(row[f"t{i}_frame"])
        frames.append(data.oMf[model.getFrameId(name)].translation * mm)
        desired = parse_vector(row.get(f"t{i}_target_mm"))
        targets.append(desired if desired.shape == (3,) else np.full(3, np.nan))
    levels = np.array([int(row[f"t{i}_level"]) for i in indices], dtype=int)
    return Posture(
        chain_mm=np.array(chain) * mm,
        frames_mm=np.array(frames).reshape(-1, 3),
        targets_mm=np.array(targets).reshape(-1, 3),
        target_levels=levels,
    )
