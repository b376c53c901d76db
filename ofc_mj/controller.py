r"""Iterative Kalman-LQG solver for the modified LQG problem (Todorov 2005).

For the model of :mod:`ofc_mj.problem` -- control-dependent noise ``B C_i u``,
state-dependent sensory noise ``D_i x``, additive ``C0`` and ``D0``, internal
estimation noise ``E0``, uncertain initial state ``S1`` -- with the control law
``u_t = -L_t xhat_t`` and the filter ``xhat_{t+1} = A xhat + B u + K_t (y - H xhat)``,
:func:`solve` alternates the two passes of Todorov's ``kalman_lqg.m``, with
``A, B, H, R`` read at step ``t`` (``EE = E0 E0'``, ``CC = C0 C0'``)::

  forward (filter) pass for the current L, from SiE_1 = S1, SiX_1 = x1 x1', SiXE_1 = 0:
    P_t    = SiE + SiX + SiXE + SiXE'                              (= E[x_t x_t'])
    K_t    = A SiE H' (H SiE H' + D0 D0' + sum_i D_i P_t D_i')^+
    SiE'   = EE + CC + (A - K H) SiE A' + sum_i B C_i L SiX L' C_i' B'
    SiX'   = EE + K H SiE A' + (A - B L) SiX (A - B L)'
             + (A - B L) SiXE H' K' + K H SiXE' (A - B L)'
    SiXE'  = (A - B L) SiXE (A - K H)' - EE

  backward (control) pass for the current K, from Sx_T = Q_T, Se_T = 0, s_T = 0
  (Sx, Se, s on the right-hand sides at t+1):
    M_t    = R + B' Sx B + sum_i C_i' B' (Sx + Se) B C_i
    L_t    = M_t^+ B' Sx A
    Sx_t   = Q_t + A' Sx (A - B L) + sum_i D_i' K' Se K D_i
    Se_t   = A' Sx B L + (A - K H)' Se (A - K H)
    s_t    = s + tr(Sx CC) + tr(Se (K D0 D0' K' + EE + CC))

``SiE`` is the covariance of the estimation error ``e = x - xhat``, ``SiX`` the
non-centred second moment of ``xhat``, ``SiXE`` the cross moment ``E[xhat e']``.
The expected cost-to-go is ``v_t(x, e) = x' Sx_t x + e' Se_t e + s_t``, so the
expected total cost ``E[sum_{t<=T} x_t' Q_t x_t + sum_{t<T} u_t' R_t u_t]`` of the
pair ``(K, L)`` is::

    cost = x1' Sx_1 x1 + tr((Sx_1 + Se_1) S1) + s_1.

Iteration (``kalman_lqg.m``'s order): each iteration is a forward pass with the
current ``L`` followed by a backward pass with the new ``K``; the first forward
pass uses ``L = 0`` (or ``init``).  The returned ``K`` is the one of the last
forward pass, ``L`` is optimal for it, and ``cost``, ``Sx``, ``Se``, ``s``
belong to that pair.

Convergence (a reading, and a parameter): ``kalman_lqg.m`` stops when the
absolute change of the cost is below 1e-15.  The cost is stationary at the
optimum, so its change is of the order of the square of the gains' change and
that rule can stop with gains still moving.  :func:`solve` stops when::

    max|L - L_prev| / max|L|  <  tol,   max|K - K_prev| / max|K|  <  tol,
    |cost - cost_prev| / |cost|  <  tol,

so that the returned gains are converged (typically one to three iterations
more than ``kalman_lqg.m``).

Gains: the reference uses pseudo-inverses.  Both ``M_t`` and the innovation
covariance ``W_t = H SiE H' + D0 D0' + ...`` are symmetric PSD; each is solved
by Cholesky, and pseudo-inverted instead (eigendecomposition by cyclic Jacobi,
cut-off ``k eps max|eig|`` as in Matlab's ``pinv`` and :func:`scipy.linalg.pinvh`)
when the factorisation fails or its pivots ``c_ii`` have
``min c_ii < eps^(1/4) max c_ii`` (condition number above about ``1/sqrt(eps)``).
Better conditioned matrices give ``pinv``'s result to rounding; singular ones
(``S1 = 0`` and no ``D0`` at ``t = 1``) get exactly the pseudo-inverse.

Implementation: the iteration and its two passes are numba-compiled loops
(``cache=True``: the first call in a fresh environment compiles for about
20-30 s, later processes load the cache in about a second).  Each pass
allocates its work matrices once and writes every product into one of them.
``SiE``, ``SiX``, ``Sx`` and ``Se`` are made exactly symmetric at every step (the
upper triangle of the sum of the step's terms is computed and mirrored): in
this arrangement of the updates an antisymmetric rounding error would grow like
``|eig A|^2`` per step (a long unstable-``A`` horizon drifts visibly without it).
Closed-loop terms are expanded, ``(A - B L) X (A - B L)' = A X A' - B L X A' -
(B L X A')' + B L X L' B'`` and ``(A - K H)' Se (A - K H) = A' Se A - H' K' Se A -
(H' K' Se A)' + H' K' Se K H``, so that every product is with one of ``A``, ``B``,
``H`` or with a thin ``L`` or ``K``.  Each of ``A``, ``B``, ``H`` with at most
``SPARSE_DENSITY`` nonzero entries in every step (delay-augmented states, states
that carry targets, selection matrices) is applied in compressed sparse row form
by loops over its nonzero entries, the others and the products with ``L`` and
``K`` by BLAS; a time-invariant matrix is held once.  Noise terms that are
identically zero are skipped (with ``E0 = 0``, ``SiXE`` stays zero; without ``C``
and ``D``, ``SiX`` does not influence ``K``).  The passes run without per-step
checks; if a result is not finite, that pass is run again with checks, and
:class:`SolverError` names the pass and the first bad time step.
"""

