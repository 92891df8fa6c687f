"""``spring_zeta``: the proposed prioritized method (Section 5.2, Eq. 33-34).

The step is Table 1's (Eq. 26-27) with the spring matrix replaced by
``K_k = diag(K_1, zeta_k K_2)`` (Eq. 33): the springs of lower-priority targets are shrunk
by zeta_k, which decreases whenever the (scaled) energy stalls (Eq. 34). Exact semantics:

1. At q_k compute e_k, J_k; ``V_k = 1/2 e_k^T K_k e_k`` with the current zeta_k.
2. Step with that K_k and ``D_k = J_k^T K_k J_k + (V_k / 2 + delta) I``.
3. ``zeta_{k+1} = max(zeta_k - decrement * zeta_0, 0)`` if ``V_k >= ratio * V_{k-1}``
   (k >= 1), else ``zeta_{k+1} = zeta_k``. Paper values: zeta_0 = 1, decrement = 1/4,
   ratio = 0.99.

Three or more levels (Appendix 2 gives only the stacking), ``level_scaling``:

* ``"uniform"``: every level below the top is scaled by the same zeta_k, as the two-level
  Eq. 33 reads (all lower levels fade together, so level 1 is given up as soon as level 2);
* ``"geometric"``: level l is scaled by zeta_k ** l, so lower levels fade faster;
* ``"sequential"`` (default): one schedule variable runs from (L - 1) zeta_0 down to 0 under
  Eq. 34, and level l is scaled by ``clip(zeta_k - (l - 1) zeta_0, 0, zeta_0)``: the lowest
  level fades first, the next one only once it is gone, and so on (a lexicographic order).
  Measured on 40 ``multilevel`` problems (seed 3): 29 converged with ``sequential``,
  none with ``uniform`` or ``geometric``.

All three reduce to Eq. 33-34 for two levels. The stopping rule is always evaluated on the
unscaled energies.
"""

from __future__ import annotations

import math

