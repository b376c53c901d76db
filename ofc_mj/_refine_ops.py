r"""Products, element loops and small PSD solves of :mod:`ofc_mj._refine_kernels` (numba).

Every matrix is named as a stack and an index, ``(X, i)`` for ``X[i]``: the
problem's stacks (``A``, ``Q``, ``C``, ... at step ``t`` or slice ``i``), the
moments and adjoint ``(Z, t)``, ``(P, t)``, the gains, and the work matrices of
the driver (stacks by shape, :class:`~ofc_mj._refine_kernels.Work`).  Every
function writes into such a matrix and allocates nothing:

* :func:`_mm` -- ``Out_k = X_i Y_j``, ``X_i' Y_j`` or ``X_i Y_j'``;
* :func:`_combine` -- element-wise results of one or two matrices or of their
  blocks: a copy, ``x + y``, ``x - y``, ``2 (x + y)``, ``2 (x - y)``,
  ``-x - y``, the four-block sums ``X_xx + X_xh + X_hx + X_hh`` and
  ``X_xx - X_xh - X_hx + X_hh`` of a joint matrix (2n, 2n), its symmetric part,
  ``blkdiag(X, 0)``;
* :func:`_add_block` -- ``X`` or ``(X + Y)`` added into a block;
* :func:`_sum_products` -- ``c + sum_ij X_ij Y_ij`` or ``c + tr(X Y)``;
* :func:`_fill_closed_loop`, :func:`_fill_system` -- the closed loop ``F`` and
  the block minimiser's (m n)-sized system;
* :func:`_psd` -- with the Jacobi-scaled Cholesky factor of a symmetric PSD
  ``S`` (relative ridge), a solve or the inverse.

Each product is one ``np.dot`` of the same operands as the formula's (the
transposes as transposed views, so that BLAS is called as ``np.dot(a.T, b)``
or ``np.dot(a, b.T)`` calls it), and each loop computes every entry in the
same operations and order as the array expression it stands for (``(a - b) -
c``, ``(-a) - b``, running sums from 0 in the order of the entries), so that
the results are those of the expressions.

Compilation: as :mod:`ofc_mj._kernels_ops` (whose ``_LOOP`` options these use,
and whose products ``a b`` and ``a' b`` :func:`_mm` calls): each function is
compiled once, for C-contiguous writable float64 stacks, int64 indices, offsets
and options (numpy scalars: ``_NN``, ``_SUM``, ...; a Python constant would be
typed as a literal and make a specialisation of its own), without the wrappers
that would let Python call it and without numba's reference counting.  The
views ``X[i]`` are taken here, once per function, not at each call site (numba
emits some forty LLVM instructions for a view, and the caller's compilation
time grows with its code); the variants of a loop are options of one function,
not functions of their own (each compiled function costs about 0.1 s).  The
kernel passes the options as run-time values (:data:`OPTIONS`, an argument of
the kernel), not as constants: with a constant option LLVM specialises the
function to it and inlines it at the call site, which multiplies the kernel's
code by the number of call sites.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ._kernels_ops import _INTERNAL, _LOOP, _gemm, _gemm_tn

#: Which product _mm forms (numpy scalars: numba types them int64, not as literals).
_NN = np.int64(0)  # X Y
_TN = np.int64(1)  # X' Y
_NT = np.int64(2)  # X Y'
#: What _combine writes.
_COPY = np.int64(0)  # x
_SUM = np.int64(1)  # x + y
_DIFF = np.int64(2)  # x - y
_TWICE_SUM = np.int64(3)  # 2 (x + y)
_TWICE_DIFF = np.int64(4)  # 2 (x - y)
_NEG_DIFF = np.int64(5)  # -x - y
_QUAD_SUM = np.int64(6)  # X_xx + X_xh + X_hx + X_hh
_QUAD_DIFF = np.int64(7)  # X_xx - X_xh - X_hx + X_hh
_SYM = np.int64(8)  # (X + X') / 2
_BLKDIAG = np.int64(9)  # blkdiag(X, 0)
#: What _add_block adds (_COPY: X), _sum_products sums (_COPY: sum_ij X_ij Y_ij), _psd
#: computes (_COPY: the solve).
_ADD_SUM = np.int64(1)  # X + Y
_TRACE = np.int64(1)  # tr(X Y)
_INVERSE = np.int64(1)  # the inverse
#: Index or offset 0.
_ZERO = np.int64(0)


class Options(NamedTuple):
    """The options above, as the kernel takes them (at run time: module docstring)."""

    NN: np.int64
    TN: np.int64
    NT: np.int64
    COPY: np.int64
    SUM: np.int64
    DIFF: np.int64
    TWICE_SUM: np.int64
    TWICE_DIFF: np.int64
    NEG_DIFF: np.int64
    QUAD_SUM: np.int64
    QUAD_DIFF: np.int64
    SYM: np.int64
    BLKDIAG: np.int64
    ADD_SUM: np.int64
    TRACE: np.int64
    INVERSE: np.int64


OPTIONS = Options(NN=_NN, TN=_TN, NT=_NT, COPY=_COPY, SUM=_SUM, DIFF=_DIFF, TWICE_SUM=_TWICE_SUM,
                  TWICE_DIFF=_TWICE_DIFF, NEG_DIFF=_NEG_DIFF, QUAD_SUM=_QUAD_SUM,
                  QUAD_DIFF=_QUAD_DIFF, SYM=_SYM, BLKDIAG=_BLKDIAG, ADD_SUM=_ADD_SUM,
                  TRACE=_TRACE, INVERSE=_INVERSE)


@numba.njit(**_INTERNAL)
def _gemm_nt(a, b, out):
    """out = a b' (BLAS on the transposed view of b)."""
    np.dot(a, b.T, out)


