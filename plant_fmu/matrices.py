"""Small dense matrices (7x7 and smaller) as lists of row lists of floats, standard library only.

What the FMUs' set-up needs of linear algebra: products, sums, transposes, the 1-norm, and
solving by LU decomposition with partial pivoting (:func:`solve`, :func:`inverse`). Every
result is computed in one stated order of operations (a sum of products left to right, no
fused multiply-add), so it is the same on every machine and every Python; the orchestrator's
numpy code takes these matrices with ``numpy.asarray``.
"""

from __future__ import annotations

from collections.abc import Sequence

Matrix = list  # list of row lists of floats


class SingularMatrixError(ArithmeticError):
    """A matrix to solve with has a zero pivot (it is singular)."""


def matrix(rows: Sequence[Sequence[float]]) -> Matrix:
    """A new matrix (list of row lists of floats) from any nested sequence."""
    return [[float(v) for v in row] for row in rows]


def zeros(n_rows: int, n_cols: int) -> Matrix:
    return [[0.0] * n_cols for _ in range(n_rows)]


def eye(n: int) -> Matrix:
    out = zeros(n, n)
    for i in range(n):
        out[i][i] = 1.0
    return out


def diag(values: Sequence[float]) -> Matrix:
    out = zeros(len(values), len(values))
    for i, v in enumerate(values):
        out[i][i] = float(v)
    return out


def transpose(a: Matrix) -> Matrix:
    return [list(col) for col in zip(*a)]


def add(a: Matrix, b: Matrix) -> Matrix:
    return [[x + y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def sub(a: Matrix, b: Matrix) -> Matrix:
    return [[x - y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def scale(a: Matrix, k: float) -> Matrix:
    return [[x * k for x in row] for row in a]


def divided(a: Matrix, k: float) -> Matrix:
    """Every entry divided by ``k``."""
    return [[x / k for x in row] for row in a]


def matmul(a: Matrix, b: Matrix) -> Matrix:
    """``a @ b``; each entry the sum of its products from the first on."""
    n_inner = len(b)
    cols = range(len(b[0]))
    out = []
    for row in a:
        new = []
        for j in cols:
            acc = row[0] * b[0][j]
            for k in range(1, n_inner):
                acc += row[k] * b[k][j]
            new.append(acc)
        out.append(new)
    return out


def matvec(a: Matrix, x: Sequence[float]) -> list[float]:
    """``a @ x`` for a vector ``x``."""
    out = []
    for row in a:
        acc = row[0] * x[0]
        for k in range(1, len(x)):
            acc += row[k] * x[k]
        out.append(acc)
    return out


def outer(u: Sequence[float], v: Sequence[float]) -> Matrix:
    return [[x * y for y in v] for x in u]


def norm1(a: Matrix) -> float:
    """The 1-norm: the largest column sum of absolute values."""
    return max(sum(abs(row[j]) for row in a) for j in range(len(a[0])))


def max_abs(a: Matrix) -> float:
    return max(abs(x) for row in a for x in row)


def lu(a: Matrix) -> tuple[Matrix, list[int]]:
    """LU decomposition with partial pivoting (Doolittle, row swaps): ``(LU, perm)`` with the unit
    lower factor below the diagonal of ``LU`` and row ``i`` of the factors from row ``perm[i]`` of ``a``.

    Raises :class:`SingularMatrixError` at a zero pivot (or one that is not finite)."""
    n = len(a)
    m = [list(row) for row in a]
    perm = list(range(n))
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(m[i][k]) > abs(m[p][k]):
                p = i
        pivot = m[p][k]
        if not (pivot != 0.0 and abs(pivot) < float("inf")):
            raise SingularMatrixError(f"the matrix is singular (pivot {pivot!r} in column {k})")
        if p != k:
            m[k], m[p] = m[p], m[k]
            perm[k], perm[p] = perm[p], perm[k]
        for i in range(k + 1, n):
            f = m[i][k] / pivot
            m[i][k] = f
            if f != 0.0:
                row_i, row_k = m[i], m[k]
                for j in range(k + 1, n):
                    row_i[j] -= f * row_k[j]
    return m, perm


def solve(a: Matrix, b: Matrix) -> Matrix:
    """``X`` with ``a X = b`` (``b`` a matrix of right-hand sides) by :func:`lu`."""
    m, perm = lu(a)
    n = len(a)
    cols = len(b[0])
    x = [list(b[perm[i]]) for i in range(n)]
    for i in range(n):  # forward: L y = P b
        for k in range(i):
            f = m[i][k]
            if f != 0.0:
                for j in range(cols):
                    x[i][j] -= f * x[k][j]
    for i in range(n - 1, -1, -1):  # back: U x = y
        for k in range(i + 1, n):
            f = m[i][k]
            if f != 0.0:
                for j in range(cols):
                    x[i][j] -= f * x[k][j]
        d = m[i][i]
        for j in range(cols):
            x[i][j] /= d
    return x


def inverse(a: Matrix) -> Matrix:
    """``a⁻¹`` by :func:`solve` with the identity."""
    return solve(a, eye(len(a)))


def symmetric_part(a: Matrix) -> Matrix:
    """``(a + aᵀ)/2``, as ``0.5 (a + aᵀ)`` entry by entry."""
    n = len(a)
    return [[0.5 * (a[i][j] + a[j][i]) for j in range(n)] for i in range(n)]
