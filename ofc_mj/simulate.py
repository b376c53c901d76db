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

All randomness is a :class:`Noise`: standard-normal draws ``z``, ``eps``, ``xi``,
``eps'`` (field ``eps_y``), ``omega``, ``eta``.  The map from those draws to the
noise that enters the model is exposed as functions (:func:`initial_states`,
:func:`control_noise`, :func:`process_noise`, :func:`sensor_noise`,
:func:`estimator_noise`), which :func:`simulate` itself uses, so that another
engine (the MuJoCo executor) fed the same :class:`Noise` applies exactly the same
perturbations (common random numbers).

Indexing: Python arrays are 0-based, so ``x[:, t]`` is :math:`x_{t+1}` of the
formulas, and step ``t`` (0..T-2) uses ``A[t]``, ``noise.eps[:, t]`` etc. to go
from ``x[:, t]`` to ``x[:, t+1]``.
"""

from __future__ import annotations

import dataclasses
import operator

import numpy as np

from ofc_mj.problem import Problem

__all__ = [
    "Noise",
    "Trajectories",
    "control_noise",
    "draw_noise",
    "estimator_noise",
    "initial_states",
    "process_noise",
    "sensor_noise",
    "simulate",
    "sqrtm_psd",
]

#: Noise fields, in draw order.
_NOISE_FIELDS = ("x1", "eps", "xi", "eps_y", "omega", "eta")


def _frozen_view(name: str, value, ndim: int) -> np.ndarray:
    """A read-only float view of ``value`` (no copy when already float)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-d array, got shape {arr.shape}")
    arr = arr.view()
    arr.flags.writeable = False
    return arr


def _noise_shapes(problem: Problem, n_trials: int) -> dict[str, tuple[int, ...]]:
    N, S = n_trials, problem.T - 1
    return {
        "x1": (N, problem.n),
        "eps": (N, S, problem.C.shape[0]),
        "xi": (N, S, problem.C0.shape[1]),
        "eps_y": (N, S, problem.D.shape[0]),
        "omega": (N, S, problem.D0.shape[1]),
        "eta": (N, S, problem.E0.shape[1]),
    }


def check_n_trials(n_trials) -> int:
    if isinstance(n_trials, bool | np.bool_):
        raise ValueError(f"n_trials must be a positive integer, got {n_trials!r}")
    try:
        N = operator.index(n_trials)
    except TypeError:
        raise ValueError(f"n_trials must be a positive integer, got {n_trials!r}") from None
    if N < 1:
        raise ValueError(f"n_trials must be a positive integer (>= 1), got {N}")
    return N


def sqrtm_psd(S: np.ndarray) -> np.ndarray:
    """Symmetric square root ``V diag(sqrt(w)) V'`` of a symmetric PSD matrix (by ``eigh``).

    Eigenvalues below ``n * eps * max(w)`` are set to zero: they are round-off
    (of either sign) of a singular ``S``, and their square roots, ``O(sqrt(eps))``,
    would move samples off the range of ``S`` (e.g. an augmented ``S1`` whose
    buffer rows are ``H`` times its state rows).  :class:`Problem` already rejects
    indefinite ``S1``.
    """
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[0] != S.shape[1]:
        raise ValueError(f"S must be a square matrix, got shape {S.shape}")
    if S.size == 0:
        return np.zeros_like(S)
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    cut = S.shape[0] * np.finfo(float).eps * max(w[-1], 0.0)
    return (V * np.sqrt(np.where(w > cut, w, 0.0))) @ V.T