@numba.njit(**_LOOP)
def _mm(X, i, Y, j, Out, k, how):
    """``Out_k = X_i Y_j`` (how = _NN), ``X_i' Y_j`` (_TN) or ``X_i Y_j'`` (_NT)."""
    if how == _NN:
        _gemm(X[i], Y[j], Out[k])
    elif how == _TN:
        _gemm_tn(X[i], Y[j], Out[k])
    else:
        _gemm_nt(X[i], Y[j], Out[k])


@numba.njit(**_LOOP)
def _combine(X, i, r0, c0, Y, j, r1, c1, how, Out, k):
    """``Out_k = x op y`` for the blocks ``x = X_i[r0:, c0:]``, ``y = Y_j[r1:, c1:]`` of
    ``Out_k``'s shape, op by how (_COPY: x; _SUM, _DIFF, _TWICE_SUM, _TWICE_DIFF,
    _NEG_DIFF); or, ignoring the offsets and Y, of the whole ``X_i``: _QUAD_SUM,
    _QUAD_DIFF (``X_i`` (2n, 2n), ``Out_k`` (n, n)), _SYM, _BLKDIAG (``Out_k`` larger)."""
    x, out = X[i], Out[k]
    rows, cols = out.shape[0], out.shape[1]
    if how == _QUAD_SUM or how == _QUAD_DIFF:
        n = rows
        for a in range(n):
            for b in range(n):
                if how == _QUAD_SUM:
                    out[a, b] = x[a, b] + x[a, n + b] + x[n + a, b] + x[n + a, n + b]
                else:
                    out[a, b] = x[a, b] - x[a, n + b] - x[n + a, b] + x[n + a, n + b]
        return
    if how == _SYM:
        for a in range(rows):
            for b in range(cols):
                out[a, b] = 0.5 * (x[a, b] + x[b, a])
        return
    if how == _BLKDIAG:
        kr, kc = x.shape[0], x.shape[1]
        for a in range(rows):
            for b in range(cols):
                out[a, b] = x[a, b] if a < kr and b < kc else 0.0
        return
    y = Y[j]
    for a in range(rows):
        for b in range(cols):
            u = x[r0 + a, c0 + b]
            if how == _COPY:
                out[a, b] = u
                continue
            v = y[r1 + a, c1 + b]
            if how == _SUM:
                out[a, b] = u + v
            elif how == _DIFF:
                out[a, b] = u - v
            elif how == _TWICE_SUM:
                out[a, b] = 2.0 * (u + v)
            elif how == _TWICE_DIFF:
                out[a, b] = 2.0 * (u - v)
            else:
                out[a, b] = -u - v


@numba.njit(**_LOOP)
def _add_block(Out, k, r, c, X, i, Y, j, how):
    """``Out_k[r:r+p, c:c+q] += X_i`` (how = _COPY) or ``+= (X_i + Y_j)`` (_ADD_SUM), for
    ``X_i``, ``Y_j`` (p, q)."""
    out, x, y = Out[k], X[i], Y[j]
    for a in range(x.shape[0]):
        for b in range(x.shape[1]):
            if how == _COPY:
                out[r + a, c + b] += x[a, b]
            else:
                out[r + a, c + b] += x[a, b] + y[a, b]


