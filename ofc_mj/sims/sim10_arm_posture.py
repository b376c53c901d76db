r"""Sim 10: learning a stationary postural feedback law by Nelder-Mead (notes, section 3).

"The postural task required the end-effector of the M = 2 system to remain at
the initial 0.6 m position indefinitely.  The stationary feedback control law was
initialized to an open-loop control law, and gradually improved using the
nonlinear simplex method ... The cost of each control law was evaluated using a
Monte Carlo method (100 trials, 2 sec each, first 1 sec discarded) ... the seed of
the random number generator was reset before each evaluation ... Learning was
interrupted after 5000 evaluations.  Average results from 5 runs with different
seeds."

Plant and noise: the telescopic arm with ``M = 2`` (Figure 1; ``common.ARM``:
first-order 40 ms filters, ``sigma_u = sigma_s = 0.5``, ``r = 0.00002``,
feedback of the length, velocity and force of each of the 3 actuators, ``p = 9``),
starting at rest at its rest lengths with zero force (``plant.x0``).

Cost (a reading: the notes give the task, not its weights).  The posture task is
the tracking task of Sim 9 with a constant target: an end-effector target
:math:`E^* = 0.6` m at every step of the ``T = 200`` steps of an evaluation,
``Q_t = w e e'`` with ``w = 1/(P+2)``, ``P = 200``, and ``R = r/T I``, ``T = 200``
(``tasks.track`` / ``tasks.endpoint``, no stopping).  The cost of a law is the
mean over trials of the part of the trial after ``discard_ms`` (1 s)::

    J = E[ sum_{s=101}^{200} x_s' Q x_s + sum_{s=101}^{199} u_s' R u_s ].

The learned law (a reading; "stationary feedback control law"): constant gains
on the sensory feedback, plus a bias,

.. math::  u_1 = b, \qquad u_{s+1} = b - G\,(y_s - y^*),

where :math:`y_s` is the noisy reading of :math:`x_s` (the newest one available
when :math:`u_{s+1}` is issued: the notes' one-step feedback delay, as for the
LQG controller) and :math:`y^*` the noise-free reading at the holding posture
(rest lengths, zero velocity, the holding forces below), so that ``b`` alone is
the open-loop law.  ``G`` is (3, 9): 30 parameters with ``b``.  It is
initialised to the *open-loop gravity-holding law* ``G = 0``, ``b = u_hold``, the
minimum-norm constant control that makes the rest posture an equilibrium of the
linear model (the holding forces are redundant: two joints, three actuators).

Optimisation: ``scipy.optimize.minimize(method="Nelder-Mead")`` (the standard
simplex, ``adaptive=False``, as Matlab's ``fminsearch``) on scaled parameters
``theta``: ``G_ij = theta_ij / s_j`` (``s_j`` the notes' sensory scale of
sensor ``j``: 0.01 m, 0.1 m/s, 1 N) and ``b = u_hold + theta_b``, from the initial
simplex ``theta_0 + simplex_step e_i`` (``simplex_step = 1``: one control unit
per sensor-noise unit), with no tolerance stop; the run ends at exactly
``max_evaluations`` evaluations (the budget is enforced by counting, since the
simplex may overshoot ``maxfev``).  The learning curve is the best cost after
each evaluation (padded with its last value should the simplex collapse before the
budget; ``evaluations`` counts the real ones).  Each evaluation uses the same
noise draws (common random numbers: the noise of a run is drawn once from
``piece_seed(seed, "learn", k)``),
so the objective is a deterministic function of the parameters.  A law whose
closed loop diverges (non-finite cost) has cost ``+inf`` (counted in
``diverged_evaluations``).  The learning loop runs in the *linear model*
(:func:`static_law_run`, vectorised over trials: fast), and the final laws are
also evaluated in MuJoCo.

Evaluation of the final laws (both engines, common random numbers): on fresh
noise (``piece_seed(seed, "evaluate")``, ``eval_trials`` trials, the same draws for
every law, so the learned cost is not biased by the selection on the learning
noise).  The learned laws are run

* in the linear model by :func:`static_law_run` (the same loop as the learning);
* in MuJoCo by :func:`ofc_mj.physics.run` with an exact K/L form of the static
  law (:func:`static_law_controller`): a controller "problem" whose estimator
  *is* the law's memory,  ``xhat_{s+1}[slots] = G y_s - G y^*`` (``K = G`` on
  ``slots``, ``A`` keeping only the constant, ``B = H = 0``) and
  ``L = [I on slots, -b on the constant]``, so ``u = -L xhat = b - G (y_s - y^*)``;
  the plant is MuJoCo's and the cost uses the task's ``Q``, ``R``.  (``slots`` are
  the activation entries, zero in ``x_1``, so ``u_1 = b``.)

Optimal reference ("optimal_cost"): the LQG controller of the same cost on a
long horizon, ``T = long_horizon = 400`` steps with the weights above (``w =
1/202``, ``R = r/200``), whose middle gains ``L_200``, ``K_200`` are stationary; the
stationary controller ``u = -L xhat`` with that constant filter, ``xhat_1 = x_1``,
is evaluated by the same Monte Carlo as the learned laws.  The time-varying
optimum of the 2 s problem is also reported (``optimal_cost_time_varying``; it
profits from end effects that no stationary law can).  With multiplicative
noise, the solver's fixed point is optimal among controllers with the model's
filter form, not provably among all laws; for ``sigma_u = 0`` (classical LQG) the
2 s time-varying optimum is a lower bound on the full-horizon expected cost of
every causal law, which the tests check with :func:`expected_cost_static`
(exact second-moment propagation of the closed loop).

Gain structure: the learned ``G`` (per seed and mean) beside the LQG
controller's gain on the same readings: ``G_dc = L_p (I - F_pp)^{-1} K_p`` with
``F = A - B L - K H`` on the plant block (the steady change of ``u`` per
sustained change of a reading, which for a static law is ``G`` itself), and
its immediate gain ``L K`` (the response of ``u_{s+1}`` to ``y_s``).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ofc_mj import plotting, tasks
from ofc_mj.controller import solve
from ofc_mj.evaluate import evaluate
from ofc_mj.executors import Piece, piece_seed, run_pieces
from ofc_mj.problem import Problem
from ofc_mj.sims import common
from ofc_mj.sims.base import Claim, SimResult, check_engine, config_dict
from ofc_mj.sims.common import check_int, check_real
from ofc_mj.simulate import draw_noise, initial_states, simulate

__all__ = [
    "DESCRIPTION",
    "NAME",
    "Config",
    "StationaryGains",
    "build_task",
    "expected_cost_lqg",
    "expected_cost_static",
    "holding_control",
    "lqg_sensor_gains",
    "plot",
    "run",
    "static_law_controller",
    "static_law_run",
    "window_cost",
]

NAME = "sim10"
DESCRIPTION = (
    "Telescopic arm (M=2) posture: stationary sensory-feedback law learned by Nelder-Mead "
    "vs the LQG optimum"
)


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 10 parameters (paper defaults; readings in the module docstring).

    Attributes:
      n_trials: Monte Carlo trials per evaluation during learning (the notes: 100).
      duration_ms: length of a trial (2000 ms: T = 200 steps).
      discard_ms: the discarded start of a trial (1000 ms).
      max_evaluations: the learning budget per run (5000).
      n_seeds: independent learning runs (5).
      eval_trials: trials of the final evaluation of every law (fresh noise).
      target_m: end-effector target (the initial 0.6 m).
      M: point masses of the arm (2).
      long_horizon: T of the long solve whose middle gains are the stationary optimum.
      simplex_step: initial simplex size, in scaled units (module docstring).
      sigma_u, sigma_s: motor and sensory noise (``common.ARM``: 0.5, 0.5).
      n_traces: trials whose end-effector traces are kept for the figure.
    """

    n_trials: int = 100
    duration_ms: float = 2000.0
    discard_ms: float = 1000.0
    max_evaluations: int = 5000
    n_seeds: int = 5
    eval_trials: int = 1000
    target_m: float = 0.6
    M: int = 2
    long_horizon: int = 400
    simplex_step: float = 1.0
    sigma_u: float = common.ARM.sigma_u
    sigma_s: float = common.ARM.sigma_s
    n_traces: int = 20

    def __post_init__(self):
        check_int("n_trials", self.n_trials, 2)
        check_int("max_evaluations", self.max_evaluations, 1)
        check_int("n_seeds", self.n_seeds, 1)
        check_int("eval_trials", self.eval_trials, 2)
        check_int("M", self.M, 2)
        check_int("n_traces", self.n_traces, 0)
        for name in ("duration_ms", "discard_ms", "target_m", "simplex_step"):
            object.__setattr__(self, name, check_real(name, getattr(self, name), positive=True))
        for name in ("sigma_u", "sigma_s"):
            v = check_real(name, getattr(self, name))
            if v < 0:
                raise ValueError(f"{name} must be >= 0, got {v}")
            object.__setattr__(self, name, v)
        T = tasks.step_at(self.duration_ms)
        k = tasks.step_at(self.discard_ms)
        if not 1 <= k < T - 1:
            raise ValueError(
                f"discard_ms must leave at least 2 steps of the {T}-step trial, got {k} discarded"
            )
        lh = check_int("long_horizon", self.long_horizon, 4)
        if lh < 2 * T:
            raise ValueError(
                f"long_horizon must be >= 2 * {T} (the middle must be far from both ends), "
                f"got {lh}"
            )

    @classmethod
    def quick(cls) -> Config:
        """The ``--quick`` size: 200 evaluations of 40 trials, 2 seeds, 200 evaluation trials."""
        return cls(n_trials=40, max_evaluations=200, n_seeds=2, eval_trials=200)

    @property
    def horizon(self) -> int:
        """T, states per trial."""
        return tasks.step_at(self.duration_ms)

    @property
    def window_start(self) -> int:
        """0-based index of the first state (and control) that counts."""
        return tasks.step_at(self.discard_ms)


