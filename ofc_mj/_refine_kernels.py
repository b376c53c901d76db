r"""The moment recursion of :mod:`ofc_mj.refine`, its adjoint and its block minimiser, compiled.

Arrays are dense float64, C-contiguous, time-first, in the joint state
``z = [x; xhat]`` of size ``2n`` (``x`` block first), as in
:mod:`ofc_mj.refine`'s docstring, whose formulas these steps follow term by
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

Each step of a pass first makes the terms that do not depend on the step's
gains -- the diagonal blocks ``Zxx, Zhh`` of ``Z_t`` and ``Pxx, Phh`` of
``P_{t+1}``, the control's weight ``Mc`` and the sensory noise covariance ``Ws``
-- which a sweep's minimiser and the recursion step after it share, then the
closed loop ``F`` of the gains (of the current gains for the minimiser, of the
new ones for the recursion).

Compilation: :func:`_refine_kernel` is the only function compiled for Python,
once (with the LLVM options of :mod:`ofc_mj._jit`): :func:`run` passes
C-contiguous writable float64 arrays (``CC``, ``EE``, ``DD0`` as stacks of one
matrix, :func:`stacks`), the mode as a numpy int64, the work matrices as a
:class:`Work` and the leaves' options as :data:`~ofc_mj._refine_ops.OPTIONS`.
The steps are inlined into it (numba IR inlining; one call site each, the closed
loop's two), so that they are compiled once, there. Each is a sequence of calls
to the once-compiled leaves of :mod:`ofc_mj._refine_ops`, on matrices named as a
stack and an index (``w.nn, _Zhh`` for the work matrix ``Zhh``, ``Z, t`` for
``Z_t``): the kernel takes no array view itself, and its leaves' options are
run-time values, so that LLVM does not inline a specialised copy of a leaf at
each of its ~150 call sites (see :mod:`ofc_mj._refine_ops`). Nothing is
allocated in compiled code (no reference counting is compiled), and every
product is one ``np.dot`` of the formula's operands, in the formula's order and
association (``Zn_hh += (K W K' + EE)`` is ``K W K'``, plus ``EE``, added to
``Zn_hh``). ``cache=True``: numba keys each cached function on its own source
file only, so after editing :mod:`ofc_mj._refine_ops` delete the ``__pycache__``
of the package (the kernel holds compiled copies of its leaves).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from . import _jit
from ._refine_ops import (
    _ZERO,
    OPTIONS,
    _add_block,
    _combine,
    _fill_closed_loop,
    _fill_system,
    _mm,
    _psd,
    _sum_products,
)

#: The passes of :func:`run` (numpy int64: one specialisation of the kernel serves all).
MOMENTS = np.int64(0)
ADJOINT = np.int64(1)
ADJOINT_GRADIENT = np.int64(2)
SWEEP_BACKWARD = np.int64(3)
SWEEP_FORWARD = np.int64(4)

# --------------------------------------------------------------------------- work
#: The work matrices, by stack (the shape of its matrices: z 2n, s m n): the names of
#: the steps' intermediates, each the index of its matrix in the stack.
_STACKS = dict(
    zz="F FZ Zn PF M Pn",
    nn="BL KH Pxx Phh Zxx Zhh Mh Me Ps Ee Pb2 Xe Pi V PbdL Cn G GZ GZG KWK DKD LML KDK N",
    mn="rhs dL BtMh McL McLZ GL BtPs PbPi R2 MtdL dLZ CL RL LZ",
    np="MeH PhhK PKW GK X XW PbdLX T1 PiT dK PhhdK dKW KW DtK KD",
    pp="Ws DZD HEH W Wi Cp KPK",
    mm="Mc BPB CB CBC Mt BPsB U",
    pn="DZ HE KtP",
    nm="PB Pb LtMc",
    mp="PbPiGK",
    ss="S Sc",
)
(_F, _FZ, _Zn, _PF, _M, _Pn) = map(np.int64, range(6))
(_BL, _KH, _Pxx, _Phh, _Zxx, _Zhh, _Mh, _Me, _Ps, _Ee, _Pb2, _Xe, _Pi, _V, _PbdL, _Cn, _G, _GZ,
 _GZG, _KWK, _DKD, _LML, _KDK, _N) = map(np.int64, range(24))
(_rhs, _dL, _BtMh, _McL, _McLZ, _GL, _BtPs, _PbPi, _R2, _MtdL, _dLZ, _CL, _RL,
 _LZ) = map(np.int64, range(14))
(_MeH, _PhhK, _PKW, _GK, _X, _XW, _PbdLX, _T1, _PiT, _dK, _PhhdK, _dKW, _KW, _DtK,
 _KD) = map(np.int64, range(15))
(_Ws, _DZD, _HEH, _W, _Wi, _Cp, _KPK) = map(np.int64, range(7))
(_Mc, _BPB, _CB, _CBC, _Mt, _BPsB, _U) = map(np.int64, range(7))
(_DZ, _HE, _KtP) = map(np.int64, range(3))
(_PB, _Pb, _LtMc) = map(np.int64, range(3))
(_PbPiGK,) = map(np.int64, range(1))
(_S, _Sc) = map(np.int64, range(2))


class Work(NamedTuple):
    """The work matrices: one stack per shape (``_STACKS``; ``n_p`` the (n, p) one),
    ``flat`` the first two ``mn`` matrices (the block minimiser's right-hand side and
    solution) as vectors, ``v`` four vectors at least ``max(m n, n, p)`` long."""

    zz: np.ndarray
    nn: np.ndarray
    mn: np.ndarray
    n_p: np.ndarray
    pp: np.ndarray
    mm: np.ndarray
    pn: np.ndarray
    nm: np.ndarray
    mp: np.ndarray
    ss: np.ndarray
    flat: np.ndarray
    v: np.ndarray


def work(n: int, m: int, p: int) -> Work:
    """The work arrays of a problem of n states, m controls and p sensors."""
    size = dict(z=2 * n, n=n, m=m, p=p, s=m * n)
    stacks = {("n_p" if key == "np" else key): np.empty((len(names.split()), size[key[0]],
                                                        size[key[1]]))
              for key, names in _STACKS.items()}
    return Work(**stacks, flat=stacks["mn"][:2].reshape(2, m * n),
                v=np.empty((4, max(m * n, n, p))))


def stacks(model: tuple) -> tuple:
    """The problem's tuple ``(A, B, H, Q, R, C, D, CC, EE, DD0)`` as the kernel takes it:
    ``CC``, ``EE``, ``DD0`` as stacks of one matrix."""
    return tuple(X[None] if X.ndim == 2 else X for X in model)


# --------------------------------------------------------------------------- terms
@numba.njit(inline="always")
def _closed_loop(A, B, H, L, K, t, w, o):
    """``F = [[A, -B L], [K H, A - B L - K H]]`` (2n, 2n) of step t."""
    _mm(B, t, L, t, w.nn, _BL, o.NN)
    _mm(K, t, H, t, w.nn, _KH, o.NN)
    _fill_closed_loop(A, t, w.nn, _BL, _KH, w.zz, _F)


@numba.njit(inline="always")
def _blocks(Z, t, P, with_P, w, o):
    """``Zxx``, ``Zhh`` of ``Z_t`` and, ``with_P``, ``Pxx``, ``Phh`` of ``P_{t+1}``."""
    n = w.nn.shape[1]
    _combine(Z, t, _ZERO, _ZERO, Z, t, _ZERO, _ZERO, o.COPY, w.nn, _Zxx)
    _combine(Z, t, n, n, Z, t, n, n, o.COPY, w.nn, _Zhh)
    if with_P:
        _combine(P, t + 1, _ZERO, _ZERO, P, t + 1, _ZERO, _ZERO, o.COPY, w.nn, _Pxx)
        _combine(P, t + 1, n, n, P, t + 1, n, n, o.COPY, w.nn, _Phh)


@numba.njit(inline="always")
def _sensed(D, DD0, w, o):
    """``Ws = DD0 + sum_i D_i Zxx D_i'`` (p, p): the sensory noise covariance."""
    _combine(DD0, _ZERO, _ZERO, _ZERO, DD0, _ZERO, _ZERO, _ZERO, o.COPY, w.pp, _Ws)
    for i in range(D.shape[0]):
        _mm(D, i, w.nn, _Zxx, w.pn, _DZ, o.NN)
        _mm(w.pn, _DZ, D, i, w.pp, _DZD, o.NT)
        _add_block(w.pp, _Ws, _ZERO, _ZERO, w.pp, _DZD, w.pp, _DZD, o.COPY)