@numba.njit(**_LOOP)
def _sum_products(s, X, i, Y, j, how):
    """``s + sum_ab X_i[a, b] Y_j[a, b]`` (how = _COPY; from ``s = 0``: ``np.sum(X_i *
    Y_j)``) or ``s + tr(X_i Y)`` (_TRACE; ``Y`` the leading block of ``Y_j`` of
    ``X_i``'s transposed shape), added to s entry by entry in the order of the
    entries."""
    x, y = X[i], Y[j]
    for a in range(x.shape[0]):
        for b in range(x.shape[1]):
            if how == _COPY:
                s += x[a, b] * y[a, b]
            else:
                s += x[a, b] * y[b, a]
    return s


@numba.njit(**_LOOP)
def _fill_closed_loop(A, t, N, iBL, iKH, Out, k):
    """``Out_k = F = [[A, -B L], [K H, A - B L - K H]]`` from ``A_t``, ``B L = N_iBL`` and
    ``K H = N_iKH``."""
    a, BL, KH, F = A[t], N[iBL], N[iKH], Out[k]
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            F[i, j] = a[i, j]
            F[i, n + j] = -BL[i, j]
            F[n + i, j] = KH[i, j]
            F[n + i, n + j] = a[i, j] - BL[i, j] - KH[i, j]


@numba.njit(**_LOOP)
def _fill_system(Mm, iMt, iU, Nn, iZhh, iV, Out, k):
    """``Out_k = S``, ``S[a n + b, c n + d] = Mt[a, c] Zhh[b, d] - U[a, c] V[b, d]`` with
    ``Mt, U`` in Mm and ``Zhh, V`` in Nn: the (m n)-sized system of the block minimiser
    (row-major dL)."""
    Mt, U, Zhh, V, S = Mm[iMt], Mm[iU], Nn[iZhh], Nn[iV], Out[k]
    m, n = Mt.shape[0], Zhh.shape[0]
    for a in range(m):
        for b in range(n):
            for c in range(m):
                for e in range(n):
                    S[a * n + b, c * n + e] = Mt[a, c] * Zhh[b, e] - U[a, c] * V[b, e]


@numba.njit(**_LOOP)
def _psd(Ss, si, ridge, how, flat, gi, xi, Xs, xk, Cs, ck, v):
    """For a symmetric PSD ``S = Ss_si`` (N, N): ``x = flat_xi`` (N,), a solution of
    ``S x = g``, ``g = flat_gi`` (how = _COPY), or ``Xs_xk`` (N, N), the inverse
    (_INVERSE), regularised: Jacobi-scaled (``d = 1/sqrt(S_ii)``, 0 where ``S_ii`` is
    below ``ridge`` times the largest), with ``ridge`` added to the scaled (unit)
    diagonal (directions of relative curvature below it barely move; a variable of
    negligible diagonal does not move), by the lower Cholesky factor ``C = Cs_ck`` of
    ``d S d + ridge I`` (1 on the diagonal of the dropped variables).  v: four work
    vectors (rows, at least N long); the result of the other kind is not touched."""
    S, C = Ss[si], Cs[ck]
    N = S.shape[0]
    d, b, y, col = v[0][:N], v[1][:N], v[2][:N], v[3][:N]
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
            s = d[i] * S[i, j] * d[j]
            if i == j:
                s += ridge if d[i] > 0 else 1.0
            for q in range(j):
                s -= C[i, q] * C[j, q]
            if i == j:
                C[j, j] = np.sqrt(s) if s > 0 else np.sqrt(ridge)
            else:
                C[i, j] = s / C[j, j]
    solve = how == _COPY
    g, x, X = flat[gi], flat[xi], Xs[xk]
    for j in range(1 if solve else N):  # C C' col = b: b = d g, or the unit vector e_j
        for i in range(N):
            if solve:
                b[i] = d[i] * g[i]
            else:
                b[i] = 1.0 if i == j else 0.0
        for i in range(N):
            s = b[i]
            for q in range(i):
                s -= C[i, q] * y[q]
            y[i] = s / C[i, i]
        for i in range(N - 1, -1, -1):
            s = y[i]
            for q in range(i + 1, N):
                s -= C[q, i] * col[q]
            col[i] = s / C[i, i]
        for i in range(N):
            if solve:
                x[i] = d[i] * col[i]
            else:
                X[i, j] = d[i] * col[i] * d[j]
