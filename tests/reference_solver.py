r"""Slow, obviously-correct reference: a line-by-line transcription of ``kalman_lqg.m``.

Todorov's ``kalman_lqg.m`` (Todorov 2005, Neural Computation 17:1084), matrix
form of every noise term, generalised only in that ``A, B, H, R`` are read at
step ``k`` from the :class:`ofc_mj.problem.Problem` stacks.  One matrix
product per term, ``pinv`` (with Octave's cut-off) for both gains, no reuse of
intermediate products, no symmetrisation: it exists to be checked by eye
against the Matlab source and to serve as the baseline of
``benchmarks/bench_solver.py``.

Forward (filter) pass for the current ``L`` (k = 1..N-1)::

    temp  = SiE + SiX + SiXE + SiXE'
    DSiD  = sum_i D_i temp D_i'
    K_k   = A SiE H' pinv(H SiE H' + D0 D0' + DSiD)
    newE  = E0 E0' + C0 C0' + (A - K H) SiE A' + sum_i B C_i L SiX L' C_i' B'
    SiX   = E0 E0' + K H SiE A' + (A - B L) SiX (A - B L)'
            + (A - B L) SiXE H' K' + K H SiXE' (A - B L)'
    SiE   = newE
    SiXE  = (A - B L) SiXE (A - K H)' - E0 E0'

Backward (control) pass for the current ``K`` (k = N-1..1), from Sx = Q_N, Se = 0::

    cost += tr(Sx C0 C0') + tr(Se (K D0 D0' K' + E0 E0' + C0 C0'))
    L_k   = pinv(R + B' Sx B + sum_i C_i' B' (Sx + Se) B C_i) B' Sx A
    newE  = A' Sx B L + (A - K H)' Se (A - K H)
    Sx    = Q_k + A' Sx (A - B L) + sum_i D_i' K' Se K D_i
    Se    = newE

    cost += X1' Sx X1 + tr((Se + Sx) S1)

Stopping rule of the Matlab code: ``|Cost(iter-1) - Cost(iter)| < 1e-15`` or
500 iterations (``niter > 0`` runs exactly ``niter`` iterations instead).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class ReferenceResult:
    K: np.ndarray  # (N-1, n, p)
    L: np.ndarray  # (N-1, m, n)
    cost: float
    cost_history: np.ndarray  # (iterations,)
    iterations: int
    Xa: np.ndarray  # (N, n)
    Ua: np.ndarray  # (N-1, m)


def pinv(X):
    """Matlab/Octave ``pinv``: singular values below ``max(size) * eps * s_max`` are dropped."""
    return np.linalg.pinv(X, rtol=None)


def forward_pass(problem, L):
    """Kalman filter gains K (N-1, n, p) for the control gains L (Eq 2 of the notes)."""
    A, B, H = problem.A, problem.B, problem.H
    C, C0, D, D0, E0 = problem.C, problem.C0, problem.D, problem.D0, problem.E0
    X1, S1 = problem.x1, problem.S1
    N, n, p = problem.T, problem.n, problem.p
    K = np.zeros((N - 1, n, p))
    SiE = S1
    SiX = np.outer(X1, X1)
    SiXE = np.zeros((n, n))
    for k in range(N - 1):
        temp = SiE + SiX + SiXE + SiXE.T
        DSiD = np.zeros((p, p))
        for i in range(D.shape[0]):
            DSiD = DSiD + D[i] @ temp @ D[i].T
        K[k] = A[k] @ SiE @ H[k].T @ pinv(H[k] @ SiE @ H[k].T + D0 @ D0.T + DSiD)

        newE = E0 @ E0.T + C0 @ C0.T + (A[k] - K[k] @ H[k]) @ SiE @ A[k].T
        LSiL = L[k] @ SiX @ L[k].T
        for i in range(C.shape[0]):
            newE = newE + B[k] @ C[i] @ LSiL @ C[i].T @ B[k].T

        SiX = (
            E0 @ E0.T
            + K[k] @ H[k] @ SiE @ A[k].T
            + (A[k] - B[k] @ L[k]) @ SiX @ (A[k] - B[k] @ L[k]).T
            + (A[k] - B[k] @ L[k]) @ SiXE @ H[k].T @ K[k].T
            + K[k] @ H[k] @ SiXE.T @ (A[k] - B[k] @ L[k]).T
        )
        SiE = newE
        SiXE = (A[k] - B[k] @ L[k]) @ SiXE @ (A[k] - K[k] @ H[k]).T - E0 @ E0.T
    return K


def backward_pass(problem, K):
    """Control gains L (N-1, m, n) for the filter gains K, and the expected cost (Eq 3)."""
    A, B, H, Q, R = problem.A, problem.B, problem.H, problem.Q, problem.R
    C, C0, D, D0, E0 = problem.C, problem.C0, problem.D, problem.D0, problem.E0
    X1, S1 = problem.x1, problem.S1
    N, n, m = problem.T, problem.n, problem.m
    L = np.zeros((N - 1, m, n))
    Sx = Q[N - 1]
    Se = np.zeros((n, n))
    cost = 0.0
    for k in range(N - 2, -1, -1):
        cost = (
            cost
            + np.trace(Sx @ C0 @ C0.T)
            + np.trace(Se @ (K[k] @ D0 @ D0.T @ K[k].T + E0 @ E0.T + C0 @ C0.T))
        )

        temp = R[k] + B[k].T @ Sx @ B[k]
        BSxeB = B[k].T @ (Sx + Se) @ B[k]
        for i in range(C.shape[0]):
            temp = temp + C[i].T @ BSxeB @ C[i]
        L[k] = pinv(temp) @ B[k].T @ Sx @ A[k]

        newE = A[k].T @ Sx @ B[k] @ L[k] + (A[k] - K[k] @ H[k]).T @ Se @ (A[k] - K[k] @ H[k])

        Sx = Q[k] + A[k].T @ Sx @ (A[k] - B[k] @ L[k])
        KSeK = K[k].T @ Se @ K[k]
        for i in range(D.shape[0]):
            Sx = Sx + D[i].T @ KSeK @ D[i]
        Se = newE
    cost = cost + X1 @ Sx @ X1 + np.trace((Se + Sx) @ S1)
    return L, float(cost)


def kalman_lqg(problem, *, niter=0, max_iter=500, eps=1e-15):
    """Iterate forward and backward passes from K = 0, L = 0 exactly as ``kalman_lqg.m``.

    ``niter > 0`` runs exactly that many iterations; otherwise stop when the
    absolute change in expected cost is below ``eps`` (or after ``max_iter``).
    """
    N, n, m = problem.T, problem.n, problem.m
    L = np.zeros((N - 1, m, n))
    costs = []
    for it in range(1, max_iter + 1):
        K = forward_pass(problem, L)
        L, cost = backward_pass(problem, K)
        costs.append(cost)
        if niter > 0:
            if it >= niter:
                break
        elif it > 1 and abs(costs[-2] - costs[-1]) < eps:
            break

    Xa = np.zeros((N, n))
    Ua = np.zeros((N - 1, m))
    Xa[0] = problem.x1
    for k in range(N - 1):
        Ua[k] = -L[k] @ Xa[k]
        Xa[k + 1] = problem.A[k] @ Xa[k] + problem.B[k] @ Ua[k]
    return ReferenceResult(
        K=K, L=L, cost=costs[-1], cost_history=np.array(costs), iterations=len(costs), Xa=Xa, Ua=Ua
    )