@numba.njit(inline="always")
def _effort(R, B, C, t, w, o):
    """``Mc = R + sum_i C_i' B' Pxx B C_i`` (m, m): the control's weight with its noise."""
    _combine(R, t, _ZERO, _ZERO, R, t, _ZERO, _ZERO, o.COPY, w.mm, _Mc)
    if C.shape[0] > 0:
        _mm(w.nn, _Pxx, B, t, w.nm, _PB, o.NN)
        _mm(B, t, w.nm, _PB, w.mm, _BPB, o.TN)
        for i in range(C.shape[0]):
            _mm(C, i, w.mm, _BPB, w.mm, _CB, o.TN)
            _mm(w.mm, _CB, C, i, w.mm, _CBC, o.NN)
            _add_block(w.mm, _Mc, _ZERO, _ZERO, w.mm, _CBC, w.mm, _CBC, o.COPY)


@numba.njit(inline="always")
def _step_cost(Q, R, L, Z, t, w, o):
    """``tr(Q Zxx) + tr(L' R L Zhh)`` of step t."""
    c = _sum_products(0.0, Q, t, Z, t, o.TRACE)
    _mm(R, t, L, t, w.mn, _RL, o.NN)
    _mm(L, t, w.nn, _Zhh, w.mn, _LZ, o.NN)
    return _sum_products(c, w.mn, _RL, w.mn, _LZ, o.COPY)