from __future__ import annotations

import dataclasses
import warnings

import numba
import numpy as np

from .problem import Problem

__all__ = ["ConvergenceWarning", "Solution", "SolverError", "solve"]

#: Cholesky pivots ``c_ii`` with ``min c_ii < PIVOT_RTOL * max c_ii`` (condition
#: number above about ``1/sqrt(eps)``) send a gain to the pseudo-inverse path.
#: Compiled into the kernels as a constant.
PIVOT_RTOL = float(np.finfo(float).eps ** 0.25)
#: A time-invariant A with at most this fraction of nonzero entries is applied
#: as a sparse matrix (delay-augmented and target-carrying states are sparse).
SPARSE_DENSITY = 0.25
_EPS = float(np.finfo(float).eps)


class SolverError(np.linalg.LinAlgError):
    """Numerical failure (non-finite values) in a pass of :func:`solve`."""


class ConvergenceWarning(UserWarning):
    """:func:`solve` stopped at ``max_iter`` before the relative change fell below ``tol``."""


@dataclasses.dataclass(frozen=True, eq=False)
class Solution:
    r"""Output of :func:`solve`: mutually optimal filter and control gains.

    Attributes:
      L: control gains, (T-1, m, n); ``u_t = -L_t xhat_t``.
      K: filter gains, (T-1, n, p).
      cost: expected total cost ``E[sum_t x_t' Q_t x_t + sum_t u_t' R_t u_t]`` of (K, L).
      cost_history: expected cost after each iteration, (iterations,).
      iterations: number of forward-backward iterations run.
      converged: whether the relative change fell below ``tol``.
      relative_change: the largest of the relative changes of L, K and cost in
        the last iteration (``inf`` after a single iteration).
      x_mean: noise-free mean path, (T, n): ``x_1 = x1``,
        ``x_{t+1} = (A_t - B_t L_t) x_t`` (the estimate equals the state).
      u_mean: its controls ``-L_t x_mean_t``, (T-1, m).
      Sx, Se: cost-to-go matrices, (T, n, n); ``Sx_T = Q_T``, ``Se_T = 0``.
      s: cost-to-go constants, (T,); ``s_T = 0``.
    """

    L: np.ndarray
    K: np.ndarray
    cost: float
    cost_history: np.ndarray
    iterations: int
    converged: bool
    relative_change: float
    x_mean: np.ndarray
    u_mean: np.ndarray
    Sx: np.ndarray
    Se: np.ndarray
    s: np.ndarray

    def __post_init__(self):
        for name in ("L", "K", "cost_history", "x_mean", "u_mean", "Sx", "Se", "s"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    def __repr__(self) -> str:
        T, m, n = self.L.shape[0] + 1, self.L.shape[1], self.L.shape[2]
        return (
            f"Solution(T={T}, n={n}, m={m}, cost={self.cost:.10g}, iterations={self.iterations}, "
            f"converged={self.converged}, relative_change={self.relative_change:.3g})"
        )


def _adopt(**fields) -> Solution:
    """The Solution of arrays that solve() made and holds no other reference to: made
    read-only in place, where Solution() would copy them (a megabyte of Sx and Se)."""
    if set(fields) != {f.name for f in dataclasses.fields(Solution)}:
        raise TypeError(f"_adopt needs every Solution field, got {sorted(fields)}")
    sol = object.__new__(Solution)
    for name, value in fields.items():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
        object.__setattr__(sol, name, value)
    return sol


# --------------------------------------------------------------------------- kernels
# numba nopython code.  Every array argument is C-contiguous float64 (slices
# X[t] of C-contiguous stacks are too).  A pass allocates its work matrices
# once and writes every product into one of them: dense products by BLAS
# (np.dot into an output array), products with a sparse operator by loops over
# its nonzero entries.  Element loops replace numpy array expressions and slice
# assignment, which compile slowly.
#
# An operator ``op = (sparse, ptr, idx, val, M, MT)`` stands for a stack M_t:
# M (s, rows, cols) and its transposes MT, with s = 1 for a time-invariant M
# (slice 0 serves every t) and s = T - 1 otherwise.  When ``sparse``, M_t is
# also held in compressed sparse row form: ``ptr`` (s, rows + 1), ``idx`` and
# ``val`` (s, max nnz).


@numba.njit(cache=True)
def _all_finite(X):
    """True when every entry of the contiguous array X is finite."""
    for v in X.ravel():
        if not np.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def _transpose(X):
    """X' as a new C-contiguous array."""
    Z = np.empty((X.shape[1], X.shape[0]))
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            Z[j, i] = X[i, j]
    return Z


@numba.njit(cache=True, _nrt=False)
def _csr_mul(ptr, idx, val, s, X, out, upper):
    """out = S X for the CSR slice s of S, or only out[i, k >= i] when ``upper``: rows of
    X combined, the inner loops run along rows; a row's first nonzero assigns."""
    c = np.uint64(X.shape[1])  # unsigned indices: no wraparound code
    for i in range(out.shape[0]):
        k0 = np.uint64(i if upper else 0)
        q0, q1 = ptr[s, i], ptr[s, i + 1]
        if q0 == q1:
            for k in range(k0, c):
                out[i, k] = 0.0
            continue
        a, j = val[s, q0], idx[s, q0]
        for k in range(k0, c):
            out[i, k] = a * X[j, k]
        for q in range(q0 + 1, q1):
            a, j = val[s, q], idx[s, q]
            for k in range(k0, c):
                out[i, k] += a * X[j, k]


@numba.njit(cache=True, _nrt=False)
def _csr_mul_add(ptr, idx, val, s, X, out, sign, transposed):
    """out += sign S X, or out += sign (S X)' when ``transposed``."""
    c = X.shape[1]
    for i in range(ptr.shape[1] - 1):
        for q in range(ptr[s, i], ptr[s, i + 1]):
            a, j = sign * val[s, q], idx[s, q]
            if transposed:
                for k in range(c):
                    out[k, i] += a * X[j, k]
            else:
                for k in range(c):
                    out[i, k] += a * X[j, k]


@numba.njit(cache=True, _nrt=False)
def _csr_mul_T(X, ptr, idx, val, s, out, symmetric):
    """out = X S': each nonzero S[i, j] adds column j of X to column i of out (the
    first assigns); a ``symmetric`` X is read by rows (X[:, j] = X[j, :])."""
    rows = X.shape[0]
    for i in range(out.shape[1]):
        q0, q1 = ptr[s, i], ptr[s, i + 1]
        if q0 == q1:
            for k in range(rows):
                out[k, i] = 0.0
            continue
        a, j = val[s, q0], idx[s, q0]
        if symmetric:
            for k in range(rows):
                out[k, i] = a * X[j, k]
        else:
            for k in range(rows):
                out[k, i] = a * X[k, j]
        for q in range(q0 + 1, q1):
            a, j = val[s, q], idx[s, q]
            if symmetric:
                for k in range(rows):
                    out[k, i] += a * X[j, k]
            else:
                for k in range(rows):
                    out[k, i] += a * X[k, j]


# The operator products below are inlined into the passes (numba IR inlining),
# and the loops they call are compiled without reference counting (_nrt=False:
# they allocate nothing): array arguments of a compiled call are otherwise
# reference-counted on entry and exit, atomic operations that rival the small
# products in cost (measured: the passes are a few per cent faster this way).
@numba.njit(cache=True, inline="always")
def _op_mul(op, t, X, out, upper):
    """out = M_t X, or only its entries out[i, k >= i] when ``upper`` (for a result
    that is symmetric: see _mirror)."""
    if op[0]:
        _csr_mul(op[1], op[2], op[3], t if op[1].shape[0] > 1 else 0, X, out, upper)
    else:
        np.dot(op[4][t if op[4].shape[0] > 1 else 0], X, out)


@numba.njit(cache=True, inline="always")
def _op_mul_add(op, t, X, out, sign, transposed):
    """out += sign M_t X, or out += sign (M_t X)' when ``transposed`` (sign = +-1)."""
    if op[0]:
        _csr_mul_add(op[1], op[2], op[3], t if op[1].shape[0] > 1 else 0, X, out, sign,
                     transposed)  # fmt: skip
    else:
        _dense_mul_add(op[4][t if op[4].shape[0] > 1 else 0], X, out, sign, transposed)


@numba.njit(cache=True)
def _dense_mul_add(M, X, out, sign, transposed):
    """out += sign M X, or out += sign (M X)' when ``transposed``."""
    Y = np.dot(M, X)
    for i in range(Y.shape[0]):
        for k in range(Y.shape[1]):
            if transposed:
                out[k, i] += sign * Y[i, k]
            else:
                out[i, k] += sign * Y[i, k]


@numba.njit(cache=True, inline="always")
def _mul_op_T(X, op, t, out, symmetric):
    """out = X M_t' (``symmetric``: X is, which the sparse product uses)."""
    if op[0]:
        _csr_mul_T(X, op[1], op[2], op[3], t if op[1].shape[0] > 1 else 0, out, symmetric)
    else:
        np.dot(X, op[5][t if op[5].shape[0] > 1 else 0], out)


@numba.njit(cache=True, _nrt=False)
def _mirror(X):
    """X[j, i] = X[i, j] for j > i: the symmetric matrix of X's upper triangle."""
    n = np.uint64(X.shape[0])  # unsigned indices: no wraparound code
    for i in range(n):
        for j in range(i + np.uint64(1), n):
            X[j, i] = X[i, j]


@numba.njit(cache=True, _nrt=False)
def _congruence_add(out, C, X, transposed, work):
    """out += sum_i C_i X C_i' (or sum_i C_i' X C_i when ``transposed``); work is (m, m)."""
    m = X.shape[0]
    for i in range(C.shape[0]):
        for a in range(m):  # work = C_i X  (or C_i' X)
            for b in range(m):
                acc = 0.0
                for u in range(m):
                    acc += (C[i, u, a] if transposed else C[i, a, u]) * X[u, b]
                work[a, b] = acc
        for a in range(m):  # out += work C_i'  (or work C_i)
            for b in range(m):
                acc = 0.0
                for v in range(m):
                    acc += work[a, v] * (C[i, v, b] if transposed else C[i, b, v])
                out[a, b] += acc


@numba.njit(cache=True)
def _jacobi_eigh(W):
    """Eigenvalues and eigenvectors of the symmetric part of W (cyclic Jacobi).

    Sweeps until the off-diagonal Frobenius norm is below ``eps`` times the
    norm of W: eigenvalues to ``eps ||W||``, as LAPACK's ``syev``.
    """
    k = W.shape[0]
    S = np.empty((k, k))
    V = np.zeros((k, k))
    total = 0.0
    for i in range(k):
        V[i, i] = 1.0
        for j in range(k):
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
    w = np.empty(k)
    for i in range(k):
        w[i] = S[i, i]
    return w, V


@numba.njit(cache=True)
def _pinvh_solve(W, Bm):
    """W^+ Bm by eigendecomposition, cut-off ``k eps max|eig|`` (as pinvh and pinv)."""
    w, V = _jacobi_eigh(W)
    k = W.shape[0]
    top = 0.0
    for i in range(k):
        top = max(top, abs(w[i]))
    cut = k * _EPS * top
    VtB = np.dot(_transpose(V), Bm)
    for i in range(k):
        f = 1.0 / w[i] if abs(w[i]) > cut else 0.0
        for j in range(VtB.shape[1]):
            VtB[i, j] *= f
    return np.dot(V, VtB)


@numba.njit(cache=True)
def _gain_solve_into(W, X, Lc):
    """X <- W^+ X for symmetric PSD W (k, k): Cholesky (Lc (k, k) is work space),
    or the pseudo-inverse when the factorisation fails or its pivots say the
    condition number exceeds ~1/sqrt(eps)."""
    k = W.shape[0]
    r = X.shape[1]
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
        Y = _pinvh_solve(W, X)
        for i in range(k):
            for c in range(r):
                X[i, c] = Y[i, c]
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
    """W^+ Bm for symmetric PSD W (k, k), as a new array (see _gain_solve_into)."""
    X = Bm.copy()
    _gain_solve_into(W, X, np.empty((W.shape[0], W.shape[0])))
    return X


@numba.njit(cache=True)
def _forward_kernel(Aop, Bop, Hop, L, S1, x1, DD0, CCEE, EE, C, D, DT,
                    has_E0, need_SiX, check, KT_out):  # fmt: skip
    """Filter pass; writes KT_out, the gains K' (T-1, p, n).  Returns -1, or the first
    step with a non-finite value (check=True), or 0 when the final values are
    non-finite (check=False).

    Symmetric results (SiE, SiX) are made exactly symmetric every step (the upper
    triangle of the sum of their terms, mirrored): in this form of the update an
    antisymmetric rounding error would grow like |eig A|^2 per step.  That symmetry
    also lets products X A' with symmetric X be formed from the rows of X.
    Closed-loop terms are expanded, ``(A - B L) SiX (A - B L)' = A SiX A'
    - B L SiX A' - (B L SiX A')' + B (L SiX L') B'``, so that every product is
    with one of A, B, H or with a thin L or K.
    """
    T1, n, p = KT_out.shape[0], S1.shape[0], KT_out.shape[1]
    m = L.shape[1]
    nc, nd = C.shape[0], D.shape[0]
    SiE = S1.copy()
    SiX = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            SiX[i, j] = x1[i] * x1[j]
    SiXE = np.zeros((n, n))
    newE, newX = np.empty((n, n)), np.empty((n, n))
    wk = np.empty((6, n, n))  # work matrices
    SAt, KG, SXA, P, Y, Z2 = wk[0], wk[1], wk[2], wk[3], wk[4], wk[5]
    Gt, HS, DP = np.empty((p, n)), np.empty((p, n)), np.empty((p, n))
    W, Wd, Lc = np.empty((p, p)), np.empty((p, p)), np.empty((p, p))
    LS, LSA, LSxe, LSLB = np.empty((m, n)), np.empty((m, n)), np.empty((m, n)), np.empty((m, n))
    LSL, CX, Cw = np.empty((m, m)), np.empty((m, m)), np.empty((m, m))
    YH = np.empty((n, p))
    for t in range(T1):
        _mul_op_T(SiE, Aop, t, SAt, True)  # SiE A'
        _op_mul(Hop, t, SAt, Gt, False)  # H SiE A' (= G', G = A SiE H')
        _op_mul(Hop, t, SiE, HS, False)
        _mul_op_T(HS, Hop, t, W, False)  # H SiE H' + D0 D0' (+ sum_i D_i P D_i')
        for i in range(p):
            for j in range(p):
                W[i, j] += DD0[i, j]
        if nd > 0:
            for i in range(n):  # P = E[x x']
                for j in range(n):
                    v = SiE[i, j] + SiX[i, j]
                    if has_E0:
                        v += SiXE[i, j] + SiXE[j, i]
                    P[i, j] = v
            for i in range(nd):
                np.dot(D[i], P, DP)
                np.dot(DP, DT[i], Wd)
                for a in range(p):
                    for b in range(p):
                        W[a, b] += Wd[a, b]
        Xg = KT_out[t]
        for i in range(p):
            for j in range(n):
                Xg[i, j] = Gt[i, j]
        _gain_solve_into(W, Xg, Lc)  # K' = W^+ H SiE A'
        np.dot(Xg.T, Gt, KG)  # K H SiE A' = G W^+ G'

        # SiE' = sym(A SiE A' - K H SiE A' + B (sum_i C_i L SiX L' C_i') B') + CC + EE
        _op_mul(Aop, t, SAt, newE, True)
        if need_SiX:
            Lt = L[t]
            np.dot(Lt, SiX, LS)  # L SiX
            for a in range(m):  # L SiX L'
                for b in range(m):
                    acc = 0.0
                    for j in range(n):
                        acc += LS[a, j] * Lt[b, j]
                    LSL[a, b] = acc
            if nc > 0:
                for a in range(m):
                    for b in range(m):
                        CX[a, b] = 0.0
                _congruence_add(CX, C, LSL, False, Cw)
                _mul_op_T(CX, Bop, t, LSLB, False)
                _op_mul_add(Bop, t, LSLB, newE, 1.0, False)
        for i in range(n):
            for j in range(np.uint64(i), np.uint64(n)):
                newE[i, j] += CCEE[i, j] - KG[i, j]
        _mirror(newE)

        if need_SiX:
            # SiX' = sym((A - B L) SiX (A - B L)' + K H SiE A' + extra)
            _mul_op_T(SiX, Aop, t, SXA, True)  # SiX A'
            _op_mul(Aop, t, SXA, newX, True)  # A SiX A'
            _mul_op_T(LS, Aop, t, LSA, False)  # L SiX A'
            _op_mul_add(Bop, t, LSA, newX, -1.0, False)  # - B L SiX A'
            _op_mul_add(Bop, t, LSA, newX, -1.0, True)  # - its transpose
            _mul_op_T(LSL, Bop, t, LSLB, False)  # + B L SiX L' B'
            _op_mul_add(Bop, t, LSLB, newX, 1.0, False)
            for i in range(n):
                for j in range(np.uint64(i), np.uint64(n)):
                    newX[i, j] += KG[i, j]
            if has_E0:  # extra = EE + Z2 + Z2', Z2 = (A - B L) SiXE H' K'
                np.dot(L[t], SiXE, LSxe)
                _op_mul(Aop, t, SiXE, Y, False)  # Y = (A - B L) SiXE
                _op_mul_add(Bop, t, LSxe, Y, -1.0, False)
                _mul_op_T(Y, Hop, t, YH, False)
                np.dot(YH, Xg, Z2)
                _mul_op_T(Y, Aop, t, SiXE, False)  # SiXE' = Y A' - Z2 - EE
                for i in range(n):
                    for j in range(n):
                        SiXE[i, j] -= Z2[i, j] + EE[i, j]
                        newX[i, j] += EE[i, j] + Z2[i, j] + Z2[j, i]
            _mirror(newX)
            SiX, newX = newX, SiX
        SiE, newE = newE, SiE
        if check and not (_all_finite(SiE) and _all_finite(SiX) and _all_finite(SiXE)
                          and _all_finite(Xg)):  # fmt: skip
            return t
    if check:
        return -1
    ok = _all_finite(SiE) and _all_finite(SiX) and _all_finite(SiXE) and _all_finite(KT_out)
    return -1 if ok else 0


@numba.njit(cache=True)
def _backward_kernel(ATop, BTop, HTop, Q, R, K, KT, C, D, DT, DD0, CC, EE,
                     has_CC, has_EE, has_DD0, check, L_out, Sx_all, Se_all, s_all):  # fmt: skip
    """Control pass; writes L_out, Sx_all, Se_all, s_all (returns as _forward_kernel).

    Sx and Se are made exactly symmetric every step (see _forward_kernel), which
    also lets products X A with symmetric X be formed from the rows of X.  The
    estimation-error
    term is expanded, ``(A - K H)' Se (A - K H) = A' Se A - H' K' Se A
    - (H' K' Se A)' + H' (K' Se K) H``.
    """
    T, n = Q.shape[0], Q.shape[1]
    m, p = L_out.shape[1], K.shape[2]
    nc, nd = C.shape[0], D.shape[0]
    Sx, Se = Sx_all[T - 1], Se_all[T - 1]  # the values at t + 1 in the loop
    for i in range(n):
        for j in range(n):
            Sx[i, j] = Q[T - 1, i, j]
            Se[i, j] = 0.0
    s = 0.0
    s_all[T - 1] = 0.0
    wk = np.empty((4, n, n))  # work matrices
    SxA, SeA, N, Dn = wk[0], wk[1], wk[2], wk[3]
    KtSe, Z, KSKH, KD = np.empty((p, n)), np.empty((p, n)), np.empty((p, n)), np.empty((p, n))
    KSK = np.empty((p, p))
    BtSx, BtSe, BSA = np.empty((m, n)), np.empty((m, n)), np.empty((m, n))
    M, X, Cw, Lc = np.empty((m, m)), np.empty((m, m)), np.empty((m, m)), np.empty((m, m))
    for t in range(T - 2, -1, -1):
        Kt = K[t]
        np.dot(KT[t], Se, KtSe)  # K' Se
        np.dot(KtSe, Kt, KSK)  # K' Se K
        # s_t = s_{t+1} + tr(Sx CC) + tr(Se (K D0 D0' K' + EE + CC))
        if has_DD0:
            for a in range(p):
                for b in range(p):
                    s += KSK[a, b] * DD0[b, a]
        if has_CC or has_EE:
            for i in range(n):
                for j in range(n):
                    s += Sx[i, j] * CC[i, j] + Se[i, j] * (CC[i, j] + EE[i, j])  # symmetric
        s_all[t] = s

        _op_mul(BTop, t, Sx, BtSx, False)  # B' Sx
        _mul_op_T(BtSx, ATop, t, BSA, False)  # B' Sx A
        _mul_op_T(BtSx, BTop, t, M, False)  # B' Sx B
        if nc > 0:  # + sum_i C_i' B' (Sx + Se) B C_i
            _op_mul(BTop, t, Se, BtSe, False)
            _mul_op_T(BtSe, BTop, t, X, False)
            for a in range(m):
                for b in range(m):
                    X[a, b] += M[a, b]
            _congruence_add(M, C, X, True, Cw)
        Rt = R[t]
        for a in range(m):
            for b in range(m):
                M[a, b] += Rt[a, b]
        Lt = L_out[t]
        for a in range(m):
            for i in range(n):
                Lt[a, i] = BSA[a, i]
        _gain_solve_into(M, Lt, Lc)  # L = M^+ B' Sx A
        np.dot(BSA.T, Lt, N)  # A' Sx B L

        newX, newE = Sx_all[t], Se_all[t]
        # Sx_t = sym(Q + A' Sx A - A' Sx B L + sum_i D_i' K' Se K D_i)
        _mul_op_T(Sx, ATop, t, SxA, True)  # Sx A
        _op_mul(ATop, t, SxA, newX, True)  # A' Sx A
        if nd > 0:
            for i in range(nd):
                np.dot(KSK, D[i], KD)
                np.dot(DT[i], KD, Dn)
                for a in range(n):
                    for b in range(n):
                        newX[a, b] += Dn[a, b]
        # Se_t = sym(A' Sx B L + (A - K H)' Se (A - K H))
        _mul_op_T(Se, ATop, t, SeA, True)  # Se A
        _op_mul(ATop, t, SeA, newE, True)  # A' Se A
        _mul_op_T(KtSe, ATop, t, Z, False)  # K' Se A
        _op_mul_add(HTop, t, Z, newE, -1.0, False)  # - H' K' Se A
        _op_mul_add(HTop, t, Z, newE, -1.0, True)  # - its transpose
        _mul_op_T(KSK, HTop, t, KSKH, False)  # K' Se K H
        _op_mul_add(HTop, t, KSKH, newE, 1.0, False)  # + H' K' Se K H
        Qt = Q[t]
        for i in range(n):
            for j in range(np.uint64(i), np.uint64(n)):
                newX[i, j] += Qt[i, j] - N[i, j]
                newE[i, j] += N[i, j]
        _mirror(newX)
        _mirror(newE)
        Sx, Se = newX, newE
        if check and not (_all_finite(Sx) and _all_finite(Se) and _all_finite(Lt)):
            return t
    if check:
        return -1
    ok = _all_finite(L_out) and _all_finite(Sx) and _all_finite(Se) and np.isfinite(s)
    return -1 if ok else 0


@numba.njit(cache=True)
def _iterate(Aop, Bop, Hop, ATop, BTop, HTop, Q, R, S1, x1, DD0, CCEE, CC, EE, C, D, DT,
             has_E0, has_CC, has_DD0, tol, max_iter, L, Sx, Se, s):  # fmt: skip
    """solve()'s iteration, from the control gains L (overwritten): forward pass, backward
    pass, until the relative changes of L, K and the cost are below tol.

    Returns (status, iterations, converged, change, L, K, KT, history) with status 0,
    or 1 / 2 / 3 when the forward pass / the backward pass / the cost is not finite in
    the last iteration (L / K then hold that pass's input); history (iterations,) is
    the cost after each iteration.  Writes Sx, Se, s (of the last backward pass).
    """
    T1, m, n = L.shape
    p = DD0.shape[0]
    nc, nd = C.shape[0], D.shape[0]
    L_new = np.empty((T1, m, n))
    K, K_new, KT = np.empty((T1, n, p)), np.empty((T1, n, p)), np.empty((T1, p, n))
    history = np.empty(min(max_iter, 64))
    change = np.inf
    it = 0
    while it < max_iter:
        # SiX enters K only through D and, when L != 0, through C (with L = 0, as in
        # the first iteration, the control-dependent noise vanishes)
        need_SiX = nd > 0
        if nc > 0 and not need_SiX:
            for v in L.ravel():
                if v != 0.0:
                    need_SiX = True
                    break
        if _forward_kernel(Aop, Bop, Hop, L, S1, x1, DD0, CCEE, EE, C, D, DT,
                           has_E0, need_SiX, False, KT) != -1:  # fmt: skip
            return 1, it + 1, False, change, L, K, KT, history[:it]
        for t in range(T1):
            for a in range(p):
                for i in range(n):
                    K_new[t, i, a] = KT[t, a, i]
        if _backward_kernel(ATop, BTop, HTop, Q, R, K_new, KT, C, D, DT, DD0, CC, EE,
                            has_CC, has_E0, has_DD0, False, L_new, Sx, Se, s) != -1:  # fmt: skip
            return 2, it + 1, False, change, L, K_new, KT, history[:it]
        cost = s[0]  # x1' Sx_1 x1 + tr((Sx_1 + Se_1) S1) + s_1
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Sx[0, i, j] * x1[j]
                cost += (Sx[0, i, j] + Se[0, i, j]) * S1[i, j]
            cost += x1[i] * acc
        if not np.isfinite(cost):
            return 3, it + 1, False, change, L, K_new, KT, history[:it]
        if it > 0:
            prev = history[it - 1]
            change = max(_rel(L_new, L), _rel(K_new, K))
            if cost != prev:
                change = max(change, abs(cost - prev) / abs(cost))
        if it == history.shape[0]:  # grow the record
            grown = np.empty(min(max_iter, 2 * it))
            grown[:it] = history
            history = grown
        history[it] = cost
        it += 1
        L, L_new = L_new, L
        K, K_new = K_new, K
        if change < tol:
            return 0, it, True, change, L, K, KT, history[:it]
    return 0, it, False, change, L, K, KT, history[:it]


# --------------------------------------------------------------------------- setup
def _w(X: np.ndarray) -> np.ndarray:
    """A writable C-contiguous float64 copy: one numba specialisation for every call
    (read-only and writable arrays are different numba types)."""
    return np.array(X, dtype=float, order="C", copy=True)


def _T(X: np.ndarray) -> np.ndarray:
    """Transposed stack (k, b, a) of a (k, a, b) stack, writable C-contiguous."""
    return _w(X.transpose(0, 2, 1))


def _sym(X: np.ndarray) -> np.ndarray:
    """(X + X') / 2 of a matrix or of each matrix of a stack."""
    return 0.5 * (X + np.swapaxes(X, -1, -2))


@numba.njit(cache=True)
def _csr(S):
    """(indptr, indices, values) of a stack S (s, r, c) in compressed sparse rows:
    indptr (s, r + 1), indices and values (s, max nnz) (padded with zeros)."""
    s, r, c = S.shape
    ptr = np.zeros((s, r + 1), dtype=np.int64)
    for t in range(s):
        for i in range(r):
            nz = 0
            for j in range(c):
                if S[t, i, j] != 0.0:
                    nz += 1
            ptr[t, i + 1] = ptr[t, i] + nz
    width = max(1, ptr[:, r].max()) if s > 0 else 1
    idx = np.zeros((s, width), dtype=np.int64)
    val = np.zeros((s, width))
    for t in range(s):
        q = 0
        for i in range(r):
            for j in range(c):
                if S[t, i, j] != 0.0:
                    idx[t, q] = j
                    val[t, q] = S[t, i, j]
                    q += 1
    return ptr, idx, val


@numba.njit(cache=True)
def _is_constant(S):
    """True when every slice of the stack S equals the first."""
    for t in range(1, S.shape[0]):
        for i in range(S.shape[1]):
            for j in range(S.shape[2]):
                if S[t, i, j] != S[0, i, j]:
                    return False
    return True


_NO_CSR = (np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1)))


