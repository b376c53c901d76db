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
  law (:func:`static_law_controller`: a controller whose estimate is the law's
  memory); the plant is MuJoCo's and the cost uses the task's ``Q``, ``R``.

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
controller's steady gain on the same readings ``G_dc`` and its immediate gain
``L K`` (:func:`lqg_sensor_gains`).

Claims (:mod:`ofc_mj.sims.sim10_claims`, thresholds argued there).  The prediction
is ``structured_variability``: the learned laws' joint correlation (below -1/2, as
the optimal law's) against the competitor, the **open-loop law** the learning starts
from.  It is the right rival here: the notes' point is that a learner that only sees
the cost finds the optimal controller's structure, and the open-loop law is what
the learner has before it learns anything; its correlation is set by the mechanics
alone (it is negative too, about -0.3, so "negative" alone would be no evidence).
``learning_improves``, ``learning_approaches_optimum`` (at the notes' budget only) and
``optimal_is_lower_bound`` are checks of the learning and of the optimum.

This module holds the parameters and the science; the task, the law and its exact
costs are :mod:`ofc_mj.sims.sim10_static_law`, the Nelder-Mead runs
:mod:`ofc_mj.sims.sim10_learning`, the claims :mod:`ofc_mj.sims.sim10_claims`, the
figures :mod:`ofc_mj.sims.sim10_plot`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from typing import Any

import numpy as np

from ofc_mj import tasks, validation
from ofc_mj.controller import solve
from ofc_mj.executors import Piece
from ofc_mj.sims import arm, common
from ofc_mj.sims.framework import Context, Outcome, SimSpec
from ofc_mj.sims.sim10_claims import claims
from ofc_mj.sims.sim10_learning import learn_piece
from ofc_mj.sims.sim10_plot import plot, scene
from ofc_mj.sims.sim10_static_law import (
    StationaryGains,
    build_task,
    expected_cost_lqg,
    expected_cost_static,
    holding_control,
    lqg_sensor_gains,
    sensor_scales,
    static_law_controller,
    static_law_run,
    window_cost,
)
from ofc_mj.simulate import draw_noise, simulate

__all__ = [
    "SPEC",
    "Config",
    "StationaryGains",
    "build_task",
    "claims",
    "expected_cost_lqg",
    "expected_cost_static",
    "holding_control",
    "lqg_sensor_gains",
    "plot",
    "run",
    "science",
    "static_law_controller",
    "static_law_run",
    "window_cost",
]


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
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("max_evaluations", self.max_evaluations, low=1)
        validation.integer("n_seeds", self.n_seeds, low=1)
        validation.integer("eval_trials", self.eval_trials, low=2)
        validation.integer("M", self.M, low=2)
        validation.integer("n_traces", self.n_traces, low=0)
        for name in ("duration_ms", "discard_ms", "target_m", "simplex_step"):
            value = validation.real(name, getattr(self, name), low=0, low_open=True)
            object.__setattr__(self, name, value)
        for name in ("sigma_u", "sigma_s"):
            object.__setattr__(self, name, validation.real(name, getattr(self, name), low=0))
        T = tasks.step_at(self.duration_ms)
        k = tasks.step_at(self.discard_ms)
        if not 1 <= k < T - 1:
            raise ValueError(
                f"discard_ms must leave at least 2 steps of the {T}-step trial, got {k} discarded"
            )
        lh = validation.integer("long_horizon", self.long_horizon, low=4)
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


# --------------------------------------------------------------------------- science
@dataclasses.dataclass(frozen=True)
class _Posture:
    """The 2 s posture task, its holding law and the LQG references on it."""

    tp: Any
    stationary: StationaryGains
    tv_sol: Any
    L_mid: np.ndarray
    K_mid: np.ndarray
    u_hold: np.ndarray
    y_ref: np.ndarray
    start: int


def _posture(config: Config) -> _Posture:
    """The task, the stationary (middle of a long solve) and time-varying optima."""
    tp = build_task(config)
    prob = tp.problem
    long_sol = solve(build_task(config, config.long_horizon).problem)
    mid = config.long_horizon // 2
    L_mid, K_mid = long_sol.L[mid], long_sol.K[mid]
    tv_sol = solve(prob)
    T = prob.T
    stationary = StationaryGains(L=np.broadcast_to(L_mid, (T - 1, *L_mid.shape)).copy(),
                                 K=np.broadcast_to(K_mid, (T - 1, *K_mid.shape)).copy())
    u_hold, x_hold = holding_control(tp)
    return _Posture(tp=tp, stationary=stationary, tv_sol=tv_sol, L_mid=L_mid, K_mid=K_mid,
                    u_hold=u_hold, y_ref=prob.H[0] @ x_hold, start=config.window_start)


def _run_law(engine: str, ps: _Posture, G, b, noise):
    """``(window cost (N,), x)`` of the static law in ``engine``."""
    from ofc_mj import physics

    prob = ps.tp.problem
    if engine == "linear":
        cost, x, _ = static_law_run(prob, noise, G, b, ps.y_ref, start=ps.start)
        return cost, x
    tp_c, gains = static_law_controller(ps.tp, G, b, ps.y_ref)
    tr = physics.run(tp_c, gains, noise=noise)
    return window_cost(prob, tr.x, tr.u, ps.start), tr.x


def _run_lqg(engine: str, ps: _Posture, gains, noise):
    """``(window cost (N,), x)`` of an LQG controller in ``engine``."""
    from ofc_mj import physics

    tr = (simulate(ps.tp.problem, gains, noise=noise) if engine == "linear"
          else physics.run(ps.tp, gains, noise=noise))
    return window_cost(ps.tp.problem, tr.x, tr.u, ps.start), tr.x


def _evaluate(config: Config, ps: _Posture, laws: dict, noise, engines) -> tuple:
    """``(costs, stats, traces)``, each ``{engine: {law: ...}}``, on the same draws."""
    costs: dict[str, dict[str, np.ndarray]] = {e: {} for e in engines}
    stats: dict[str, dict[str, dict]] = {e: {} for e in engines}
    traces: dict[str, dict[str, np.ndarray]] = {e: {} for e in engines}
    endpoint = np.asarray(ps.tp.plant.endpoint, dtype=float)
    k_tr = min(config.n_traces, config.eval_trials)
    for e in engines:
        # one law at a time (generators): a law's trials are dropped before the next runs
        runs = itertools.chain(
            ((name, _run_law(e, ps, G, b, noise)) for name, (G, b) in laws.items()),
            ((name, _run_lqg(e, ps, gains, noise))
             for name, gains in (("optimal", ps.stationary), ("optimal_tv", ps.tv_sol))),
        )
        for name, (cost, x) in runs:
            costs[e][name] = cost
            stats[e][name] = _endpoint_stats(ps.tp, x, ps.start, config.target_m)
            traces[e][name] = np.asarray(x)[:k_tr, :, : ps.tp.nx] @ endpoint
    return costs, stats, traces


def _exact_costs(ps: _Posture, laws: dict) -> dict[str, float]:
    """Exact expected window costs of the LQG references and of every static law."""
    prob = ps.tp.problem
    exact = {
        "optimal": expected_cost_lqg(prob, ps.L_mid, ps.K_mid, start=ps.start),
        "optimal_tv": expected_cost_lqg(prob, ps.tv_sol.L, ps.tv_sol.K, start=ps.start),
    }
    for name, (G, b) in laws.items():
        exact[name] = expected_cost_static(prob, ps.tp.const_index, G, b, ps.y_ref,
                                           start=ps.start)
    return exact


def science(config: Config, ctx: Context) -> Outcome:
    """Sim 10 (module docstring): learning runs as pieces, then every law on fresh noise."""
    pieces = [
        Piece(f"run{k}", learn_piece, (config, k, ctx.seed_for("learn", k)))
        for k in range(config.n_seeds)
    ]
    learned = list(ctx.run_pieces(pieces).values())
    t0 = time.perf_counter()
    ps = _posture(config)
    solve_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    noise = draw_noise(ps.tp.problem, config.eval_trials,
                       np.random.default_rng(ctx.seed_for("evaluate")))
    laws = {"initial": (np.zeros((ps.tp.problem.m, ps.tp.problem.p)), ps.u_hold)}
    laws.update({f"learned{r['run']}": (r["G"], r["b"]) for r in learned})
    costs, stats, traces = _evaluate(config, ps, laws, noise, ctx.engines)
    eval_s = time.perf_counter() - t0
    exact = _exact_costs(ps, laws)
    metrics = {e: _metrics(config, learned, costs[e], stats[e],
                           exact if e == "linear" else None) for e in ctx.engines}
    data = _data(config, ps, learned, traces)
    data["timing"] = np.array([sum(r["learn_s"] for r in learned), solve_s, eval_s])
    return Outcome(
        expected_cost={"optimal_stationary_window": exact["optimal"],
                       "optimal_time_varying_window": exact["optimal_tv"],
                       "optimal_time_varying_total": float(ps.tv_sol.cost)},
        metrics=metrics,
        data=data,
        notes=_notes(config, metrics, ctx.engines),
    )


def _data(config: Config, ps: _Posture, learned: list[dict], traces: dict) -> dict:
    tp = ps.tp
    G_dc, G_now = lqg_sensor_gains(tp, ps.L_mid, ps.K_mid)
    data = {
        "curves": np.array([r["curve"] for r in learned]),
        "learned_G": np.array([r["G"] for r in learned]),
        "learned_b": np.array([r["b"] for r in learned]),
        "optimal_G_dc": G_dc,
        "optimal_G_now": G_now,
        "optimal_L": ps.L_mid,
        "u_hold": ps.u_hold,
        "sensor_scales": sensor_scales(tp),
        "sensor_names": np.array(tp.plant.sensor_names)[np.asarray(tp.sensor_index)],
        "actuator_names": arm.actuator_names(tp),
        "time_s": (np.arange(tp.problem.T) + 1) * common.ARM.dt,
        "window_start_s": np.array((ps.start + 1) * common.ARM.dt),
        "target_m": np.array(config.target_m),
    }
    for e, by_law in traces.items():
        for name, tr_e in by_law.items():
            data[f"{e}_trace_{name}"] = tr_e
    return data


def _endpoint_stats(tp, x, start: int, target: float) -> dict:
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
        f"Joint correlation X1, X2 after 1 s: learned "
        f"{np.round(m['joint_correlation_learned'], 3).tolist()}, optimal "
        f"{m['joint_correlation_optimal']:.3f}, open-loop law (competitor) "
        f"{m['joint_correlation_initial']:.3f}.",
        "The notes give no numbers (the main text shows averages of the 5 runs).",
    ]
    return " ".join(parts)


SPEC = SimSpec(
    name="sim10",
    weight=4.5,
    title="Arm posture: learned static law",
    description=(
        "Telescopic arm (M=2) posture: stationary sensory-feedback law learned by Nelder-Mead "
        "vs the LQG optimum"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
)
run = SPEC.run
