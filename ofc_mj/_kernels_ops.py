r"""Operator products, gain solves and element loops of the solver's passes (numba).

An :class:`Operator` stands for a stack of matrices ``M_t`` (``A_t``, ``B_t``,
``H_t`` or a transpose), ``rows x cols`` each, with ``s = 1`` slices for a
time-invariant one (slice 0 serves every ``t``) and ``s = T - 1`` otherwise, in
two arrays: ``F`` (s, w + 2 rows cols) holds each ``M_t`` and then ``M_t'``,
row-major, after ``w`` entries ``val``; when ``sparse``, ``M_t`` is also held in
compressed sparse row form, ``csr`` (s, rows + 1 + w), unsigned 64-bit: the row
pointers ``ptr`` and then the column indices ``idx`` of the nonzero values
``val`` (``w``: the largest slice's nonzero entries; 0 when dense).
The products with an operator at step ``t``::

    op_mul:      out  = M_t X            (part: all, or only out[i, k >= i])
    op_mul_add:  out += sign M_t X       (part: all, only out[i, k >= i], or the
                                          upper triangle of out += sign (M_t X)')
    mul_op_T:    out  = X M_t'           (X general, or exactly symmetric)

are loops over the nonzero entries of ``M_t`` when it is sparse, BLAS otherwise.
The upper-triangle parts serve symmetric results, whose lower triangle is then
mirrored from the upper one (each closing sum is written to both triangles):
what they skip would be overwritten.  A sparse product assigns a row's first
term and adds the others in the order of the row's nonzero entries; a dense one
adds BLAS's product.

Gains: ``X <- W^+ X`` for symmetric PSD ``W`` by Cholesky, or by the
pseudo-inverse (eigendecomposition by cyclic Jacobi, cut-off ``k eps max|eig|``
as in Matlab's ``pinv``) when the factorisation fails or its pivots ``c_ii`` have
``min c_ii < PIVOT_RTOL max c_ii``.

Compilation: every function here is compiled once, for C-contiguous writable
float64 arrays (slices ``X[t]`` of such stacks are too) and int64 indices (the
stack ``Q`` is read-only: only the functions named for it take it), without
the wrappers that would let Python call it (only the kernel of
:mod:`ofc_mj._kernels` has them; :func:`_gain_solve` is the tests' entry).
Their options are numpy int64 scalars (``_FULL``, ``_UPPER``, ...): a Python
constant would be typed as a literal and make a specialisation of its own.  The
element loops of the passes live here too, so that the kernel is a sequence of
calls: numba's code for one array element
access is some forty LLVM instructions, and the size of the kernel's code is
what its compilation time grows with.  An operator is two arrays (and three
scalars) rather than six: numba passes every array as some ten values, at each
call site of the kernel and in the wrapper that unboxes its arguments.
``cache=True``: numba keys each cached function on its own source file only, so
after editing this module delete the
``__pycache__`` of the package (the kernel of :mod:`ofc_mj._kernels` holds
compiled copies of these functions).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

#: Cholesky pivots ``c_ii`` with ``min c_ii < PIVOT_RTOL * max c_ii`` (condition
#: number above about ``1/sqrt(eps)``) send a gain to the pseudo-inverse path.
#: Compiled into the kernels as a constant.
PIVOT_RTOL = float(np.finfo(float).eps ** 0.25)
_EPS = float(np.finfo(float).eps)

#: Options of every internal function: compiled once, cached, callable from compiled code
#: only, with numba's reference counting (``_nrt``) set, not inherited from the caller (the
#: kernel has none); ``_LOOP``: for loops that allocate nothing, without it.
_INTERNAL = dict(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=True)
_LOOP = dict(_INTERNAL, _nrt=False)


class Operator(NamedTuple):
    """A stack M_t (see the module docstring) as the kernels take it: csr (1, 1) when
    dense."""

    sparse: bool
    rows: int
    cols: int
    csr: np.ndarray
    F: np.ndarray

    @property
    def M(self) -> np.ndarray:
        """The stack M (s, rows, cols), a view of F (for Python; the kernels use _dense)."""
        r, c = self.rows, self.cols
        w = self.F.shape[1] - 2 * r * c
        return self.F[:, w : w + r * c].reshape(self.F.shape[0], r, c)


@numba.njit(inline="always")
def _slice(op, t):
    """The slice of the operator serving step t (0 when it is time-invariant)."""
    return t if op.F.shape[0] > 1 else 0


@numba.njit(inline="always")
def _dense(op, t):
    """M_t, a (rows, cols) view of F."""
    r, c = op.rows, op.cols
    w = op.F.shape[1] - 2 * r * c
    return op.F[_slice(op, t), w : w + r * c].reshape((r, c))


@numba.njit(inline="always")
def _dense_T(op, t):
    """M_t', a (cols, rows) view of F."""
    r, c = op.rows, op.cols
    w = op.F.shape[1] - r * c
    return op.F[_slice(op, t), w : w + r * c].reshape((c, r))