def _operators(S: np.ndarray):
    """Kernel operators (see the kernels' notes) for a stack S (T-1, r, c) and for its
    transposes: sparse when no slice has more than SPARSE_DENSITY nonzero entries.
    A time-invariant S is held as one slice (the kernels use it for every t)."""
    M = _w(S[:1] if S.shape[0] > 0 and _is_constant(_ro(S)) else S)
    MT = _T(M)
    if M.shape[0] == 0:
        return (False, *_NO_CSR, M, MT), (False, *_NO_CSR, MT, M)
    csr = _csr(M)
    if csr[0][:, -1].max() > SPARSE_DENSITY * M.shape[1] * M.shape[2]:  # nnz per slice
        return (False, *_NO_CSR, M, MT), (False, *_NO_CSR, MT, M)
    return (True, *csr, M, MT), (True, *_csr(MT), MT, M)


def _ro(X: np.ndarray) -> np.ndarray:
    """X itself when it is a read-only C-contiguous float64 array (as Problem's are),
    else such a copy: one numba specialisation, and no copy of a large stack."""
    if X.dtype == np.float64 and X.flags.c_contiguous and not X.flags.writeable:
        return X
    X = _w(X)
    X.flags.writeable = False
    return X


def _own(X: np.ndarray) -> np.ndarray:
    """X itself when it is a writable C-contiguous float64 array, else such a copy."""
    if X.dtype == np.float64 and X.flags.c_contiguous and X.flags.writeable:
        return X
    return _w(X)