@numba.njit(inline="always")
def _noise_cost(CC, EE, DD0, K, P, t, w, o):
    """``tr(Pxx CC) + tr(Phh (K DD0 K' + EE))``: the additive noise of step t, costed by
    ``P = P_{t+1}``."""
    n = CC.shape[1]
    _mm(K, t, DD0, _ZERO, w.n_p, _KD, o.NN)
    _mm(w.n_p, _KD, K, t, w.nn, _KDK, o.NT)
    _combine(w.nn, _KDK, _ZERO, _ZERO, EE, _ZERO, _ZERO, _ZERO, o.SUM, w.nn, _N)
    c = 0.0
    Pt, CC0, N = P[t + 1], CC[0], w.nn[_N]
    for i in range(n):
        for j in range(n):
            c += Pt[i, j] * CC0[j, i] + Pt[n + i, n + j] * N[j, i]
    return c


# --------------------------------------------------------------------------- steps
@numba.njit(inline="always")
def _moment_step(B, C, CC, EE, L, K, Z, t, w, o):
    """``Z_{t+1}`` from ``Z_t`` with the gains of step t (F, Zhh and Ws made)."""
    n = w.nn.shape[1]
    _mm(w.zz, _F, Z, t, w.zz, _FZ, o.NN)
    _mm(w.zz, _FZ, w.zz, _F, w.zz, _Zn, o.NT)  # F Z F'
    for i in range(C.shape[0]):  # + G_i Zhh G_i', G_i = B C_i L
        _mm(C, i, L, t, w.mn, _CL, o.NN)
        _mm(B, t, w.mn, _CL, w.nn, _G, o.NN)
        _mm(w.nn, _G, w.nn, _Zhh, w.nn, _GZ, o.NN)
        _mm(w.nn, _GZ, w.nn, _G, w.nn, _GZG, o.NT)
        _add_block(w.zz, _Zn, _ZERO, _ZERO, w.nn, _GZG, w.nn, _GZG, o.COPY)
    _add_block(w.zz, _Zn, _ZERO, _ZERO, CC, _ZERO, CC, _ZERO, o.COPY)
    _mm(K, t, w.pp, _Ws, w.n_p, _KW, o.NN)
    _mm(w.n_p, _KW, K, t, w.nn, _KWK, o.NT)
    _add_block(w.zz, _Zn, n, n, w.nn, _KWK, EE, _ZERO, o.ADD_SUM)  # + (K W K' + EE)
    _combine(w.zz, _Zn, _ZERO, _ZERO, w.zz, _Zn, _ZERO, _ZERO, o.SYM, Z, t + 1)