# --------------------------------------------------------------------------- task
def build_task(config: Config, horizon: int | None = None) -> tasks.TaskProblem:
    """The posture task: target at every step, weights of the ``config.horizon``-step task.

    ``horizon`` (default ``config.horizon``) sets the number of steps; the weights
    ``w = 1/(P+2)`` with ``P = config.horizon`` and ``R = r/config.horizon`` do not
    change with it (the long solve has the same per-step cost).
    """
    s = common.ARM
    plant, model = common.load_linear_plant("telescopic_arm", M=config.M)
    T0 = config.horizon
    T = T0 if horizon is None else check_int("horizon", horizon, 2)
    steps = np.arange(1, T + 1)
    task = tasks.Task(
        T, tasks.track(tasks.endpoint, plant, steps, np.full(T, config.target_m)),
        r=s.r, stop=None, error_scale=1.0 / (T0 + 2), effort_horizon=T0,
    )
    return tasks.build(model, plant, task, tasks.NoiseModel(config.sigma_u, config.sigma_s))


def holding_control(task_problem: tasks.TaskProblem) -> tuple[np.ndarray, np.ndarray]:
    """``(u_hold, x_hold)``: the minimum-norm constant control holding ``x1``'s posture.

    ``x_hold`` is ``x1``'s positions at zero velocity with the equilibrium
    activations; with ``a`` the activations and ``z = (q, 0, a, 1)``, ``z = A z + B u``
    is solved for ``(a, u)`` with ``u`` of least norm.
    """
    tp = task_problem
    prob = tp.problem
    A, B = prob.A[0], prob.B[0]
    plant = tp.plant
    vel = np.asarray(plant.velocity_index, dtype=int)
    act = np.asarray(plant.force_index, dtype=int)
    c = tp.const_index
    if c is None:
        raise ValueError("holding_control needs the constant-1 encoding (gravity term)")
    x = np.asarray(prob.x1, dtype=float).copy()
    x[vel] = 0.0
    # activations at equilibrium for control u: a = (I - A_aa)^{-1} (A_a,rest x + B_a u)
    rest = np.setdiff1d(np.arange(prob.n), act)
    x_rest = x.copy()
    x_rest[act] = 0.0
    Ia = np.eye(act.size) - A[np.ix_(act, act)]
    Pa = np.linalg.solve(Ia, B[act])  # a = a0 + Pa u
    a0 = np.linalg.solve(Ia, A[np.ix_(act, rest)] @ x_rest[rest])
    # the velocity rows must give zero change: A_v (x_rest + a) + B_v u = x_v = 0
    Av = A[vel]
    M = Av[:, act] @ Pa + B[vel]
    r = -(Av @ x_rest + Av[:, act] @ a0)
    u = np.linalg.pinv(M) @ r
    x[act] = a0 + Pa @ u
    resid = A @ x + B @ u - x
    if np.abs(resid).max() > 1e-9 * max(1.0, np.abs(x).max()):
        raise ValueError(f"holding_control: no equilibrium at x1's posture (residual {resid})")
    return u, x