class _Setup:
    """Per-solve constants: contiguous stacks, their operators, noise products."""

    def __init__(self, pr: Problem):
        self.pr = pr
        self.T, self.n, self.m, self.p = pr.T, pr.n, pr.m, pr.p
        # the passes add only the upper triangle of symmetric terms (see _mirror):
        # Problem's Q is exactly symmetric, the noise covariances are symmetrised
        self.Q, self.R = _ro(pr.Q), _w(pr.R)
        self.Aop, self.ATop = _operators(pr.A)
        self.Bop, self.BTop = _operators(pr.B)
        self.Hop, self.HTop = _operators(pr.H)
        self.sparse = self.Aop[0]
        C = _w(pr.C[np.any(pr.C, axis=(1, 2))])  # drop all-zero terms
        D = _w(pr.D[np.any(pr.D, axis=(1, 2))])
        self.C, self.D, self.DT = C, D, _T(D)
        self.EE = _w(_sym(pr.E0 @ pr.E0.T))
        self.CC = _w(_sym(pr.C0 @ pr.C0.T))
        self.CCEE = self.CC + self.EE
        self.DD0 = _w(_sym(pr.D0 @ pr.D0.T))
        self.has_E0 = bool(np.any(self.EE))
        self.has_CC = bool(np.any(self.CC))
        self.has_DD0 = bool(np.any(self.DD0))
        self.S1, self.x1 = _w(pr.S1), _w(pr.x1)
        # cost-to-go output of backward(), overwritten by every call
        self.Sx, self.Se = np.empty((self.T, self.n, self.n)), np.empty((self.T, self.n, self.n))

    def forward(self, L: np.ndarray):
        """Kalman gains K (T-1, n, p) and their transposes (T-1, p, n) for control gains L."""
        KT = np.empty((self.T - 1, self.p, self.n))
        L = _own(L)
        # SiX enters K only through D and, when L != 0, through C (with L = 0, as in
        # the first iteration, the control-dependent noise vanishes)
        need_SiX = self.D.shape[0] > 0 or (self.C.shape[0] > 0 and bool(np.any(L)))
        args = (self.Aop, self.Bop, self.Hop, L, self.S1, self.x1,
                self.DD0, self.CCEE, self.EE, self.C, self.D, self.DT,
                self.has_E0, need_SiX)  # fmt: skip
        if _forward_kernel(*args, False, KT) != -1:
            t = _forward_kernel(*args, True, KT)
            if t >= 0:
                _fail("forward", t, "filter covariance or Kalman gain")
        return np.ascontiguousarray(KT.transpose(0, 2, 1)), KT

    def backward(self, K: np.ndarray, KT: np.ndarray | None = None):
        """Control gains L, Sx, Se (T, n, n), s (T,) and the expected cost for gains K
        (KT: their transposes, when at hand)."""
        T, n, m = self.T, self.n, self.m
        L = np.empty((T - 1, m, n))
        Sx, Se, s = self.Sx, self.Se, np.empty(T)
        K = _own(K)
        KT = _T(K) if KT is None else _own(KT)
        args = (self.ATop, self.BTop, self.HTop, self.Q, self.R, K, KT,
                self.C, self.D, self.DT, self.DD0, self.CC, self.EE,
                self.has_CC, self.has_E0, self.has_DD0 and self.p > 0)  # fmt: skip
        if _backward_kernel(*args, False, L, Sx, Se, s) != -1:
            t = _backward_kernel(*args, True, L, Sx, Se, s)
            if t >= 0:
                _fail("backward", t, "cost-to-go matrix or control gain")
        x1, S1 = self.x1, self.S1
        cost = float(x1 @ Sx[0] @ x1 + np.sum((Sx[0] + Se[0]) * S1) + s[0])
        if not np.isfinite(cost):
            _fail("backward", 0, "expected cost")
        return L, Sx, Se, s, cost

    def iterate(self, L: np.ndarray, tol: float, max_iter: int):
        """Run solve()'s iteration from the control gains L (see _iterate); raise
        SolverError, naming the pass and the step, where it breaks down.  Returns
        (iterations, converged, change, L, K, Sx, Se, s, history)."""
        s = np.empty(self.T)
        status, it, converged, change, L, K, KT, history = _iterate(
            self.Aop, self.Bop, self.Hop, self.ATop, self.BTop, self.HTop, self.Q, self.R,
            self.S1, self.x1, self.DD0, self.CCEE, self.CC, self.EE, self.C, self.D, self.DT,
            self.has_E0, self.has_CC, self.has_DD0 and self.p > 0, tol, max_iter,
            _w(L), self.Sx, self.Se, s,
        )  # fmt: skip
        if status == 1:  # rerun the pass with per-step checks: it raises
            self.forward(L)
        elif status > 1:  # the pass, or its expected cost
            self.backward(K, KT)
        if status != 0:
            raise SolverError(f"{'forward' if status == 1 else 'backward'} pass: non-finite values")
        return it, converged, change, L, K, self.Sx, self.Se, s, history.copy()


