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

import numpy as np

from ikbench.methods.framework.capabilities import Capabilities
from ikbench.methods.framework.damped_step import (
    DELTA_PARAMETER,
    DampedSpringStep,
    resolve_delta,
)
from ikbench.methods.framework.driver import iterate
from ikbench.methods.framework.protocol import Method, Parameter
from ikbench.problems import Problem, Result, TaskStack


def next_zeta(
    zeta: float,
    energy: float,
    previous_energy: float | None,
    zeta0: float,
    decrement: float,
    ratio: float,
) -> float:
    """Eq. 34: shrink zeta by ``decrement * zeta0`` when the energy fell by less than 1 - ratio."""
    if previous_energy is not None and energy >= ratio * previous_energy:
        return max(zeta - decrement * zeta0, 0.0)
    return zeta


def initial_zeta(zeta0: float, n_levels: int, scaling: str) -> float:
    """Start of the schedule variable: zeta_0, or (L - 1) zeta_0 for ``sequential``."""
    return zeta0 * max(1, n_levels - 1) if scaling == "sequential" else zeta0


def level_scales(
    zeta: float, n_levels: int, scaling: str, out: np.ndarray, zeta0: float = 1.0
) -> np.ndarray:
    """Spring scale of each level under ``scaling`` (see the module docstring); top = 1."""
    out[0] = 1.0
    for level in range(1, n_levels):
        if scaling == "uniform":
            out[level] = zeta
        elif scaling == "geometric":
            out[level] = zeta**level
        else:
            out[level] = min(max(zeta - (level - 1) * zeta0, 0.0), zeta0)
    return out


class ZetaStep:
    """The step of Eq. 26-27 with K_k of Eq. 33, and the state of Eq. 34.

    Attributes:
        zeta: The schedule variable zeta_k.
        previous_energy: The scaled energy V_{k-1} of the last step (None before the first).
        scales: Spring scale of each level at zeta_k.
        zeta_trace: zeta_k of every step taken.
    """

    def __init__(self, problem: Problem, stack: TaskStack, params: dict, delta: float) -> None:
        self.zeta0 = float(params["zeta0"])
        self.decrement = float(params["decrement"])
        self.ratio = float(params["ratio"])
        self.scaling = params["level_scaling"]
        self.n_levels = problem.n_levels
        self.damped_step = DampedSpringStep(stack, delta)
        self.zeta = initial_zeta(self.zeta0, self.n_levels, self.scaling)
        self.previous_energy: float | None = None
        self.scales = level_scales(
            self.zeta, self.n_levels, self.scaling, np.ones(self.n_levels), self.zeta0
        )
        self.scaled_spring = (stack.spring * self.scales[stack.row_level])[:, None]
        self.zeta_trace: list[float] = []

    def __call__(
        self, q: np.ndarray, stack: TaskStack, level_energy: np.ndarray, k: int
    ) -> np.ndarray:
        zeta = self.zeta
        self.zeta_trace.append(zeta)
        energy = float(np.dot(level_energy, self.scales))  # V_k with K_k (Eq. 20, 33)
        delta_q = self.damped_step(stack.J, self.scaled_spring, stack.e, energy)
        new_zeta = next_zeta(
            zeta, energy, self.previous_energy, self.zeta0, self.decrement, self.ratio
        )
        if new_zeta != zeta:
            level_scales(new_zeta, self.n_levels, self.scaling, self.scales, self.zeta0)
            np.multiply(stack.spring, self.scales[stack.row_level], out=self.scaled_spring[:, 0])
        self.zeta = new_zeta
        self.previous_energy = energy
        return delta_q


class SpringZeta(Method):
    """Virtual springs with zeta-shrunk low-priority springs (Eq. 26, 27, 33, 34)."""

    name = "spring_zeta"
    description = "proposed: virtual springs with zeta-shrunk low-priority springs (Eq. 33-34)"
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

    def solve(self, problem: Problem) -> Result:
        stack = TaskStack(problem)
        delta = resolve_delta(self.params["delta"], problem)
        step = ZetaStep(problem, stack, self.params, delta)
        result = iterate(problem, step, stack=stack, info={"delta": delta})
        result.info["final_zeta"] = step.zeta
        result.info["zeta_trace"] = np.array(step.zeta_trace)
        return result
