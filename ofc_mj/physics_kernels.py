r"""The element-wise parts of a closed-loop step over all trials, compiled (numba).

:mod:`ofc_mj.physics_loop` forms every matrix product of a step with numpy
(``P = X M'`` by BLAS, the products of before) and leaves the element loops
between them to these functions, one pass over the trials each::

    noisy_control:   ctrl = u + sum_i eps_i P_i        (P_i = u C_i', added one by one)
    advance_state:   x~_{t+1} = [qpos, qvel, act, z_t[nx:nz], b^2_t .. b^d_t, s_t]
                     y_t      = b^1_t (s_t when d = 0)  (+ P,  P = omega D0')
    estimate_sum:    xhat_{t+1} += P_B;  += P_K  (+= P_E)   (xhat_{t+1} holding xhat_t A')

each returning whether what it wrote is finite, and the copies of a block of
steps between the trajectories' layout ``(trials, steps, .)`` and the loop's
time-first one ``(steps, trials, .)``, the loop over the trials outside::

    to_trials_first: out[i, b] = a[b, i]        to_time_first: out[b, i] = a[i, b]

The sums are those of the numpy statements they replace, term by term in the
same order (no fast-math, no fused multiply-add), so the trajectories are the
same bits.

Compilation: one signature each (five functions, about 1-1.5 s on a cold
cache), for the loop's C-contiguous float64 work arrays and, where the batch
state or the caller's arrays are passed, any layout; read-only where only read;
they release the GIL.  ``cache=True``:
compiled or loaded when this module is first imported (by the first closed-loop
run).  numba keys the cache on this file: after editing it delete
``ofc_mj/__pycache__/physics_kernels*``.
"""

from __future__ import annotations

import math

import numba
from numba import types

__all__ = ["advance_state", "estimate_sum", "noisy_control", "to_time_first", "to_trials_first"]

_C2 = types.Array(types.float64, 2, "C")
_A2 = types.Array(types.float64, 2, "A")
_C2r = types.Array(types.float64, 2, "C", readonly=True)
_A2r = types.Array(types.float64, 2, "A", readonly=True)
_C3r = types.Array(types.float64, 3, "C", readonly=True)
_A3 = types.Array(types.float64, 3, "A")
_A3r = types.Array(types.float64, 3, "A", readonly=True)
_OPTS = dict(cache=True, nogil=True, error_model="numpy")


@numba.njit(types.boolean(_C2r, _C2r, _C3r, _A2), **_OPTS)
def noisy_control(u, eps, P, ctrl):  # pragma: no cover - compiled
    """``ctrl = u + sum_i eps[:, i] P[i]``, the terms added in order; True when finite."""
    ok = True
    for r in range(u.shape[0]):
        for j in range(u.shape[1]):
            v = u[r, j]
            for i in range(P.shape[0]):
                v += eps[r, i] * P[i, r, j]
            ctrl[r, j] = v
            ok &= math.isfinite(v)
    return ok


@numba.njit(types.boolean(_A2r, _A2r, _A2r, _A2r, _C2r, _C2r, _C2, _C2, types.int64,
                          types.int64, types.boolean), **_OPTS)
def advance_state(qpos, qvel, act, s, x, P, x_next, y, nz, d, add):  # pragma: no cover
    """``x_next``: the batch state, ``x``'s entries nx..nz, ``x``'s buffer (d slots of
    ``s.shape[1]`` readings from entry nz) shifted and ``s`` newest; ``y``: the oldest slot
    (``s`` when d = 0), ``+ P`` when ``add``.  True when ``x_next`` is finite."""
    nq, nv, na, p = qpos.shape[1], qvel.shape[1], act.shape[1], s.shape[1]
    nx, n = nq + nv + na, x.shape[1]
    shifted = nz + (d - 1) * p if d else nz  # x_next[nz:shifted] = x[nz + p:]
    ok = True
    for r in range(x.shape[0]):
        xr, nr = x[r], x_next[r]
        for j in range(nq):
            nr[j] = qpos[r, j]
        for j in range(nv):
            nr[nq + j] = qvel[r, j]
        for j in range(na):
            nr[nq + nv + j] = act[r, j]
        for j in range(nx, nz):
            nr[j] = xr[j]
        for j in range(nz, shifted):
            nr[j] = xr[j + p]
        if d:
            for j in range(p):
                nr[shifted + j] = s[r, j]
        for j in range(n):
            ok &= math.isfinite(nr[j])
        for j in range(p):
            v = xr[nz + j] if d else s[r, j]
            y[r, j] = v + P[r, j] if add else v
    return ok


@numba.njit(types.boolean(_C2, _C2r, _C2r, _C2r, types.boolean), **_OPTS)
def estimate_sum(h, PB, PK, PE, add):  # pragma: no cover - compiled
    """``h += PB``, ``h += PK``, then ``h += PE`` when ``add``; True when ``h`` is finite."""
    ok = True
    for r in range(h.shape[0]):
        for j in range(h.shape[1]):
            v = (h[r, j] + PB[r, j]) + PK[r, j]
            if add:
                v += PE[r, j]
            h[r, j] = v
            ok &= math.isfinite(v)
    return ok


@numba.njit(types.void(_A3r, _A3), **_OPTS)
def to_time_first(a, out):  # pragma: no cover - compiled
    """``out[b, i] = a[i, b]`` for ``a`` (trials, steps, k), the loop over the trials outside."""
    for i in range(a.shape[0]):
        for b in range(a.shape[1]):
            for j in range(a.shape[2]):
                out[b, i, j] = a[i, b, j]


@numba.njit(types.void(_A3r, _A3), **_OPTS)
def to_trials_first(a, out):  # pragma: no cover - compiled
    """``out[i, b] = a[b, i]`` for ``a`` (steps, trials, k), the loop over the trials outside."""
    for i in range(out.shape[0]):
        for b in range(out.shape[1]):
            for j in range(out.shape[2]):
                out[i, b, j] = a[b, i, j]
