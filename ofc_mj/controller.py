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

Implementation: the two passes are numba-compiled loops (``cache=True``: the
first call in a fresh environment compiles for about 10-30 s, later processes
load the cache in well under a second) that call BLAS for the dense products.
``SiE``, ``SiX``, ``Sx`` and ``Se`` are symmetrised at every step: in this
arrangement of the updates an antisymmetric rounding error would grow like
``|eig A|^2`` per step (a long unstable-``A`` horizon drifts visibly without it).
Closed-loop products use ``(A - B L) X = A X - B (L X)`` and
``(A - K H)' X = A' X - H' (K' X)``, so that a time-invariant ``A`` with at most
``SPARSE_DENSITY`` nonzero entries (delay-augmented states, states that carry
targets) is applied in compressed sparse row form; other ``A`` go through BLAS.
Noise terms that are identically zero are skipped (with ``E0 = 0``, ``SiXE``
stays zero; without ``C`` and ``D``, ``SiX`` does not influence ``K``).  A pass
first runs without per-step checks; if its results are not finite it is run
again with checks, and :class:`SolverError` names the pass and the first bad
time step.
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


# --------------------------------------------------------------------------- kernels
# numba nopython code.  Every array argument is C-contiguous float64 (slices
# X[t] of C-contiguous stacks are too); products take transposed stacks
# (AT = A', ...) instead of X.T operands, which numba would copy.  Element loops
# replace numpy array expressions and slice assignment, which compile slowly.


@numba.njit(cache=True)
def _all_finite(X):
    """True when every entry of the contiguous array X is finite."""
    for v in X.ravel():
        if not np.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def _axpy(Y, X, a):
    """Y += a X (in place)."""
    for i in range(Y.shape[0]):
        for j in range(Y.shape[1]):
            Y[i, j] += a * X[i, j]


@numba.njit(cache=True)
def _axpyT(Y, X, a):
    """Y += a X' (in place)."""
    for i in range(Y.shape[0]):
        for j in range(Y.shape[1]):
            Y[i, j] += a * X[j, i]


@numba.njit(cache=True)
def _transpose(X):
    """X' as a new C-contiguous array."""
    Z = np.empty((X.shape[1], X.shape[0]))
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            Z[j, i] = X[i, j]
    return Z


@numba.njit(cache=True)
def _store(S, t, X):
    """S[t] = X (element loop: avoids numba's broadcasting machinery)."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            S[t, i, j] = X[i, j]


@numba.njit(cache=True)
def _store_T(S, t, X):
    """S[t] = X'."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            S[t, j, i] = X[i, j]


@numba.njit(cache=True)
def _mm(X, Y):
    """X Y (BLAS gemm)."""
    return np.dot(X, Y)


@numba.njit(cache=True)
def _mm3(X, Y, Z):
    """X Y Z, left to right."""
    return _mm(_mm(X, Y), Z)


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
def _gain_solve(W, Bm):
    """W^+ Bm for symmetric PSD W (k, k): Cholesky, or the pseudo-inverse when the
    factorisation fails or its pivots say the condition number exceeds ~1/sqrt(eps)."""
    k = W.shape[0]
    r = Bm.shape[1]
    Lc = np.zeros((k, k))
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
        return _pinvh_solve(W, Bm)
    X = Bm.copy()
    for i in range(k):  # Lc Y = Bm, row by row (inner loops over the r right-hand sides)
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
    return X


@numba.njit(cache=True)
def _sym_sum(X1, a2, X2, X3):
    """sym(X1 + a2 X2 + X3), sym(Y) = (Y + Y') / 2, in one pass (new array)."""
    n = X1.shape[0]
    Z = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            v = 0.5 * (X1[i, j] + X1[j, i] + a2 * (X2[i, j] + X2[j, i]) + X3[i, j] + X3[j, i])
            Z[i, j] = v
            Z[j, i] = v
    return Z


