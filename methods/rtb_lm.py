"""``rtb_lm``: the Robotics Toolbox for Python's compiled Levenberg-Marquardt solver,
``ETS.ik_LM``, with the damping of Chan, Sugihara or Wampler.

Each step is ``dq = (J^T W J + W_n)^-1 J^T W e`` with E = 1/2 e^T W e and
``W_n = k E I`` (``chan``), ``(E + k) I`` (``sugihara``) or ``k I`` (``wampler``); k is
unitless for ``chan`` and in m^2 (= rad^2) otherwise. Robot, query, stopping rule, loop and
joint limits: :mod:`ikbench.methods.adapters.rtb_model`.

Measured defaults (``k="measured"``, :data:`MEASURED_K`): ``ikbench run --suite pose --robot
panda --robot ur5 --count 50`` over k in 1, 1e-1, ..., 1e-5 for each damping (the rates
are in ``docs/peers.md``); the Toolbox's own default k = 1 fails at our tolerance for
Sugihara and Wampler (their step stalls: W_n dominates J^T J near the solution).
"""

from __future__ import annotations

from typing import Any

from ikbench.methods.adapters.rtb_model import RTB_IMPORTS, RtbMethod, loop_parameters
from ikbench.methods.framework.interface import EVERY_SUITE, MethodInfo, Parameter

LM_METHODS = ("chan", "sugihara", "wampler")
MEASURED_K = {"chan": 1.0, "sugihara": 1e-4, "wampler": 1e-4}


class RtbLm(RtbMethod):
    """The Toolbox's ik_LM (C++), Chan / Sugihara / Wampler damping."""

    name = "rtb_lm"
    description = "Robotics Toolbox ik_LM (C++ Levenberg-Marquardt), one pose, own loop"
    info = MethodInfo(
        role="peer",
        imports=RTB_IMPORTS,
        rank=80,
        suites={EVERY_SUITE: ("rtb_lm", "rtb_lm:method=sugihara", "rtb_lm:method=wampler")},
    )
    solver = "ik_LM"
    parameters = {
        "method": Parameter(
            "chan", "damping W_n: chan k E I, sugihara (E + k) I, wampler k I", LM_METHODS
        ),
        "k": Parameter(
            "measured",
            "damping gain (chan unitless, else m^2); 'measured' = per method, MEASURED_K",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        **loop_parameters(),
    }

    def solver_arguments(self) -> dict[str, Any]:
        method = self.params["method"]
        k = self.params["k"]
        return {"method": method, "k": float(MEASURED_K[method] if k == "measured" else k)}