@numba.njit(**_LOOP)
def _fill_csr(op):
    """Fill a sparse operator's compressed sparse rows (allocated by the driver, as wide
    as the largest slice's nonzero entries) from its M: each row's nonzero entries in
    the order of their columns."""
    if not op.sparse:
        return
    csr, F, r, c = op.csr, op.F, op.rows, op.cols
    w = F.shape[1] - 2 * r * c
    for t in range(F.shape[0]):
        csr[t, 0] = 0
        q = 0
        for i in range(r):
            for j in range(c):
                v = F[t, w + i * c + j]
                if v != 0.0:
                    csr[t, r + 1 + q] = j
                    F[t, q] = v
                    q += 1
            csr[t, i + 1] = q  # (uint64 arrays: the counts are nonnegative)


# --------------------------------------------------------------------------- dense products
@numba.njit(**_INTERNAL)
def _gemm(a, b, out):
    """out = a b (BLAS, or gemv/dot when a side is a vector, as np.dot picks)."""
    np.dot(a, b, out)


@numba.njit(**_INTERNAL)
def _gemm_tn(a, b, out):
    """out = a' b (BLAS on the transposed view of a)."""
    np.dot(a.T, b, out)


# --------------------------------------------------------------------------- operators
# The sparse loops index with unsigned integers (uint64 ptr and idx, loop counters from
# range(_U(...)); mixing them with signed ones would make floats): numba then emits no
# code for negative indices.  _ONE is the unsigned 1.
_U = np.uint64
_ONE = np.uint64(1)

#: Which entries a product writes (numpy scalars: numba types them int64, where Python
#: ints would be literals, each making a specialisation of its own).
_FULL = np.int64(0)  # all of them
_UPPER = np.int64(1)  # out[i, k >= i] (a symmetric result)
_TUPPER = np.int64(2)  # out[k <= i, i] of the transposed product (_op_mul_add)
#: What _mul_op_T may assume of X.
_GENERAL = np.int64(0)
_SYMMETRIC = np.int64(1)  # exactly symmetric: column j read as row j (contiguous)
#: Whether _congruence_add adds to out or sets it.
_SET = np.int64(0)
_ADD = np.int64(1)


@numba.njit(inline="always")
def _csr_slice(op, t):
    """The CSR slice of the operator serving step t, unsigned."""
    return _U(t) if op.csr.shape[0] > 1 else _U(0)


@numba.njit(**_LOOP)
def _op_mul(op, t, X, out, part):
    """out = M_t X, all of it or (part = _UPPER, for a symmetric result; dense: all of
    it) out[i, k >= i]; sparse: rows of X combined, the inner loops along rows."""
    if not op.sparse:
        _gemm(_dense(op, t), X, out)
        return
    ptr, val, s = op.csr, op.F, _csr_slice(op, t)
    o = _U(op.rows + 1)  # idx[s, q] is ptr[s, o + q]
    c, upper = _U(X.shape[1]), _U(part == _UPPER)
    for i in range(_U(out.shape[0])):
        k0 = i * upper
        q0, q1 = ptr[s, i], ptr[s, i + _ONE]
        if q0 == q1:
            for k in range(k0, c):
                out[i, k] = 0.0
            continue
        a, j = val[s, q0], ptr[s, o + q0]
        for k in range(k0, c):
            out[i, k] = a * X[j, k]
        for q in range(q0 + _ONE, q1):
            a, j = val[s, q], ptr[s, o + q]
            for k in range(k0, c):
                out[i, k] += a * X[j, k]


@numba.njit(**_LOOP)
def _op_mul_add(op, t, X, out, sign, part, dense):
    """out += sign M_t X (sign = +-1): all of it, its upper triangle (part = _UPPER) or
    the upper triangle of out += sign (M_t X)' (part = _TUPPER).  Sparse: one nonzero of
    M_t at a time; dense: sign times BLAS's product, made in dense (1-d, at least rows x
    cols of the product)."""
    if not op.sparse:
        M = _dense(op, t)
        Y = dense[: M.shape[0] * X.shape[1]].reshape((M.shape[0], X.shape[1]))
        _gemm(M, X, Y)
        for i in range(Y.shape[0]):
            if part == _TUPPER:
                for k in range(i + 1):
                    out[k, i] += sign * Y[i, k]
            else:
                for k in range(i if part == _UPPER else 0, Y.shape[1]):
                    out[i, k] += sign * Y[i, k]
        return
    ptr, val, s = op.csr, op.F, _csr_slice(op, t)
    o = _U(op.rows + 1)  # idx[s, q] is ptr[s, o + q]
    c, upper = _U(X.shape[1]), _U(part == _UPPER)
    for i in range(_U(op.rows)):
        k0 = i * upper
        for q in range(ptr[s, i], ptr[s, i + _ONE]):
            a, j = sign * val[s, q], ptr[s, o + q]
            if part == _TUPPER:
                for k in range(i + _ONE):
                    out[k, i] += a * X[j, k]
            else:
                for k in range(k0, c):
                    out[i, k] += a * X[j, k]


