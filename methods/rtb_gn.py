"""``rtb_gn``: the Robotics Toolbox for Python's compiled Gauss-Newton solver, ``ETS.ik_GN``:
``dq = (J^T W J)^+ J^T W e`` (SVD when ``pinv``, else a column-pivoting QR). Robot, query,
stopping rule, loop and joint limits: :mod:`ikbench.methods.adapters.rtb_model`.
"""

from __future__ import annotations

from ikbench.methods.adapters.rtb_model import (
    RTB_IMPORTS,
    RtbMethod,
    loop_parameters,
    pinv_parameters,
)
from ikbench.methods.framework.interface import EVERY_SUITE, MethodInfo


class RtbGn(RtbMethod):
    """The Toolbox's ik_GN (C++)."""

    name = "rtb_gn"
    description = "Robotics Toolbox ik_GN (C++ Gauss-Newton), one pose, own loop"
    info = MethodInfo(
        role="peer",
        imports=RTB_IMPORTS,
        rank=100,
        suites=(EVERY_SUITE,),
    )
    solver = "ik_GN"
    parameters = {**pinv_parameters(), **loop_parameters()}
