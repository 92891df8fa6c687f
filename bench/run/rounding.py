"""Rounding to significant digits in one compiled call: the numbers
:func:`ikbench.bench.results.significant` gives (its ``%.{d}g`` text read back), bit for bit.

A row's vectors are rounded to their column's digits when the row is made (a configuration
on every row), and the text round trip costs about 5 us for 7 values. The same numbers come
from exact IEEE arithmetic: with ``k = d - 1 - floor(log10 |x|)`` and ``p = 10**k`` (exact
for ``0 <= k <= 22``), the text holds ``m = round(x p)`` digits, and ``float(text)`` is the
double nearest ``m / 10**k``, which is what one IEEE division ``m / p`` returns (both
operands exact, the quotient correctly rounded). The product ``x p`` is rounded once, and
rounding is monotone: every half-integer below ``2**52`` is a double, so the rounded
product lies on the same side of each as the exact one, and ``m`` is the text's unless the
rounded product is a half-integer itself. A zero and an infinity are their own text
(``0``, ``-0``, ``inf``, ``-inf``), so they stay as they are. Such a tie, a value whose
magnitude the logarithm misjudged (``x p`` below ``10**(d-1)``, or ``m`` above ``10**d``), a
NaN, and a magnitude outside ``[1e-11, 1e11)`` for 12 digits go through the text instead
(at 12 digits, about one configuration entry in 10 000).
"""

from __future__ import annotations

import math

import numpy as np

from ikbench.bench.results import significant
from ikbench.problems.compiled import jit

_POWERS = np.array([10.0**k for k in range(23)])  # exact doubles (10**22 < 2**53 * 2**22)
MAX_DIGITS = 15  # m < 10**15 < 2**53: an exact integer


@jit
def _round_kernel(values, digits, powers, out):
    """Round each of ``values`` into ``out``; NaN where the text must decide (the module
    docstring); the number of those."""
    low, high = powers[digits - 1], powers[digits]
    undecided = 0
    for i in range(values.size):
        x = values[i]
        magnitude = abs(x)
        if magnitude == 0.0 or magnitude == math.inf:  # "0", "-0", "inf", "-inf": itself
            out[i] = x
            continue
        if not magnitude > 0.0:  # NaN
            out[i] = math.nan
            undecided += 1
            continue
        k = digits - 1 - math.floor(math.log10(magnitude))
        if k < 0 or k > 22:
            out[i] = math.nan
            undecided += 1
            continue
        p = powers[k]
        y = magnitude * p
        whole = math.floor(y)
        fraction = y - whole  # exact: y and its floor share their exponent's range
        if fraction == 0.5:  # the exact product may lie on either side
            out[i] = math.nan
            undecided += 1
            continue
        m = whole + 1.0 if fraction > 0.5 else whole
        if y < low or m > high:  # log10 misjudged the magnitude (m = 10**d is 10**(d-1) later)
            out[i] = math.nan
            undecided += 1
            continue
        out[i] = m / p if x > 0.0 else -(m / p)
    return undecided


def rounded(values: np.ndarray, digits: int = 12) -> np.ndarray:
    """``values`` (any shape) flattened and rounded to ``digits`` significant digits: the
    array :func:`~ikbench.bench.results.significant` gives, bit for bit."""
    flat = np.ascontiguousarray(values, dtype=float).ravel()
    if not 1 <= digits <= MAX_DIGITS or not flat.size:
        return significant(flat, digits)
    if not flat.flags.writeable:  # the kernel's compiled type takes writeable arrays
        flat = flat.copy()
    out = np.empty(flat.size)
    if _round_kernel(flat, digits, _POWERS, out):
        undecided = np.flatnonzero(np.isnan(out))
        out[undecided] = significant(flat[undecided], digits)
    return out