@numba.njit(cache=True)
def _csr_mm(ptr, idx, val, X):
    """S X for S in CSR form (ptr, idx, val) and dense X."""
    out = np.zeros((ptr.shape[0] - 1, X.shape[1]))
    for i in range(ptr.shape[0] - 1):
        for q in range(ptr[i], ptr[i + 1]):
            a, j = val[q], idx[q]
            for c in range(X.shape[1]):
                out[i, c] += a * X[j, c]
    return out


@numba.njit(cache=True)
def _csr_mm_T(ptr, idx, val, X):
    """(S X)' for S in CSR form and dense X (the transpose written directly)."""
    out = np.zeros((X.shape[1], ptr.shape[0] - 1))
    for i in range(ptr.shape[0] - 1):
        for q in range(ptr[i], ptr[i + 1]):
            a, j = val[q], idx[q]
            for c in range(X.shape[1]):
                out[c, i] += a * X[j, c]
    return out


# Products with A_t.  ``sp = (ptr, idx, val, ptr', idx', val')`` holds A and A' in
# CSR form when ``sparse`` (a time-invariant A with at most SPARSE_DENSITY nonzero
# entries); otherwise the dense stacks A, AT are used with BLAS.
@numba.njit(cache=True)
def _Ax(sparse, sp, A, t, X):
    """A_t X."""
    return _csr_mm(sp[0], sp[1], sp[2], X) if sparse else _mm(A[t], X)


@numba.njit(cache=True)
def _ATx(sparse, sp, AT, t, X):
    """A_t' X."""
    return _csr_mm(sp[3], sp[4], sp[5], X) if sparse else _mm(AT[t], X)


@numba.njit(cache=True)
def _XAT(sparse, sp, AT, t, X):
    """X A_t' for symmetric X (= (A_t X)')."""
    return _csr_mm_T(sp[0], sp[1], sp[2], X) if sparse else _mm(X, AT[t])


@numba.njit(cache=True)
def _XA(sparse, sp, A, t, X):
    """X A_t for symmetric X (= (A_t' X)')."""
    return _csr_mm_T(sp[3], sp[4], sp[5], X) if sparse else _mm(X, A[t])


@numba.njit(cache=True)
def _Acl_x(sparse, sp, A, t, X, B, L):
    """(A_t - B L) X = A_t X - B (L X)."""
    Y = _Ax(sparse, sp, A, t, X)
    _axpy(Y, _mm(B, _mm(L, X)), -1.0)
    return Y