# --------------------------------------------------------------------------- static law
def _scales(task_problem: tasks.TaskProblem) -> np.ndarray:
    kinds = tasks.sensor_kinds(task_problem.plant.model)
    return np.array([tasks.SENSOR_SCALES[kinds[i]] for i in task_problem.sensor_index])


def _unpack(theta, u_hold, scales):
    m, p = u_hold.size, scales.size
    theta = np.asarray(theta, dtype=float)
    G = theta[: m * p].reshape(m, p) / scales
    b = u_hold + theta[m * p :]
    return G, b


def window_cost(problem: Problem, x, u, start: int) -> np.ndarray:
    """(N,) ``sum_{k>=start} x_k' Q_k x_k + sum_{k>=start} u_k' R_k u_k`` (0-based k)."""
    cost = 0.0
    for z, W in ((x, problem.Q), (u, problem.R)):
        zt = np.swapaxes(np.asarray(z)[:, start:], 0, 1)  # (steps, N, dim)
        cost = cost + np.sum(np.matmul(zt, W[start:]) * zt, axis=(0, 2))
    return cost


class _StaticLoop:
    """The linear closed loop of the static law on fixed noise draws (common random numbers).

    ``x_{k+1} = A x_k + B (u_k + sum_i eps_i C_i u_k) + C0 xi_k``,
    ``y_k = H x_k + D0 omega_k``, ``u_0 = b``, ``u_{k+1} = b - G (y_k - y*)``.
    """

    def __init__(self, problem: Problem, noise, start: int):
        if problem.D.shape[0] or problem.E0.shape[1]:
            raise ValueError("static_law_run supports problems without D and E0 noise")
        if not problem.time_invariant:
            raise ValueError("static_law_run needs a time-invariant problem")
        noise.validate(problem)
        self.problem = problem
        self.start = start
        self.A, self.B, self.H = problem.A[0], problem.B[0], problem.H[0]
        self.x1 = initial_states(problem, noise)
        self.ynoise = noise.omega @ problem.D0.T  # (N, T-1, p)
        C = problem.C
        self.diag = bool(np.all(C == np.einsum("cii->ci", C)[:, :, None] * np.eye(C.shape[1])))
        if self.diag:
            self.ufac = 1.0 + noise.eps @ np.einsum("cii->ci", C)  # (N, T-1, m)
        else:
            self.umat = np.eye(problem.m) + np.einsum("ntc,cij->ntij", noise.eps, C)
        self.proc = noise.xi @ problem.C0.T if problem.C0.shape[1] else None
        self.Q, self.R = problem.Q, problem.R

    def __call__(self, G, b, y_ref, *, record: bool = False):
        prob = self.problem
        T, n, m = prob.T, prob.n, prob.m
        N = self.x1.shape[0]
        G = np.asarray(G, dtype=float)
        b = np.asarray(b, dtype=float)
        # x_{k+1} = x_k A' + v_k B' and  G y_k = x_k H'G' + omega_k D0'G': one product per step
        AHG = np.concatenate([self.A.T, self.H.T @ G.T], axis=1)  # (n, n + m)
        noise_g = self.ynoise @ G.T  # (N, T-1, m)
        bias = b + G @ y_ref
        B_t = self.B.T
        xs = np.empty((N, T, n))
        us = np.empty((N, T - 1, m))
        x = self.x1
        u = np.broadcast_to(b, (N, m)).copy()
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(T - 1):
                xs[:, k], us[:, k] = x, u
                out = x @ AHG
                v = u * self.ufac[:, k] if self.diag else np.einsum(
                    "nij,nj->ni", self.umat[:, k], u)
                x = out[:, :n] + v @ B_t
                if self.proc is not None:
                    x += self.proc[:, k]
                u = bias - out[:, n:] - noise_g[:, k]
            xs[:, T - 1] = x
            cost = window_cost(prob, xs, us, self.start)
        if record:
            return cost, xs, us
        return cost