@numba.njit(inline="always")
def _adjoint_step(B, H, Q, D, L, K, Z, P, gL, gK, t, grad, w, o):
    """``P_t`` from ``P_{t+1}`` with the gains of step t (F, the blocks, Mc and Ws made);
    with ``grad``, the gradient of step t into ``gL_t``, ``gK_t``."""
    n = w.nn.shape[1]
    _mm(P, t + 1, w.zz, _F, w.zz, _PF, o.NN)
    if grad:
        _mm(w.zz, _PF, Z, t, w.zz, _M, o.NN)  # P F Z
        _combine(w.zz, _M, _ZERO, n, w.zz, _M, n, n, o.SUM, w.nn, _Mh)  # M_xh + M_hh
        _mm(w.mm, _Mc, L, t, w.mn, _McL, o.NN)
        _mm(w.mn, _McL, w.nn, _Zhh, w.mn, _McLZ, o.NN)
        _mm(B, t, w.nn, _Mh, w.mn, _BtMh, o.TN)
        _combine(w.mn, _McLZ, _ZERO, _ZERO, w.mn, _BtMh, _ZERO, _ZERO, o.TWICE_DIFF, gL, t)
        _combine(w.zz, _M, n, _ZERO, w.zz, _M, n, n, o.DIFF, w.nn, _Me)  # M_hx - M_hh
        _mm(w.nn, _Me, H, t, w.n_p, _MeH, o.NT)
        _mm(w.nn, _Phh, K, t, w.n_p, _PhhK, o.NN)
        _mm(w.n_p, _PhhK, w.pp, _Ws, w.n_p, _PKW, o.NN)
        _combine(w.n_p, _MeH, _ZERO, _ZERO, w.n_p, _PKW, _ZERO, _ZERO, o.TWICE_SUM, gK, t)
    _mm(w.zz, _F, w.zz, _PF, w.zz, _Pn, o.TN)  # F' P F
    _add_block(w.zz, _Pn, _ZERO, _ZERO, Q, t, Q, t, o.COPY)
    if D.shape[0] > 0:
        _mm(K, t, w.nn, _Phh, w.pn, _KtP, o.TN)
        _mm(w.pn, _KtP, K, t, w.pp, _KPK, o.NN)  # K' Phh K
        for i in range(D.shape[0]):
            _mm(D, i, w.pp, _KPK, w.n_p, _DtK, o.TN)
            _mm(w.n_p, _DtK, D, i, w.nn, _DKD, o.NN)
            _add_block(w.zz, _Pn, _ZERO, _ZERO, w.nn, _DKD, w.nn, _DKD, o.COPY)
    _mm(L, t, w.mm, _Mc, w.nm, _LtMc, o.TN)
    _mm(w.nm, _LtMc, L, t, w.nn, _LML, o.NN)
    _add_block(w.zz, _Pn, n, n, w.nn, _LML, w.nn, _LML, o.COPY)
    _combine(w.zz, _Pn, _ZERO, _ZERO, w.zz, _Pn, _ZERO, _ZERO, o.SYM, P, t)