def _fail(pass_name: str, t: int, what: str):
    raise SolverError(
        f"{pass_name} pass: non-finite {what} at time step t={t + 1} (index {t}); "
        "the problem overflows (check the scale of A, B, Q, R and the noise terms)"
    )


@numba.njit(cache=True)
def _rel(new, old):
    """max|new - old| / max|new| (0 when equal, inf when new = 0 != old)."""
    a, b = new.ravel(), old.ravel()
    diff, scale = 0.0, 0.0
    for i in range(a.size):
        diff = max(diff, abs(a[i] - b[i]))
        scale = max(scale, abs(a[i]))
    if diff == 0.0:
        return 0.0
    return diff / scale if scale > 0 else np.inf


@numba.njit(cache=True)
def _mean_path(Aop, Bop, L, x1, x_mean, u_mean):
    """x_mean[0] = x1, u_t = -L_t x_t, x_{t+1} = A_t x_t + B_t u_t; writes x_mean, u_mean."""
    n, m = x1.shape[0], L.shape[1]
    x, u, x_next = np.empty((n, 1)), np.empty((m, 1)), np.empty((n, 1))
    for i in range(n):
        x[i, 0] = x1[i]
        x_mean[0, i] = x1[i]
    for t in range(L.shape[0]):
        for a in range(m):
            acc = 0.0
            for j in range(n):
                acc += L[t, a, j] * x[j, 0]
            u[a, 0] = -acc
            u_mean[t, a] = -acc
        _op_mul(Aop, t, x, x_next, False)
        _op_mul_add(Bop, t, u, x_next, 1.0, False)
        for i in range(n):
            x[i, 0] = x_next[i, 0]
            x_mean[t + 1, i] = x_next[i, 0]