@numba.njit(**_LOOP)
def _mul_op_T(X, op, t, out, X_is):
    """out = X M_t'.  Sparse: each nonzero M_t[i, j] adds column j of X to column i of out
    (the first assigns; X_is = _SYMMETRIC: column j read as row j), or, for X of one or
    two rows, each entry summed in turn."""
    if not op.sparse:
        _gemm(X, _dense_T(op, t), out)
        return
    ptr, val, s = op.csr, op.F, _csr_slice(op, t)
    o = _U(op.rows + 1)  # idx[s, q] is ptr[s, o + q]
    rows, r = _U(X.shape[0]), _U(out.shape[1])
    if X_is == _SYMMETRIC:
        for i in range(r):
            q0, q1 = ptr[s, i], ptr[s, i + _ONE]
            if q0 == q1:
                for k in range(rows):
                    out[k, i] = 0.0
                continue
            a, j = val[s, q0], ptr[s, o + q0]
            for k in range(rows):
                out[k, i] = a * X[j, k]
            for q in range(q0 + _ONE, q1):
                a, j = val[s, q], ptr[s, o + q]
                for k in range(rows):
                    out[k, i] += a * X[j, k]
        return
    if rows <= 2:  # the same sums, entry by entry (fewer loops)
        for k in range(rows):
            for i in range(r):
                q0, q1 = ptr[s, i], ptr[s, i + _ONE]
                if q0 == q1:
                    out[k, i] = 0.0
                    continue
                v = val[s, q0] * X[k, ptr[s, o + q0]]
                for q in range(q0 + _ONE, q1):
                    v += val[s, q] * X[k, ptr[s, o + q]]
                out[k, i] = v
        return
    for i in range(r):
        q0, q1 = ptr[s, i], ptr[s, i + _ONE]
        if q0 == q1:
            for k in range(rows):
                out[k, i] = 0.0
            continue
        a, j = val[s, q0], ptr[s, o + q0]
        for k in range(rows):
            out[k, i] = a * X[k, j]
        for q in range(q0 + _ONE, q1):
            a, j = val[s, q], ptr[s, o + q]
            for k in range(rows):
                out[k, i] += a * X[k, j]


# --------------------------------------------------------------------------- element loops
@numba.njit(**_LOOP)
def _all_finite(X):
    """True when every entry of the 2-d array X is finite."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            if not np.isfinite(X[i, j]):
                return False
    return True


@numba.njit(**_LOOP)
def _add_into(out, X):
    """out += X."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] += X[i, j]


@numba.njit(**_LOOP)
def _add_diff_mirror(out, X, Y):
    """out[i, j] += X[i, j] - Y[i, j] for j >= i, each sum also written to out[j, i]: the
    symmetric matrix of the upper triangle."""
    n = _U(out.shape[0])
    for i in range(n):
        for j in range(i, n):
            v = out[i, j] + (X[i, j] - Y[i, j])
            out[i, j] = v
            out[j, i] = v


@numba.njit(**_LOOP)
def _mul_bt(X, Y, out):
    """out = X Y' by loops (each entry summed from 0 in the order of the columns)."""
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            acc = 0.0
            for j in range(X.shape[1]):
                acc += X[a, j] * Y[b, j]
            out[a, b] = acc


@numba.njit(**_LOOP)
def _congruence_add(out, C, X, work, how):
    """out += sum_i C_i X C_i' (how = _ADD), or out = that, summed from zero (_SET); work
    is (m, m).  (With C' for C: sum_i C_i' X C_i.)"""
    m = X.shape[0]
    if how == _SET:
        for a in range(m):
            for b in range(m):
                out[a, b] = 0.0
    for i in range(C.shape[0]):
        for a in range(m):  # work = C_i X
            for b in range(m):
                acc = 0.0
                for u in range(m):
                    acc += C[i, a, u] * X[u, b]
                work[a, b] = acc
        for a in range(m):  # out += work C_i'
            for b in range(m):
                acc = 0.0
                for v in range(m):
                    acc += work[a, v] * C[i, b, v]
                out[a, b] += acc