@numba.njit(cache=True)
def _forward_kernel(A, AT, sparse, sp, B, BT, H, HT, L, LT, S1, x1, DD0, CCEE, EE, C, CT, D, DT,
                    has_E0, has_CCEE, need_SiX, check, K_out):  # fmt: skip
    """Filter pass; writes K_out.  Returns -1, or the first step with a non-finite
    value (check=True), or 0 when the final values are non-finite (check=False).

    Symmetric results (SiE, SiX) are symmetrised every step: in this form of the
    update an antisymmetric rounding error would grow like |eig A|^2 per step.
    That symmetry also lets products X A' with symmetric X be formed as (A X)'.
    """
    T1, n = A.shape[0], A.shape[1]
    nc, nd = C.shape[0], D.shape[0]
    SiE = S1.copy()
    SiX = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            SiX[i, j] = x1[i] * x1[j]
    SiXE = np.zeros((n, n))
    zero = np.zeros((n, n))
    for t in range(T1):
        SAt = _XAT(sparse, sp, AT, t, SiE)  # SiE A'
        Gt = _mm(H[t], SAt)  # H SiE A' (= G', G = A SiE H')
        W = _mm3(H[t], SiE, HT[t])  # H SiE H' + D0 D0' (+ sum_i D_i P D_i')
        _axpy(W, DD0, 1.0)
        if nd > 0:
            P = SiE.copy()  # E[x x']
            _axpy(P, SiX, 1.0)
            if has_E0:
                _axpy(P, SiXE, 1.0)
                _axpyT(P, SiXE, 1.0)
            for i in range(nd):
                _axpy(W, _mm3(D[i], P, DT[i]), 1.0)
        X = _gain_solve(W, Gt)  # K' = W^+ H SiE A'
        _store_T(K_out, t, X)
        KG = _mm(Gt.T, X)  # K H SiE A' = G W^+ G'
        ASA = _Ax(sparse, sp, A, t, SAt)  # A SiE A'
        extra = zero
        if need_SiX and nc > 0:  # sum_i B C_i L SiX L' C_i' B'
            LSL = _mm3(L[t], SiX, LT[t])
            CX = np.zeros_like(LSL)
            for i in range(nc):
                _axpy(CX, _mm3(C[i], LSL, CT[i]), 1.0)
            extra = _mm3(B[t], CX, BT[t])
        if has_CCEE:
            extra = extra + CCEE
        newE = _sym_sum(ASA, -1.0, KG, extra)
        if need_SiX:
            Ut = _XAT(sparse, sp, AT, t, SiX)  # SiX (A - B L)' = SiX A' - (L SiX)' B'
            _axpy(Ut, _mm(_mm(L[t], SiX).T, BT[t]), -1.0)
            V = _Acl_x(sparse, sp, A, t, Ut, B[t], L[t])  # (A - B L) SiX (A - B L)'
            extra = zero
            if has_E0:
                Y = _Acl_x(sparse, sp, A, t, SiXE, B[t], L[t])  # (A - B L) SiXE
                Z2 = _mm3(Y, HT[t], X)  # (A - B L) SiXE H' K'
                extra = EE + Z2 + _transpose(Z2)
                SiXE = _transpose(_Ax(sparse, sp, A, t, _transpose(Y)))  # Y A'
                _axpy(SiXE, Z2, -1.0)
                _axpy(SiXE, EE, -1.0)
            SiX = _sym_sum(V, 1.0, KG, extra)
        SiE = newE
        if check and not (_all_finite(SiE) and _all_finite(SiX) and _all_finite(SiXE)
                          and _all_finite(X)):  # fmt: skip
            return t
    if check:
        return -1
    ok = _all_finite(SiE) and _all_finite(SiX) and _all_finite(SiXE) and _all_finite(K_out)
    return -1 if ok else 0


@numba.njit(cache=True)
def _backward_kernel(A, AT, sparse, sp, B, BT, H, HT, Q, R, K, KT, C, CT, D, DT, DD0, CC, EE,
                     has_CC, has_EE, has_DD0, check, L_out, Sx_all, Se_all, s_all):  # fmt: skip
    """Control pass; writes L_out, Sx_all, Se_all, s_all (returns as _forward_kernel).

    Sx and Se are symmetrised every step (see _forward_kernel), which also lets
    products X A with symmetric X be formed as (A' X)'.
    """
    T, n = Q.shape[0], A.shape[1]
    nc, nd = C.shape[0], D.shape[0]
    Sx = Q[T - 1].copy()
    Se = np.zeros((n, n))
    _store(Sx_all, T - 1, Sx)
    _store(Se_all, T - 1, Se)
    s = 0.0
    s_all[T - 1] = 0.0
    zero = np.zeros((n, n))
    for t in range(T - 2, -1, -1):
        # s_t = s_{t+1} + tr(Sx CC) + tr(Se (K D0 D0' K' + EE + CC))
        SeK = _mm(Se, K[t])
        if has_DD0:
            KD = _mm(K[t], DD0)
            for i in range(SeK.shape[0]):
                for j in range(SeK.shape[1]):
                    s += SeK[i, j] * KD[i, j]
        if has_CC or has_EE:
            for i in range(n):
                for j in range(n):
                    s += Sx[i, j] * CC[j, i] + Se[i, j] * (CC[j, i] + EE[j, i])
        s_all[t] = s

        SxA = _XA(sparse, sp, A, t, Sx)  # Sx A
        SxB = _mm(Sx, B[t])
        AtSxB = _ATx(sparse, sp, AT, t, SxB)  # A' Sx B
        M = _mm(BT[t], SxB)  # B' Sx B
        SeF = _XA(sparse, sp, A, t, Se)  # Se (A - K H)
        _axpy(SeF, _mm(SeK, H[t]), -1.0)
        FSF = _ATx(sparse, sp, AT, t, SeF)  # (A - K H)' Se (A - K H)
        _axpy(FSF, _mm3(HT[t], KT[t], SeF), -1.0)
        if nc > 0:
            X = _mm3(BT[t], Se, B[t])  # B' (Sx + Se) B
            _axpy(X, M, 1.0)
            for i in range(nc):
                _axpy(M, _mm3(CT[i], X, C[i]), 1.0)
        _axpy(M, R[t], 1.0)
        Lt = _gain_solve(M, _transpose(AtSxB))  # M^+ B' Sx A
        _store(L_out, t, Lt)
        N = _mm(AtSxB, Lt)  # A' Sx B L
        extra = Q[t]  # Q + A' Sx (A - B L) (+ sum_i D_i' K' Se K D_i)
        if nd > 0:
            KSK = _mm(KT[t], SeK)
            extra = extra.copy()
            for i in range(nd):
                _axpy(extra, _mm3(DT[i], KSK, D[i]), 1.0)
        Sx = _sym_sum(_ATx(sparse, sp, AT, t, SxA), -1.0, N, extra)
        Se = _sym_sum(FSF, 1.0, N, zero)  # A' Sx B L + (A - K H)' Se (A - K H)
        _store(Sx_all, t, Sx)
        _store(Se_all, t, Se)
        if check and not (_all_finite(Sx) and _all_finite(Se) and _all_finite(Lt)):
            return t
    if check:
        return -1
    ok = _all_finite(L_out) and _all_finite(Sx) and _all_finite(Se) and np.isfinite(s)
    return -1 if ok else 0