@numba.njit(inline="always")
def _block_minimise(B, H, L, K, Z, P, t, ridge, w, o):
    """Replace ``(L_t, K_t)`` by the minimiser of the cost over this step's gains, the
    others fixed (F of the current gains, the blocks, Mc and Ws made).  The cost is an
    exact convex quadratic in them (module docstring of :mod:`ofc_mj.refine`); its
    Newton step ``(dL, dK)`` solves, with ``G`` minus half the gradient::

        Mt dL Zhh - Pb' dK X' = G_L,      Phh dK W - Pb dL X = G_K

    by eliminating ``dK = Phh^+ (G_K + Pb dL X) W^+`` (``^+``: inverses with a relative
    ridge): ``Mt dL Zhh - U dL V = G_L + Pb' Phh^+ G_K W^+ X'`` with ``U = Pb' Phh^+ Pb``,
    ``V = X W^+ X'``, an (m n)-sized system.  A step that would not lower the cost (in
    rounding) is not taken."""
    n = w.nn.shape[1]
    zz, nn, mn, n_p, pp, mm = w.zz, w.nn, w.mn, w.n_p, w.pp, w.mm
    _mm(P, t + 1, zz, _F, zz, _PF, o.NN)
    _mm(zz, _PF, Z, t, zz, _M, o.NN)  # P F Z
    # G_L = B' (M_xh + M_hh) - Mc L Zhh,  G_K = -(M_hx - M_hh) H' - Phh K Ws
    _combine(zz, _M, _ZERO, n, zz, _M, n, n, o.SUM, nn, _Mh)
    _mm(B, t, nn, _Mh, mn, _BtMh, o.TN)
    _mm(mm, _Mc, L, t, mn, _McL, o.NN)
    _mm(mn, _McL, nn, _Zhh, mn, _McLZ, o.NN)
    _combine(mn, _BtMh, _ZERO, _ZERO, mn, _McLZ, _ZERO, _ZERO, o.DIFF, mn, _GL)
    _combine(zz, _M, n, _ZERO, zz, _M, n, n, o.DIFF, nn, _Me)
    _mm(nn, _Me, H, t, n_p, _MeH, o.NT)
    _mm(nn, _Phh, K, t, n_p, _PhhK, o.NN)
    _mm(n_p, _PhhK, pp, _Ws, n_p, _PKW, o.NN)
    _combine(n_p, _MeH, _ZERO, _ZERO, n_p, _PKW, _ZERO, _ZERO, o.NEG_DIFF, n_p, _GK)
    # Mt = Mc + B' Ps B,  W = Ws + H Ee H',  Pb = (P_hx + P_hh) B,  X = (Z_hx - Z_hh) H'
    _combine(P, t + 1, _ZERO, _ZERO, P, t + 1, _ZERO, _ZERO, o.QUAD_SUM, nn, _Ps)
    _mm(B, t, nn, _Ps, mn, _BtPs, o.TN)
    _mm(mn, _BtPs, B, t, mm, _BPsB, o.NN)
    _combine(mm, _Mc, _ZERO, _ZERO, mm, _BPsB, _ZERO, _ZERO, o.SUM, mm, _Mt)
    _combine(Z, t, _ZERO, _ZERO, Z, t, _ZERO, _ZERO, o.QUAD_DIFF, nn, _Ee)
    _mm(H, t, nn, _Ee, w.pn, _HE, o.NN)
    _mm(w.pn, _HE, H, t, pp, _HEH, o.NT)
    _combine(pp, _Ws, _ZERO, _ZERO, pp, _HEH, _ZERO, _ZERO, o.SUM, pp, _W)
    _combine(P, t + 1, n, _ZERO, P, t + 1, n, n, o.SUM, nn, _Pb2)
    _mm(nn, _Pb2, B, t, w.nm, _Pb, o.NN)
    _combine(Z, t, n, _ZERO, Z, t, n, n, o.DIFF, nn, _Xe)
    _mm(nn, _Xe, H, t, n_p, _X, o.NT)
    _psd(nn, _Phh, ridge, o.INVERSE, w.flat, _ZERO, _ZERO, nn, _Pi, nn, _Cn, w.v)
    _psd(pp, _W, ridge, o.INVERSE, w.flat, _ZERO, _ZERO, pp, _Wi, pp, _Cp, w.v)
    # U = Pb' Pi Pb,  V = X Wi X',  rhs = G_L + Pb' Pi G_K (X Wi)'
    _mm(w.nm, _Pb, nn, _Pi, mn, _PbPi, o.TN)
    _mm(mn, _PbPi, w.nm, _Pb, mm, _U, o.NN)
    _mm(n_p, _X, pp, _Wi, n_p, _XW, o.NN)
    _mm(n_p, _XW, n_p, _X, nn, _V, o.NT)
    _mm(mn, _PbPi, n_p, _GK, w.mp, _PbPiGK, o.NN)
    _mm(w.mp, _PbPiGK, n_p, _XW, mn, _R2, o.NT)
    _combine(mn, _GL, _ZERO, _ZERO, mn, _R2, _ZERO, _ZERO, o.SUM, mn, _rhs)
    _fill_system(mm, _Mt, _U, nn, _Zhh, _V, w.ss, _S)
    _psd(w.ss, _S, ridge, o.COPY, w.flat, _rhs, _dL, w.ss, _S, w.ss, _Sc, w.v)
    # dK = Pi (G_K + Pb dL X) Wi
    _mm(w.nm, _Pb, mn, _dL, nn, _PbdL, o.NN)
    _mm(nn, _PbdL, n_p, _X, n_p, _PbdLX, o.NN)
    _combine(n_p, _GK, _ZERO, _ZERO, n_p, _PbdLX, _ZERO, _ZERO, o.SUM, n_p, _T1)
    _mm(nn, _Pi, n_p, _T1, n_p, _PiT, o.NN)
    _mm(n_p, _PiT, pp, _Wi, n_p, _dK, o.NN)
    # the exact change of the cost: q(dL, dK) - 2 <G, (dL, dK)>
    _mm(mm, _Mt, mn, _dL, mn, _MtdL, o.NN)
    _mm(mn, _dL, nn, _Zhh, mn, _dLZ, o.NN)
    _mm(nn, _Phh, n_p, _dK, n_p, _PhhdK, o.NN)
    _mm(n_p, _dK, pp, _W, n_p, _dKW, o.NN)
    change = (_sum_products(0.0, mn, _MtdL, mn, _dLZ, o.COPY)
              + _sum_products(0.0, n_p, _PhhdK, n_p, _dKW, o.COPY)
              - 2.0 * _sum_products(0.0, n_p, _PbdLX, n_p, _dK, o.COPY)
              - 2.0 * (_sum_products(0.0, mn, _GL, mn, _dL, o.COPY)
                       + _sum_products(0.0, n_p, _GK, n_p, _dK, o.COPY)))
    if change < 0.0:
        _add_block(L, t, _ZERO, _ZERO, mn, _dL, mn, _dL, o.COPY)
        _add_block(K, t, _ZERO, _ZERO, n_p, _dK, n_p, _dK, o.COPY)


