"""linalg.py - unrolled symbolic linear algebra for the kernels: LDLᵀ for D, Householder QR for the loops' Jacobian."""
from __future__ import annotations

import casadi as ca

from codegen.derive.symbols import permutation_sign
from codegen.emit.to_casadi import nonzero


def row_major(m: ca.SX) -> ca.SX:
    """m's entries as one column, row by row (the C's layout of a matrix)."""
    return ca.reshape(m.T, m.numel(), 1)


def spd_solve(A: ca.SX, b: ca.SX) -> tuple[ca.SX, ca.SX]:
    """x with A x = b for a symmetric positive definite A, by a symbolic LDLᵀ factorization; and its pivot ratios.

    No pivoting and no square root: A = ρᵀD'ρ is positive definite wherever the model
    is accepted, so every pivot is positive there. For the small n here this is a handful
    of operations, where CasADi's general symbolic solve builds a QR factorization. A
    fused kernel also runs where σ fails; a zero pivot is then replaced by 1 (nonzero),
    so nothing divides by zero, and the C discards the result.
    """
    n = A.size1()
    L = [[ca.SX(0)] * n for _ in range(n)]
    d = [ca.SX(0)] * n
    for j in range(n):
        d[j] = A[j, j] - sum((L[j][k] * L[j][k] * d[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), ca.SX(0))) / nonzero(d[j])
    y = [ca.SX(0)] * n
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    x = [ca.SX(0)] * n
    for i in reversed(range(n)):
        x[i] = y[i] / nonzero(d[i]) - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    # each pivot over its diagonal entry: 1 for a diagonal A, near 0 where A is near singular (exactly 0
    # where a pivot is, and the solve above is then meaningless), so the C can refuse it
    ratios = [d[i] / nonzero(A[i, i]) for i in range(n)]
    return ca.vertcat(*x), ca.vertcat(*ratios)


class HouseholderQR:
    """A = Q R of a square SX matrix by Householder reflections, unrolled; solve() reuses it for any right side.

    Backward stable without pivoting, so no branch is taken on the values. Structural zeros
    stay zeros (CasADi folds 0·x), so a sparse A costs less than a dense one. `det` is
    det A = (−1)^m Π R_kk (each of the m reflections has determinant −1). A zero column
    makes its reflection the identity (nonzero() guards the division); R_kk is then 0 and
    so is det, which the C refuses before any result is used.
    """

    def __init__(self, A: ca.SX) -> None:
        m = A.size1()
        self.m = m
        R = [[A[i, j] for j in range(m)] for i in range(m)]
        self.reflectors: list[tuple[int, list[ca.SX], ca.SX]] = []
        det = ca.SX(1)
        for k in range(m):
            x = [R[i][k] for i in range(k, m)]
            norm = ca.sqrt(sum((xi * xi for xi in x[1:]), x[0] * x[0]))
            sign = ca.if_else(x[0] < 0, -1, 1)
            alpha = -sign * norm                         # R_kk; v = x − alpha e1 avoids cancellation
            v = [x[0] - alpha] + x[1:]
            scale = 2 / nonzero(sum((vi * vi for vi in v[1:]), v[0] * v[0]))
            self.reflectors.append((k, v, scale))
            R[k][k] = alpha
            for i in range(k + 1, m):
                R[i][k] = ca.SX(0)
            for j in range(k + 1, m):
                dot = sum((v[i - k] * R[i][j] for i in range(k + 1, m)), v[0] * R[k][j]) * scale
                for i in range(k, m):
                    R[i][j] = R[i][j] - dot * v[i - k]
            det = det * (-alpha)
        self.R = R
        self.det = det

    def solve(self, B: ca.SX) -> ca.SX:
        """X with A X = B (B: m x r)."""
        m = self.m
        cols = []
        for c in range(B.size2()):
            y = [B[i, c] for i in range(m)]
            for k, v, scale in self.reflectors:
                dot = sum((v[i - k] * y[i] for i in range(k + 1, m)), v[0] * y[k]) * scale
                for i in range(k, m):
                    y[i] = y[i] - dot * v[i - k]
            x = [ca.SX(0)] * m
            for i in reversed(range(m)):
                acc = y[i] - sum((self.R[i][j] * x[j] for j in range(i + 1, m)), ca.SX(0))
                x[i] = acc / nonzero(self.R[i][i])
            cols.append(ca.vertcat(*x))
        return ca.horzcat(*cols) if cols else ca.SX(m, 0)


