"""The allocation-free linear algebra of ``dls_nullspace`` against LAPACK (SciPy)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import lstsq, svd

from ikbench.methods.numerics.small_linalg import (
    householder_qr,
    jacobi_svd,
    min_norm_solve,
    qr_abs_det,
    qr_certifies_rank,
    qr_work_size,
    subtract_row_space,
    subtract_row_space_qr,
    svd_work_size,
)

SHAPES = [(1, 1), (3, 7), (6, 7), (6, 9), (6, 17), (7, 7), (9, 6), (12, 9)]


def matrix(m: int, n: int, rank: int | None = None, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rank = min(m, n) if rank is None else rank
    return rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))


def row_space_projector(X: np.ndarray, rcond: float) -> np.ndarray:
    _, s, vt = svd(X, full_matrices=False)
    v = vt[s > rcond * s[0]]
    return v.T @ v


@pytest.mark.parametrize(("m", "n"), SHAPES)
def test_jacobi_svd_gives_lapacks_singular_values_and_least_squares(m, n):
    X = matrix(m, n)
    work, s = np.zeros(svd_work_size(m, n)), np.zeros(m)
    jacobi_svd(X, work, s, True)
    expected = np.zeros(m)
    expected[: min(m, n)] = svd(X, compute_uv=False)
    np.testing.assert_allclose(np.sort(s), np.sort(expected), rtol=1e-13, atol=1e-13 * s.max())
    y, out = np.random.default_rng(1).normal(size=m), np.zeros(n)
    min_norm_solve(m, n, work, s, y, out)
    np.testing.assert_allclose(out, lstsq(X, y)[0], rtol=0, atol=1e-12)
    P = np.eye(n)
    subtract_row_space(P, m, n, work, s, 1e-10)
    np.testing.assert_allclose(P, np.eye(n) - row_space_projector(X, 1e-10), atol=1e-13)
    assert np.array_equal(P, P.T)


@pytest.mark.parametrize(("m", "n", "rank"), [(6, 9, 4), (3, 6, 2), (9, 6, 3)])
def test_rank_deficient_matrices_get_the_projector_and_solution_of_their_rank(m, n, rank):
    X = matrix(m, n, rank, seed=2)
    work, s = np.zeros(svd_work_size(m, n)), np.zeros(m)
    jacobi_svd(X, work, s, True)
    P = np.eye(n)
    subtract_row_space(P, m, n, work, s, 1e-10)
    np.testing.assert_allclose(P, np.eye(n) - row_space_projector(X, 1e-10), atol=1e-12)
    y, out = np.random.default_rng(3).normal(size=m), np.zeros(n)
    min_norm_solve(m, n, work, s, y, out)
    np.testing.assert_allclose(out, lstsq(X, y)[0], rtol=0, atol=1e-10)


@pytest.mark.parametrize(("m", "n"), [(mn[0], mn[1]) for mn in SHAPES if mn[0] <= mn[1]])
def test_householder_qr_gives_the_projector_and_the_manipulability(m, n):
    X = matrix(m, n, seed=4)
    work, order = np.zeros(qr_work_size(m, n)), np.zeros(n, dtype=np.int64)
    householder_qr(X, work, order)
    assert qr_certifies_rank(m, n, work, order, 1e-10)
    assert qr_abs_det(m, n, work, 2.0) == pytest.approx(
        np.prod(svd(X, compute_uv=False) / 2.0), rel=1e-12
    )
    P = np.eye(n)
    subtract_row_space_qr(P, m, n, work, order)
    np.testing.assert_allclose(P, np.eye(n) - row_space_projector(X, 1e-10), atol=1e-13)
    assert np.array_equal(P, P.T)


def test_qr_does_not_certify_a_rank_deficient_matrix():
    X = matrix(3, 6, 2, seed=5)
    work, order = np.zeros(qr_work_size(3, 6)), np.zeros(6, dtype=np.int64)
    householder_qr(X, work, order)
    assert not qr_certifies_rank(3, 6, work, order, 1e-10)


def test_zero_columns_stay_exactly_zero_in_the_projectors():
    """A clamped joint's zeroed column: its row and column of P stay those of I exactly."""
    X = matrix(6, 9, seed=6)
    X[:, [2, 7]] = 0.0
    work, order = np.zeros(qr_work_size(6, 9)), np.zeros(9, dtype=np.int64)
    householder_qr(X, work, order)
    P = np.eye(9)
    subtract_row_space_qr(P, 6, 9, work, order)
    svd_work, s = np.zeros(svd_work_size(6, 9)), np.zeros(6)
    jacobi_svd(X, svd_work, s, False)
    P_svd = np.eye(9)
    subtract_row_space(P_svd, 6, 9, svd_work, s, 1e-10)
    for projector in (P, P_svd):
        for j in (2, 7):
            expected = np.zeros(9)
            expected[j] = 1.0
            assert np.array_equal(projector[j], expected)
            assert np.array_equal(projector[:, j], expected)
