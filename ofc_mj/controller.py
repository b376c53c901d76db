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

Implementation: the iteration, its two passes and the mean path are one
numba-compiled kernel, :func:`ofc_mj._kernels._solve_kernel`, over the operator
products, gain solves and element loops of :mod:`ofc_mj._kernels_ops`; this
module validates the input, builds the kernel's arguments (every array it
writes included, so that it allocates nothing) and reports the result.  The
arguments are always of the same types (C-contiguous float64 arrays, writable
except ``Q``, ``S1``, ``x1``; uint64 sparse indices), so that one compiled
specialisation serves every problem (``cache=True``: the first call in a fresh
environment compiles for some 7-10 s, with the LLVM options of :mod:`ofc_mj._jit`,
later processes load the cache in a fraction of a second;
``benchmarks/bench_compile.py`` measures it).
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

import numpy as np

from . import _jit, validation
from ._kernels import Buffers, Model, Noise, _solve_kernel, work_shapes
from ._kernels_ops import Operator
from .problem import Problem

__all__ = ["ConvergenceWarning", "Solution", "SolverError", "solve"]

#: A matrix stack with at most this fraction of nonzero entries in every slice is
#: applied as a sparse matrix (delay-augmented and target-carrying states are sparse).
#: Read when a solve starts.
SPARSE_DENSITY = 0.25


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


_FIELDS = frozenset(f.name for f in dataclasses.fields(Solution))


def _adopt(**fields) -> Solution:
    """The Solution of arrays that solve() made and holds no other reference to: made
    read-only in place, where Solution() would copy them (a megabyte of Sx and Se)."""
    if fields.keys() != _FIELDS:
        raise TypeError(f"_adopt needs every Solution field, got {sorted(fields)}")
    sol = object.__new__(Solution)
    for name, value in fields.items():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
        object.__setattr__(sol, name, value)
    return sol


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


_NO_CSR = np.zeros((1, 1), dtype=np.uint64)


def _is_constant(S: np.ndarray) -> bool:
    """True when every slice of the stack S equals the first."""
    return np.array_equal(S[1:], S[:-1])


def _operators(S: np.ndarray) -> tuple[Operator, Operator]:
    """Kernel operators (see :mod:`ofc_mj._kernels_ops`) for a stack S (T-1, r, c) and for
    its transposes: sparse when no slice has more than SPARSE_DENSITY nonzero entries.
    A time-invariant S is held as one slice (the kernels use it for every t).  The
    compressed sparse rows of a sparse one are allocated here (as wide as the largest
    slice's nonzero entries) and filled by the kernel (_fill_csr)."""
    M = _w(S[:1] if S.shape[0] > 1 and _is_constant(S) else S)
    MT = _T(M)
    s, r, c = M.shape
    nnz = np.count_nonzero(M) if s == 1 else int(np.count_nonzero(M, axis=(1, 2)).max())
    sparse = nnz <= SPARSE_DENSITY * r * c
    w = max(1, nnz) if sparse else 0

    def operator(X, XT):
        """The Operator of the stack X (rows x cols slices) and its transposes XT."""
        rows, cols = X.shape[1:]
        F = np.zeros((s, w + 2 * rows * cols))
        F[:, w : w + rows * cols] = X.reshape(s, -1)
        F[:, w + rows * cols :] = XT.reshape(s, -1)
        csr = np.zeros((s, rows + 1 + w), dtype=np.uint64) if sparse else _NO_CSR
        return Operator(sparse, rows, cols, csr, F)

    return operator(M, MT), operator(MT, M)


def _ro(X: np.ndarray) -> np.ndarray:
    """X itself when it is a read-only C-contiguous float64 array (as Problem's are),
    else such a copy: one numba specialisation, and no copy of a large stack."""
    if X.dtype == np.float64 and X.flags.c_contiguous and not X.flags.writeable:
        return X
    X = _w(X)
    X.flags.writeable = False
    return X


def _model(pr: Problem) -> Model:
    """The problem's stacks as the kernels take them.  The passes add only the upper
    triangle of symmetric terms (see ofc_mj._kernels_ops): Problem's Q is exactly
    symmetric.  Q, S1 and x1 are read-only (the kernels read them in functions of their
    own)."""
    A, AT = _operators(pr.A)
    B, BT = _operators(pr.B)
    H, HT = _operators(pr.H)
    return Model(A, B, H, AT, BT, HT, Q=_ro(pr.Q), R=_w(pr.R), S1=_ro(pr.S1), x1=_ro(pr.x1))


def _nonzero_slices(X: np.ndarray) -> np.ndarray:
    """The slices of the stack X that have a nonzero entry (a writable copy)."""
    return _w(X[[i for i in range(X.shape[0]) if np.count_nonzero(X[i])]])


def _covariance(F: np.ndarray) -> np.ndarray:
    """sym(F F') (see _sym), writable; the zero matrix when F is zero."""
    if not np.count_nonzero(F):
        return np.zeros((F.shape[0], F.shape[0]))
    return _w(_sym(F @ F.T))