# --------------------------------------------------------------------------- solve
def solve(
    problem: Problem,
    *,
    tol: float = 1e-10,
    max_iter: int = 500,
    init: Solution | np.ndarray | None = None,
) -> Solution:
    r"""Mutually optimal filter ``K`` and control law ``L`` for a modified LQG problem.

    Iterates the forward (filter) and backward (control) passes of the module
    docstring until the relative changes of ``L``, ``K`` and the expected cost
    between iterations are all below ``tol``.

    Args:
      problem: the :class:`~ofc_mj.problem.Problem`.
      tol: relative tolerance on ``max|dL|/max|L|``, ``max|dK|/max|K|`` and
        ``|dcost|/cost``, > 0.
      max_iter: largest number of iterations, >= 1.
      init: control gains for the first forward pass: a :class:`Solution`
        (its ``L``) or a (T-1, m, n) array; default ``L = 0`` as in
        ``kalman_lqg.m``.  The first iteration is never declared converged
        (there is no previous ``K`` or cost to compare with).

    Returns:
      A :class:`Solution`.

    Raises:
      ValueError: ``tol <= 0``, ``max_iter < 1``, or ``init`` of the wrong shape.
      SolverError: a pass produced non-finite values; the message names the
        pass (``"forward"`` or ``"backward"``) and the time step.

    Warns:
      ConvergenceWarning: ``max_iter`` iterations without convergence (the
        returned Solution has ``converged=False``).
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be an ofc_mj.Problem, got {type(problem).__name__}")
    real = (int, float, np.floating, np.integer)
    if isinstance(tol, bool) or not isinstance(tol, real) or not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite number > 0, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    T, n, m = problem.T, problem.n, problem.m
    if init is None:
        L = np.zeros((T - 1, m, n))
    else:
        L0 = init.L if isinstance(init, Solution) else init
        try:
            L = np.array(L0, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"init must be a Solution or an array of gains L: {exc}") from None
        if L.shape != (T - 1, m, n):
            raise ValueError(
                f"init must have L of shape (T-1, m, n) = {(T - 1, m, n)}, got {L.shape}"
            )
        if not np.isfinite(L).all():
            raise ValueError("init must have finite gains L")

    su = _Setup(problem)
    with np.errstate(all="ignore"):
        iterations, converged, change, L, K, Sx, Se, s, history = su.iterate(L, tol, max_iter)

        # noise-free mean path: x_{t+1} = (A_t - B_t L_t) x_t
        x_mean, u_mean = np.empty((T, n)), np.empty((T - 1, m))
        _mean_path(su.Aop, su.Bop, L, su.x1, x_mean, u_mean)
        if not np.isfinite(x_mean).all():
            t = int(np.argmax(~np.isfinite(x_mean).all(axis=1)))
            raise SolverError(
                f"mean path: non-finite state at time step t={t + 1} (index {t}); "
                "the closed loop A - B L overflows"
            )

    if not converged:
        warnings.warn(
            f"solve() did not converge in {max_iter} iteration(s): last relative change "
            f"{change:.3g} >= tol = {tol:.3g}",
            ConvergenceWarning,
            stacklevel=2,
        )
    return _adopt(
        L=L,
        K=K,
        cost=float(history[-1]),
        cost_history=history,
        iterations=int(iterations),
        converged=bool(converged),
        relative_change=float(change),
        x_mean=x_mean,
        u_mean=u_mean,
        Sx=Sx,
        Se=Se,
        s=s,
    )