# --------------------------------------------------------------------------- kernel
@numba.njit(cache=True, _nrt=False, no_cfunc_wrapper=True)
def _refine_kernel(model, L, K, Z, P, gL, gK, mode, ridge, w, o):
    """One pass of ``mode`` (module docstring) over the steps; returns its cost, or inf
    where it is not a finite non-negative number.  ``model`` as :func:`stacks` makes it,
    ``w`` as :func:`work`, ``o`` the leaves' options (:data:`~ofc_mj._refine_ops.OPTIONS`,
    passed at run time: module docstring)."""
    A, B, H, Q, R, C, D, CC, EE, DD0 = model
    T = Q.shape[0]
    last = T - 1
    forward = mode == MOMENTS or mode == SWEEP_FORWARD
    sweep = mode == SWEEP_BACKWARD or mode == SWEEP_FORWARD
    grad = mode == ADJOINT_GRADIENT
    with_P = sweep or not forward
    if not forward:  # P_T = blkdiag(Q_T, 0)
        _combine(Q, last, _ZERO, _ZERO, Q, last, _ZERO, _ZERO, o.BLKDIAG, P, last)
    cost = 0.0
    for s in range(T - 1):
        t = s if forward else T - 2 - s
        _blocks(Z, t, P, with_P, w, o)
        _sensed(D, DD0, w, o)
        if with_P:
            _effort(R, B, C, t, w, o)
        if sweep:
            _closed_loop(A, B, H, L, K, t, w, o)
            _block_minimise(B, H, L, K, Z, P, t, ridge, w, o)
        _closed_loop(A, B, H, L, K, t, w, o)  # of the new gains
        if forward:
            cost += _step_cost(Q, R, L, Z, t, w, o)
            _moment_step(B, C, CC, EE, L, K, Z, t, w, o)
        else:
            cost += _noise_cost(CC, EE, DD0, K, P, t, w, o)
            _adjoint_step(B, H, Q, D, L, K, Z, P, gL, gK, t, grad, w, o)
    if forward:
        cost = _sum_products(cost, Q, last, Z, last, o.TRACE)
    else:
        cost = _sum_products(cost, P, _ZERO, Z, _ZERO, o.TRACE)
    return cost if np.isfinite(cost) and cost >= 0.0 else np.inf


def _writable(X: np.ndarray) -> np.ndarray:
    """X as the kernel takes it: C-contiguous writable float64 (a copy where it is not)."""
    ok = X.dtype == np.float64 and X.flags.c_contiguous and X.flags.writeable
    return X if ok else np.array(X, dtype=np.float64, order="C")


def run(model: tuple, mode: np.int64, L: np.ndarray, K: np.ndarray, Z: np.ndarray,
        P: np.ndarray, w: Work, gL: np.ndarray | None = None, gK: np.ndarray | None = None,
        ridge: float = 0.0) -> float:
    """One pass of ``mode`` (module docstring) on ``model`` (:func:`stacks`) with the gains
    ``L`` (T-1, m, n), ``K`` (T-1, n, p) (changed in place by a sweep: they must then be
    C-contiguous writable float64), the moments ``Z`` and adjoint ``P`` (T, 2n, 2n)
    (``Z[0]`` given; the others filled or read as the mode says), the gradient into
    ``gL``, ``gK`` (``ADJOINT_GRADIENT``) and a sweep's ``ridge``; returns the cost."""
    if mode == SWEEP_BACKWARD or mode == SWEEP_FORWARD:
        if _writable(L) is not L or _writable(K) is not K:
            raise ValueError("a sweep changes L and K in place: C-contiguous writable float64")
    else:
        L, K = _writable(L), _writable(K)
    for G in (gL, gK):
        if G is not None and _writable(G) is not G:
            raise ValueError("the gradient is written in place: C-contiguous writable float64")
    gL = L if gL is None else gL
    gK = K if gK is None else gK
    return float(_jit.call(_refine_kernel, model, L, K, Z, P, gL, gK, np.int64(mode),
                           float(ridge), w, OPTIONS))
