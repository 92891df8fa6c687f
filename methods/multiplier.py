"""``multiplier``: Sugihara's Hestenes-Powell multiplier method (Section 5.1, Eq. 31-32, 41).

Table 1's step (Eq. 26-27, unscaled K) with the error of the high-priority targets
replaced by ``e'_1 = e_1 + lambda_k`` (Eq. 31) and the multiplier updated by
``lambda_{k+1} = lambda_k + alpha e_1(q_k)``, ``lambda_0 = 0`` (Eq. 41; alpha = 1 is Eq. 32).
V_k in D_k is the energy of e'. The stopping rule uses the true e_1.

Orientation part of lambda: angle-axis vectors are not added. Each full-pose target keeps
a rotation Lambda_k (Lambda_0 = I), and

* ``e'_rot = log3(Lambda_k  R_d R(q_k)^T)`` -- Lambda shifts the desired rotation in the
  world frame, ``R_d' = Lambda_k R_d``, just as lambda_pos shifts the desired position;
* ``Lambda_{k+1} = exp3(alpha e_rot(q_k)) Lambda_k`` -- the new increment is composed on the
  left (world frame), the order in which the error rotation ``R_d R^T`` itself acts.

To first order both reduce to the vector sums of Eq. 31-32. With three or more levels every
level except the lowest carries a multiplier (each pushed towards its own zero error); this
is our generalization, the paper has two levels.
"""

from __future__ import annotations

import numpy as np

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.compiled import CompiledMethod, CompiledSolver, Segments
from ikbench.methods.framework.driver import (
    CONTINUE,
    NOT_POSITIVE_DEFINITE,
    begin_iteration,
    end_iteration,
)
from ikbench.methods.framework.interface import EVERY_SUITE, FigureStyle, MethodInfo, Parameter
from ikbench.methods.numerics.damped_step import (
    DELTA_PARAMETER,
    N_DAMPED_SLOTS,
    damped_segments,
    packed_damped_step,
    resolve_delta,
    write_delta,
)
from ikbench.problems import Problem, TaskStack
from ikbench.problems.compiled import exp3, fseg, iseg, jit, log3, matmul3, matmul3_transposed
from ikbench.problems.kinematics import DESIRED, FRAME_ROTATION, SPRING, E

# Slots of the method's own segments. CONSTRAINED: per target with a multiplier, its index,
# first row and whether it has an orientation; LAMBDA_POS: 3 values (length unit) and
# LAMBDA_ROT: a rotation (row-major) per such target; WORK: alpha, then scratch.
CONSTRAINED, LAMBDA_POS, LAMBDA_ROT, E_PRIME, WORK = range(N_DAMPED_SLOTS, N_DAMPED_SLOTS + 5)

# The gains alpha of the paper suite's multiplier sweep (the alpha figure): 0.2, 0.3, ..., 1.2.
PAPER_ALPHAS = tuple(round(0.1 * k, 1) for k in range(2, 13))


