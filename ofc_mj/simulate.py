r"""Monte Carlo simulation of the linear modified-LQG model under a given controller.

For a :class:`~ofc_mj.problem.Problem` and gains ``L`` (T-1, m, n), ``K`` (T-1, n, p)
(a :class:`~ofc_mj.controller.Solution`, or any object with those two attributes),
each trial runs, for ``t = 1, ..., T-1``::

    u_t        = -L_t xhat_t                                        (commanded control)
    y_t        = H_t x_t + sum_i eps'_{i,t} D_i x_t + D0 omega_t
    x_{t+1}    = A_t x_t + B_t (u_t + sum_i eps_{i,t} C_i u_t) + C0 xi_t
    xhat_{t+1} = A_t xhat_t + B_t u_t + K_t (y_t - H_t xhat_t) + E0 eta_t

from ``x_1 = x1 + S1^{1/2} z`` (``S1^{1/2}`` the symmetric PSD square root, by
``eigh``) and ``xhat_1 = x1``.  The cost of a trial is
``sum_{t=1}^{T} x_t' Q_t x_t + sum_{t=1}^{T-1} u_t' R_t u_t``; its mean over trials
estimates the solver's expected cost.

All randomness is a :class:`~ofc_mj.noise.Noise` of standard-normal draws; the
map from the draws to the noise terms of the model is :mod:`ofc_mj.noise`
(:func:`initial_states`, :func:`control_noise`, :func:`process_noise`,
:func:`sensor_noise`, :func:`estimator_noise`, re-exported here), which the
MuJoCo executor also uses, so that both engines fed the same :class:`Noise`
apply the same perturbations (common random numbers).

Indexing: Python arrays are 0-based, so ``x[:, t]`` is :math:`x_{t+1}` of the
formulas, and step ``t`` (0..T-2) uses ``A[t]``, ``noise.eps[:, t]`` etc. to go
from ``x[:, t]`` to ``x[:, t+1]``.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from ofc_mj import validation
from ofc_mj.noise import (
    Noise,
    RngLike,
    TrialIndex,
    check_n_trials,
    control_noise,
    control_term,
    draw_noise,
    estimator_noise,
    estimator_term,
    initial_states,
    process_noise,
    process_term,
    read_only_view,
    resolve_noise,
    sensor_noise,
    sensor_term,
    sqrtm_psd,
)
from ofc_mj.problem import Problem

__all__ = [
    "Noise",
    "SupportsGains",
    "Trajectories",
    "check_gains",
    "check_n_trials",
    "control_noise",
    "draw_noise",
    "estimator_noise",
    "initial_states",
    "process_noise",
    "sensor_noise",
    "simulate",
    "sqrtm_psd",
]


# --------------------------------------------------------------------------- Trajectories
@dataclasses.dataclass(frozen=True, eq=False)
class Trajectories:
    """Simulated trials (of either engine), time on the second axis.

    Attributes:
      x: (N, T, n) true states x_1..x_T.
      xhat: (N, T, n) state estimates.
      u: (N, T-1, m) commanded controls ``u_t = -L_t xhat_t`` (before motor noise).
      y: (N, T-1, p) sensory readings y_1..y_{T-1} (with noise).
      cost: (N,) realised cost of each trial.

    Arrays are read-only views.  ``dataclasses.replace`` gives a re-validated copy
    with some fields swapped (e.g. states mapped to other coordinates);
    :meth:`take` selects trials.
    """

    x: np.ndarray
    xhat: np.ndarray
    u: np.ndarray
    y: np.ndarray
    cost: np.ndarray

    def __post_init__(self) -> None:
        x = read_only_view("Trajectories.x", self.x, 3)
        xhat = read_only_view("Trajectories.xhat", self.xhat, 3)
        u = read_only_view("Trajectories.u", self.u, 3)
        y = read_only_view("Trajectories.y", self.y, 3)
        cost = read_only_view("Trajectories.cost", self.cost, 1)
        N, T = x.shape[:2]
        if xhat.shape != x.shape:
            raise ValueError(
                f"Trajectories.xhat must have the shape of x {x.shape}, got {xhat.shape}"
            )
        if u.shape[:2] != (N, T - 1):
            raise ValueError(f"Trajectories.u must have shape ({N}, {T - 1}, m), got {u.shape}")
        if y.shape[:2] != (N, T - 1):
            raise ValueError(f"Trajectories.y must have shape ({N}, {T - 1}, p), got {y.shape}")
        if cost.shape != (N,):
            raise ValueError(f"Trajectories.cost must have shape ({N},), got {cost.shape}")
        for name, arr in dict(x=x, xhat=xhat, u=u, y=y, cost=cost).items():
            object.__setattr__(self, name, arr)

    @property
    def n_trials(self) -> int:
        """Number of trials N."""
        return self.x.shape[0]

    @property
    def T(self) -> int:
        """Horizon (states per trial)."""
        return self.x.shape[1]

    @property
    def cost_mean(self) -> float:
        """Monte Carlo estimate of the expected cost."""
        return float(self.cost.mean())

    @property
    def cost_sem(self) -> float:
        """Standard error of :attr:`cost_mean` (sample std with ddof=1 over sqrt N)."""
        if self.n_trials < 2:
            raise ValueError(f"cost_sem needs at least 2 trials, got {self.n_trials}")
        return float(self.cost.std(ddof=1) / np.sqrt(self.n_trials))

    def x_mean(self) -> np.ndarray:
        """(T, n) mean state over trials."""
        return self.x.mean(axis=0)

    def x_cov(self) -> np.ndarray:
        """(T, n, n) covariance of the state over trials (ddof=1)."""
        if self.n_trials < 2:
            raise ValueError(f"x_cov needs at least 2 trials, got {self.n_trials}")
        dx = self.x - self.x.mean(axis=0)
        return np.einsum("kti,ktj->tij", dx, dx) / (self.n_trials - 1)

    @classmethod
    def handed_over(
        cls, x: np.ndarray, xhat: np.ndarray, u: np.ndarray, y: np.ndarray, cost: np.ndarray
    ) -> Trajectories:
        """Trajectories of arrays that an engine hands over: they are made read-only."""
        for arr in (x, xhat, u, y, cost):
            arr.flags.writeable = False
        return cls(x=x, xhat=xhat, u=u, y=y, cost=cost)

    def take(self, index: TrialIndex) -> Trajectories:
        """A subset of trials (``index``: int array, slice or mask)."""
        if isinstance(index, int | np.integer):
            index = [index]
        return Trajectories(
            x=self.x[index], xhat=self.xhat[index], u=self.u[index], y=self.y[index],
            cost=self.cost[index],
        )


# ------------------------------------------------------------------------------ simulate
class SupportsGains(Protocol):
    """A controller: gains ``L`` (T-1, m, n) and ``K`` (T-1, n, p), e.g. a Solution."""

    L: np.ndarray
    K: np.ndarray


def check_gains(problem: Problem, solution: SupportsGains) -> tuple[np.ndarray, np.ndarray]:
    """``(L, K)`` of ``solution`` as float arrays, checked against ``problem``'s shapes.

    Raises:
      TypeError: ``solution`` has no ``L`` or ``K``, or they are not numeric.
      ValueError: a gain of the wrong shape, or non-finite.
    """
    S, n, m, p = problem.T - 1, problem.n, problem.m, problem.p
    out = []
    for name, want in (("L", (S, m, n)), ("K", (S, n, p))):
        if not hasattr(solution, name):
            raise TypeError(
                f"solution must have gains L and K (a Solution); "
                f"{type(solution).__name__} has no attribute {name!r}"
            )
        out.append(validation.array(f"solution.{name}", getattr(solution, name), shape=want))
    return out[0], out[1]


def _raise_nonfinite(what: str, arr: np.ndarray, t: int) -> None:
    bad = np.nonzero(~np.all(np.isfinite(arr), axis=-1))[0]
    raise FloatingPointError(
        f"simulate: {what} became non-finite at time index {t} (0-based; {what}_{t + 1} "
        f"of the model) in trial {int(bad[0])} "
        f"({bad.size} trial(s) affected); the closed loop diverges"
    )


def _quadratic(v: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``v_k' W v_k`` for every row ``k`` of ``v``."""
    return np.einsum("ki,ki->k", v @ W, v)


