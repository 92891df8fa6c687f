"""Scalar arithmetic that gives the same bits on every CPU, for problem generation.

A generated problem is identified by the SHA-256 of its numbers (``Problem.content_hash``),
and its shipped reference, its rows and their comparison across machines rely on that hash.
NumPy's ``np.linalg.norm`` of a 3-vector calls BLAS ``ddot``, whose kernel depends on the
CPU: OpenBLAS rounds ``x² + y² + z²`` with fused multiply-adds on an Intel Xeon and without
them on an AMD EPYC, so one default problem (``unreachable/paper9-planar/019``) had another
target in its last bit, and another hash, on each. :func:`norm3` fixes the order and the
rounding: ``sqrt(fma(z, z, fma(y, y, x * x)))`` with each fused multiply-add rounded once
(exactly, by rational arithmetic; ``math.fma`` where Python has it), which is what the
FMA kernels compute, so the problems of the committed reference run keep their hashes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from fractions import Fraction

import numpy as np


def _fma(a: float, b: float, c: float) -> float:
    """``a * b + c`` rounded once to the nearest double."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


fma = getattr(math, "fma", _fma)


def norm3(vector: Iterable[float] | np.ndarray) -> float:
    """The Euclidean norm of a vector (any length; translations have 3 entries) as a
    fused multiply-add chain from the first entry, the same on every CPU."""
    values = [float(x) for x in np.asarray(vector, dtype=float).ravel()]
    if not values:
        return 0.0
    total = values[0] * values[0]
    for x in values[1:]:
        total = fma(x, x, total)
    return math.sqrt(total)
