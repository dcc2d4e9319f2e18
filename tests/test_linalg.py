"""test_linalg.py - the kernels' unrolled linear algebra (codegen/emit/linalg.py) against numpy's LAPACK routes."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from codegen.emit.linalg import HouseholderQR, sparse_order, spd_solve

# Householder QR is backward stable: the error of x is about cond(A) * eps (2.2e-16). The matrices
# below have cond(A) <= ~1e4, so 1e-10 relative leaves a margin of ~50; det is a product of m
# factors each exact to a few eps, hence 1e-12 relative for m <= 15.
TOL_X, TOL_DET = 1e-10, 1e-12


def _solve_numeric(A: np.ndarray, B: np.ndarray, order=None) -> tuple[np.ndarray, float]:
    m = A.shape[0]
    a = ca.SX.sym("a", m, m)
    b = ca.SX.sym("b", m, B.shape[1])
    if order is None:
        qr = HouseholderQR(a)
        x = qr.solve(b)
    else:
        rows, cols = order
        qr = HouseholderQR(a[rows, cols])
        x = qr.solve(b[rows, :])[[cols.index(k) for k in range(m)], :]
    f = ca.Function("f", [a, b], [x, qr.det])
    X, det = f(A, B)
    return np.array(X), float(det)


def _sign(order: list[int]) -> int:
    return round(np.linalg.det(np.eye(len(order))[order]))


@pytest.mark.parametrize("m", [1, 2, 3, 5, 9, 15])
def test_qr_solves_and_det_dense(m: int) -> None:
    rng = np.random.default_rng(m)
    A = rng.normal(size=(m, m)) + 2 * np.eye(m) * (rng.random() > 0.5)
    B = rng.normal(size=(m, 4))
    X, det = _solve_numeric(A, B)
    np.testing.assert_allclose(A @ X, B, rtol=0, atol=TOL_X * np.abs(B).max() * np.linalg.cond(A))
    assert det == pytest.approx(np.linalg.det(A), rel=TOL_DET * np.linalg.cond(A))


def _block_pattern(blocks: int, local: int, shared: int, rng) -> np.ndarray:
    """Rows in blocks of (local + 1); each block touches its own `local` columns and every shared one."""
    rows = blocks * (local + 1)
    m = blocks * local + shared
    assert rows == m, "square by construction"
    A = np.zeros((m, m))
    for b in range(blocks):
        r = slice(b * (local + 1), (b + 1) * (local + 1))
        A[r, b * local:(b + 1) * local] = rng.normal(size=(local + 1, local))
        A[r, blocks * local:] = rng.normal(size=(local + 1, shared))
    return A


@pytest.mark.parametrize("blocks,local,shared", [(5, 2, 5), (3, 2, 3), (4, 1, 4)])
def test_sparse_order_solves_the_same_system(blocks: int, local: int, shared: int) -> None:
    """The loops' pattern of the Stewart platform (5 blocks of 3 rows, 2 own + 5 shared columns) and the
    Delta's (3 blocks, 2 own + 3 shared): the permuted factorization solves A x = b and gives det A."""
    rng = np.random.default_rng(blocks * 10 + local)
    A = _block_pattern(blocks, local, shared, rng)
    # scramble rows and columns so that the order has to be found, not read off
    pr, pc = rng.permutation(len(A)), rng.permutation(len(A))
    A = A[pr][:, pc]
    B = rng.normal(size=(len(A), 3))
    order = sparse_order([[x != 0 for x in row] for row in A])
    assert sorted(order[0]) == list(range(len(A))) and sorted(order[1]) == list(range(len(A)))
    X, det = _solve_numeric(A, B, order)
    np.testing.assert_allclose(A @ X, B, rtol=0, atol=TOL_X * np.abs(B).max() * np.linalg.cond(A))
    signed = _sign(order[0]) * _sign(order[1]) * det
    assert signed == pytest.approx(np.linalg.det(A), rel=TOL_DET * np.linalg.cond(A))


def test_sparse_order_keeps_loops_local() -> None:
    """On the Stewart pattern with rows and columns scrambled, the order eliminates each block's own
    columns inside the block first, so the factorization has fewer operations than in the given order."""
    rng = np.random.default_rng(7)
    A = _block_pattern(5, 2, 5, rng)
    pr, pc = rng.permutation(15), rng.permutation(15)
    A = A[pr][:, pc]
    rows, cols = sparse_order([[x != 0 for x in row] for row in A])
    assert {int(pc[c]) for c in cols[:10]} == set(range(10))       # the ten own columns come first
    a = ca.SX.sym("a", 15, 15)
    sym = ca.SX(15, 15)
    for i, j in zip(*np.nonzero(A)):
        sym[int(i), int(j)] = a[int(i), int(j)]
    dense = ca.Function("d", [a], [HouseholderQR(sym).det]).n_instructions()
    sparse = ca.Function("s", [a], [HouseholderQR(sym[rows, cols]).det]).n_instructions()
    assert sparse < dense / 2, (sparse, dense)


def test_zero_column_gives_zero_det_and_finite_values() -> None:
    """A structurally singular matrix: det is exactly 0 (the C refuses it), and nothing divides by zero."""
    A = np.array([[1.0, 0.0], [2.0, 0.0]])
    X, det = _solve_numeric(A, np.array([[1.0], [1.0]]))
    assert det == 0.0 and np.all(np.isfinite(X))


def test_spd_solve_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    M = rng.normal(size=(6, 6))
    A = M @ M.T + 6 * np.eye(6)
    b = rng.normal(size=6)
    a, bb = ca.SX.sym("a", 6, 6), ca.SX.sym("b", 6)
    x, piv = spd_solve(a, bb)
    X, P = ca.Function("f", [a, bb], [x, piv])(A, b)
    np.testing.assert_allclose(np.array(X).ravel(), np.linalg.solve(A, b), rtol=1e-12)
    d = np.diag(np.linalg.cholesky(A)) ** 2          # the LDLᵀ pivots are the squared Cholesky diagonal
    np.testing.assert_allclose(np.array(P).ravel(), d / np.diag(A), rtol=1e-12)