def sparse_order(pattern: list[list[bool]]) -> tuple[list[int], list[int]]:
    """A row and a column order of a square structural pattern for HouseholderQR with little fill-in.

    Greedy, by simulation: each step takes the remaining column touching the fewest remaining
    rows (ties: the lowest index), one of those rows as its pivot row, and gives every touched
    row the union of their patterns (what a reflection of those rows fills in). Any order is a
    valid factorization; this one keeps a loop's own coordinates inside its own rows, so a
    mechanism of k loops costs k small blocks and one dense block of the shared coordinates
    (the Stewart platform's 15 x 15 φ_p: ten 3-row steps and a 5 x 5 block).
    """
    m = len(pattern)
    rows = {r: {c for c in range(m) if pattern[r][c]} for r in range(m)}
    free_rows, free_cols = set(range(m)), set(range(m))
    row_order: list[int] = []
    col_order: list[int] = []
    for _ in range(m):
        def touched(c: int) -> list[int]:
            return sorted(r for r in free_rows if c in rows[r])
        col = min(sorted(free_cols), key=lambda c: (len(touched(c)) or m + 1))
        hit = touched(col) or [min(free_rows)]
        pivot = min(hit, key=lambda r: (len(rows[r] & free_cols), r))
        union = set().union(*(rows[r] for r in hit)) & free_cols
        for r in hit:
            rows[r] = rows[r] | union
        row_order.append(pivot)
        col_order.append(col)
        free_rows.discard(pivot)
        free_cols.discard(col)
    return row_order, col_order


def _cross(a: list, b: list) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a: list, b: list) -> ca.SX:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class LegPlatformSolve:
    """A X = B for the 9 x 9 loop Jacobian of a platform on three legs (derive.spatial_closed), by its blocks.

    Loop i's 3 rows are non-zero only in its leg's 2 columns, U_i = [c_1 c_2], and the
    platform's 3 columns, P_i. With n_i = c_1 × c_2 (normal to U_i), Q_i = [c_1 c_2 n_i] has
    det Q_i = |n_i|² and Q_i⁻¹'s rows (c_2 × n_i, n_i × c_1, n_i)/|n_i|². Its last row
    eliminates the leg: M X_p = (n_iᵀ B_i)_i with M's rows n_iᵀ P_i (3 x 3, by its adjugate),
    then each leg's 2 rows X_i = (c_2 × n_i, n_i × c_1)ᵀ (B_i − P_i X_p)/|n_i|². So
    det A = ± det M (the sign of the rows' and columns' permutation into block order), zero
    exactly where A is singular: at a leg's gimbal lock n_i = 0, or where the n_iᵀP_i are
    dependent. Divisors are guarded by nonzero(), as HouseholderQR's; the C refuses det = 0.
    """

    def __init__(self, A: ca.SX, legs: list[tuple[int, int]], platform: tuple[int, int, int]) -> None:
        self.legs, self.platform = legs, platform
        self.c = [[[A[3 * i + r, j] for r in range(3)] for j in cols] for i, cols in enumerate(legs)]
        self.P = [[[A[3 * i + r, j] for j in platform] for r in range(3)] for i in range(len(legs))]
        self.n = [_cross(c1, c2) for c1, c2 in self.c]
        self.nn = [nonzero(_dot(n, n)) for n in self.n]
        M = [[sum((self.n[i][r] * self.P[i][r][k] for r in range(1, 3)), self.n[i][0] * self.P[i][0][k])
              for k in range(3)] for i in range(3)]
        adj = [[M[(j + 1) % 3][(i + 1) % 3] * M[(j + 2) % 3][(i + 2) % 3]
                - M[(j + 1) % 3][(i + 2) % 3] * M[(j + 2) % 3][(i + 1) % 3] for j in range(3)] for i in range(3)]
        det_m = sum((M[0][k] * adj[k][0] for k in range(1, 3)), M[0][0] * adj[0][0])
        self.adj, self.det_m = adj, nonzero(det_m)
        # rows in block order: each loop's first two rows, then the three third rows; columns: legs, platform
        rows = [3 * i + r for i in range(3) for r in range(2)] + [3 * i + 2 for i in range(3)]
        cols = [j for pair in legs for j in pair] + list(platform)
        self.det = permutation_sign(rows) * permutation_sign(cols) * det_m

    def solve(self, B: ca.SX) -> ca.SX:
        """X with A X = B (B: 9 x r)."""
        out = []
        for col in range(B.size2()):
            b = [[B[3 * i + r, col] for r in range(3)] for i in range(3)]
            rhs = [_dot(self.n[i], b[i]) for i in range(3)]
            xp = [sum((self.adj[k][i] * rhs[i] for i in range(1, 3)), self.adj[k][0] * rhs[0]) / self.det_m
                  for k in range(3)]
            x = [ca.SX(0)] * 9
            for k, j in enumerate(self.platform):
                x[j] = xp[k]
            for i, (j1, j2) in enumerate(self.legs):
                r = [b[i][row] - sum((self.P[i][row][k] * xp[k] for k in range(1, 3)), self.P[i][row][0] * xp[0])
                     for row in range(3)]
                c1, c2 = self.c[i]
                x[j1] = _dot(_cross(c2, self.n[i]), r) / self.nn[i]
                x[j2] = _dot(_cross(self.n[i], c1), r) / self.nn[i]
            out.append(ca.vertcat(*x))
        return ca.horzcat(*out)
