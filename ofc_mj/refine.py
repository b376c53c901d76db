r"""The exactly optimal linear gains under internal noise: the adjoint of the moment recursion.

:func:`~ofc_mj.solve` alternates a filter pass and a control pass, each optimal given
the other when the estimate is unbiased, ``E[xhat e'] = 0`` (``e = x - xhat``).
Internal estimation noise (``E0 != 0``) breaks that: the fixed point is then not
the best pair of linear gains.  :func:`refine` minimises the exact expected cost
of :func:`ofc_mj.evaluate.evaluate` over all ``L_t`` and ``K_t`` directly, with its
exact gradient.

Moments (time first, ``t = 1..T``; ``A, B, H, R, L, K`` at step ``t``).  With the
joint state ``z = [x; xhat]`` the closed loop of :mod:`ofc_mj.simulate` is
``z_{t+1} = F_t z_t + w_t`` with

.. math:: F_t = \begin{bmatrix} A & -B L \\ K H & A - B L - K H \end{bmatrix}

and zero-mean noise ``w_t`` independent of ``z_t``.  Its second moment
``Z_t = E[z_t z_t']`` (blocks ``Z_xx, Z_xh, Z_hx, Z_hh``; the mean needs no
recursion of its own) obeys::

    Z_1     = [[S1 + x1 x1', x1 x1'], [x1 x1', x1 x1']]
    Z_{t+1} = Phi_t(Z_t) + N_t
    Phi_t(Z) = F Z F' + blkdiag(sum_i G_i Z_hh G_i',  sum_i K D_i Z_xx D_i' K'),  G_i = B C_i L
    N_t     = blkdiag(CC,  K DD0 K' + EE)          (CC = C0 C0', EE = E0 E0', DD0 = D0 D0')

and the expected cost is ``J = sum_{t=1}^{T} tr(W_t Z_t)``, ``W_t = blkdiag(Q_t, L' R L)``
(``W_T = blkdiag(Q_T, 0)``): the cost of :func:`~ofc_mj.evaluate.evaluate` (which
propagates mean and covariance instead; equal to rounding, tested).

Adjoint.  ``J`` is linear in every ``Z_t`` and ``Z_{t+1}`` is affine in ``Z_t``, so
``J = tr(P_1 Z_1) + sum_{t<T} tr(P_{t+1} N_t)`` with the backward recursion::

    P_T = W_T,    P_t = W_t + Phi_t*(P_{t+1}),
    Phi_t*(P) = F' P F + blkdiag(sum_i D_i' K' P_hh K D_i,  sum_i G_i' P_xx G_i)

(``Phi*`` the adjoint of ``Phi`` under ``<X, Y> = tr(X Y)``; ``z' P_t z`` is the cost
to go from ``z_t = z`` less the noise's).  A change of the gains of step ``t``
changes ``J`` by ``tr(dW_t Z_t) + tr(P_{t+1} (dPhi_t(Z_t) + dN_t))``: later moments
respond linearly and ``P_{t+1}`` costs them.  With ``dF = -[B; B] dL [0, I] +
[0; I] dK H [I, -I]`` and, for ``P = P_{t+1}``, ``Z = Z_t``::

    M  = P F Z,   Mc = R + sum_i C_i' B' P_xx B C_i,   Ws = DD0 + sum_i D_i Z_xx D_i'
    dJ/dL_t = 2 Mc L Z_hh - 2 B' (M_xh + M_hh)
    dJ/dK_t = 2 (M_hx - M_hh) H' + 2 P_hh K Ws

One forward and one backward pass give the cost and the whole gradient.

One step's gains.  With every other gain fixed, ``J`` is a convex quadratic in
``(L_t, K_t)`` (``Z_t`` does not depend on them, nor does ``P_{t+1}``); its second-order
part is::

    tr(Mt dL Z_hh dL') + tr(P_hh dK W dK') - 2 tr(Pb dL X dK'),
    Mt = Mc + B' (P_xx + P_xh + P_hx + P_hh) B,    W = Ws + H E[e e'] H',
    Pb = (P_hx + P_hh) B,    X = E[xhat e'] H' = (Z_hx - Z_hh) H'

The cross term holds the estimate's bias moment ``E[xhat e']``: it vanishes without
internal noise (``solve``'s ``SiXE = 0``), which decouples ``L_t`` from ``K_t`` and
makes Todorov's alternation exact -- the gradient is then zero at ``solve``'s fixed
point (tested) -- and it does not otherwise.

Minimisation, in two phases (``cost_history`` has the cost after each iteration):

1. Block sweeps: for ``t = T-1`` down to 1, then from 1 up, replace ``(L_t, K_t)`` by
   the exact minimiser of that quadratic -- ``Z`` of the old gains and the refilled
   ``P`` on the way back, ``P`` of the new gains and the refilled ``Z`` on the way
   forward.  The minimiser is the Newton step of the block: with ``G`` minus half
   the gradient, ``Mt dL Z_hh - Pb' dK X' = G_L`` and ``P_hh dK W - Pb dL X = G_K``;
   eliminating ``dK = P_hh^+ (G_K + Pb dL X) W^+`` leaves an ``(m n)``-sized system
   (:mod:`ofc_mj._refine_kernels`; inverses with the relative ridge :data:`RIDGE`).
   Each sweep is one iteration and lowers the cost (a block step that would not,
   in rounding, is not taken; a sweep that would not is undone).  Sweeps stop when
   one lowers the cost by less than :data:`SWEEP_SHARE` of the first sweep's
   decrease: the first sweep takes most of the improvement.
2. Quasi-Newton: L-BFGS (:mod:`ofc_mj._lbfgs`, :data:`MEMORY` pairs, Armijo backtracking) in
   the variables ``theta`` of ``L_t = L_t^0 + s Mt^{-1/2} theta^L_t Z_hh^{-1/2}``,
   ``K_t = K_t^0 + s P_hh^{-1/2} theta^K_t W^{-1/2}``, ``s = sqrt(J_0 / 2)``, with the
   factors of the phase's start (eigenvalues floored at :data:`EIG_FLOOR` of the
   largest), in which the diagonal blocks of the Hessian of ``J / J_0`` are the
   identity.  (A plain L-BFGS in the gains needs thousands of iterations here;
   ``scipy.optimize``'s L-BFGS-B spends more per iteration on its bound logic than
   a gradient costs.)

Both phases stop when an iteration lowers the cost by less than ``tol`` relative
(``converged``), or after ``max_iter`` iterations in all.  That is a local
criterion on a slow tail: the cost is flat in some directions of the gains
(filter gains of the last steps act on few controls; entries of the estimate
that the controller barely reads can serve as memory), and long runs lower it
further only as some filter gains grow large (measured on the notes' via-point
task: filter gains of 1e3 to 1e4 where the defaults stop near 1e2; the cost left
is in ``benchmarks/bench_refine.py``).  The problem is not convex in all the gains
together: the result is a local improvement of the start, and ``solve``'s gains
(the default start) are the natural one.

Accuracy.  Large gains amplify rounding in the moments.  Every cost that refine
acts on is computed in two forms -- the forward sum ``sum_t tr(W_t Z_t)`` and the
adjoint form ``tr(P_1 Z_1) + sum_t tr(P_{t+1} N_t)``, equal in exact arithmetic --
and is refused (a sweep undone, a line-search step rejected) where they disagree
by more than :data:`VERIFY_RTOL`; the result's cost is
:func:`~ofc_mj.evaluate.evaluate`'s (centred moments), and a result on which
evaluate disagrees as much is not returned (the sweeps' result, else the start,
is).

The returned :class:`~ofc_mj.controller.Solution` has ``solve``'s fields: ``L``,
``K``, ``cost``, ``cost_history``, ``iterations``, ``converged``, ``x_mean`` and
``u_mean`` (the noise-free mean path of the new ``L``, which is also the mean
state: the mean estimation error stays zero); ``relative_change`` holds the
relative improvement ``(J_start - J) / J_start >= 0``.  ``Sx``, ``Se`` and ``s``
are NaN: for gains other than ``solve``'s the cost to go is a quadratic form in
``(x, xhat)`` jointly (``P_t``), with cross terms that the solver's
``x' Sx x + e' Se e + s`` cannot hold.  The result never costs more than the
start: when no iteration lowers the cost beyond rounding (:data:`ROUNDING`), the
start's gains are returned unchanged.

The recursions are one numba-compiled kernel (:mod:`ofc_mj._refine_kernels`, a pass
per call: moments, adjoint, sweeps; about 5 s to compile in a fresh installation,
cached on disk after the first call) and run with one BLAS thread (products of
``2n``-sized matrices, where BLAS threads only contend).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import _refine_kernels as kernels
from ofc_mj import blas, validation
from ofc_mj._lbfgs import lbfgs
from ofc_mj.controller import ConvergenceWarning, Solution, solve
from ofc_mj.evaluate import evaluate
from ofc_mj.problem import Problem
from ofc_mj.simulate import check_gains

__all__ = ["EIG_FLOOR", "MEMORY", "RIDGE", "ROUNDING", "SWEEP_SHARE", "VERIFY_RTOL", "Gradient",
           "gradient", "joint_moments", "refine"]

#: Relative ridge of the Jacobi-scaled block systems of the sweeps (directions of relative
#: curvature below it barely move: it keeps flat directions from driving gains huge).
RIDGE = 1e-6
#: Sweeps stop when one lowers the cost by less than this share of the first's decrease.
SWEEP_SHARE = 0.01
#: Eigenvalue floor (relative to the largest) of the quasi-Newton phase's factors.
EIG_FLOOR = 1e-8
#: Correction pairs kept by the L-BFGS phase.
MEMORY = 10
#: Relative decreases of the cost below this are rounding (the start is kept).
ROUNDING = 1e-12
#: Two forms of the cost (forward and adjoint recursions, and evaluate's) must agree to
#: this (relative); where they do not, rounding has taken over and the gains are rejected.
#: Below the default ``tol``, so that rounding cannot pass for an iteration's decrease
#: there; about 1e-15 on solve's gains, it grows with the gains (1e-9 at gains of 1e3).
VERIFY_RTOL = 1e-7


@dataclasses.dataclass(frozen=True, eq=False)
class Gradient:
    """The exact expected cost of gains ``(L, K)`` and its gradient (:func:`gradient`).

    Attributes:
      cost: the expected total cost ``J`` (as :func:`ofc_mj.evaluate.evaluate`'s).
      L: ``dJ/dL``, (T-1, m, n).
      K: ``dJ/dK``, (T-1, n, p).
    """

    cost: float
    L: np.ndarray
    K: np.ndarray


def _c(X: np.ndarray) -> np.ndarray:
    return np.array(X, dtype=float, order="C", copy=True)


class _Moments:
    """The kernels' arguments and work buffers for one problem."""

    def __init__(self, problem: Problem):
        pr = problem
        T, n = pr.T, pr.n
        self.problem = pr
        self.model = (_c(pr.A), _c(pr.B), _c(pr.H), _c(pr.Q), _c(pr.R), _c(pr.C), _c(pr.D),
                      _c(pr.C0 @ pr.C0.T), _c(pr.E0 @ pr.E0.T), _c(pr.D0 @ pr.D0.T))
        self.Z = np.empty((T, 2 * n, 2 * n))
        X1 = np.outer(pr.x1, pr.x1)
        self.Z[0] = np.block([[pr.S1 + X1, X1], [X1, X1]])
        self.P = np.empty_like(self.Z)
        self.work = kernels.work(n, pr.m, pr.p)
        self.stacks = kernels.stacks(self.model)

    def _run(self, mode, L, K, gL=None, gK=None) -> float:
        """One pass of the kernel (``mode``: :mod:`ofc_mj._refine_kernels`) on the gains."""
        return kernels.run(self.stacks, mode, L, K, self.Z, self.P, self.work, gL, gK, RIDGE)

    def cost(self, L: np.ndarray, K: np.ndarray) -> float:
        """``J`` of the gains (and their moments into ``Z``)."""
        return self._run(kernels.MOMENTS, L, K)

    def gradient(self, L: np.ndarray, K: np.ndarray) -> tuple[float, float, np.ndarray,
                                                              np.ndarray]:
        """``(J, J in its adjoint form, dJ/dL, dJ/dK)``; ``Z`` and ``P`` then belong to
        these gains (the two forms agree in exact arithmetic)."""
        cost = self.cost(L, K)
        gL, gK = np.zeros_like(L), np.zeros_like(K)
        dual = np.inf
        if np.isfinite(cost):
            dual = self._run(kernels.ADJOINT_GRADIENT, L, K, gL, gK)
        return cost, dual, gL, gK

    def checked_gradient(self, L: np.ndarray, K: np.ndarray):
        """:meth:`gradient` with ``J = inf`` where its two forms disagree beyond
        :data:`VERIFY_RTOL` (rounding has taken over: nothing there is to be trusted)."""
        cost, dual, gL, gK = self.gradient(L, K)
        return (cost if _agree(cost, dual) else np.inf), gL, gK

    def sweep(self, L: np.ndarray, K: np.ndarray, backward: bool) -> float:
        """One sweep of block minimisations in place (``Z`` must belong to the gains for a
        backward sweep, ``P`` for a forward one); the new cost, checked against its other
        form (one more pass; ``inf`` where they disagree beyond :data:`VERIFY_RTOL`)."""
        cost = self._run(kernels.SWEEP_BACKWARD if backward else kernels.SWEEP_FORWARD, L, K)
        if not np.isfinite(cost):
            return cost
        if backward:  # the sweep's cost is the adjoint form: the forward one, and Z
            other = self.cost(L, K)
        else:  # the forward form: the adjoint one
            other = self._run(kernels.ADJOINT, L, K)
        return cost if _agree(cost, other) else np.inf

    def factors(self) -> tuple[np.ndarray, ...]:
        """The quasi-Newton variables' factors ``Mt^-1/2, Z_hh^-1/2, P_hh^-1/2, W^-1/2`` (one
        per step) from the current ``Z`` and ``P`` (after :meth:`gradient`)."""
        A, B, H, Q, R, C, D, _, _, DD0 = self.model
        n = self.problem.n
        Z, P = self.Z[:-1], self.P[1:]
        Bt, Ht = B.transpose(0, 2, 1), H.transpose(0, 2, 1)
        Pxx, Phh, Zxx, Zhh = P[:, :n, :n], P[:, n:, n:], Z[:, :n, :n], Z[:, n:, n:]
        Mt = R + Bt @ (Pxx + P[:, :n, n:] + P[:, n:, :n] + Phh) @ B
        for Ci in C:
            Mt = Mt + Ci.T @ Bt @ Pxx @ B @ Ci
        W = DD0 + H @ (Zxx - Z[:, :n, n:] - Z[:, n:, :n] + Zhh) @ Ht
        for Di in D:
            W = W + Di @ Zxx @ Di.T
        return tuple(_inverse_sqrt(S) for S in (Mt, Zhh, Phh, W))


def _agree(a: float, b: float) -> bool:
    """Whether two forms of one cost agree to :data:`VERIFY_RTOL` (both finite)."""
    return bool(np.isfinite(a) and np.isfinite(b) and abs(a - b) <= VERIFY_RTOL * abs(a))


def _inverse_sqrt(S: np.ndarray) -> np.ndarray:
    """``S^-1/2`` of each symmetric PSD matrix of a stack, eigenvalues floored at
    ``EIG_FLOOR`` times the largest of each."""
    w, V = np.linalg.eigh(0.5 * (S + S.transpose(0, 2, 1)))
    top = np.maximum(w[:, -1:], np.finfo(float).tiny)
    w = np.maximum(w, EIG_FLOOR * top)
    return (V / np.sqrt(w)[:, None, :]) @ V.transpose(0, 2, 1)


def _check_gains(problem: Problem, L: ArrayLike, K: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    T, n, m, p = problem.T, problem.n, problem.m, problem.p
    L = np.ascontiguousarray(validation.array("L", L, shape=(T - 1, m, n)))
    K = np.ascontiguousarray(validation.array("K", K, shape=(T - 1, n, p)))
    return L, K


def gradient(problem: Problem, L: ArrayLike, K: ArrayLike) -> Gradient:
    r"""The exact expected cost of the gains ``(L, K)`` on ``problem`` and its gradient.

    The adjoint of the moment recursion (module docstring): one forward pass for
    the moments and the cost, one backward pass for ``P_t`` and the gradient.

    Args:
      problem: the model.
      L: (T-1, m, n) control gains, ``u = -L xhat``.
      K: (T-1, n, p) filter gains.

    Raises:
      TypeError: ``problem`` not a Problem, non-numeric gains.
      ValueError: gains of the wrong shape or non-finite.
      FloatingPointError: the moments overflowed.
    """
    validation.instance("problem", problem, Problem, "an ofc_mj.Problem")
    L, K = _check_gains(problem, L, K)
    with blas.one_thread():
        cost, dual, gL, gK = _Moments(problem).gradient(L, K)
    if not (np.isfinite(cost) and np.isfinite(dual)):
        raise FloatingPointError("gradient: the moments overflowed (the closed loop diverges)")
    if not _agree(cost, dual):
        raise FloatingPointError(
            f"gradient: the forward and adjoint forms of the cost disagree ({cost:.10g} vs "
            f"{dual:.10g}): rounding has taken over at these gains"
        )
    return Gradient(cost=cost, L=gL, K=gK)


def joint_moments(problem: Problem, L: ArrayLike, K: ArrayLike) -> np.ndarray:
    r"""The second moments ``Z_t = E[z_t z_t']`` of ``z = [x; xhat]`` under the gains, (T, 2n, 2n).

    The forward recursion of the module docstring (``x`` block first).  The
    estimate's bias is read from it: ``E[x | xhat]`` is affine in ``xhat`` with
    slope ``Cov(x, xhat) Var(xhat)^{-1}`` (the identity for an estimate with
    ``E[x | xhat] = xhat``).

    Raises:
      TypeError, ValueError: as :func:`gradient`.
      FloatingPointError: the moments overflowed.
    """
    validation.instance("problem", problem, Problem, "an ofc_mj.Problem")
    L, K = _check_gains(problem, L, K)
    mo = _Moments(problem)
    with blas.one_thread():
        cost = mo.cost(L, K)
    if not np.isfinite(cost):
        raise FloatingPointError("joint_moments: the moments overflowed (the closed loop "
                                 "diverges)")
    return mo.Z


# ------------------------------------------------------------------------------ phases
@dataclasses.dataclass
class _Run:
    """The state of one refine: gains, their cost, the iterations so far."""

    L: np.ndarray
    K: np.ndarray
    cost: float
    tol: float
    max_iter: int
    history: list[float] = dataclasses.field(default_factory=list)
    converged: bool = False

    @property
    def left(self) -> int:
        return self.max_iter - len(self.history)

    def small(self, before: float, after: float) -> bool:
        """Whether the decrease from ``before`` to ``after`` is below ``tol`` relative."""
        return before - after <= self.tol * abs(before)


def _sweeps(mo: _Moments, run: _Run) -> None:
    """Phase 1: block sweeps, backward and forward in turn (module docstring)."""
    mo.cost(run.L, run.K)  # Z of the current gains, for the first (backward) sweep
    first, backward = None, True
    while run.left > 0:
        L, K = run.L.copy(), run.K.copy()
        cost = mo.sweep(L, K, backward)
        run.history.append(min(cost, run.cost))
        if not cost < run.cost:  # rounding (or a breakdown): undone; on by quasi-Newton
            return
        decrease, before = run.cost - cost, run.cost
        run.L, run.K, run.cost = L, K, cost
        first = decrease if first is None else first
        if run.small(before, cost):
            run.converged = True
            return
        if decrease < SWEEP_SHARE * first:
            return
        backward = not backward


def _quasi_newton(mo: _Moments, run: _Run) -> None:
    """Phase 2: preconditioned L-BFGS from the run's gains (module docstring)."""
    L0, K0 = run.L, run.K
    J0, gL, gK = mo.checked_gradient(L0, K0)
    if not np.isfinite(J0):
        return
    SM, SZ, SP, SW = mo.factors()
    scale = np.sqrt(J0 / 2.0)
    SM, SP = scale * SM, scale * SP
    nL = L0.size

    def gains(theta):
        return (L0 + SM @ theta[:nL].reshape(L0.shape) @ SZ,
                K0 + SP @ theta[nL:].reshape(K0.shape) @ SW)

    def pulled(dL, dK):  # the gradient in theta, of J / J0
        return np.concatenate([(SM @ dL @ SZ).ravel(), (SP @ dK @ SW).ravel()]) / J0

    def value_and_gradient(theta):
        c, dL, dK = mo.checked_gradient(*gains(theta))
        return c / J0, pulled(dL, dK)

    x0 = np.zeros(nL + K0.size)
    for theta, value, ok in lbfgs(value_and_gradient, x0, 1.0, pulled(gL, gK), run.left,
                                  memory=MEMORY):
        before = run.cost
        if not ok:  # no decrease along a descent direction: the cost is at rounding
            run.history.append(before)
            run.converged = True
            return
        run.L, run.K = gains(theta)
        run.cost = value * J0
        run.history.append(run.cost)
        if run.small(before, run.cost):
            run.converged = True
            return


def _verified(problem: Problem, candidates, start):
    """The first candidate ``(L, K, cost)`` whose cost :func:`~ofc_mj.evaluate.evaluate`
    confirms (to :data:`VERIFY_RTOL`) and which is below the start's beyond rounding,
    with evaluate's cost; else ``start``."""
    for L, K, cost in candidates:
        try:
            exact = evaluate(problem, L, K).cost
        except FloatingPointError:
            continue
        if abs(exact - cost) <= VERIFY_RTOL * exact and exact < start[2] * (1.0 - ROUNDING):
            return L, K, exact
    return start


def _mean_path(problem: Problem, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The noise-free mean path ``x_{t+1} = (A_t - B_t L_t) x_t`` and its controls."""
    T, n, m = problem.T, problem.n, problem.m
    x, u = np.empty((T, n)), np.empty((T - 1, m))
    x[0] = problem.x1
    for t in range(T - 1):
        u[t] = -L[t] @ x[t]
        x[t + 1] = problem.A[t] @ x[t] + problem.B[t] @ u[t]
    return x, u


# ------------------------------------------------------------------------------ refine
def refine(
    problem: Problem,
    solution: Solution | None = None,
    *,
    tol: float = 1e-6,
    max_iter: int = 500,
) -> Solution:
    r"""The best linear gains ``(L_t, K_t)`` for the exact expected cost, from ``solution``.

    Minimises the exact expected cost (:func:`ofc_mj.evaluate.evaluate`) over all
    control and filter gains with its exact gradient: block sweeps, then
    preconditioned L-BFGS (module docstring).  Without internal noise
    (``E0 = 0``) ``solve``'s gains are already stationary and come back unchanged.

    Args:
      problem: the :class:`~ofc_mj.problem.Problem`.
      solution: the start (any object with gains ``L``, ``K``, e.g. a Solution);
        default ``solve(problem)``.
      tol: stop when an iteration lowers the cost by less than ``tol`` relative, > 0.
      max_iter: iterations (sweeps and quasi-Newton steps together), >= 1.

    Returns:
      A :class:`~ofc_mj.controller.Solution` with ``solve``'s fields, whose cost is
      at most the start's; ``relative_change`` is the relative improvement, and
      ``Sx``, ``Se``, ``s`` are NaN (undefined for these gains; module docstring).

    Raises:
      TypeError: ``problem`` not a Problem, ``solution`` without gains, ``tol`` or
        ``max_iter`` of the wrong type.
      ValueError: gains of the wrong shape or non-finite, ``tol <= 0``, ``max_iter < 1``.
      FloatingPointError: the start's moments overflow.

    Warns:
      ConvergenceWarning: ``max_iter`` iterations without convergence.
    """
    validation.instance("problem", problem, Problem, "an ofc_mj.Problem")
    tol = validation.real("tol", tol, low=0.0, low_open=True)
    max_iter = validation.integer("max_iter", max_iter, low=1)
    start = solve(problem) if solution is None else solution
    L0, K0 = check_gains(problem, start)
    L0, K0 = np.ascontiguousarray(L0), np.ascontiguousarray(K0)
    mo = _Moments(problem)
    start_cost = mo.cost(L0, K0)
    if not np.isfinite(start_cost):
        raise FloatingPointError("refine: the start's moments overflow (the closed loop "
                                 "diverges)")
    run = _Run(L=L0.copy(), K=K0.copy(), cost=start_cost, tol=tol, max_iter=max_iter)
    # products of (2n, 2n) matrices: BLAS threads only contend (measured 100x slower
    # on a loaded 2-core machine)
    with np.errstate(all="ignore"), blas.one_thread():
        _sweeps(mo, run)
        swept = (run.L, run.K, run.cost)
        if not run.converged and run.left > 0:
            _quasi_newton(mo, run)
    start_cost = evaluate(problem, L0, K0).cost
    L, K, cost = _verified(problem, [(run.L, run.K, run.cost), swept], (L0, K0, start_cost))
    if not run.converged:
        warnings.warn(
            f"refine() did not converge in {max_iter} iteration(s): the last lowered the "
            f"cost by more than tol = {tol:.3g} relative",
            ConvergenceWarning,
            stacklevel=2,
        )
    x_mean, u_mean = _mean_path(problem, L)
    T, n = problem.T, problem.n
    return Solution(
        L=L, K=K, cost=float(cost), cost_history=np.array(run.history),
        iterations=len(run.history), converged=run.converged,
        relative_change=float((start_cost - cost) / start_cost) if start_cost else 0.0,
        x_mean=x_mean, u_mean=u_mean,
        Sx=np.full((T, n, n), np.nan), Se=np.full((T, n, n), np.nan), s=np.full(T, np.nan),
    )
