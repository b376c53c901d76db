r"""Element loops and small PSD solves of :mod:`ofc_mj._refine_kernels` (numba).

Every function writes into arrays its caller passes (work matrices of the
driver's :class:`~ofc_mj._refine_kernels.Work`) and allocates nothing:

* block loops on a joint matrix ``X`` (2n, 2n) with blocks ``X_xx, X_xh, X_hx,
  X_hh`` -- copies, sums and differences of two blocks, the four-block sums of
  ``Ps`` and ``Ee``, adding into a block, the symmetric part;
* element-wise sums of two matrices (``X + Y``, ``X - Y``, ``2 (X + Y)``,
  ``2 (X - Y)``, ``-X - Y``) and the running sums ``c + sum_ij X_ij Y_ij`` and
  ``c + tr(X Y)``;
* the Jacobi-scaled Cholesky factor of a symmetric PSD ``S`` with a relative
  ridge, and with it the solve :func:`_psd_solve` and the inverse
  :func:`_pinv_psd` of :mod:`ofc_mj.refine`'s block minimiser.

Each loop computes every entry in the same operations and order as the array
expression it stands for (``(a - b) - c``, ``(-a) - b``, running sums from 0 in
the order of the entries), so that the results are those of the expressions.

Compilation: as :mod:`ofc_mj._kernels_ops` (whose ``_LOOP`` options these use):
each function is compiled once, for C-contiguous writable float64 arrays,
int64 offsets and options (numpy scalars: ``_SUM``, ``_DIFF``, ...), without
the wrappers that would let Python call it, and without numba's reference
counting.  :func:`_gemm_nt` completes :mod:`ofc_mj._kernels_ops`' products
(``a b``, ``a' b``) with ``a b'``: each is one ``np.dot`` on the transposed
view, so that it calls BLAS as ``np.dot(a, b.T)`` does.
"""

from __future__ import annotations

import numba
import numpy as np

from ._kernels_ops import _INTERNAL, _LOOP

#: What _combine writes (numpy scalars: numba types them int64, not as literals).
_SUM = np.int64(0)  # x + y
_DIFF = np.int64(1)  # x - y
_TWICE_SUM = np.int64(2)  # 2 (x + y)
_TWICE_DIFF = np.int64(3)  # 2 (x - y)
_NEG_DIFF = np.int64(4)  # -x - y
#: Offsets of a block (numpy scalars, as above).
_ZERO = np.int64(0)


@numba.njit(**_INTERNAL)
def _gemm_nt(a, b, out):
    """out = a b' (BLAS on the transposed view of b)."""
    np.dot(a, b.T, out)


# --------------------------------------------------------------------------- blocks
@numba.njit(**_LOOP)
def _copy_block(X, r, c, out):
    """out = X[r:r+k, c:c+l] for out (k, l)."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = X[r + i, c + j]


@numba.njit(**_LOOP)
def _combine(X, r0, c0, Y, r1, c1, how, out):
    """out = x op y for the blocks x = X[r0:, c0:], y = Y[r1:, c1:] of out's shape; op
    by how: _SUM, _DIFF, _TWICE_SUM, _TWICE_DIFF or _NEG_DIFF."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            x, y = X[r0 + i, c0 + j], Y[r1 + i, c1 + j]
            if how == _SUM:
                out[i, j] = x + y
            elif how == _DIFF:
                out[i, j] = x - y
            elif how == _TWICE_SUM:
                out[i, j] = 2.0 * (x + y)
            elif how == _TWICE_DIFF:
                out[i, j] = 2.0 * (x - y)
            else:
                out[i, j] = -x - y


@numba.njit(**_LOOP)
def _quad(X, how, out):
    """``X_xx + X_xh + X_hx + X_hh`` (how = _SUM) or ``X_xx - X_xh - X_hx + X_hh``
    (_DIFF), summed left to right, for out (n, n)."""
    n = out.shape[0]
    for i in range(n):
        for j in range(n):
            if how == _SUM:
                out[i, j] = X[i, j] + X[i, n + j] + X[n + i, j] + X[n + i, n + j]
            else:
                out[i, j] = X[i, j] - X[i, n + j] - X[n + i, j] + X[n + i, n + j]


@numba.njit(**_LOOP)
def _add_block(out, r, c, X):
    """out[r:r+k, c:c+l] += X for X (k, l)."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            out[r + i, c + j] += X[i, j]


@numba.njit(**_LOOP)
def _add_sum_block(out, r, c, X, Y):
    """out[r:r+k, c:c+l] += (X + Y) for X, Y (k, l)."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            out[r + i, c + j] += X[i, j] + Y[i, j]


@numba.njit(**_LOOP)
def _sym_into(X, out):
    """``out = (X + X') / 2``."""
    k = X.shape[0]
    for i in range(k):
        for j in range(k):
            out[i, j] = 0.5 * (X[i, j] + X[j, i])