# --------------------------------------------------------------------------- gains
@numba.njit(**_LOOP)
def _pinvh_solve_into(W, X, S, V, Vt, VtB):
    """X <- W^+ X by the eigendecomposition of the symmetric part of W (cyclic Jacobi),
    cut-off ``k eps max|eig|`` (as pinvh and pinv); S, V, Vt (k, k) and VtB (k, r) are
    work space.

    Jacobi sweeps until the off-diagonal Frobenius norm is below ``eps`` times the
    norm of W: eigenvalues to ``eps ||W||``, as LAPACK's ``syev``.
    """
    k = W.shape[0]
    total = 0.0
    for i in range(k):
        for j in range(k):
            V[i, j] = 1.0 if i == j else 0.0
            S[i, j] = 0.5 * (W[i, j] + W[j, i])
            total += S[i, j] * S[i, j]
    for _sweep in range(100):
        off = 0.0
        for i in range(k):
            for j in range(i + 1, k):
                off += 2.0 * S[i, j] * S[i, j]
        if off <= _EPS * _EPS * total:
            break
        for p in range(k):
            for q in range(p + 1, k):
                if S[p, q] == 0.0:
                    continue
                theta = (S[q, q] - S[p, p]) / (2.0 * S[p, q])
                tt = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    tt = -tt
                c = 1.0 / np.sqrt(tt * tt + 1.0)
                s = tt * c
                for r in range(k):  # S <- S G (columns p, q)
                    srp, srq = S[r, p], S[r, q]
                    S[r, p] = c * srp - s * srq
                    S[r, q] = s * srp + c * srq
                for r in range(k):  # S <- G' S (rows p, q)
                    spr, sqr = S[p, r], S[q, r]
                    S[p, r] = c * spr - s * sqr
                    S[q, r] = s * spr + c * sqr
                for r in range(k):
                    vrp, vrq = V[r, p], V[r, q]
                    V[r, p] = c * vrp - s * vrq
                    V[r, q] = s * vrp + c * vrq
    top = 0.0
    for i in range(k):
        top = max(top, abs(S[i, i]))
    cut = k * _EPS * top
    for i in range(k):
        for j in range(k):
            Vt[j, i] = V[i, j]
    _gemm(Vt, X, VtB)
    for i in range(k):
        f = 1.0 / S[i, i] if abs(S[i, i]) > cut else 0.0
        for j in range(VtB.shape[1]):
            VtB[i, j] *= f
    _gemm(V, VtB, X)


@numba.njit(**_LOOP)
def _gain_solve_into(W, G, X, work, VtB):
    """X = W^+ G for symmetric PSD W (k, k): Cholesky, or the pseudo-inverse when the
    factorisation fails or its pivots say the condition number exceeds ~1/sqrt(eps).
    work: a stack of three (k, k) matrices, VtB (k, r): work space."""
    Lc = work[0]
    k = W.shape[0]
    r = X.shape[1]
    for i in range(k):
        for c in range(r):
            X[i, c] = G[i, c]
    ok = True
    for j in range(k):
        s = W[j, j]
        for q in range(j):
            s -= Lc[j, q] * Lc[j, q]
        if not s > 0.0:
            ok = False
            break
        d = np.sqrt(s)
        Lc[j, j] = d
        for i in range(j + 1, k):
            s2 = W[i, j]
            for q in range(j):
                s2 -= Lc[i, q] * Lc[j, q]
            Lc[i, j] = s2 / d
    if ok and k > 0:
        dmin = Lc[0, 0]
        dmax = Lc[0, 0]
        for j in range(1, k):
            dmin = min(dmin, Lc[j, j])
            dmax = max(dmax, Lc[j, j])
        ok = dmin >= PIVOT_RTOL * dmax
    if not ok:
        _pinvh_solve_into(W, X, Lc, work[1], work[2], VtB)
        return
    for i in range(k):  # Lc Y = X, row by row (inner loops over the r right-hand sides)
        for q in range(i):
            f = Lc[i, q]
            for c in range(r):
                X[i, c] -= f * X[q, c]
        f = 1.0 / Lc[i, i]
        for c in range(r):
            X[i, c] *= f
    for i in range(k - 1, -1, -1):  # Lc' X = Y
        for q in range(i + 1, k):
            f = Lc[q, i]
            for c in range(r):
                X[i, c] -= f * X[q, c]
        f = 1.0 / Lc[i, i]
        for c in range(r):
            X[i, c] *= f


@numba.njit(cache=True)
def _gain_solve(W, Bm):
    """W^+ Bm for symmetric PSD W (k, k), as a new array (see _gain_solve_into); the
    tests' entry."""
    G = np.ascontiguousarray(Bm).copy()
    X, VtB = np.empty_like(G), np.empty_like(G)
    k = W.shape[0]
    _gain_solve_into(np.ascontiguousarray(W).copy(), G, X, np.empty((3, k, k)), VtB)
    return X