# ---------------------------------------------------------------------------------- Noise
@dataclasses.dataclass(frozen=True, eq=False)
class Noise:
    """Standard-normal draws for ``N`` trials of a problem with horizon ``T``.

    Attributes:
      x1: (N, n) initial-state draws ``z`` (``x_1 = x1 + S1^{1/2} z``).
      eps: (N, T-1, c) control-dependent noise, multiplies ``C_i u_t``.
      xi: (N, T-1, k) additive process noise, through ``C0``.
      eps_y: (N, T-1, d) state-dependent sensory noise, multiplies ``D_i x_t``.
      omega: (N, T-1, q) additive sensory noise, through ``D0``.
      eta: (N, T-1, r) internal estimation noise, through ``E0``.

    Arrays are stored as read-only views (not copied).  A term absent from the
    problem has a zero-sized last axis.  Build one with :func:`draw_noise` (random)
    or :meth:`zeros` (the noise-free trial); :meth:`validate` checks it against a
    problem, :meth:`take` selects trials.
    """

    x1: np.ndarray
    eps: np.ndarray
    xi: np.ndarray
    eps_y: np.ndarray
    omega: np.ndarray
    eta: np.ndarray

    def __post_init__(self):
        arrays = {}
        for name in _NOISE_FIELDS:
            arr = _frozen_view(f"Noise.{name}", getattr(self, name), 2 if name == "x1" else 3)
            if not np.all(np.isfinite(arr)):
                bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
                raise ValueError(f"Noise.{name} must be finite; entry {bad} is {arr[bad]}")
            arrays[name] = arr
        N = arrays["x1"].shape[0]
        S = arrays["eps"].shape[1]
        for name in _NOISE_FIELDS[1:]:
            shape = arrays[name].shape
            if shape[:2] != (N, S):
                raise ValueError(
                    f"Noise.{name} must have shape ({N}, {S}, ?) (N from x1, T-1 from eps), "
                    f"got {shape}"
                )
        for name, arr in arrays.items():
            object.__setattr__(self, name, arr)

    @property
    def n_trials(self) -> int:
        """Number of trials N."""
        return self.x1.shape[0]

    @property
    def T(self) -> int:
        """Horizon (number of states per trial)."""
        return self.eps.shape[1] + 1

    @classmethod
    def zeros(cls, problem: Problem, n_trials: int = 1) -> Noise:
        """All-zero draws: every trial is the noise-free trajectory from ``x1``."""
        N = check_n_trials(n_trials)
        return cls(**{k: np.zeros(s) for k, s in _noise_shapes(problem, N).items()})

    def validate(self, problem: Problem) -> None:
        """Raise ``ValueError`` unless every field has the shape ``problem`` needs."""
        if not isinstance(problem, Problem):
            raise TypeError(f"problem must be a Problem, got {type(problem).__name__}")
        for name, want in _noise_shapes(problem, self.n_trials).items():
            got = getattr(self, name).shape
            if got != want:
                raise ValueError(
                    f"Noise.{name} must have shape {want} for {problem!r}, got {got}"
                )

    def take(self, index) -> Noise:
        """The draws of a subset of trials (``index``: int array, slice or mask)."""
        if isinstance(index, int | np.integer):
            index = [index]
        return Noise(**{k: getattr(self, k)[index] for k in _NOISE_FIELDS})


def draw_noise(problem: Problem, n_trials: int, rng) -> Noise:
    """Draw the standard-normal :class:`Noise` of ``n_trials`` trials.

    Args:
      problem: sets the dimensions (n, T and the sizes c, k, d, q, r of the noises).
      n_trials: N >= 1.
      rng: a ``numpy.random.Generator`` or anything ``numpy.random.default_rng``
        accepts (a seed).  Required: there is no global random state.

    Draw order (fixed, part of the contract): one call
    ``rng.standard_normal((N, w))`` whose row ``i`` holds trial ``i``'s draws, laid
    out as ``x1`` (n), then ``eps`` (T-1, c), ``xi`` (T-1, k), ``eps_y`` (T-1, d),
    ``omega`` (T-1, q), ``eta`` (T-1, r), each block time-major.  Hence the same
    seed gives bit-identical noise, and the first ``N'`` trials of an ``N``-trial
    draw equal an ``N'``-trial draw from the same seed.
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a Problem, got {type(problem).__name__}")
    N = check_n_trials(n_trials)
    if rng is None:
        raise ValueError("rng is required: pass a numpy Generator or an integer seed")
    rng = np.random.default_rng(rng)
    shapes = _noise_shapes(problem, N)
    widths = [int(np.prod(s[1:])) for s in shapes.values()]
    z = rng.standard_normal((N, sum(widths)))
    fields, start = {}, 0
    for (name, shape), w in zip(shapes.items(), widths, strict=True):
        fields[name] = z[:, start : start + w].reshape(shape)
        start += w
    return Noise(**fields)


# ----------------------------------------------------------- draws -> model noise terms
def _check_step(problem: Problem, noise: Noise, t) -> int:
    noise.validate(problem)
    t = operator.index(t)
    if not 0 <= t < problem.T - 1:
        raise ValueError(f"t must be a step index in [0, {problem.T - 2}], got {t}")
    return t


def _check_batch(name: str, v, N: int, dim: int) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (N, dim):
        raise ValueError(f"{name} must have shape ({N}, {dim}) (trials, dim), got {v.shape}")
    return v


def initial_states(problem: Problem, noise: Noise) -> np.ndarray:
    """``x_1 = x1 + S1^{1/2} z`` for every trial: (N, n)."""
    noise.validate(problem)
    return problem.x1 + noise.x1 @ sqrtm_psd(problem.S1).T


def control_noise(problem: Problem, noise: Noise, t: int, u) -> np.ndarray:
    """``sum_i eps_{i,t} C_i u_t`` (N, m): the perturbation of the commanded control.

    The plant receives ``u + control_noise(...)`` (for MuJoCo: ``ctrl``).
    """
    t = _check_step(problem, noise, t)
    u = _check_batch("u", u, noise.n_trials, problem.m)
    return _control_noise(problem.C, noise.eps[:, t], u)


def process_noise(problem: Problem, noise: Noise, t: int) -> np.ndarray:
    """``C0 xi_t`` (N, n): additive noise on ``x_{t+1}``."""
    t = _check_step(problem, noise, t)
    return noise.xi[:, t] @ problem.C0.T


def sensor_noise(problem: Problem, noise: Noise, t: int, x) -> np.ndarray:
    """``sum_i eps'_{i,t} D_i x_t + D0 omega_t`` (N, p): added to ``H_t x_t``."""
    t = _check_step(problem, noise, t)
    x = _check_batch("x", x, noise.n_trials, problem.n)
    return _sensor_noise(problem.D, problem.D0, noise.eps_y[:, t], noise.omega[:, t], x)