def static_law_run(problem: Problem, noise, G, b, y_ref, *, start: int = 0):
    """The static law in the linear model: ``(window cost (N,), x (N, T, n), u (N, T-1, m))``.

    ``u_1 = b``, ``u_{k+1} = b - G (y_k - y_ref)`` with ``y_k = H x_k + D0 omega_k``
    and the plant ``x_{k+1} = A x_k + B (u_k + sum_i eps_i C_i u_k) + C0 xi_k``
    (the noise of ``noise``: common random numbers with :func:`ofc_mj.physics.run`).
    Non-finite values are returned as they are (the caller decides: learning
    treats them as an infinite cost).
    """
    G = np.asarray(G, dtype=float)
    if G.shape != (problem.m, problem.p):
        raise ValueError(f"G must have shape ({problem.m}, {problem.p}), got {G.shape}")
    b = np.asarray(b, dtype=float)
    if b.shape != (problem.m,):
        raise ValueError(f"b must have shape ({problem.m},), got {b.shape}")
    y_ref = np.asarray(y_ref, dtype=float)
    if y_ref.shape != (problem.p,):
        raise ValueError(f"y_ref must have shape ({problem.p},), got {y_ref.shape}")
    return _StaticLoop(problem, noise, start)(G, b, y_ref, record=True)


@dataclasses.dataclass(frozen=True)
class StationaryGains:
    """Gains ``L`` (T-1, m, n), ``K`` (T-1, n, p) for :func:`ofc_mj.simulate` / ``physics.run``."""

    L: np.ndarray
    K: np.ndarray


def static_law_controller(task_problem: tasks.TaskProblem, G, b, y_ref):
    """``(task_problem', gains)``: the static law in the K/L form that ``physics.run`` runs.

    The controller's "estimate" is the law's memory (module docstring): ``A'``
    keeps the constant (``A'[c, c] = 1``) and writes ``-G y_ref`` into ``slots``,
    ``B' = H' = 0``, ``K'[slots] = G``, ``L'[:, slots] = I``, ``L'[:, c] = -b``.
    ``slots`` are the activation entries of the plant state, which must be zero in
    ``x1`` (so that ``u_1 = b``).  The plant, sensors, noise and cost are the
    task's (``physics.run`` takes the plant from MuJoCo and the cost from ``Q``, ``R``).
    """
    tp = task_problem
    prob = tp.problem
    n, m, p, T = prob.n, prob.m, prob.p, prob.T
    if tp.delay:
        raise ValueError("static_law_controller needs a task without extra delay")
    slots = np.asarray(tp.plant.force_index, dtype=int)
    c = tp.const_index
    if c is None or slots.size != m:
        raise ValueError(f"static_law_controller needs a constant entry and {m} activation slots")
    if np.any(prob.x1[slots] != 0):
        raise ValueError(f"x1 must be zero on the activations {slots}, got {prob.x1[slots]}")
    G, b, y_ref = (np.asarray(v, dtype=float) for v in (G, b, y_ref))
    A = np.zeros((n, n))
    A[c, c] = 1.0
    A[slots, c] = -G @ y_ref
    K = np.zeros((n, p))
    K[slots] = G
    L = np.zeros((m, n))
    L[:, slots] = np.eye(m)
    L[:, c] = -b
    ctrl = Problem(A, np.zeros((n, m)), np.zeros((p, n)), prob.Q, prob.R, C=prob.C,
                   D0=prob.D0, x1=prob.x1, S1=prob.S1)
    gains = StationaryGains(L=np.broadcast_to(L, (T - 1, m, n)).copy(),
                            K=np.broadcast_to(K, (T - 1, n, p)).copy())
    return dataclasses.replace(tp, problem=ctrl, base=ctrl), gains


# --------------------------------------------------------------------------- exact costs
def _moment_cost(F, Fi, W, z1, weights, start: int) -> float:
    """``sum_{k>=start} tr(Wz_k E[z_k z_k'])`` for ``z' = F_k z + sum_i eps_i Fi_k z + W_k w``."""
    Mz = np.outer(z1, z1)
    total = 0.0
    S = len(F)
    for k in range(S + 1):
        if k >= start:
            total += float(np.sum(weights(k) * Mz))
        if k == S:
            break
        Mn = F[k] @ Mz @ F[k].T + W[k] @ W[k].T
        for Fk in Fi[k]:
            Mn += Fk @ Mz @ Fk.T
        Mz = 0.5 * (Mn + Mn.T)
    return total


def expected_cost_static(problem: Problem, const_index: int, G, b, y_ref, *,
                         start: int = 0) -> float:
    """Exact expected window cost of the static law (linear model, second moments).

    State ``z = [x; u]``: ``x' = A x + B (I + sum eps_i C_i) u``,
    ``u' = (b + G y_ref) x_c - G H x - G D0 omega`` (``x_c`` the constant entry),
    ``z_1 = [x1; b]`` (``S1`` added to the ``x`` block).
    """
    n, m, T = problem.n, problem.m, problem.T
    G, b, y_ref = (np.asarray(v, dtype=float) for v in (G, b, y_ref))
    A, B, H = problem.A, problem.B, problem.H
    F, Fi, W = [], [], []
    for k in range(T - 1):
        Fk = np.zeros((n + m, n + m))
        Fk[:n, :n], Fk[:n, n:] = A[k], B[k]
        Fk[n:, :n] = -G @ H[k]
        Fk[n:, const_index] += b + G @ y_ref
        F.append(Fk)
        blocks = []
        for Ci in problem.C:
            Z = np.zeros((n + m, n + m))
            Z[:n, n:] = B[k] @ Ci
            blocks.append(Z)
        Fi.append(blocks)
        Wk = np.zeros((n + m, problem.D0.shape[1] + problem.C0.shape[1]))
        Wk[n:, : problem.D0.shape[1]] = -G @ problem.D0
        Wk[:n, problem.D0.shape[1] :] = problem.C0
        W.append(Wk)
    z1 = np.concatenate([problem.x1, b])

    def weights(k):
        Wz = np.zeros((n + m, n + m))
        Wz[:n, :n] = problem.Q[k]
        if k < T - 1:
            Wz[n:, n:] = problem.R[k]
        return Wz

    return _moment_cost(F, Fi, W, z1, weights, start) + _s1_term(problem, start)