@jit
def multiplier_iteration(sf, si, mf, mi):
    """Iteration k of the multiplier method after Pinocchio's pass (Eq. 26-27, 31, 41).

    e' = e + lambda on positions and log3(Lambda_k R_d R^T) on orientations, the step on e'
    with V = 1/2 e'^T K e', then lambda += alpha e_pos and Lambda <- exp3(alpha e_rot) Lambda.
    Returns a status code.
    """
    status = begin_iteration(sf, si, mf, mi)
    if status != CONTINUE:
        return status
    e, spring = fseg(sf, si, E), fseg(sf, si, SPRING)
    desired, rotations = fseg(sf, si, DESIRED), fseg(sf, si, FRAME_ROTATION)
    constrained, lambda_pos = iseg(mi, CONSTRAINED), fseg(mf, mi, LAMBDA_POS)
    lambda_rot, e_prime, work = fseg(mf, mi, LAMBDA_ROT), fseg(mf, mi, E_PRIME), fseg(mf, mi, WORK)
    alpha, shifted, error, scratch = work[0], work[1:10], work[10:19], work[19:40]
    e_prime[:] = e
    for j in range(constrained.size // 3):
        i, s, oriented = constrained[3 * j], constrained[3 * j + 1], constrained[3 * j + 2]
        for k in range(3):
            e_prime[s + k] += lambda_pos[3 * j + k]
        if oriented:
            matmul3(lambda_rot[9 * j : 9 * j + 9], desired[12 * i : 12 * i + 9], shifted)
            matmul3_transposed(shifted, rotations[9 * i : 9 * i + 9], error)
            log3(error, e_prime[s + 3 : s + 6], scratch)
    energy = 0.0
    for r in range(e.size):
        energy += spring[r] * e_prime[r] * e_prime[r]
    if not packed_damped_step(sf, si, mf, mi, spring, e_prime, 0.5 * energy):
        return NOT_POSITIVE_DEFINITE
    for j in range(constrained.size // 3):
        s, oriented = constrained[3 * j + 1], constrained[3 * j + 2]
        for k in range(3):
            lambda_pos[3 * j + k] += alpha * e[s + k]
        if oriented:
            increment, turn = scratch[0:3], scratch[3:12]
            for k in range(3):
                increment[k] = alpha * e[s + 3 + k]
            exp3(increment, turn)
            shifted[:] = lambda_rot[9 * j : 9 * j + 9]
            matmul3(turn, shifted, lambda_rot[9 * j : 9 * j + 9])
    return end_iteration(sf, si, mf, mi)


def multiplier_segments(problem: Problem, stack: TaskStack, alpha: float) -> list:
    """The method's segments: the targets with a multiplier (every level but the lowest, or
    all with one level), lambda_0 = 0 and Lambda_0 = I for each, e' and the work space."""
    lowest = problem.n_levels - 1
    constrained = [
        (i, stack.row_start[i], t.rotation is not None)
        for i, t in enumerate(problem.targets)
        if t.level < lowest or problem.n_levels == 1
    ]
    work = np.zeros(40)
    work[0] = alpha
    return [
        (CONSTRAINED, np.array(constrained, dtype=np.int64).reshape(-1)),
        (LAMBDA_POS, np.zeros(3 * len(constrained))),
        (LAMBDA_ROT, np.tile(np.eye(3).reshape(-1), len(constrained))),
        (E_PRIME, np.zeros(stack.n_rows)),
        (WORK, work),
    ]


class Multiplier(CompiledMethod):
    """Sugihara's multiplier method with the alpha of Eq. 41."""

    name = "multiplier"
    description = "Sugihara's multiplier method with gain alpha (Eq. 31-32, 41)"
    info = MethodInfo(
        role="paper",
        rank=30,
        suites={"paper": tuple(f"multiplier:alpha={a}" for a in PAPER_ALPHAS), EVERY_SUITE: ()},
        style=FigureStyle("#0072B2", "s", "-"),
        compiled=True,
        speed_goal=4.0,
    )
    capabilities = Capabilities(priorities="strict")
    parameters = {
        "alpha": Parameter(
            0.4, "multiplier gain alpha of Eq. 41 (Eq. 32 is alpha = 1)", minimum=0.0
        ),
        "delta": DELTA_PARAMETER,
    }

    kernel = staticmethod(multiplier_iteration)

    def method_segments(self, problem: Problem, stack: TaskStack, traces: bool) -> Segments:
        delta = resolve_delta(self.params["delta"], problem)
        damped = damped_segments(problem.robot.nv, delta)
        return [*damped, *multiplier_segments(problem, stack, float(self.params["alpha"]))]

    def write_query(self, solver: CompiledSolver, damping: float) -> dict:
        return {"delta": write_delta(solver.buffers, self.params["delta"], damping)}