def estimator_noise(problem: Problem, noise: Noise, t: int) -> np.ndarray:
    """``E0 eta_t`` (N, n): internal noise on the estimate ``xhat_{t+1}``."""
    t = _check_step(problem, noise, t)
    return noise.eta[:, t] @ problem.E0.T


def _control_noise(C: np.ndarray, eps_t: np.ndarray, u: np.ndarray) -> np.ndarray:
    if C.shape[0] == 0:
        return np.zeros_like(u)
    return np.einsum("nc,cij,nj->ni", eps_t, C, u, optimize=True)


def _sensor_noise(D, D0, eps_y_t, omega_t, x) -> np.ndarray:
    out = omega_t @ D0.T
    if D.shape[0]:
        out = out + np.einsum("nc,cij,nj->ni", eps_y_t, D, x, optimize=True)
    return out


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

    def __post_init__(self):
        x = _frozen_view("Trajectories.x", self.x, 3)
        xhat = _frozen_view("Trajectories.xhat", self.xhat, 3)
        u = _frozen_view("Trajectories.u", self.u, 3)
        y = _frozen_view("Trajectories.y", self.y, 3)
        cost = _frozen_view("Trajectories.cost", self.cost, 1)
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

    def take(self, index) -> Trajectories:
        """A subset of trials (``index``: int array, slice or mask)."""
        if isinstance(index, int | np.integer):
            index = [index]
        return Trajectories(
            x=self.x[index], xhat=self.xhat[index], u=self.u[index], y=self.y[index],
            cost=self.cost[index],
        )


# ------------------------------------------------------------------------------ simulate
def check_gains(problem: Problem, solution) -> tuple[np.ndarray, np.ndarray]:
    """``(L, K)`` of ``solution`` as float arrays, checked against ``problem``'s shapes."""
    S, n, m, p = problem.T - 1, problem.n, problem.m, problem.p
    out = []
    for name, want in (("L", (S, m, n)), ("K", (S, n, p))):
        if not hasattr(solution, name):
            raise TypeError(
                f"solution must have gains L and K (a Solution); "
                f"{type(solution).__name__} has no attribute {name!r}"
            )
        G = np.asarray(getattr(solution, name), dtype=float)
        if G.shape != want:
            raise ValueError(
                f"solution.{name} must have shape {want} for {problem!r}, got {G.shape}"
            )
        if not np.all(np.isfinite(G)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(G))[0])
            raise ValueError(f"solution.{name} must be finite; entry {bad} is {G[bad]}")
        out.append(G)
    return out[0], out[1]