def _noise(pr: Problem) -> Noise:
    """The noise terms as the kernels take them: all-zero C_i and D_i dropped, the
    covariances symmetrised (see _model)."""
    C, D = _nonzero_slices(pr.C), _nonzero_slices(pr.D)
    EE, CC, DD0 = _covariance(pr.E0), _covariance(pr.C0), _covariance(pr.D0)
    return Noise(
        C, _T(C), D, _T(D), CC, EE, CC + EE, DD0,
        has_CC=bool(np.count_nonzero(CC)), has_E0=bool(np.count_nonzero(EE)),
        has_DD0=bool(np.count_nonzero(DD0)),
    )  # fmt: skip


def _buffers(pr: Problem, L: np.ndarray, max_iter: int) -> Buffers:
    """The kernel's output and work arrays, L0 = L."""
    T, n, m, p = pr.T, pr.n, pr.m, pr.p
    return Buffers(
        L0=_w(L), L1=np.empty((T - 1, m, n)),
        K0=np.empty((T - 1, n, p)), K1=np.empty((T - 1, n, p)), KT=np.empty((T - 1, p, n)),
        Sx=np.empty((T, n, n)), Se=np.empty((T, n, n)), s=np.empty(T),
        x_mean=np.empty((T, n)), u_mean=np.empty((T - 1, m)),
        history=np.empty(min(max_iter, 64)), dense=np.empty(n * n),
        **{name: np.empty(shape) for name, shape in work_shapes(n, m, p).items()},
    )  # fmt: skip


def _iterate(pr: Problem, L: np.ndarray, tol: float, max_iter: int):
    """Run solve()'s iteration and mean path (see _solve_kernel) from the control gains L;
    raise SolverError, naming the pass and the step, where it breaks down.  Returns
    (iterations, converged, change, buffers, cur): the result is L_cur, K_cur of buffers."""
    model, noise, buf = _model(pr), _noise(pr), _buffers(pr, L, max_iter)
    it, cur, change = 0, 0, np.inf
    while True:
        status, t, it, cur, change = _jit.call(_solve_kernel, model, noise, tol, max_iter,
                                               it, cur, change, buf)  # fmt: skip
        if status != 4:
            break
        grown = np.empty(min(max_iter, 2 * it))  # the history is full: grow it, go on
        grown[:it] = buf.history
        buf = buf._replace(history=grown)
    if status == 1 and t >= 0:
        _fail("forward", t, "filter covariance or Kalman gain")
    if status == 2 and t >= 0:
        _fail("backward", t, "cost-to-go matrix or control gain")
    if status == 3:
        _fail("backward", 0, "expected cost")
    if status != 0:
        raise SolverError(f"{'forward' if status == 1 else 'backward'} pass: non-finite values")
    return it, change < tol, change, buf, cur


def _initial_gains(problem: Problem, init: Solution | np.ndarray | None) -> np.ndarray:
    """The control gains L (T-1, m, n) of solve()'s first forward pass: init's, or 0."""
    T, n, m = problem.T, problem.n, problem.m
    if init is None:
        return np.zeros((T - 1, m, n))
    if isinstance(init, Solution):
        return validation.array("init.L", init.L, shape=(T - 1, m, n))
    return validation.array("init", init, shape=(T - 1, m, n))


def _fail(pass_name: str, t: int, what: str):
    raise SolverError(
        f"{pass_name} pass: non-finite {what} at time step t={t + 1} (index {t}); "
        "the problem overflows (check the scale of A, B, Q, R and the noise terms)"
    )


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
      TypeError: ``problem`` not a Problem, ``tol`` not a real number, ``max_iter``
        not an integer, or ``init`` neither a Solution nor a numeric array.
      ValueError: ``tol <= 0`` or not finite, ``max_iter < 1``, or ``init`` of the
        wrong shape or not finite.
      SolverError: a pass produced non-finite values; the message names the
        pass (``"forward"`` or ``"backward"``) and the time step.

    Warns:
      ConvergenceWarning: ``max_iter`` iterations without convergence (the
        returned Solution has ``converged=False``).
    """
    validation.instance("problem", problem, Problem, "an ofc_mj.Problem")
    tol = validation.real("tol", tol, low=0.0, low_open=True)
    max_iter = validation.integer("max_iter", max_iter, low=1)
    L = _initial_gains(problem, init)

    with np.errstate(all="ignore"):
        # the iteration, then the noise-free mean path x_{t+1} = (A_t - B_t L_t) x_t
        iterations, converged, change, buf, cur = _iterate(problem, L, tol, max_iter)
        x_mean = buf.x_mean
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
    history = buf.history[:iterations].copy()
    return _adopt(
        L=buf.L0 if cur == 0 else buf.L1,
        K=buf.K0 if cur == 0 else buf.K1,
        cost=float(history[-1]),
        cost_history=history,
        iterations=int(iterations),
        converged=bool(converged),
        relative_change=float(change),
        x_mean=x_mean,
        u_mean=buf.u_mean,
        Sx=buf.Sx,
        Se=buf.Se,
        s=buf.s,
    )
