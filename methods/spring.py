"""``spring``: the non-prioritized virtual-spring method (Section 3-4, Table 1).

Implements Eq. 15-16 with the damping of Eq. 26:
``q_{k+1} = q_k + D_k^{-1} J_k^T K e_k``, ``D_k = J_k^T K J_k + (V_k / 2 + delta) I_n``,
``V_k = 1/2 e_k^T K e_k`` (Eq. 20), solved with a Cholesky factorization. All targets get
their springs unscaled, whatever their level: this method ignores priorities and minimizes
the total energy (QP1). The iteration after Pinocchio's pass is one compiled call,
:func:`spring_iteration`.
"""

from __future__ import annotations

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.compiled import CompiledMethod, CompiledSolver, Segments
from ikbench.methods.framework.driver import (
    CONTINUE,
    NOT_POSITIVE_DEFINITE,
    begin_iteration,
    end_iteration,
)
from ikbench.methods.framework.interface import FigureStyle, MethodInfo
from ikbench.methods.numerics.damped_step import (
    DELTA_PARAMETER,
    damped_segments,
    packed_damped_step,
    resolve_delta,
    write_delta,
)
from ikbench.problems import Problem, TaskStack
from ikbench.problems.compiled import fseg, jit
from ikbench.problems.kinematics import LEVEL_ENERGY, SPRING, E


@jit
def spring_iteration(sf, si, mf, mi):
    """Iteration k of Table 1 (Eq. 15, 20, 26, 27) after Pinocchio's pass; a status code."""
    status = begin_iteration(sf, si, mf, mi)
    if status != CONTINUE:
        return status
    energy = fseg(sf, si, LEVEL_ENERGY)
    total = 0.0
    for level in range(energy.size):
        total += energy[level]
    if not packed_damped_step(sf, si, mf, mi, fseg(sf, si, SPRING), fseg(sf, si, E), total):
        return NOT_POSITIVE_DEFINITE
    return end_iteration(sf, si, mf, mi)


class Spring(CompiledMethod):
    """Non-prioritized virtual springs with joint damping (Table 1, Eq. 15, 20, 26, 27)."""

    name = "spring"
    description = "virtual springs, Levenberg-Marquardt joint damping, no priorities (Table 1)"
    info = MethodInfo(
        role="paper",
        rank=10,
        suites={"paper": ()},
        style=FigureStyle("#000000", "X", ":"),
        compiled=True,
        speed_goal=4.0,
    )
    capabilities = Capabilities(priorities="none")
    parameters = {
        "delta": DELTA_PARAMETER,
    }

    kernel = staticmethod(spring_iteration)

    def method_segments(self, problem: Problem, stack: TaskStack, traces: bool) -> Segments:
        return damped_segments(problem.robot.nv, resolve_delta(self.params["delta"], problem))

    def write_query(self, solver: CompiledSolver, damping: float) -> dict:
        return {"delta": write_delta(solver.buffers, self.params["delta"], damping)}