def _closed_loop(
    problem: Problem, L: np.ndarray, K: np.ndarray, noise: Noise, *,
    belief: Problem | None = None, seen=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x, xhat, u, y, cost)`` of every trial (the loop of the module docstring).

    ``belief`` (default ``problem``): the model the estimator predicts with (its
    ``A``, ``B``, ``H``, ``E0``, ``x1``), where it differs from the real plant's
    (:mod:`ofc_mj.mismatch`).  ``seen``: an object whose ``reading(x_t, y)`` and
    ``state(x_t, x_next)`` overwrite, in place, what the sensors report of ``x_t``
    (the noise-free readings, or the newest slot of a delay buffer), e.g. a shifted
    view of the hand; None for the plant's own sensors.
    """
    N, T, n, m, p = noise.n_trials, problem.T, problem.n, problem.m, problem.p
    A, B, H, Q, R = problem.A, problem.B, problem.H, problem.Q, problem.R
    belief = problem if belief is None else belief
    Ab, Bb, Hb = belief.A, belief.B, belief.H
    x = np.empty((N, T, n))
    xhat = np.empty((N, T, n))
    u = np.empty((N, T - 1, m))
    y = np.empty((N, T - 1, p))
    xt = initial_states(problem, noise)
    ht = np.broadcast_to(belief.x1, (N, n)).copy()
    x[:, 0], xhat[:, 0] = xt, ht
    cost = np.zeros(N)
    for t in range(T - 1):
        ut = -(ht @ L[t].T)
        cost += _quadratic(xt, Q[t]) + _quadratic(ut, R[t])
        clean = xt @ H[t].T
        if seen is not None:
            seen.reading(xt, clean)
        yt = clean + sensor_term(
            problem.D, problem.D0, noise.eps_y[:, t], noise.omega[:, t], xt
        )
        x_next = (
            xt @ A[t].T
            + (ut + control_term(problem.C, noise.eps[:, t], ut)) @ B[t].T
            + process_term(problem.C0, noise.xi[:, t])
        )
        if seen is not None:
            seen.state(xt, x_next)
        h_next = (
            ht @ Ab[t].T
            + ut @ Bb[t].T
            + (yt - ht @ Hb[t].T) @ K[t].T
            + estimator_term(belief.E0, noise.eta[:, t])
        )
        if not np.all(np.isfinite(x_next)):
            _raise_nonfinite("x", x_next, t + 1)
        if not np.all(np.isfinite(h_next)):
            _raise_nonfinite("xhat", h_next, t + 1)
        u[:, t], y[:, t] = ut, yt
        x[:, t + 1], xhat[:, t + 1] = x_next, h_next
        xt, ht = x_next, h_next
    cost += _quadratic(xt, Q[T - 1])
    return x, xhat, u, y, cost


def _check_cost(cost: np.ndarray) -> None:
    if not np.all(np.isfinite(cost)):
        bad = np.nonzero(~np.isfinite(cost))[0]
        raise FloatingPointError(
            f"simulate: the cost of trial {int(bad[0])} overflowed ({bad.size} trial(s) "
            "affected) although its states are finite"
        )


def simulate(
    problem: Problem,
    solution: SupportsGains,
    *,
    n_trials: int | None = None,
    rng: RngLike | None = None,
    noise: Noise | None = None,
) -> Trajectories:
    """Run the closed loop of the module docstring for every trial, vectorised.

    Args:
      problem: the model.
      solution: the controller; any object with ``L`` (T-1, m, n) and
        ``K`` (T-1, n, p) (normally :func:`ofc_mj.controller.solve`'s result).
      n_trials, rng: draw ``n_trials`` trials with :func:`draw_noise` from ``rng``
        (a Generator or a seed) ...
      noise: ... or use these draws (exactly one of the two ways; see
        :func:`ofc_mj.noise.resolve_noise`).

    Returns:
      :class:`Trajectories`.  With ``noise=draw_noise(problem, N, seed)`` the
      result is bit-identical to ``n_trials=N, rng=seed``.

    Raises:
      TypeError: ``problem`` not a Problem, ``solution`` without gains, ``noise``
        not a Noise, ``n_trials`` not an integer.
      ValueError: ``n_trials < 1``, missing ``rng``, both or neither way of
        giving the noise, or shapes of the gains / noise that do not fit.
      FloatingPointError: a state, estimate or cost overflowed (names the trial
        and the time index).
    """
    validation.instance("problem", problem, Problem, "a Problem")
    L, K = check_gains(problem, solution)
    noise = resolve_noise(problem, n_trials=n_trials, rng=rng, noise=noise)
    with np.errstate(over="ignore", invalid="ignore"):
        x, xhat, u, y, cost = _closed_loop(problem, L, K, noise)
    _check_cost(cost)
    return Trajectories.handed_over(x, xhat, u, y, cost)
