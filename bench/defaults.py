"""Which methods run on which suite by default."""

from __future__ import annotations

MULTIPLIER_ALPHAS = tuple(round(0.1 * k, 1) for k in range(2, 13))  # 0.2, 0.3, ..., 1.2

# Baselines (issue 3), default parameters.
BASELINE_METHODS: tuple[str, ...] = ("dls_nullspace", "mink", "hqp")

PAPER_METHODS: tuple[str, ...] = (
    "spring",
    "spring_zeta",
    *(f"multiplier:alpha={alpha}" for alpha in MULTIPLIER_ALPHAS),
    *BASELINE_METHODS,
)

# Methods run on every suite unless ``--method`` is given.
GENERAL_METHODS: tuple[str, ...] = ("spring_zeta", "multiplier", *BASELINE_METHODS)

SUITE_METHODS: dict[str, tuple[str, ...]] = {"paper": PAPER_METHODS}


def default_method_specs(suite: str) -> tuple[str, ...]:
    """Method specs run on ``suite`` when the user names none."""
    return SUITE_METHODS.get(suite, GENERAL_METHODS)
