r"""The moment recursion of :mod:`ofc_mj.refine`, its adjoint and its block minimiser, compiled.

Arrays are dense float64, C-contiguous, time-first, in the joint state
``z = [x; xhat]`` of size ``2n`` (``x`` block first), as in
:mod:`ofc_mj.refine`'s docstring, whose formulas these loops follow term by
term.  One kernel runs one pass over the steps (:func:`run`, by ``mode``):

* ``MOMENTS`` -- the forward recursion of ``Z_t = E[z_t z_t']`` and the cost;
* ``ADJOINT`` / ``ADJOINT_GRADIENT`` -- the backward recursion of ``P_t`` from
  the moments, and with it the gradient ``dJ/dL_t``, ``dJ/dK_t``; the cost in
  its adjoint form;
* ``SWEEP_BACKWARD`` / ``SWEEP_FORWARD`` -- one pass of exact minimisations of
  the cost over one step's ``(L_t, K_t)`` at a time, the others fixed: from the
  last step to the first with ``Z`` fixed and ``P`` refilled (the adjoint
  recursion of the new gains), or from the first with ``P`` fixed and ``Z``
  refilled (the forward one).

The problem is the tuple ``(A, B, H, Q, R, C, D, CC, EE, DD0)`` (``CC = C0 C0'``,
``EE = E0 E0'``, ``DD0 = D0 D0'``; ``C`` (c, m, m) and ``D`` (d, p, n) may have
no slices).  The costs are ``inf`` where they are not finite non-negative
numbers (moments that overflowed, or lost their semi-definiteness to rounding).

Compilation: :func:`_refine_kernel` is the only function compiled for Python,
once (the driver :func:`run` passes C-contiguous writable float64 arrays, the
mode as a numpy int64, the work matrices as a :class:`Work`).  The steps
(:func:`_moment_step`, :func:`_adjoint_step`, :func:`_block_minimise` and the
step costs) are compiled once each, as functions callable from compiled code
only, each a sequence of calls to the products of :mod:`ofc_mj._kernels_ops`
(``a b``, ``a' b``, compiled with the solver) and of :mod:`ofc_mj._refine_ops`
(``a b'`` and the element loops), with every product and intermediate written
into the work matrices.  Nothing here allocates, so that nothing is compiled
with numba's reference counting, and every product is one ``np.dot`` of the
same operands as in the formulas, in the same order and association
(``Zn_hh += (K W K' + EE)`` is ``K W K'``, plus ``EE``, added to ``Zn_hh``).
``cache=True``: numba keys each cached function on its own source file only, so
after editing :mod:`ofc_mj._refine_ops` delete the ``__pycache__`` of the
package.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ._kernels_ops import _LOOP, _add_into, _gemm, _gemm_tn
from ._refine_ops import (
    _DIFF,
    _NEG_DIFF,
    _SUM,
    _TWICE_DIFF,
    _TWICE_SUM,
    _ZERO,
    _add_block,
    _add_sum_block,
    _combine,
    _copy_block,
    _dot_add,
    _fill_closed_loop,
    _fill_system,
    _gemm_nt,
    _pinv_psd,
    _psd_solve,
    _quad,
    _sym_into,
    _terminal,
    _trace_add,
)

#: The passes of :func:`run` (numpy int64: one specialisation of the kernel serves all).
MOMENTS = np.int64(0)
ADJOINT = np.int64(1)
ADJOINT_GRADIENT = np.int64(2)
SWEEP_BACKWARD = np.int64(3)
SWEEP_FORWARD = np.int64(4)


class Work(NamedTuple):
    """The steps' work matrices, stacks of each shape (see :func:`work`): ``zz`` (2n, 2n),
    ``nn``, ``mn``, ``nm``, ``n_p`` (n, p), ``pn``, ``pp``, ``mm``, ``mp``; ``S`` the
    block minimiser's system and its factor (m n, m n); ``flat`` the first two ``mn``
    matrices (its right-hand side and solution) as vectors; ``v`` vectors (at least
    m n, n and p long)."""

    zz: np.ndarray
    nn: np.ndarray
    mn: np.ndarray
    nm: np.ndarray
    n_p: np.ndarray
    pn: np.ndarray
    pp: np.ndarray
    mm: np.ndarray
    mp: np.ndarray
    S: np.ndarray
    flat: np.ndarray
    v: np.ndarray


def work(n: int, m: int, p: int) -> Work:
    """The work matrices of a problem of n states, m controls and p sensors."""
    mn = np.empty((11, m, n))
    return Work(zz=np.empty((4, 2 * n, 2 * n)), nn=np.empty((16, n, n)), mn=mn,
                nm=np.empty((2, n, m)), n_p=np.empty((12, n, p)), pn=np.empty((2, p, n)),
                pp=np.empty((6, p, p)), mm=np.empty((7, m, m)), mp=np.empty((1, m, p)),
                S=np.empty((2, m * n, m * n)), flat=mn[:2].reshape(2, m * n),
                v=np.empty((4, max(m * n, n, p))))


# --------------------------------------------------------------------------- terms
@numba.njit(**_LOOP)
def _closed_loop(A, B, H, L, K, BL, KH, F):
    """``F = [[A, -B L], [K H, A - B L - K H]]`` (2n, 2n); BL, KH (n, n): work."""
    _gemm(B, L, BL)
    _gemm(K, H, KH)
    _fill_closed_loop(A, BL, KH, F)


@numba.njit(**_LOOP)
def _sensed(D, DD0, Zxx, W, DZ, DZD):
    """``W = DD0 + sum_i D_i Zxx D_i'`` (p, p): the sensory noise covariance; DZ (p, n),
    DZD (p, p): work."""
    _copy_block(DD0, _ZERO, _ZERO, W)
    for i in range(D.shape[0]):
        _gemm(D[i], Zxx, DZ)
        _gemm_nt(DZ, D[i], DZD)
        _add_into(W, DZD)


@numba.njit(**_LOOP)
def _effort(R, B, C, Pxx, Mc, PB, BPB, CB, CBC):
    """``Mc = R + sum_i C_i' B' Pxx B C_i`` (m, m): the control's weight with its noise;
    PB (n, m), BPB, CB, CBC (m, m): work."""
    _copy_block(R, _ZERO, _ZERO, Mc)
    if C.shape[0] > 0:
        _gemm(Pxx, B, PB)
        _gemm_tn(B, PB, BPB)
        for i in range(C.shape[0]):
            _gemm_tn(C[i], BPB, CB)
            _gemm(CB, C[i], CBC)
            _add_into(Mc, CBC)


@numba.njit(**_LOOP)
def _step_cost(Q, R, L, Z, w):
    """``tr(Q Zxx) + tr(L' R L Zhh)`` of one step."""
    n = Q.shape[0]
    Zhh, RL, LZ = w.nn[0], w.mn[0], w.mn[1]
    c = _trace_add(0.0, Q, Z)
    _gemm(R, L, RL)
    _copy_block(Z, n, n, Zhh)
    _gemm(L, Zhh, LZ)
    return _dot_add(c, RL, LZ)


@numba.njit(**_LOOP)
def _noise_cost(CC, EE, DD0, K, P, w):
    """``tr(Pxx CC) + tr(Phh (K DD0 K' + EE))``: the additive noise of one step, costed
    by ``P = P_{t+1}``."""
    n = CC.shape[0]
    KD, KDK, N = w.n_p[0], w.nn[0], w.nn[1]
    _gemm(K, DD0, KD)
    _gemm_nt(KD, K, KDK)
    _combine(KDK, _ZERO, _ZERO, EE, _ZERO, _ZERO, _SUM, N)
    c = 0.0
    for i in range(n):
        for j in range(n):
            c += P[i, j] * CC[j, i] + P[n + i, n + j] * N[j, i]
    return c


# --------------------------------------------------------------------------- steps
@numba.njit(**_LOOP)
def _moment_step(A, B, H, C, D, CC, EE, DD0, L, K, Z, out, w):
    """``out = Z_{t+1}`` from ``Z = Z_t`` with the gains ``L = L_t``, ``K = K_t``."""
    n = A.shape[0]
    F, FZ, Zn = w.zz[0], w.zz[1], w.zz[2]
    BL, KH, Zhh, Zxx, G, GZ, GZG, KWK = w.nn[0], w.nn[1], w.nn[2], w.nn[3], w.nn[4], \
        w.nn[5], w.nn[6], w.nn[7]
    CL, W, DZ, DZD, KW = w.mn[0], w.pp[0], w.pn[0], w.pp[1], w.n_p[0]
    _closed_loop(A, B, H, L, K, BL, KH, F)
    _gemm(F, Z, FZ)
    _gemm_nt(FZ, F, Zn)  # F Z F'
    _copy_block(Z, n, n, Zhh)
    for i in range(C.shape[0]):  # + G_i Zhh G_i', G_i = B C_i L
        _gemm(C[i], L, CL)
        _gemm(B, CL, G)
        _gemm(G, Zhh, GZ)
        _gemm_nt(GZ, G, GZG)
        _add_block(Zn, _ZERO, _ZERO, GZG)
    _add_block(Zn, _ZERO, _ZERO, CC)
    _copy_block(Z, _ZERO, _ZERO, Zxx)
    _sensed(D, DD0, Zxx, W, DZ, DZD)
    _gemm(K, W, KW)
    _gemm_nt(KW, K, KWK)
    _add_sum_block(Zn, n, n, KWK, EE)  # + (K W K' + EE)
    _sym_into(Zn, out)


@numba.njit(**_LOOP)
def _adjoint_step(A, B, H, Q, R, C, D, DD0, L, K, Z, P, out, gL, gK, grad, w):
    """``out = P_t`` from ``P = P_{t+1}``; with ``grad``, the gradient of step t into gL,
    gK."""
    n = A.shape[0]
    F, PF, M, Pn = w.zz[0], w.zz[1], w.zz[2], w.zz[3]
    BL, KH, Pxx, Phh, Zxx, Zhh = w.nn[0], w.nn[1], w.nn[2], w.nn[3], w.nn[4], w.nn[5]
    Mh, Me, DKD, LML = w.nn[6], w.nn[7], w.nn[8], w.nn[9]
    Mc, BPB, CB, CBC, PB, LtMc = w.mm[0], w.mm[1], w.mm[2], w.mm[3], w.nm[0], w.nm[1]
    W, DZ, DZD, KtP, KPK = w.pp[0], w.pn[0], w.pp[1], w.pn[1], w.pp[2]
    _closed_loop(A, B, H, L, K, BL, KH, F)
    _gemm(P, F, PF)
    _copy_block(P, _ZERO, _ZERO, Pxx)
    _copy_block(P, n, n, Phh)
    _copy_block(Z, _ZERO, _ZERO, Zxx)
    _copy_block(Z, n, n, Zhh)
    _effort(R, B, C, Pxx, Mc, PB, BPB, CB, CBC)
    _sensed(D, DD0, Zxx, W, DZ, DZD)
    if grad:
        McL, McLZ, BtMh = w.mn[0], w.mn[1], w.mn[2]
        MeH, PhhK, PKW = w.n_p[0], w.n_p[1], w.n_p[2]
        _gemm(PF, Z, M)  # P F Z
        _combine(M, _ZERO, n, M, n, n, _SUM, Mh)  # M_xh + M_hh
        _gemm(Mc, L, McL)
        _gemm(McL, Zhh, McLZ)
        _gemm_tn(B, Mh, BtMh)
        _combine(McLZ, _ZERO, _ZERO, BtMh, _ZERO, _ZERO, _TWICE_DIFF, gL)
        _combine(M, n, _ZERO, M, n, n, _DIFF, Me)  # M_hx - M_hh
        _gemm_nt(Me, H, MeH)
        _gemm(Phh, K, PhhK)
        _gemm(PhhK, W, PKW)
        _combine(MeH, _ZERO, _ZERO, PKW, _ZERO, _ZERO, _TWICE_SUM, gK)
    _gemm_tn(F, PF, Pn)  # F' P F
    _add_block(Pn, _ZERO, _ZERO, Q)
    if D.shape[0] > 0:
        DtK = w.n_p[3]
        _gemm_tn(K, Phh, KtP)
        _gemm(KtP, K, KPK)  # K' Phh K
        for i in range(D.shape[0]):
            _gemm_tn(D[i], KPK, DtK)
            _gemm(DtK, D[i], DKD)
            _add_block(Pn, _ZERO, _ZERO, DKD)
    _gemm_tn(L, Mc, LtMc)
    _gemm(LtMc, L, LML)
    _add_block(Pn, n, n, LML)
    _sym_into(Pn, out)


@numba.njit(**_LOOP)
def _block_minimise(A, B, H, R, C, D, DD0, L, K, Z, P, ridge, w):
    """Replace ``(L, K)`` in place by the minimiser of the cost over this step's gains, the
    others fixed.  The cost is an exact convex quadratic in them (module docstring of
    :mod:`ofc_mj.refine`); its Newton step ``(dL, dK)`` solves, with ``G`` minus half
    the gradient::

        Mt dL Zhh - Pb' dK X' = G_L,      Phh dK W - Pb dL X = G_K

    by eliminating ``dK = Phh^+ (G_K + Pb dL X) W^+`` (``^+``: inverses with a relative
    ridge): ``Mt dL Zhh - U dL V = G_L + Pb' Phh^+ G_K W^+ X'`` with ``U = Pb' Phh^+ Pb``,
    ``V = X W^+ X'``, an (m n)-sized system.  A step that would not lower the cost (in
    rounding) is not taken."""
    n = A.shape[0]
    F, PF, M = w.zz[0], w.zz[1], w.zz[2]
    nn, mn, n_p, pp, mm, v = w.nn, w.mn, w.n_p, w.pp, w.mm, w.v
    BL, KH, Pxx, Phh, Zxx, Zhh, Mh, Me = nn[0], nn[1], nn[2], nn[3], nn[4], nn[5], nn[6], nn[7]
    Ps, Ee, Pb2, Xe, Pi, V, PbdL, Cn = nn[8], nn[9], nn[10], nn[11], nn[12], nn[13], nn[14], \
        nn[15]
    rhs, dL, BtMh, McL, McLZ, GL = mn[0], mn[1], mn[2], mn[3], mn[4], mn[5]
    BtPs, PbPi, R2, MtdL, dLZ = mn[6], mn[7], mn[8], mn[9], mn[10]
    MeH, PhhK, PKW, GK, X, XW = n_p[0], n_p[1], n_p[2], n_p[3], n_p[4], n_p[5]
    PbdLX, T1, PiT, dK, PhhdK, dKW = n_p[6], n_p[7], n_p[8], n_p[9], n_p[10], n_p[11]
    Ws, DZD, HEH, W, Wi, Cp = pp[0], pp[1], pp[2], pp[3], pp[4], pp[5]
    Mc, BPB, CB, CBC, Mt, BPsB, U = mm[0], mm[1], mm[2], mm[3], mm[4], mm[5], mm[6]
    DZ, HE, PB, Pb, PbPiGK = w.pn[0], w.pn[1], w.nm[0], w.nm[1], w.mp[0]
    _closed_loop(A, B, H, L, K, BL, KH, F)
    _copy_block(P, _ZERO, _ZERO, Pxx)
    _copy_block(P, n, n, Phh)
    _copy_block(Z, _ZERO, _ZERO, Zxx)
    _copy_block(Z, n, n, Zhh)
    _effort(R, B, C, Pxx, Mc, PB, BPB, CB, CBC)
    _sensed(D, DD0, Zxx, Ws, DZ, DZD)
    _gemm(P, F, PF)
    _gemm(PF, Z, M)  # P F Z
    # G_L = B' (M_xh + M_hh) - Mc L Zhh,  G_K = -(M_hx - M_hh) H' - Phh K Ws
    _combine(M, _ZERO, n, M, n, n, _SUM, Mh)
    _gemm_tn(B, Mh, BtMh)
    _gemm(Mc, L, McL)
    _gemm(McL, Zhh, McLZ)
    _combine(BtMh, _ZERO, _ZERO, McLZ, _ZERO, _ZERO, _DIFF, GL)
    _combine(M, n, _ZERO, M, n, n, _DIFF, Me)
    _gemm_nt(Me, H, MeH)
    _gemm(Phh, K, PhhK)
    _gemm(PhhK, Ws, PKW)
    _combine(MeH, _ZERO, _ZERO, PKW, _ZERO, _ZERO, _NEG_DIFF, GK)
    # Mt = Mc + B' Ps B,  W = Ws + H Ee H',  Pb = (P_hx + P_hh) B,  X = (Z_hx - Z_hh) H'
    _quad(P, _SUM, Ps)
    _gemm_tn(B, Ps, BtPs)
    _gemm(BtPs, B, BPsB)
    _combine(Mc, _ZERO, _ZERO, BPsB, _ZERO, _ZERO, _SUM, Mt)
    _quad(Z, _DIFF, Ee)
    _gemm(H, Ee, HE)
    _gemm_nt(HE, H, HEH)
    _combine(Ws, _ZERO, _ZERO, HEH, _ZERO, _ZERO, _SUM, W)
    _combine(P, n, _ZERO, P, n, n, _SUM, Pb2)
    _gemm(Pb2, B, Pb)
    _combine(Z, n, _ZERO, Z, n, n, _DIFF, Xe)
    _gemm_nt(Xe, H, X)
    p = W.shape[0]
    _pinv_psd(Phh, ridge, Pi, v[0][:n], Cn, v[1][:n], v[2][:n], v[3][:n])
    _pinv_psd(W, ridge, Wi, v[0][:p], Cp, v[1][:p], v[2][:p], v[3][:p])
    # U = Pb' Pi Pb,  V = X Wi X',  rhs = G_L + Pb' Pi G_K (X Wi)'
    _gemm_tn(Pb, Pi, PbPi)
    _gemm(PbPi, Pb, U)
    _gemm(X, Wi, XW)
    _gemm_nt(XW, X, V)
    _gemm(PbPi, GK, PbPiGK)
    _gemm_nt(PbPiGK, XW, R2)
    _combine(GL, _ZERO, _ZERO, R2, _ZERO, _ZERO, _SUM, rhs)
    S, Sc, N = w.S[0], w.S[1], w.flat.shape[1]
    _fill_system(Mt, Zhh, U, V, S)
    _psd_solve(S, w.flat[0], ridge, w.flat[1], v[0][:N], Sc, v[1][:N], v[2][:N], v[3][:N])
    # dK = Pi (G_K + Pb dL X) Wi
    _gemm(Pb, dL, PbdL)
    _gemm(PbdL, X, PbdLX)
    _combine(GK, _ZERO, _ZERO, PbdLX, _ZERO, _ZERO, _SUM, T1)
    _gemm(Pi, T1, PiT)
    _gemm(PiT, Wi, dK)
    # the exact change of the cost: q(dL, dK) - 2 <G, (dL, dK)>
    _gemm(Mt, dL, MtdL)
    _gemm(dL, Zhh, dLZ)
    _gemm(Phh, dK, PhhdK)
    _gemm(dK, W, dKW)
    change = (_dot_add(0.0, MtdL, dLZ) + _dot_add(0.0, PhhdK, dKW)
              - 2.0 * _dot_add(0.0, PbdLX, dK)
              - 2.0 * (_dot_add(0.0, GL, dL) + _dot_add(0.0, GK, dK)))
    if change < 0.0:
        _add_into(L, dL)
        _add_into(K, dK)


# --------------------------------------------------------------------------- kernel
@numba.njit(cache=True, _nrt=False, no_cfunc_wrapper=True)
def _refine_kernel(model, L, K, Z, P, gL, gK, mode, ridge, w):
    """One pass of ``mode`` (module docstring) over the steps; returns its cost, or inf
    where it is not a finite non-negative number."""
    A, B, H, Q, R, C, D, CC, EE, DD0 = model
    T, n = Q.shape[0], A.shape[1]
    sweep = mode == SWEEP_BACKWARD or mode == SWEEP_FORWARD
    cost = 0.0
    if mode == MOMENTS or mode == SWEEP_FORWARD:
        for t in range(T - 1):
            if sweep:
                _block_minimise(A[t], B[t], H[t], R[t], C, D, DD0, L[t], K[t], Z[t], P[t + 1],
                                ridge, w)
            cost += _step_cost(Q[t], R[t], L[t], Z[t], w)
            _moment_step(A[t], B[t], H[t], C, D, CC, EE, DD0, L[t], K[t], Z[t], Z[t + 1], w)
        cost = _trace_add(cost, Q[T - 1], Z[T - 1])
    else:  # P_T = blkdiag(Q_T, 0)
        _terminal(Q[T - 1], P[T - 1])
        grad = mode == ADJOINT_GRADIENT
        for t in range(T - 2, -1, -1):
            if sweep:
                _block_minimise(A[t], B[t], H[t], R[t], C, D, DD0, L[t], K[t], Z[t], P[t + 1],
                                ridge, w)
            cost += _noise_cost(CC, EE, DD0, K[t], P[t + 1], w)
            _adjoint_step(A[t], B[t], H[t], Q[t], R[t], C, D, DD0, L[t], K[t], Z[t], P[t + 1],
                          P[t], gL[t], gK[t], grad, w)
        cost = _trace_add(cost, P[0], Z[0])
    return cost if np.isfinite(cost) and cost >= 0.0 else np.inf


def _writable(X: np.ndarray) -> np.ndarray:
    """X as the kernel takes it: C-contiguous writable float64 (a copy where it is not)."""
    ok = X.dtype == np.float64 and X.flags.c_contiguous and X.flags.writeable
    return X if ok else np.array(X, dtype=np.float64, order="C")


def run(model: tuple, mode: np.int64, L: np.ndarray, K: np.ndarray, Z: np.ndarray,
        P: np.ndarray, w: Work, gL: np.ndarray | None = None, gK: np.ndarray | None = None,
        ridge: float = 0.0) -> float:
    """One pass of ``mode`` (module docstring) with the gains ``L`` (T-1, m, n), ``K``
    (T-1, n, p) (changed in place by a sweep: they must then be C-contiguous writable
    float64), the moments ``Z`` and adjoint ``P`` (T, 2n, 2n) (``Z[0]`` given; the
    others filled or read as the mode says), the gradient into ``gL``, ``gK``
    (``ADJOINT_GRADIENT``) and a sweep's ``ridge``; returns the cost."""
    if mode == SWEEP_BACKWARD or mode == SWEEP_FORWARD:
        if _writable(L) is not L or _writable(K) is not K:
            raise ValueError("a sweep changes L and K in place: C-contiguous writable float64")
    else:
        L, K = _writable(L), _writable(K)
    gL = L if gL is None else gL
    gK = K if gK is None else gK
    return float(_refine_kernel(model, L, K, Z, P, gL, gK, np.int64(mode), float(ridge), w))
