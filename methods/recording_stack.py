"""A TaskStack that also remembers the configuration it was last updated at.

:func:`methods.base.iterate` hands a step function the stack (e, J at q_k) but not q_k
itself; methods whose step needs q_k (joint-limit bounds in ``hqp``, the MuJoCo
configuration in ``mink``) pass a :class:`RecordingStack` as ``stack=``.
"""

from __future__ import annotations

import numpy as np

from problems import TaskStack


class RecordingStack(TaskStack):
    """:class:`problems.TaskStack` plus ``q``, a copy of the last configuration (rad)."""

    def update(self, q: np.ndarray) -> None:
        """Record q, then recompute e and J at q (one Pinocchio pass)."""
        self.q = np.array(q, dtype=float)
        super().update(q)
