r"""Sim 8: trajectory-tracking controllers built from the Sim 7 optimum, under Sim 7's cost.

Notes, section 3, Sim 8.  The task-optimal controller of Sim 7 (the 4-target
task of the telescopic arm, here with ``M = 2`` masses by default) is computed
and its average trajectory is taken at four levels of description: the
end-effector :math:`e_t = X_1 + \dots + X_M`, the joint lengths :math:`X_{i,t}`,
the actuator forces :math:`f_{j,t}` and the control signals :math:`u_{j,t}`.
Each is turned into a tracking controller:

* ``track_endpoint``, ``track_joints``, ``track_forces``: optimal controllers
  (same plant, noise, sensors and effort weight as Sim 7) for a task error with a
  target at *every* step ``t = 1..T`` on that level,
  :math:`Q_t = D_t' D_t / (P + 2)` (notes section 2, the tracking form through the
  constant-1 state) with ``P = T = 100`` targets (ERRATA 9; the target at step 1
  is met by the fixed initial state).  ``D_t`` are ``tasks.endpoint`` (the
  ``Plant.endpoint`` row), ``tasks.states`` on ``Plant.position_index`` and
  ``tasks.forces`` (rows ``force_gain * e_{force_index}``: the first-order
  MuJoCo filter stores ``act = (1 - a) f``, so the targets are forces in newtons
  ``force_gain * act_mean``).  No stopping terms.
* ``open_loop``: the average control signals replayed without feedback,
  :math:`u_t = \bar u_t`.  The ``Problem``/``simulate``/``physics.run`` law is
  ``u = -L \hat x``; the open loop is the gain whose only non-zero column is the
  constant-1 state, ``L_t[:, c] = -\bar u_t``, with ``K = 0`` (:func:`open_loop_controller`).
  The estimate of the constant stays exactly 1 (its row of ``A`` is the identity
  row, of ``B`` zero, of ``K`` zero), so ``u_t = \bar u_t`` in both engines; the
  multiplicative noise still acts on it (``ctrl = u + sum_i eps_i C_i u``).

All five controllers are run on the *Sim 7 problem* (same dynamics and noise;
only ``Q`` differs between the tasks), so the Monte Carlo cost of a trajectory
is Sim 7's: ``sum_t x_t' Q_t x_t`` (``task_cost``) plus ``sum_t u_t' R u_t``
(``effort_cost``, commanded controls), ``total_cost`` their sum.  All
controllers see the same noise draws (common random numbers: one seed,
``piece_seed(seed, "noise")``, for every controller and both engines), and the
comparison uses the paired per-trial differences to ``task_optimal``.  The
primary evidence for the optimality claim is exact: for the linear model the
expected Sim 7 cost of a fixed ``(L, K)`` is computed from its moments
(:func:`ofc_mj.evaluate.evaluate`; for ``task_optimal`` it
equals the solver's cost), keys ending in ``_exact``.  Theory guarantees that the
task-optimal controller has the lowest expected Sim 7 cost among all
controllers (the others are admissible controllers of the same problem).

Readings taken (besides Sim 7's, see that module):

* The "average trajectory" is the linear model's exact mean path
  ``Solution.x_mean``/``u_mean`` (the noise-free closed loop; the mean of a
  linear system with zero-mean noise), not a Monte Carlo average, so the
  tracking controllers do not depend on the seed.
* A target at every step ``t = 1..T`` (100 targets), ``P = 100`` in ``1/(P+2)``.
* Joint "angles" are the lengths ``X_i`` (positions only, no velocities);
  forces are the ``2M - 1`` actuator forces.
* ``effort`` is ``E sum_t |u_t|^2`` (N^2) of the commanded controls.
* The paper gives no trial count: default 1,000 trials per controller.

Each controller is one piece through :mod:`ofc_mj.executors` (all with the same
noise seed, by design).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ofc_mj.controller import SolverError, solve
from ofc_mj.evaluate import evaluate
from ofc_mj.executors import Piece, piece_seed, run_pieces
from ofc_mj.sims import common
from ofc_mj.sims import sim7_arm_synergy as sim7
from ofc_mj.sims.base import Claim, SimResult, check_engine, config_dict

__all__ = [
    "CONTROLLERS",
    "DESCRIPTION",
    "NAME",
    "Config",
    "OpenLoop",
    "open_loop_controller",
    "plot",
    "run",
    "tracking_task",
]

NAME = "sim8"
DESCRIPTION = (
    "Telescopic arm (M = 2): tracking the Sim 7 optimum's mean trajectory at four levels "
    "costs more than the task-optimal controller"
)
#: The controllers, in the notes' order of levels.
CONTROLLERS = ("task_optimal", "track_endpoint", "track_joints", "track_forces", "open_loop")
#: Lower limit of the variance axis (mm^2): the first steps, before the noise reaches the
#: positions, have variances down to rounding level.
VAR_FLOOR_MM2 = 0.1
LABELS = {
    "task_optimal": "task-optimal",
    "track_endpoint": "track end-effector",
    "track_joints": "track joints",
    "track_forces": "track forces",
    "open_loop": "open loop (u)",
}


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 8 parameters (the Sim 7 task fields have Sim 7's defaults).

    Attributes:
      M: arm size (notes: 2).
      target_offsets_m, target_ms, horizon_ms, sigma_u, sigma_s, r: the Sim 7 task.
      controllers: which controllers to run (subset of :data:`CONTROLLERS`).
      n_trials: Monte Carlo trials per controller (the paper gives none).
    """

    M: int = 2
    target_offsets_m: tuple[float, ...] = sim7.Config.target_offsets_m
    target_ms: tuple[float, ...] = sim7.Config.target_ms
    horizon_ms: float = sim7.Config.horizon_ms
    sigma_u: float = sim7.Config.sigma_u
    sigma_s: float = sim7.Config.sigma_s
    r: float = sim7.Config.r
    controllers: tuple[str, ...] = CONTROLLERS
    n_trials: int = 1000

    @classmethod
    def quick(cls) -> Config:
        """Small size for tests and ``--quick`` (a few seconds for both engines)."""
        return cls(n_trials=300)