def _raise_nonfinite(what: str, arr: np.ndarray, t: int) -> None:
    bad = np.nonzero(~np.all(np.isfinite(arr), axis=-1))[0]
    raise FloatingPointError(
        f"simulate: {what} became non-finite at time index {t} (0-based; {what}_{t + 1} "
        f"of the model) in trial {int(bad[0])} "
        f"({bad.size} trial(s) affected); the closed loop diverges"
    )


def simulate(problem: Problem, solution, *, n_trials=None, rng=None, noise=None) -> Trajectories:
    """Run the closed loop of the module docstring for every trial, vectorised.

    Args:
      problem: the model.
      solution: the controller; any object with ``L`` (T-1, m, n) and
        ``K`` (T-1, n, p) (normally :func:`ofc_mj.controller.solve`'s result).
      n_trials, rng: draw ``n_trials`` trials with :func:`draw_noise` from ``rng``
        (a Generator or a seed) ...
      noise: ... or use these draws (exactly one of the two ways).

    Returns:
      :class:`Trajectories`.  With ``noise=draw_noise(problem, N, seed)`` the
      result is bit-identical to ``n_trials=N, rng=seed``.

    Raises:
      ValueError: bad ``n_trials``, missing ``rng``, both or neither way of
        giving the noise, or shapes of the gains / noise that do not fit.
      FloatingPointError: a state, estimate or cost overflowed (names the trial
        and the time index).
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a Problem, got {type(problem).__name__}")
    L, K = check_gains(problem, solution)
    if noise is None:
        if n_trials is None:
            raise ValueError("pass either n_trials (with rng) or noise")
        N = check_n_trials(n_trials)
        if rng is None:
            raise ValueError(
                "rng is required with n_trials: pass a numpy Generator or an integer seed"
            )
        noise = draw_noise(problem, N, rng)
    else:
        if n_trials is not None or rng is not None:
            raise ValueError("pass either noise, or n_trials with rng, not both")
        if not isinstance(noise, Noise):
            raise TypeError(f"noise must be a Noise, got {type(noise).__name__}")
        noise.validate(problem)

    N, T, n, m, p = noise.n_trials, problem.T, problem.n, problem.m, problem.p
    A, B, H, Q, R = problem.A, problem.B, problem.H, problem.Q, problem.R
    x = np.empty((N, T, n))
    xhat = np.empty((N, T, n))
    u = np.empty((N, T - 1, m))
    y = np.empty((N, T - 1, p))
    with np.errstate(over="ignore", invalid="ignore"):
        xt = initial_states(problem, noise)
        ht = np.broadcast_to(problem.x1, (N, n)).copy()
        x[:, 0], xhat[:, 0] = xt, ht
        cost = np.zeros(N)
        for t in range(T - 1):
            ut = -(ht @ L[t].T)
            cost += np.einsum("ki,ki->k", xt @ Q[t], xt) + np.einsum("ki,ki->k", ut @ R[t], ut)
            yt = xt @ H[t].T + _sensor_noise(
                problem.D, problem.D0, noise.eps_y[:, t], noise.omega[:, t], xt
            )
            x_next = (
                xt @ A[t].T
                + (ut + _control_noise(problem.C, noise.eps[:, t], ut)) @ B[t].T
                + noise.xi[:, t] @ problem.C0.T
            )
            h_next = (
                ht @ A[t].T
                + ut @ B[t].T
                + (yt - ht @ H[t].T) @ K[t].T
                + noise.eta[:, t] @ problem.E0.T
            )
            if not np.all(np.isfinite(x_next)):
                _raise_nonfinite("x", x_next, t + 1)
            if not np.all(np.isfinite(h_next)):
                _raise_nonfinite("xhat", h_next, t + 1)
            u[:, t], y[:, t] = ut, yt
            x[:, t + 1], xhat[:, t + 1] = x_next, h_next
            xt, ht = x_next, h_next
        cost += np.einsum("ki,ki->k", xt @ Q[T - 1], xt)
    if not np.all(np.isfinite(cost)):
        bad = np.nonzero(~np.isfinite(cost))[0]
        raise FloatingPointError(
            f"simulate: the cost of trial {int(bad[0])} overflowed ({bad.size} trial(s) "
            "affected) although its states are finite"
        )
    for arr in (x, xhat, u, y, cost):
        arr.flags.writeable = False
    return Trajectories(x=x, xhat=xhat, u=u, y=y, cost=cost)