def _s1_term(problem: Problem, start: int) -> float:
    if np.any(problem.S1 != 0):
        raise ValueError("the exact costs here assume a known initial state (S1 = 0)")
    return 0.0


def expected_cost_lqg(problem: Problem, L, K, *, start: int = 0) -> float:
    """Exact expected window cost (steps ``>= start``) of ``u = -L_k xhat_k`` with filter ``K_k``.

    ``L``, ``K`` as (T-1, ...) stacks or single (stationary) matrices; with
    ``start = 0`` and a Solution's gains this is the solver's expected cost
    (:func:`ofc_mj.evaluate.evaluate`).
    """
    n, m, T = problem.n, problem.m, problem.T
    L = np.broadcast_to(np.asarray(L, dtype=float), (T - 1, m, n))
    K = np.broadcast_to(np.asarray(K, dtype=float), (T - 1, n, problem.p))
    return evaluate(problem, L, K).window_cost(start)


def lqg_sensor_gains(task_problem: tasks.TaskProblem, L, K) -> tuple[np.ndarray, np.ndarray]:
    """``(G_dc, G_now)`` (m, p): the stationary LQG controller's gains on the readings.

    ``G_dc = L_p (I - F_pp)^{-1} K_p`` with ``F = A - B L - K H`` on the plant block
    (``u`` changes by ``-G_dc dy`` for a sustained change ``dy`` of the readings),
    ``G_now = L K`` (the change of ``u_{s+1}`` per ``y_s``), signs as ``u = b - G y``.
    """
    prob = task_problem.problem
    L, K = np.asarray(L, dtype=float), np.asarray(K, dtype=float)
    Fm = prob.A[0] - prob.B[0] @ L - K @ prob.H[0]
    pl = np.arange(task_problem.nx)
    c = task_problem.const_index
    if c is not None and np.abs(K[c]).max() > 0:
        raise ValueError("the filter gain must not act on the constant entry")
    G_dc = L[:, pl] @ np.linalg.solve(np.eye(pl.size) - Fm[np.ix_(pl, pl)], K[pl])
    return G_dc, L @ K


# --------------------------------------------------------------------------- learning
class _Budget(Exception):
    pass