# --------------------------------------------------------------------------- controllers
@dataclasses.dataclass(frozen=True, eq=False)
class OpenLoop:
    """A controller ``u_t = -L_t xhat_t`` whose ``L`` reads only the constant-1 state.

    Attributes:
      L: (T-1, m, n) gains, zero except column ``const_index`` = ``-u``.
      K: (T-1, n, p) zero filter gains (no feedback).
      u: (T-1, m) the replayed control signals.
    """

    L: np.ndarray
    K: np.ndarray
    u: np.ndarray


def open_loop_controller(task_problem, u) -> OpenLoop:
    """The open-loop replay of ``u`` (T-1, m) on ``task_problem`` (constant encoding).

    ``u = -L xhat`` with ``L_t[:, c] = -u_t`` on the constant-1 entry ``c`` and
    ``K = 0``: the estimate of the constant stays 1, so the command is ``u_t``.
    """
    pr = task_problem.problem
    c = task_problem.const_index
    if c is None:
        raise ValueError("task_problem must have a constant-1 state (encoding='constant')")
    u = np.asarray(u, dtype=float)
    if u.shape != (pr.T - 1, pr.m):
        raise ValueError(f"u must have shape (T-1, m) = {(pr.T - 1, pr.m)}, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("u must be finite")
    if np.any(pr.A[:, c] != np.eye(pr.n)[c]) or np.any(pr.B[:, c] != 0):
        raise ValueError("task_problem: the constant state is not kept constant by A and B")
    L = np.zeros((pr.T - 1, pr.m, pr.n))
    L[:, :, c] = -u
    K = np.zeros((pr.T - 1, pr.n, pr.p))
    return OpenLoop(L=L, K=K, u=u.copy())


def _joints(plant, step: int, target):
    from ofc_mj import tasks

    return tasks.states(plant, step, plant.position_index, target)


def tracking_task(task_problem, x_mean, level: str, *, r: float):
    """The tracking :class:`ofc_mj.tasks.TaskProblem` of one level of a mean path.

    Args:
      task_problem: the Sim 7 TaskProblem (plant, model and noise are reused).
      x_mean: (T, n) mean problem state; its plant part gives the targets.
      level: ``"endpoint"``, ``"joints"`` or ``"forces"``.
      r: effort weight (``R = r / T``).
    """
    from ofc_mj import tasks

    tp = task_problem
    T = tp.problem.T
    x_mean = np.asarray(x_mean, dtype=float)
    if x_mean.shape != (T, tp.problem.n):
        raise ValueError(f"x_mean must have shape {(T, tp.problem.n)}, got {x_mean.shape}")
    plant = tp.plant
    xm = x_mean[:, : tp.nx]
    steps = range(1, T + 1)
    if level == "endpoint":
        cons = tasks.track(tasks.endpoint, plant, steps, xm @ np.asarray(plant.endpoint))
    elif level == "joints":
        cons = tasks.track(_joints, plant, steps, xm[:, np.asarray(plant.position_index)])
    elif level == "forces":
        frc = np.asarray(plant.force_index)
        gain = np.asarray(plant.force_gain, dtype=float)
        cons = tasks.track(tasks.forces, plant, steps, xm[:, frc] * gain)
    else:
        raise ValueError(f"level must be 'endpoint', 'joints' or 'forces', got {level!r}")
    task = tasks.Task(T, cons, r=r, stop=None)
    return tasks.build(tp.model, plant, task, tp.noise)


# --------------------------------------------------------------------------- pieces
def _solve(problem, what: str):
    sol = solve(problem)
    if not sol.converged:
        raise SolverError(
            f"sim8 {what}: the solver did not converge in {sol.iterations} iterations"
        )
    return sol


def _piece_controller(config: Config, name: str, seed: int, engine: str) -> dict:
    """One controller: build it, run it on the Sim 7 problem, evaluate Sim 7's cost."""
    T, steps = sim7.check_task_config(config, [config.M])
    tp7 = sim7.build_task(config, config.M)
    sol7 = _solve(tp7.problem, "task_optimal")
    own_cost = None
    if name == "task_optimal":
        ctrl = sol7
        own_cost = float(sol7.cost)
    elif name.startswith("track_"):
        tpk = tracking_task(tp7, sol7.x_mean, name[len("track_"):], r=config.r)
        ctrl = _solve(tpk.problem, name)
        own_cost = float(ctrl.cost)
    elif name == "open_loop":
        ctrl = open_loop_controller(tp7, sol7.u_mean)
    else:
        raise ValueError(f"unknown controller {name!r}; choose from {CONTROLLERS}")
    trajs = common.run_engines(tp7, ctrl, n_trials=config.n_trials, seed=seed, engine=engine)
    Q, R = tp7.problem.Q, tp7.problem.R
    P0 = float(np.asarray(tp7.plant.endpoint) @ np.asarray(tp7.plant.x0))
    targets = P0 + np.asarray(config.target_offsets_m, dtype=float)
    metrics, data, costs = {}, {}, {}
    for e, traj in trajs.items():
        x, u = np.asarray(traj.x), np.asarray(traj.u)
        task_c = np.einsum("nti,tij,ntj->n", x, Q, x)
        eff_c = np.einsum("nti,tij,ntj->n", u, R[: T - 1], u)
        total = task_c + eff_c
        stats = sim7.arm_statistics(tp7, common.plant_states(tp7, traj), steps)
        N = total.size
        bias = stats["endpoint_mean_targets"] - targets
        metrics[e] = {
            "endpoint_var_at_targets_m2": float(stats["endpoint_var_targets"].mean()),
            "endpoint_mean_error_at_targets_m": bias,
            "endpoint_rms_mean_error_at_targets_m": float(np.sqrt(np.mean(bias**2))),
            "endpoint_var_per_target_m2": stats["endpoint_var_targets"],
            "task_cost": float(task_c.mean()),
            "effort_cost": float(eff_c.mean()),
            "total_cost": float(total.mean()),
            "total_cost_sem": float(total.std(ddof=1) / math.sqrt(N)),
            "effort": float(np.einsum("nti,nti->n", u, u).mean()),
        }
        common.finite_or_raise(f"sim8 {name} {e}", [metrics[e]["total_cost"]])
        data[f"{e}_{name}_endpoint_var"] = stats["endpoint_var"]
        data[f"{e}_{name}_endpoint_mean"] = stats["endpoint_mean"]
        costs[e] = total
    pm = evaluate(tp7.problem, ctrl.L, ctrl.K)
    if "linear" in metrics:
        row = np.zeros(tp7.problem.n)
        row[: tp7.nx] = tp7.plant.endpoint
        ev = np.einsum("i,tij,j->t", row, pm.x_cov, row)
        bias = (pm.x_mean @ row)[np.asarray(steps) - 1] - targets
        metrics["linear"].update(
            endpoint_rms_mean_error_at_targets_m_exact=float(np.sqrt(np.mean(bias**2))),
            endpoint_var_at_targets_m2_exact=float(ev[np.asarray(steps) - 1].mean()),
            task_cost_exact=pm.task_cost,
            effort_cost_exact=pm.effort_cost,
            total_cost_exact=pm.cost,
        )
    return {"metrics": metrics, "data": data, "costs": costs, "own_cost": own_cost,
            "exact_cost": float(pm.cost), "solver_cost": float(sol7.cost)}


# --------------------------------------------------------------------------- run
def _check_config(config: Config) -> list[str]:
    if not isinstance(config, Config):
        raise ValueError(f"config must be a sim8.Config, got {type(config).__name__}")
    sim7.check_task_config(config, [config.M])
    names = list(config.controllers)
    bad = [c for c in names if c not in CONTROLLERS]
    if not names or bad or len(set(names)) != len(names):
        raise ValueError(
            f"config.controllers must be a non-empty subset of {CONTROLLERS} without repeats, "
            f"got {config.controllers}"
        )
    return names


def _claims(names, metrics, exact, costs) -> list[Claim]:
    opt = "task_optimal"
    others = [c for c in names if c != opt]
    if opt not in names or not others:
        return []
    claims = []
    order = sorted(names, key=lambda c: exact[c])
    claims.append(
        Claim(
            id="task_optimal_lowest_cost_exact",
            text=(
                "the task-optimal controller has the lowest expected Sim 7 cost (exact, linear "
                "model: moments of each fixed (L, K) under Sim 7's Q and R)"
            ),
            holds=bool(all(exact[opt] < exact[c] for c in others)),
            values={"total_cost_exact": {c: exact[c] for c in names},
                    "ratio_to_task_optimal": {c: exact[c] / exact[opt] for c in names},
                    "ordering": order},
        )
    )
    values, holds = {}, True
    for e, by_c in metrics.items():
        diffs = {}
        for c in others:
            d = costs[e][c] - costs[e][opt]
            diffs[c] = {"mean": float(d.mean()), "sem": float(d.std(ddof=1) / math.sqrt(d.size))}
            holds = holds and by_c[c]["total_cost"] > by_c[opt]["total_cost"]
        values[e] = {
            "total_cost": {c: by_c[c]["total_cost"] for c in names},
            "paired_difference_to_task_optimal": diffs,
            "ordering": sorted(names, key=lambda c: by_c[c]["total_cost"]),
        }
    claims.append(
        Claim(
            id="task_optimal_lowest_cost_mc",
            text=(
                "the task-optimal controller has the lowest Monte Carlo Sim 7 cost in every "
                "engine (common random numbers; paired differences with standard errors)"
            ),
            holds=bool(holds),
            values=values,
        )
    )
    return claims


def _notes(config: Config, names, metrics, exact) -> str:
    T = sim7.check_task_config(config, [config.M])[0]
    lines = [
        f"Readings: Sim 7's task with M = {config.M} (targets P + offsets "
        f"{tuple(config.target_offsets_m)} m at {tuple(config.target_ms)} ms, no stopping, "
        f"1/(P+2) with P = {len(config.target_ms)}); tracking targets at every step t = 1..T "
        f"from the exact mean path (Solution.x_mean), P = T = {T}; forces in newtons "
        "(force_gain * act); open loop = "
        "gain on the constant-1 state, K = 0; every controller run on the Sim 7 problem with "
        "the same noise draws, cost = Sim 7's Q and R.",
        "The paper shows these results only in a figure of the main text (not available here).",
    ]
    if exact:
        ref = exact.get("task_optimal")
        parts = ", ".join(
            f"{c} {exact[c]:.4g}" + (f" (x{exact[c] / ref:.3g})" if ref else "")
            for c in sorted(names, key=lambda c: exact[c])
        )
        lines.append(f"Expected Sim 7 cost, exact (linear model), lowest first: {parts}.")
    for e, by_c in metrics.items():
        order = sorted(names, key=lambda c: by_c[c]["total_cost"])
        parts = ", ".join(
            f"{c} {by_c[c]['total_cost']:.4g} (task {by_c[c]['task_cost']:.3g}, effort "
            f"{by_c[c]['effort_cost']:.3g}; end-effector var "
            f"{by_c[c]['endpoint_var_at_targets_m2']:.3g} m^2, rms mean error "
            f"{1e3 * by_c[c]['endpoint_rms_mean_error_at_targets_m']:.3g} mm)"
            for c in order
        )
        lines.append(f"{e} Monte Carlo ({config.n_trials} trials), lowest first: {parts}.")
    return "\n".join(lines)


def run(config: Config, *, seed: int, engine: str = "both", executor=None) -> SimResult:
    """Run Sim 8 (one piece per controller; see the module docstring).

    Args:
      config: the :class:`Config`.
      seed: the run's seed; every controller uses the same noise,
        ``piece_seed(seed, "noise")`` (common random numbers).
      engine: ``"linear"``, ``"mujoco"`` or ``"both"``.
      executor: a ``concurrent.futures`` executor for the pieces (None: here).
    """
    names = _check_config(config)
    engines = check_engine(engine)
    with common.Timer() as timer:
        noise_seed = piece_seed(seed, "noise")
        pieces = [Piece(c, _piece_controller, (config, c, noise_seed, engine)) for c in names]
        out = run_pieces(pieces, executor=executor)
        metrics = {e: {c: out[c]["metrics"][e] for c in names} for e in engines}
        costs = {e: {c: out[c]["costs"][e] for c in names} for e in engines}
        exact = {c: out[c]["exact_cost"] for c in names}
        for e in engines:
            if "task_optimal" in names:
                for c in names:
                    d = costs[e][c] - costs[e]["task_optimal"]
                    metrics[e][c]["total_cost_minus_task_optimal"] = float(d.mean())
                    metrics[e][c]["total_cost_minus_task_optimal_sem"] = float(
                        d.std(ddof=1) / math.sqrt(d.size)
                    )
            for c in names:
                if out[c]["own_cost"] is not None:
                    metrics[e][c]["own_task_expected_cost"] = out[c]["own_cost"]
        T, steps = sim7.check_task_config(config, [config.M])
        data = {
            "time_ms": 10.0 * np.arange(1, T + 1),
            "target_ms": np.asarray(config.target_ms, dtype=float),
            "controllers": np.array(names),
        }
        for c in names:
            data.update(out[c]["data"])
            for e in engines:
                data[f"{e}_{c}_cost_trials"] = costs[e][c]
        claims = _claims(names, metrics, exact, costs)
        notes = _notes(config, names, metrics, exact)
    return SimResult(
        sim=NAME,
        seed=int(seed),
        quick=False,
        config=config_dict(config),
        expected_cost=exact,
        metrics=metrics,
        claims=claims,
        data=data,
        runtime_s=timer.seconds,
        notes=notes,
    )


# --------------------------------------------------------------------------- plot
def plot(result: SimResult) -> dict:
    """Figures: Sim 7 cost per controller (bars), end-effector variance over time."""
    from ofc_mj import plotting

    data = result.data
    names = [str(c) for c in np.asarray(data["controllers"])]
    engines = [e for e in ("linear", "mujoco") if e in result.metrics]
    labels = [LABELS.get(c, c) for c in names]
    x = np.arange(len(names))
    figs = {}

    # 1. costs
    fig, (a1, a2) = plotting.new_figure(1, 2, figsize=(11.0, 4.2))
    series = [(f"{plotting.ENGINE_LABEL[e]} (Monte Carlo)", e, "total_cost") for e in engines]
    if "linear" in engines:
        series.append(("linear model (exact)", "linear", "total_cost_exact"))
    w = 0.8 / len(series)
    for k, (lab, e, key) in enumerate(series):
        vals = [result.metrics[e][c][key] for c in names]
        err = None
        if key == "total_cost":
            err = [2 * result.metrics[e][c]["total_cost_sem"] for c in names]
        a1.bar(x + (k - (len(series) - 1) / 2) * w, vals, w, yerr=err, capsize=2,
               label=lab, color=f"C{k}", hatch="//" if key.endswith("exact") else None,
               edgecolor="white" if key.endswith("exact") else None)
    a1.set_yscale("log")
    a1.set_xticks(x, labels, rotation=20, ha="right")
    a1.set_ylabel("expected Sim 7 cost (task + effort)")
    a1.set_title("Sim 7 cost per controller (error bars ±2 SE)")
    a1.legend()
    e0 = "linear" if "linear" in engines else engines[0]
    suffix = "_exact" if e0 == "linear" else ""
    task = np.array([result.metrics[e0][c]["task_cost" + suffix] for c in names])
    eff = np.array([result.metrics[e0][c]["effort_cost" + suffix] for c in names])
    a2.bar(x - 0.2, task, 0.4, label="task error", color="C0")
    a2.bar(x + 0.2, eff, 0.4, label="effort", color="C3")
    a2.set_yscale("log")
    a2.set_xticks(x, labels, rotation=20, ha="right")
    a2.set_ylabel("expected Sim 7 cost")
    src = "linear model, exact" if e0 == "linear" else f"{plotting.ENGINE_LABEL[e0]}, Monte Carlo"
    a2.set_title(f"task / effort split ({src})")
    a2.legend()
    plotting.engine_note(fig, " & ".join(plotting.ENGINE_LABEL[e] for e in engines))
    figs["costs"] = fig

    # 2. end-effector variance over time
    t = np.asarray(data["time_ms"])
    tgt = np.asarray(data["target_ms"])
    fig, axes = plotting.new_figure(1, len(engines), figsize=(5.2 * len(engines), 4.0),
                                    sharey=True, squeeze=False)
    for j, e in enumerate(engines):
        ax = axes[0, j]
        for k, c in enumerate(names):
            ax.plot(t, 1e6 * np.asarray(data[f"{e}_{c}_endpoint_var"]), color=f"C{k}",
                    label=LABELS.get(c, c))
        for tt in tgt:
            ax.axvline(tt, color="0.6", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax.set_ylim(bottom=VAR_FLOOR_MM2)
        ax.set_xlabel("time (ms)")
        ax.set_title(f"{plotting.ENGINE_LABEL[e]}: end-effector variance")
        if j == 0:
            ax.set_ylabel("end-effector variance (mm²)")
            ax.legend()
    plotting.engine_note(fig, " & ".join(plotting.ENGINE_LABEL[e] for e in engines),
                         f"M = {result.config.get('M')}; dotted: target times")
    figs["endpoint_variance"] = fig
    return figs