import numpy as np

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.compiled import CompiledMethod, CompiledSolver, Segments
from ikbench.methods.framework.driver import (
    CONTINUE,
    LOOP,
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
from ikbench.problems import Problem, Result, TaskStack
from ikbench.problems.compiled import fseg, inline, iseg, jit
from ikbench.problems.kinematics import LEVEL_ENERGY, ROW_LEVEL, SPRING, E

SCALINGS = ("uniform", "geometric", "sequential")  # codes 0, 1, 2 in the kernels

# Slots of the method's own segments. STATE: zeta_k, zeta_0, decrement, ratio, V_{k-1}
# (NaN before the first step); SCALING: the level_scaling code.
STATE, SCALES, SCALED_SPRING, ZETA_TRACE, SCALING = range(N_DAMPED_SLOTS, N_DAMPED_SLOTS + 5)


@jit
def zeta_update(zeta, energy, previous_energy, zeta0, decrement, ratio):
    """Eq. 34: shrink zeta by ``decrement * zeta0`` when the energy fell by less than 1 - ratio
    (``previous_energy`` NaN: no previous step, zeta is kept)."""
    if not math.isnan(previous_energy) and energy >= ratio * previous_energy:
        return max(zeta - decrement * zeta0, 0.0)
    return zeta


def next_zeta(
    zeta: float,
    energy: float,
    previous_energy: float | None,
    zeta0: float,
    decrement: float,
    ratio: float,
) -> float:
    """Eq. 34: shrink zeta by ``decrement * zeta0`` when the energy fell by less than 1 - ratio."""
    previous = math.nan if previous_energy is None else float(previous_energy)
    return float(zeta_update(float(zeta), float(energy), previous, zeta0, decrement, ratio))


def initial_zeta(zeta0: float, n_levels: int, scaling: str) -> float:
    """Start of the schedule variable: zeta_0, or (L - 1) zeta_0 for ``sequential``."""
    return zeta0 * max(1, n_levels - 1) if scaling == "sequential" else zeta0


@jit
def scales_of(zeta, scaling, out, zeta0):
    """Spring scale of each level (``out``, one per level) under the scaling code; top = 1."""
    out[0] = 1.0
    for level in range(1, out.size):
        if scaling == 0:
            out[level] = zeta
        elif scaling == 1:
            out[level] = zeta**level
        else:
            out[level] = min(max(zeta - (level - 1) * zeta0, 0.0), zeta0)


def level_scales(
    zeta: float, n_levels: int, scaling: str, out: np.ndarray, zeta0: float = 1.0
) -> np.ndarray:
    """Spring scale of each level under ``scaling`` (see the module docstring); top = 1."""
    scales_of(float(zeta), SCALINGS.index(scaling), out[:n_levels], float(zeta0))
    return out


@inline
def _scale_springs(spring, scales, row_level, out):
    for r in range(spring.size):
        out[r] = spring[r] * scales[row_level[r]]


@jit
def zeta_iteration(sf, si, mf, mi):
    """Iteration k of the proposed method after Pinocchio's pass (Eq. 26-27, 33-34).

    V_k = sum_l s_l V_l with the scales of zeta_k (Eq. 20, 33), the step with those springs,
    then zeta_{k+1} by Eq. 34 and the scaled springs for it. Returns a status code.
    """
    status = begin_iteration(sf, si, mf, mi)
    if status != CONTINUE:
        return status
    state, scales = fseg(mf, mi, STATE), fseg(mf, mi, SCALES)
    scaled = fseg(mf, mi, SCALED_SPRING)
    zeta = state[0]
    loop = iseg(mi, LOOP)
    fseg(mf, mi, ZETA_TRACE)[loop[0] * loop[4]] = zeta  # zeta_k of step k (0 if not kept)
    level_energy = fseg(sf, si, LEVEL_ENERGY)
    energy = 0.0
    for level in range(scales.size):
        energy += level_energy[level] * scales[level]
    if not packed_damped_step(sf, si, mf, mi, scaled, fseg(sf, si, E), energy):
        return NOT_POSITIVE_DEFINITE
    new_zeta = zeta_update(zeta, energy, state[4], state[1], state[2], state[3])
    if new_zeta != zeta:
        scales_of(new_zeta, iseg(mi, SCALING)[0], scales, state[1])
        _scale_springs(fseg(sf, si, SPRING), scales, iseg(si, ROW_LEVEL), scaled)
    state[0] = new_zeta
    state[4] = energy
    return end_iteration(sf, si, mf, mi)


def zeta_segments(
    problem: Problem, stack: TaskStack, params: dict, traces: bool = True
) -> list[tuple[int, np.ndarray]]:
    """The method's segments: the schedule state, the level scales at zeta_0, the springs
    scaled by them, room for the zeta of every step (of one, overwritten, without
    ``traces``), and the scaling code."""
    zeta0, scaling = float(params["zeta0"]), params["level_scaling"]
    zeta = initial_zeta(zeta0, problem.n_levels, scaling)
    scales = level_scales(zeta, problem.n_levels, scaling, np.ones(problem.n_levels), zeta0)
    state = [zeta, zeta0, float(params["decrement"]), float(params["ratio"]), math.nan]
    return [
        (STATE, np.array(state)),
        (SCALES, scales),
        (SCALED_SPRING, stack.spring * scales[stack.row_level]),
        (ZETA_TRACE, np.zeros(problem.max_iter + 1 if traces else 1)),
        (SCALING, np.array([SCALINGS.index(scaling)], dtype=np.int64)),
    ]


class SpringZeta(CompiledMethod):
    """Virtual springs with zeta-shrunk low-priority springs (Eq. 26, 27, 33, 34)."""

    name = "spring_zeta"
    description = "proposed: virtual springs with zeta-shrunk low-priority springs (Eq. 33-34)"
    info = MethodInfo(
        role="proposed",
        rank=20,
        suites=(EVERY_SUITE,),
        style=FigureStyle("#D55E00", "o", "-"),
        compiled=True,
        speed_goal=3.0,
    )
    capabilities = Capabilities(priorities="weighted")
    parameters = {
        "zeta0": Parameter(
            1.0, "initial spring scale zeta_0 of the lower levels (Eq. 34)", minimum=0.0
        ),
        "decrement": Parameter(
            0.25,
            "zeta decrement per stall, as a fraction of zeta_0 (Eq. 34)",
            minimum=0.0,
            maximum=1.0,
        ),
        "ratio": Parameter(
            0.99,
            "stall test V_k >= ratio * V_{k-1} (Eq. 34)",
            minimum=0.0,
            exclusive_minimum=True,
            maximum=1.0,
        ),
        "delta": DELTA_PARAMETER,
        "level_scaling": Parameter(
            "sequential",
            "how zeta scales levels >= 1 with 3+ levels",
            ("uniform", "geometric", "sequential"),
        ),
    }

    kernel = staticmethod(zeta_iteration)

    def method_segments(self, problem: Problem, stack: TaskStack, traces: bool) -> Segments:
        delta = resolve_delta(self.params["delta"], problem)
        damped = damped_segments(problem.robot.nv, delta)
        own = zeta_segments(problem, stack, self.params, traces)
        return [*damped, *own]

    def write_query(self, solver: CompiledSolver, damping: float) -> dict:
        """delta, and the springs of the query scaled by the level scales at zeta_0 (Eq. 33);
        the scales are the prepared ones (they depend on the structure only)."""
        buffers, stack = solver.buffers, solver.stack
        _, row_scales, scaled, _, _ = self._layout(solver)
        np.multiply(stack.spring, row_scales, out=scaled)
        return {"delta": write_delta(buffers, self.params["delta"], damping)}

    def _layout(self, solver: CompiledSolver) -> tuple:
        """(buffers, the prepared scale of each row, the SCALED_SPRING, STATE and ZETA_TRACE
        views) of the solver's buffers, made once per build."""
        buffers = solver.buffers
        if solver.layout is None or solver.layout[0] is not buffers:
            row_scales = buffers.view(SCALES)[solver.stack.row_level]
            views = (buffers.view(SCALED_SPRING), buffers.view(STATE), buffers.view(ZETA_TRACE))
            solver.layout = (buffers, row_scales, *views)
        return solver.layout

    def finish(self, solver: CompiledSolver, result: Result) -> None:
        _, _, _, state, zeta_trace = self._layout(solver)
        result.info["final_zeta"] = float(state[0])
        if solver.traces:
            result.info["zeta_trace"] = zeta_trace[: result.iterations].copy()
