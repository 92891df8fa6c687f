"""``rtb_nr``: the Robotics Toolbox for Python's compiled Newton-Raphson solver,
``ETS.ik_NR``: ``dq = J^+ e`` (the damped pseudo-inverse when ``pinv``, always on a
chain of other than 6 joints; ``J^-1 e`` otherwise). Robot, query, stopping rule, loop and
joint limits: :mod:`ikbench.methods.adapters.rtb_model`.
"""

from __future__ import annotations

from ikbench.methods.adapters.rtb_model import (
    RTB_IMPORTS,
    RtbMethod,
    loop_parameters,
    pinv_parameters,
)
from ikbench.methods.framework.interface import EVERY_SUITE, MethodInfo


class RtbNr(RtbMethod):
    """The Toolbox's ik_NR (C++)."""

    name = "rtb_nr"
    description = "Robotics Toolbox ik_NR (C++ Newton-Raphson), one pose, own loop"
    info = MethodInfo(
        role="peer",
        imports=RTB_IMPORTS,
        rank=90,
        suites=(EVERY_SUITE,),
    )
    solver = "ik_NR"
    parameters = {**pinv_parameters(), **loop_parameters()}