def _learn_piece(config: Config, run_index: int, learn_seed: int) -> dict:
    """One Nelder-Mead learning run on the linear model (a module-level piece)."""
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    tp = build_task(config)
    prob = tp.problem
    u_hold, x_hold = holding_control(tp)
    y_ref = prob.H[0] @ x_hold
    scales = _scales(tp)
    m, p = prob.m, prob.p
    noise = draw_noise(prob, config.n_trials, np.random.default_rng(learn_seed))
    loop = _StaticLoop(prob, noise, config.window_start)
    values: list[float] = []
    best = {"f": math.inf, "theta": None}
    n_diverged = 0

    def objective(theta):
        nonlocal n_diverged
        if len(values) >= config.max_evaluations:
            raise _Budget
        G, b = _unpack(theta, u_hold, scales)
        f = float(np.mean(loop(G, b, y_ref)))
        if not math.isfinite(f):
            n_diverged += 1
            f = math.inf
        values.append(f)
        if f < best["f"]:
            best["f"], best["theta"] = f, np.array(theta, dtype=float)
        return f

    theta0 = np.zeros(m * p + m)
    simplex = np.vstack([theta0, theta0 + config.simplex_step * np.eye(theta0.size)])
    try:
        minimize(objective, theta0, method="Nelder-Mead",
                 options=dict(initial_simplex=simplex, maxfev=config.max_evaluations + 1,
                              maxiter=10**9, xatol=0.0, fatol=0.0, adaptive=False))
    except _Budget:
        pass
    if best["theta"] is None:
        raise FloatingPointError(f"sim10 run {run_index}: every evaluation diverged")
    G, b = _unpack(best["theta"], u_hold, scales)
    curve = np.minimum.accumulate(np.array(values))
    if curve.size < config.max_evaluations:  # the simplex collapsed: the best stays
        curve = np.concatenate([curve, np.full(config.max_evaluations - curve.size, curve[-1])])
    return {
        "run": run_index,
        "theta": best["theta"],
        "G": G,
        "b": b,
        "curve": curve,
        "initial_cost_train": values[0],
        "learned_cost_train": float(curve[-1]),
        "evaluations": len(values),
        "diverged_evaluations": n_diverged,
        "learn_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------- run
def _endpoint_stats(tp, x, start, target):
    xp = np.asarray(x)[:, start:, : tp.nx]
    e = xp @ np.asarray(tp.plant.endpoint, dtype=float)
    X1, X2 = xp[..., 0], xp[..., 1]
    c = np.mean([np.corrcoef(X1[:, k], X2[:, k])[0, 1] for k in range(X1.shape[1])])
    return {
        "endpoint_sd_m": float(np.sqrt(np.mean(np.var(e, axis=0, ddof=1)))),
        "joint_sd_m": [float(np.sqrt(np.mean(np.var(X, axis=0, ddof=1)))) for X in (X1, X2)],
        "joint_correlation": float(c),
        "endpoint_mean_error_m": float(np.mean(e) - target),
    }


def run(config: Config, *, seed, engine: str = "both", executor=None) -> SimResult:
    """Run Sim 10 (one piece per learning run; see the module docstring); pure, no I/O."""
    from ofc_mj import physics

    if not isinstance(config, Config):
        raise ValueError(f"config must be a sim10 Config, got {type(config).__name__}")
    engines = check_engine(engine)
    with common.Timer() as timer:
        pieces = [
            Piece(f"run{k}", _learn_piece, (config, k, piece_seed(seed, "learn", k)))
            for k in range(config.n_seeds)
        ]
        learned = list(run_pieces(pieces, executor=executor).values())

        t0 = time.perf_counter()
        tp = build_task(config)
        prob = tp.problem
        long_sol = solve(build_task(config, config.long_horizon).problem)
        mid = config.long_horizon // 2
        L_mid, K_mid = long_sol.L[mid], long_sol.K[mid]
        tv_sol = solve(prob)
        solve_s = time.perf_counter() - t0
        T = prob.T
        stationary = StationaryGains(L=np.broadcast_to(L_mid, (T - 1, *L_mid.shape)).copy(),
                                     K=np.broadcast_to(K_mid, (T - 1, *K_mid.shape)).copy())
        u_hold, x_hold = holding_control(tp)
        y_ref = prob.H[0] @ x_hold
        start = config.window_start

        t0 = time.perf_counter()
        noise = draw_noise(prob, config.eval_trials, np.random.default_rng(
            piece_seed(seed, "evaluate")))
        laws = {"initial": (np.zeros((prob.m, prob.p)), u_hold)}
        laws.update({f"learned{r['run']}": (r["G"], r["b"]) for r in learned})
        costs: dict[str, dict[str, np.ndarray]] = {e: {} for e in engines}
        stats: dict[str, dict[str, dict]] = {e: {} for e in engines}
        traces: dict[str, dict[str, np.ndarray]] = {e: {} for e in engines}
        endpoint = np.asarray(tp.plant.endpoint, dtype=float)
        k_tr = min(config.n_traces, config.eval_trials)
        for e in engines:
            for name, (G, b) in laws.items():
                if e == "linear":
                    cost, x, _ = static_law_run(prob, noise, G, b, y_ref, start=start)
                else:
                    tp_c, gains = static_law_controller(tp, G, b, y_ref)
                    tr = physics.run(tp_c, gains, noise=noise)
                    x = tr.x
                    cost = window_cost(prob, tr.x, tr.u, start)
                costs[e][name] = cost
                stats[e][name] = _endpoint_stats(tp, x, start, config.target_m)
                traces[e][name] = np.asarray(x)[:k_tr, :, : tp.nx] @ endpoint
            for name, gains in (("optimal", stationary), ("optimal_tv", tv_sol)):
                tr = (simulate(prob, gains, noise=noise) if e == "linear"
                      else physics.run(tp, gains, noise=noise))
                costs[e][name] = window_cost(prob, tr.x, tr.u, start)
                stats[e][name] = _endpoint_stats(tp, tr.x, start, config.target_m)
                traces[e][name] = np.asarray(tr.x)[:k_tr, :, : tp.nx] @ endpoint
        eval_s = time.perf_counter() - t0

        exact = {
            "optimal": expected_cost_lqg(prob, L_mid, K_mid, start=start),
            "optimal_tv": expected_cost_lqg(prob, tv_sol.L, tv_sol.K, start=start),
            "initial": expected_cost_static(prob, tp.const_index, laws["initial"][0], u_hold,
                                            y_ref, start=start),
        }
        for r in learned:
            exact[f"learned{r['run']}"] = expected_cost_static(
                prob, tp.const_index, r["G"], r["b"], y_ref, start=start)
        metrics = {e: _metrics(config, learned, costs[e], stats[e],
                               exact if e == "linear" else None) for e in engines}
        claims = _claims(metrics)
        G_dc, G_now = lqg_sensor_gains(tp, L_mid, K_mid)
        scales = _scales(tp)
        data = {
            "curves": np.array([r["curve"] for r in learned]),
            "learned_G": np.array([r["G"] for r in learned]),
            "learned_b": np.array([r["b"] for r in learned]),
            "optimal_G_dc": G_dc,
            "optimal_G_now": G_now,
            "optimal_L": L_mid,
            "u_hold": u_hold,
            "sensor_scales": scales,
            "sensor_names": np.array(tp.plant.sensor_names)[np.asarray(tp.sensor_index)],
            "actuator_names": np.array([n.split(":", 1)[1] for n in
                                        np.array(tp.state_names)[tp.plant.force_index]]),
            "time_s": (np.arange(T) + 1) * common.ARM.dt,
            "window_start_s": np.array((start + 1) * common.ARM.dt),
            "target_m": np.array(config.target_m),
            "timing": np.array([sum(r["learn_s"] for r in learned), solve_s, eval_s]),
        }
        for e in engines:
            for name, tr_e in traces[e].items():
                data[f"{e}_trace_{name}"] = tr_e
    notes = _notes(config, metrics, engines)
    return SimResult(
        sim=NAME,
        seed=seed,
        quick=False,
        config=config_dict(config),
        expected_cost={"optimal_stationary_window": exact["optimal"],
                       "optimal_time_varying_window": exact["optimal_tv"],
                       "optimal_time_varying_total": float(tv_sol.cost)},
        metrics=metrics,
        claims=claims,
        data=data,
        runtime_s=timer.seconds,
        notes=notes,
    )


def _mean_sem(c: np.ndarray) -> tuple[float, float]:
    return float(np.mean(c)), float(np.std(c, ddof=1) / math.sqrt(c.size))


def _metrics(config: Config, learned: list[dict], costs: dict, stats: dict, exact) -> dict:
    names = [f"learned{r['run']}" for r in learned]
    opt, opt_se = _mean_sem(costs["optimal"])
    out = {
        "learned_cost": [_mean_sem(costs[n])[0] for n in names],
        "learned_cost_sem": [_mean_sem(costs[n])[1] for n in names],
        "optimal_cost": opt,
        "optimal_cost_sem": opt_se,
        "optimal_cost_time_varying": _mean_sem(costs["optimal_tv"])[0],
        "initial_cost": _mean_sem(costs["initial"])[0],
        "initial_cost_sem": _mean_sem(costs["initial"])[1],
    }
    out["learned_cost_mean"] = float(np.mean(out["learned_cost"]))
    out["learned_over_optimal"] = out["learned_cost_mean"] / opt
    out["learned_over_optimal_per_seed"] = [c / opt for c in out["learned_cost"]]
    # paired (common random numbers) differences: learned - optimal, initial - learned
    diffs = [_mean_sem(costs[n] - costs["optimal"]) for n in names]
    out["learned_minus_optimal"] = [d[0] for d in diffs]
    out["learned_minus_optimal_sem"] = [d[1] for d in diffs]
    gains = [_mean_sem(costs["initial"] - costs[n]) for n in names]
    out["initial_minus_learned"] = [g[0] for g in gains]
    out["initial_minus_learned_sem"] = [g[1] for g in gains]
    for key in ("endpoint_sd_m", "joint_sd_m", "joint_correlation"):
        out[f"{key}_learned"] = [stats[n][key] for n in names]
        out[f"{key}_optimal"] = stats["optimal"][key]
        out[f"{key}_initial"] = stats["initial"][key]
    out["eval_trials"] = config.eval_trials
    if exact is not None:
        out["learned_cost_exact"] = [exact[n] for n in names]
        out["optimal_cost_exact"] = exact["optimal"]
        out["optimal_cost_time_varying_exact"] = exact["optimal_tv"]
        out["initial_cost_exact"] = exact["initial"]
        out["learned_over_optimal_exact"] = float(np.mean(out["learned_cost_exact"])
                                                  / exact["optimal"])
        out["learned_cost_train"] = [r["learned_cost_train"] for r in learned]
        out["initial_cost_train"] = [r["initial_cost_train"] for r in learned]
        out["evaluations"] = [r["evaluations"] for r in learned]
        out["diverged_evaluations"] = [r["diverged_evaluations"] for r in learned]
    common.finite_or_raise("sim10 metrics", [*out["learned_cost"], opt, out["initial_cost"]])
    return out


def _claims(metrics: dict) -> list[Claim]:
    vals, holds = {}, []
    for e, m in metrics.items():
        z = [d / s if s > 0 else math.inf for d, s in
             zip(m["initial_minus_learned"], m["initial_minus_learned_sem"], strict=True)]
        vals[e] = {"initial_cost": m["initial_cost"], "learned_cost": m["learned_cost"],
                   "z_initial_minus_learned": z}
        holds.append(all(v > 2 for v in z))
    claims = [Claim(
        id="learning_improves",
        text=("Every learned law costs less than the initial open-loop law on fresh noise "
              "(paired difference > 2 standard errors), in every engine"),
        holds=bool(all(holds)),
        values=vals,
    )]
    vals, holds = {}, []
    for e, m in metrics.items():
        z = [d / s if s > 0 else math.inf for d, s in
             zip(m["learned_minus_optimal"], m["learned_minus_optimal_sem"], strict=True)]
        vals[e] = {"optimal_cost": m["optimal_cost"], "learned_over_optimal":
                   m["learned_over_optimal"], "z_learned_minus_optimal": z}
        holds.append(all(v > -2 for v in z))
    claims.append(Claim(
        id="optimal_is_lower_bound",
        text=("No learned law beats the stationary LQG controller on fresh noise by more than "
              "2 standard errors of the paired difference, in every engine"),
        holds=bool(all(holds)),
        values=vals,
    ))
    vals, holds = {}, []
    for e, m in metrics.items():
        vals[e] = {"joint_correlation_learned": m["joint_correlation_learned"],
                   "joint_correlation_optimal": m["joint_correlation_optimal"],
                   "joint_correlation_initial": m["joint_correlation_initial"]}
        holds.append(all(c < 0 for c in m["joint_correlation_learned"])
                     and m["joint_correlation_optimal"] < 0)
    claims.append(Claim(
        id="structured_variability",
        text=("Under the learned and the optimal laws the two joint lengths covary negatively "
              "(trial-to-trial correlation of X1, X2 < 0 after 1 s): the joints vary in the "
              "direction that leaves the end-effector in place"),
        holds=bool(all(holds)),
        values=vals,
    ))
    return claims


def _notes(config: Config, metrics: dict, engines) -> str:
    e = engines[0]
    m = metrics[e]
    parts = [
        "Readings: cost = posture tracking task (target 0.6 m every step, w = 1/(P+2), P = "
        f"{config.horizon}, R = r/{config.horizon}) summed after {config.discard_ms:g} ms; law "
        "u_{s+1} = b - G (y_s - y*) (sensory feedback, one-step delay, 30 parameters) from the "
        "minimum-norm open-loop holding law; Nelder-Mead in the linear model, "
        f"{config.max_evaluations} evaluations of {config.n_trials} trials, common random "
        f"numbers; final laws on {config.eval_trials} fresh trials in both engines; optimum: "
        f"middle gains of a T = {config.long_horizon} solve.",
        f"{e}: learned cost {np.round(m['learned_cost'], 6).tolist()} (mean "
        f"{m['learned_cost_mean']:.4g}), optimal {m['optimal_cost']:.4g}, learned/optimal "
        f"{m['learned_over_optimal']:.3f}, initial open loop {m['initial_cost']:.4g}.",
        "The notes give no numbers (the main text shows averages of the 5 runs).",
    ]
    return " ".join(parts)


# --------------------------------------------------------------------------- plot
def _engines(result) -> list[str]:
    return [e for e in ("linear", "mujoco") if e in result.metrics]


def plot(result: SimResult) -> dict:
    """Figures from saved data: learning curves, gain matrices, end-effector traces."""
    engines = _engines(result)
    d = result.data
    if "curves" not in d or not engines:
        raise ValueError("result.data has no learning curves: not a sim10 result")
    figs = {}
    lin = result.metrics.get("linear")

    # 1. learning curves
    fig, ax = plotting.new_figure(figsize=(6.4, 4.2))
    curves = np.asarray(d["curves"])
    ev = np.arange(1, curves.shape[1] + 1)
    for k, c in enumerate(curves):
        ax.plot(ev, c, lw=1.0, label=f"run {k} (learning noise)")
    if curves.shape[0] > 1:
        ax.plot(ev, curves.mean(axis=0), color="k", lw=1.8, label="mean of runs")
    for e, ls in zip(engines, ("--", ":"), strict=False):
        m = result.metrics[e]
        ax.axhline(m["optimal_cost"], color="0.35", ls=ls, lw=1.2,
                   label=f"stationary LQG ({plotting.ENGINE_LABEL[e]}, fresh noise)")
    if lin is not None:
        ax.axhline(lin["optimal_cost_exact"], color="0.6", lw=0.8,
                   label="stationary LQG, exact expectation")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("best cost so far (second 1 s of a trial)")
    ax.set_title("Nelder-Mead learning of the postural law (linear model)")
    ax.legend(fontsize=7)
    plotting.engine_note(fig, "learning: linear model; reference lines as labelled",
                         extra=f"seed {result.seed}")
    figs["sim10_learning"] = fig

    # 2. gain matrices (scaled: per sensor-noise unit)
    s = np.asarray(d["sensor_scales"])
    mats = [("learned G (mean of runs)", np.asarray(d["learned_G"]).mean(axis=0) * s),
            ("LQG steady gain on readings", np.asarray(d["optimal_G_dc"]) * s),
            ("LQG immediate gain L K", np.asarray(d["optimal_G_now"]) * s)]
    fig, axes = plotting.new_figure(1, 3, figsize=(12.0, 3.4))
    sensors = [str(v) for v in d["sensor_names"]]
    acts = [str(v) for v in d["actuator_names"]]
    for ax, (title, Mx) in zip(axes, mats, strict=True):
        lim = float(np.abs(Mx).max()) or 1.0
        im = ax.imshow(Mx, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
        ax.set_xticks(range(len(sensors)), sensors, rotation=60, fontsize=7)
        ax.set_yticks(range(len(acts)), acts, fontsize=7)
        ax.set_title(title)
        ax.grid(False)
        fig.colorbar(im, ax=ax, label="control per sensor-noise unit")
    fig.suptitle("gains on the sensory readings (u = b - G y); each panel has its own scale",
                 fontsize=9)
    plotting.engine_note(fig, "gains (engine-independent)", extra=f"seed {result.seed}")
    figs["sim10_gains"] = fig

    # 3. end-effector traces
    t = np.asarray(d["time_s"])
    best = int(np.argmin(result.metrics[engines[0]]["learned_cost"]))
    laws = [("initial", "open-loop (initial)"), (f"learned{best}", f"learned (run {best})"),
            ("optimal", "stationary LQG")]
    fig, axes = plotting.new_figure(len(engines), 3, figsize=(11.0, 3.0 * len(engines)),
                                    squeeze=False, sharey=True)
    for i, e in enumerate(engines):
        for j, (name, label) in enumerate(laws):
            ax = axes[i, j]
            key = f"{e}_trace_{name}"
            if key not in d:
                continue
            tr = 1e3 * (np.asarray(d[key]) - float(d["target_m"]))
            ax.plot(t, tr.T, color="C0", lw=0.5, alpha=0.6)
            ax.axvline(float(d["window_start_s"]), color="0.5", lw=0.8)
            ax.axhline(0, color="k", lw=0.6)
            sd = result.metrics[e].get("endpoint_sd_m_" + name.rstrip("0123456789"))
            if name.startswith("learned"):
                sd = result.metrics[e]["endpoint_sd_m_learned"][best]
            ax.set_title(f"{label}, {plotting.ENGINE_LABEL[e]}\nSD after 1 s: "
                         f"{1e3 * sd:.2f} mm", fontsize=8)
            ax.set_xlabel("time (s)")
        axes[i, 0].set_ylabel("end-effector - 0.6 m (mm)")
    plotting.engine_note(fig, ", ".join(plotting.ENGINE_LABEL[e] for e in engines) +
                         " (rows)", extra=f"seed {result.seed}")
    figs["sim10_traces"] = fig
    return figs
