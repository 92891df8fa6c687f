"""The compiled rounding gives the numbers of the text round trip, bit for bit, and the row
builder rounds each vector to its declared column's digits."""

import numpy as np
import pytest
from _factories import two_level_problem

from ikbench.bench import schema
from ikbench.bench.results import significant
from ikbench.bench.run import rows
from ikbench.bench.run.job import Job
from ikbench.bench.run.rounding import _POWERS, _round_kernel, rounded
from ikbench.bench.run.solve import solve_job
from ikbench.methods import parse_method_spec


def _same_bits(got: np.ndarray, expected: np.ndarray) -> bool:
    return got.dtype == np.float64 and got.tobytes() == expected.tobytes()


def _near_ties(rng: np.random.Generator, digits: int, size: int) -> np.ndarray:
    """Values within a few ulps of a half-way point between two ``digits``-digit decimals,
    and of powers of ten (where the logarithm may misjudge the magnitude)."""
    k = rng.integers(0, 23 - digits, size)
    m = rng.integers(10 ** (digits - 1), 10**digits, size).astype(float)
    ties = (m + 0.5) / 10.0**k
    powers = 10.0 ** rng.integers(-12, 12, size)
    values = np.concatenate([ties, powers])
    return values * (1.0 + rng.integers(-6, 7, values.size) * 2.0**-52)


@pytest.mark.parametrize("digits", [1, 2, 6, 9, 12, 14, 15, 16, 17])
def test_rounded_matches_the_text_round_trip(digits):
    rng = np.random.default_rng(digits)
    cases = [
        rng.uniform(-3.5, 3.5, 20_000),  # configurations (rad)
        rng.standard_normal(20_000) * 10.0 ** rng.integers(-30, 30, 20_000),
        _near_ties(rng, min(digits, 15), 10_000),
        np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, 1.7976931348623157e308]),
        np.array([0.1, -2.5, 0.5, 1e22, 1e-12, 1e11, 9.999999999999992e-06]),
    ]
    for values in cases:
        assert _same_bits(rounded(values, digits), significant(values, digits))


def test_the_kernel_decides_almost_every_configuration_itself():
    # the text is the fallback, not the path: at 12 digits under 1 % of angles go to it
    values = np.random.default_rng(3).uniform(-3.5, 3.5, 100_000)
    out = np.empty(values.size)
    undecided = _round_kernel(values, 12, _POWERS, out)
    assert undecided < 0.01 * values.size
    decided = ~np.isnan(out)
    assert _same_bits(out[decided], significant(values[decided], 12))


@pytest.mark.parametrize("digits", [1, 12, 15])
def test_the_kernel_keeps_zeros_and_infinities_with_their_sign(digits):
    # a joint a method never moves stays exactly 0: its text "0" / "-0" is the value itself
    values = np.array([0.0, -0.0, np.inf, -np.inf, 0.0])
    out = np.full(values.size, 7.0)
    assert _round_kernel(values, digits, _POWERS, out) == 0
    assert _same_bits(out, significant(values, digits))
    assert list(np.signbit(out)) == [False, True, False, True, False]


def test_rounded_takes_any_layout_and_leaves_its_input_alone():
    values = np.arange(24, dtype=float).reshape(4, 6) / 7.0
    frozen = values.copy()
    frozen.flags.writeable = False
    for given in (values, values.T, values[:, ::2], frozen, values.tolist(), np.zeros(0)):
        before = np.array(given, dtype=float, copy=True)
        assert _same_bits(rounded(given, 12), significant(given, 12))
        assert np.array_equal(np.asarray(given, dtype=float), before)
    assert rounded(np.zeros(0)).shape == (0,)


def test_every_vector_of_a_row_is_rounded_as_its_declared_column(monkeypatch):
    # a misspelt name (e.g. "t{i}_target_mm" unformatted) would fall back to 12 digits
    # silently; every name the row builder rounds must be a declared column
    names: list[str] = []
    original = rows.vector

    def recording(name, values):
        names.append(name)
        return original(name, values)

    monkeypatch.setattr(rows, "vector", recording)
    job = Job(two_level_problem(3), parse_method_spec("spring_zeta"), record_traces=True)
    row = solve_job(job).row
    assert {"t0_target_mm", "t1_target_mm", "q_final_rad", "posture_final_mm"} <= set(names)
    assert [name for name in names if schema.column_of(name) is None] == []
    assert all(name in row for name in names)