# --------------------------------------------------------------------------- setup
def _w(X: np.ndarray) -> np.ndarray:
    """A writable C-contiguous float64 copy: one numba specialisation for every call
    (read-only and writable arrays are different numba types)."""
    return np.array(X, dtype=float, order="C", copy=True)


def _T(X: np.ndarray) -> np.ndarray:
    """Transposed stack (k, b, a) of a (k, a, b) stack, writable C-contiguous."""
    return _w(X.transpose(0, 2, 1))


def _csr(S: np.ndarray):
    """(indptr, indices, values) of a dense matrix (compressed sparse rows)."""
    rows, cols = np.nonzero(S)
    ptr = np.zeros(S.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=S.shape[0]), out=ptr[1:])
    return ptr, cols.astype(np.int64), np.ascontiguousarray(S[rows, cols], dtype=float)


class _Setup:
    """Per-solve constants: contiguous stacks, their transposes, noise products."""

    def __init__(self, pr: Problem):
        self.pr = pr
        self.T, self.n, self.m, self.p = pr.T, pr.n, pr.m, pr.p
        self.A, self.B, self.H, self.Q, self.R = (_w(X) for X in (pr.A, pr.B, pr.H, pr.Q, pr.R))
        self.AT, self.BT, self.HT = _T(pr.A), _T(pr.B), _T(pr.H)
        C = _w(pr.C[np.any(pr.C, axis=(1, 2))])  # drop all-zero terms
        D = _w(pr.D[np.any(pr.D, axis=(1, 2))])
        self.C, self.CT, self.D, self.DT = C, _T(C), D, _T(D)
        self.EE = _w(pr.E0 @ pr.E0.T)
        self.CC = _w(pr.C0 @ pr.C0.T)
        self.CCEE = self.CC + self.EE
        self.DD0 = _w(pr.D0 @ pr.D0.T)
        self.has_E0 = bool(np.any(self.EE))
        self.has_CC = bool(np.any(self.CC))
        self.has_DD0 = bool(np.any(self.DD0))
        self.S1, self.x1 = _w(pr.S1), _w(pr.x1)
        A0 = pr.A[0]
        self.sparse = bool(np.all(pr.A == A0) and np.count_nonzero(A0) <= SPARSE_DENSITY * A0.size)
        self.sp = _csr(A0) + _csr(A0.T) if self.sparse else _csr(np.zeros((0, 0))) * 2

    def forward(self, L: np.ndarray) -> np.ndarray:
        """Kalman gains (T-1, n, p) for control gains L."""
        K = np.empty((self.T - 1, self.n, self.p))
        L = _w(L)
        # SiX enters K only through D and, when L != 0, through C (with L = 0, as in
        # the first iteration, the control-dependent noise vanishes)
        need_SiX = self.D.shape[0] > 0 or (self.C.shape[0] > 0 and bool(np.any(L)))
        args = (self.A, self.AT, self.sparse, self.sp, self.B, self.BT, self.H, self.HT, L, _T(L),
                self.S1, self.x1,
                self.DD0, self.CCEE, self.EE, self.C, self.CT, self.D, self.DT,
                self.has_E0, bool(np.any(self.CCEE)), need_SiX)  # fmt: skip
        if _forward_kernel(*args, False, K) != -1:
            t = _forward_kernel(*args, True, K)
            if t >= 0:
                _fail("forward", t, "filter covariance or Kalman gain")
        return K

    def backward(self, K: np.ndarray):
        """Control gains L, Sx, Se (T, n, n), s (T,) and the expected cost for gains K."""
        T, n, m = self.T, self.n, self.m
        L = np.empty((T - 1, m, n))
        Sx, Se, s = np.empty((T, n, n)), np.empty((T, n, n)), np.empty(T)
        K = _w(K)
        args = (self.A, self.AT, self.sparse, self.sp, self.B, self.BT, self.H, self.HT, self.Q,
                self.R, K, _T(K),
                self.C, self.CT, self.D, self.DT, self.DD0, self.CC, self.EE,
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


def _fail(pass_name: str, t: int, what: str):
    raise SolverError(
        f"{pass_name} pass: non-finite {what} at time step t={t + 1} (index {t}); "
        "the problem overflows (check the scale of A, B, Q, R and the noise terms)"
    )


def _rel(new: np.ndarray, old: np.ndarray) -> float:
    if new.size == 0:
        return 0.0
    diff = float(np.abs(new - old).max())
    if diff == 0.0:
        return 0.0
    scale = float(np.abs(new).max())
    return diff / scale if scale > 0 else np.inf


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
    history: list[float] = []
    converged = False
    change = np.inf
    K_prev = None
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            K_new = su.forward(L)
            L_new, Sx, Se, s, cost = su.backward(K_new)
            if history:
                change = max(
                    _rel(L_new, L),
                    _rel(K_new, K_prev),
                    abs(cost - history[-1]) / abs(cost) if cost != history[-1] else 0.0,
                )
            history.append(cost)
            K_prev = K = K_new
            L = L_new
            if change < tol:
                converged = True
                break

        # noise-free mean path: x_{t+1} = (A_t - B_t L_t) x_t
        Acl = problem.A - np.matmul(problem.B, L)
        x_mean = np.empty((T, n))
        x = problem.x1
        x_mean[0] = x
        for t in range(T - 1):
            x = Acl[t].dot(x)
            x_mean[t + 1] = x
        if not np.isfinite(x_mean).all():
            t = int(np.argmax(~np.isfinite(x_mean).all(axis=1)))
            raise SolverError(
                f"mean path: non-finite state at time step t={t + 1} (index {t}); "
                "the closed loop A - B L overflows"
            )
        u_mean = -np.matmul(L, x_mean[:-1, :, None])[..., 0]

    if not converged:
        warnings.warn(
            f"solve() did not converge in {max_iter} iteration(s): last relative change "
            f"{change:.3g} >= tol = {tol:.3g}",
            ConvergenceWarning,
            stacklevel=2,
        )
    return Solution(
        L=L,
        K=K,
        cost=history[-1],
        cost_history=np.array(history),
        iterations=len(history),
        converged=converged,
        relative_change=float(change),
        x_mean=x_mean,
        u_mean=u_mean,
        Sx=Sx,
        Se=Se,
        s=s,
    )