@numba.njit(**_LOOP)
def _terminal(Q, P):
    """``P = blkdiag(Q, 0)``."""
    n = Q.shape[0]
    for i in range(P.shape[0]):
        for j in range(P.shape[1]):
            P[i, j] = Q[i, j] if i < n and j < n else 0.0


@numba.njit(**_LOOP)
def _fill_closed_loop(A, BL, KH, F):
    """``F = [[A, -B L], [K H, A - B L - K H]]`` from ``B L`` and ``K H``."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            F[i, j] = A[i, j]
            F[i, n + j] = -BL[i, j]
            F[n + i, j] = KH[i, j]
            F[n + i, n + j] = A[i, j] - BL[i, j] - KH[i, j]


# --------------------------------------------------------------------------- sums
@numba.njit(**_LOOP)
def _dot_add(c, X, Y):
    """``c + sum_ij X_ij Y_ij``, added entry by entry in the order of the entries (from
    ``c = 0``: ``np.sum(X * Y)``)."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            c += X[i, j] * Y[i, j]
    return c


@numba.njit(**_LOOP)
def _trace_add(c, X, Y):
    """``c + tr(X Y_k)``, ``Y_k`` the leading block of Y of X's transposed shape, added
    entry by entry."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            c += X[i, j] * Y[j, i]
    return c


# --------------------------------------------------------------------------- PSD solves
@numba.njit(**_LOOP)
def _scaled_cholesky(S, ridge, d, C):
    """For a symmetric PSD ``S`` (N, N): the Jacobi scaling ``d`` (``1/sqrt(S_ii)``, 0
    where ``S_ii`` is below ``ridge`` times the largest) and the lower Cholesky factor
    ``C`` of ``d S d + ridge I`` (1 on the diagonal of the dropped variables)."""
    N = S.shape[0]
    top = 0.0
    for i in range(N):
        top = max(top, S[i, i])
    for i in range(N):
        d[i] = 0.0
        if S[i, i] > ridge * top:
            d[i] = 1.0 / np.sqrt(S[i, i])
        for j in range(N):
            C[i, j] = 0.0
    for j in range(N):
        for i in range(j, N):
            v = d[i] * S[i, j] * d[j]
            if i == j:
                v += ridge if d[i] > 0 else 1.0
            for k in range(j):
                v -= C[i, k] * C[j, k]
            if i == j:
                C[j, j] = np.sqrt(v) if v > 0 else np.sqrt(ridge)
            else:
                C[i, j] = v / C[j, j]


@numba.njit(**_LOOP)
def _cholesky_solve(C, b, y, x):
    """``x`` with ``C C' x = b`` for a lower triangular ``C`` (y: work, as long as b)."""
    N = b.shape[0]
    for i in range(N):
        v = b[i]
        for k in range(i):
            v -= C[i, k] * y[k]
        y[i] = v / C[i, i]
    for i in range(N - 1, -1, -1):
        v = y[i]
        for k in range(i + 1, N):
            v -= C[k, i] * x[k]
        x[i] = v / C[i, i]


@numba.njit(**_LOOP)
def _psd_solve(S, g, ridge, out, d, C, db, y, x):
    """``out``, a solution of ``S out = g`` for a symmetric PSD ``S``: Jacobi-scaled, with
    ``ridge`` added to the scaled (unit) diagonal (directions of relative curvature
    below it barely move; a variable of negligible diagonal does not move).  d, db, y,
    x (as long as g) and C (as S): work."""
    _scaled_cholesky(S, ridge, d, C)
    for i in range(g.shape[0]):
        db[i] = d[i] * g[i]
    _cholesky_solve(C, db, y, x)
    for i in range(g.shape[0]):
        out[i] = d[i] * x[i]


@numba.njit(**_LOOP)
def _pinv_psd(S, ridge, out, d, C, e, y, col):
    """``out``, the inverse of a symmetric PSD ``S`` regularised as in :func:`_psd_solve`;
    d, e, y, col (N,) and C (N, N): work."""
    N = S.shape[0]
    _scaled_cholesky(S, ridge, d, C)
    for j in range(N):
        e[j] = 0.0
    for j in range(N):
        e[j] = 1.0
        _cholesky_solve(C, e, y, col)
        e[j] = 0.0
        for i in range(N):
            out[i, j] = d[i] * col[i] * d[j]


@numba.njit(**_LOOP)
def _fill_system(Mt, Zhh, U, V, S):
    """``S[a n + b, c n + d] = Mt[a, c] Zhh[b, d] - U[a, c] V[b, d]``: the (m n)-sized
    system of the block minimiser (row-major dL)."""
    m, n = Mt.shape[0], Zhh.shape[0]
    for a in range(m):
        for b in range(n):
            for c in range(m):
                for e in range(n):
                    S[a * n + b, c * n + e] = Mt[a, c] * Zhh[b, e] - U[a, c] * V[b, e]
