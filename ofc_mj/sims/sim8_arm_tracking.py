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
  constant-1 state) with ``P = T = 100`` targets (reading R9; the target at step 1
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
``ctx.seed_for("noise")`` = ``piece_seed(seed, "noise")``, for every controller and both
engines), and the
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

Claims.  "The task-optimal controller has the lowest Sim 7 cost" (exact and
Monte Carlo) is a guarantee of the mathematics: a ``check`` of the code, not
evidence.  The predictions are Sim 7's synergy statistic
:math:`\rho = \operatorname{Var}(e) / \sum_i \operatorname{Var}(X_i)` at the targets
(:mod:`ofc_mj.sims.synergy`), computed for every controller from the same draws:

* ``synergy_below_one``: the task-optimal ratio below 1; competitor the open loop,
  which satisfies it too (the mechanics make the joints covary negatively):
  no evidence, reported as such.
* ``synergy_beyond_mechanics_vs_<level>``, one per competitor (``track_endpoint``,
  ``track_joints``, ``track_forces``, ``open_loop``): the ratio at most
  ``synergy.MECHANICS_FACTOR = 1/2`` times the open loop's (the mechanics').  A
  tracker of joints or forces corrects every coordinate of its level and keeps
  the mechanics' ratio; the tracker of the end-effector corrects only the
  end-effector, like the optimal controller; the threshold's argument is in
  :mod:`ofc_mj.sims.synergy`.  Metrics per controller: ``joint_var_sum_m2`` and
  ``endpoint_var_over_joint_var_sum`` (and ``_exact`` for the linear engine).

The controllers are built by :func:`ofc_mj.sims.arm.build_controller` (shared with
Sim 7, which runs the same competitors for every ``M``); ``tracking_task`` is
:func:`ofc_mj.sims.arm.level_tracking_task`, re-exported.

Each controller is one executor piece (``ctx.run_pieces``), named after it, all
with the same noise seed (by design).  The task, its checks and the statistics
are Sim 7's (:mod:`ofc_mj.sims.arm`).  The figures are drawn by
:mod:`ofc_mj.sims.sim8_arm_tracking_plot` from the saved data.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ofc_mj import validation
from ofc_mj.evaluate import evaluate
from ofc_mj.executors import Piece
from ofc_mj.sims import arm, common, synergy
from ofc_mj.sims.base import Claim
from ofc_mj.sims.competitors import OpenLoop, open_loop
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec
from ofc_mj.sims.sim8_arm_tracking_plot import LABELS, plot

__all__ = [
    "CONTROLLERS",
    "SPEC",
    "Config",
    "OpenLoop",
    "claims",
    "open_loop_controller",
    "plot",
    "run",
    "science",
    "tracking_task",
]

#: The controllers, in the notes' order of levels.
CONTROLLERS = ("task_optimal", *arm.COMPETITORS)
#: The levels of description a tracking controller follows (``track_<level>``).
LEVELS = arm.LEVELS


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 8 parameters (the Sim 7 task fields have Sim 7's defaults).

    Attributes:
      M: arm size (notes: 2).
      target_offsets_m, target_ms, horizon_ms, sigma_u, sigma_s, r: the Sim 7 task.
      controllers: which controllers to run (subset of :data:`CONTROLLERS`).
      n_trials: Monte Carlo trials per controller (the paper gives none; >= 2).
    """

    M: int = 2
    target_offsets_m: tuple[float, ...] = arm.TARGET_OFFSETS_M
    target_ms: tuple[float, ...] = arm.TARGET_MS
    horizon_ms: float = arm.HORIZON_MS
    sigma_u: float = common.ARM.sigma_u
    sigma_s: float = common.ARM.sigma_s
    r: float = common.ARM.r
    controllers: tuple[str, ...] = CONTROLLERS
    n_trials: int = 1000

    def __post_init__(self):
        for name, value in arm.check_task_fields(self).items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "M", arm.check_M("M", self.M))
        validation.instance("controllers", self.controllers, (tuple, list),
                            "a tuple of controller names")
        names = tuple(validation.choice("controllers", c, CONTROLLERS) for c in self.controllers)
        if not names or len(set(names)) != len(names):
            raise ValueError(
                f"controllers must be a non-empty subset of {CONTROLLERS} without repeats, "
                f"got {names}"
            )
        object.__setattr__(self, "controllers", names)

    @classmethod
    def quick(cls) -> Config:
        """Small size for tests and ``--quick`` (a few seconds for both engines)."""
        return cls(n_trials=300)


# --------------------------------------------------------------------------- controllers
#: The open-loop replay of the optimal mean controls (shared competitor).
open_loop_controller = open_loop


#: The tracking task of one level of a mean path (shared with Sim 7).
tracking_task = arm.level_tracking_task


# --------------------------------------------------------------------------- pieces
def _mc_metrics(
    tp7, traj, steps: Sequence[int], targets: np.ndarray
) -> tuple[dict, dict, np.ndarray]:
    """Monte Carlo metrics of one engine's trials under Sim 7's Q and R; data; trial costs."""
    T = tp7.problem.T
    Q, R = tp7.problem.Q, tp7.problem.R
    x, u = np.asarray(traj.x), np.asarray(traj.u)
    task_c = np.einsum("nti,tij,ntj->n", x, Q, x)
    eff_c = np.einsum("nti,tij,ntj->n", u, R[: T - 1], u)
    total = task_c + eff_c
    stats = arm.arm_statistics(tp7, common.plant_states(tp7, traj), steps)
    bias = stats["endpoint_mean_targets"] - targets
    metrics = {
        "endpoint_var_at_targets_m2": float(stats["endpoint_var_targets"].mean()),
        "endpoint_mean_error_at_targets_m": bias,
        "endpoint_rms_mean_error_at_targets_m": float(np.sqrt(np.mean(bias**2))),
        "endpoint_var_per_target_m2": stats["endpoint_var_targets"],
        "task_cost": float(task_c.mean()),
        "effort_cost": float(eff_c.mean()),
        "total_cost": float(total.mean()),
        "total_cost_sem": float(total.std(ddof=1) / math.sqrt(total.size)),
        "effort": float(np.einsum("nti,nti->n", u, u).mean()),
    }
    ratio = synergy.synergy_metrics(stats)
    metrics["joint_var_sum_m2"] = ratio["joint_var_sum_m2"]
    metrics["endpoint_var_over_joint_var_sum"] = ratio["endpoint_var_over_joint_var_sum"]
    data = {"endpoint_var": stats["endpoint_var"], "endpoint_mean": stats["endpoint_mean"]}
    return metrics, data, total


def _exact_metrics(tp7, pm, steps: Sequence[int], targets: np.ndarray) -> dict:
    """The linear model's exact metrics of a fixed controller (its moments ``pm``)."""
    ex = arm.exact_statistics(tp7, pm, steps)
    bias = ex["endpoint_mean_targets"] - targets
    ratio = synergy.exact_synergy_metrics(ex)
    return {
        "endpoint_rms_mean_error_at_targets_m_exact": float(np.sqrt(np.mean(bias**2))),
        "endpoint_var_at_targets_m2_exact": float(ex["endpoint_var_targets"].mean()),
        "joint_var_sum_m2_exact": ratio["joint_var_sum_m2_exact"],
        "endpoint_var_over_joint_var_sum_exact": ratio["endpoint_var_over_joint_var_sum_exact"],
        "task_cost_exact": pm.task_cost,
        "effort_cost_exact": pm.effort_cost,
        "total_cost_exact": pm.cost,
    }


def _piece_controller(config: Config, name: str, seed: int, engine: str) -> dict:
    """One controller: build it, run it on the Sim 7 problem, evaluate Sim 7's cost."""
    _, steps = arm.task_steps(config)
    tp7 = arm.build_task(config, config.M)
    sol7 = arm.solve_converged(tp7.problem, "sim8 task_optimal")
    ctrl, own_cost = arm.build_controller(name, tp7, sol7, r=config.r)
    trajs = common.run_engines(tp7, ctrl, n_trials=config.n_trials, seed=seed, engine=engine)
    targets = arm.target_heights(config, tp7.plant)
    metrics, data, costs = {}, {}, {}
    for e, traj in trajs.items():
        metrics[e], d, costs[e] = _mc_metrics(tp7, traj, steps, targets)
        common.finite_or_raise(f"sim8 {name} {e}", [metrics[e]["total_cost"]])
        data.update({f"{e}_{name}_{k}": v for k, v in d.items()})
    pm = evaluate(tp7.problem, ctrl.L, ctrl.K)
    if "linear" in metrics:
        metrics["linear"].update(_exact_metrics(tp7, pm, steps, targets))
    return {"metrics": metrics, "data": data, "costs": costs, "own_cost": own_cost,
            "exact_cost": float(pm.cost), "solver_cost": float(sol7.cost)}


# --------------------------------------------------------------------------- claims
def claims(metrics: dict, *, config: dict, expected_cost: dict) -> list[Claim]:
    """The optimality checks and the synergy predictions, from the saved metrics (plain data).

    ``expected_cost`` holds the exact Sim 7 cost of each controller; the paired
    differences to ``task_optimal`` are the metrics ``total_cost_minus_task_optimal``
    and ``..._sem``.
    """
    names = list(config["controllers"])
    opt = "task_optimal"
    if opt not in names or len(names) < 2:
        return []
    return [*_cost_checks(metrics, names, expected_cost), *_synergy_claims(metrics, config)]


def _synergy_claims(metrics: dict, config: dict) -> list[Claim]:
    """Sim 7's synergy predictions for every competitor run (:mod:`ofc_mj.sims.synergy`)."""
    M = int(config["M"])
    key = f"M={M}"
    comps = [c for c in config["controllers"] if c != synergy.OPTIMAL]
    ratios = {e: {key: {c: by_c[c]["endpoint_var_over_joint_var_sum"]
                        for c in config["controllers"]}} for e, by_c in metrics.items()}
    if M < 2:
        reason = "M = 1: the end-effector is the one joint, the ratio is 1 by identity"
        ids = ["synergy_below_one", *(f"synergy_beyond_mechanics_vs_{c}" for c in comps)]
        return [Claim(id=i, text=f"{key}: a synergy (see Sim 7)", holds=None, values={},
                      reason=reason, kind="prediction", competitor=c)
                for i, c in zip(ids, [synergy.MECHANICS, *comps], strict=True)]
    values = {e: {key: {k: by_c[synergy.OPTIMAL][k] for k in
                        ("endpoint_var_at_targets_m2", "joint_var_sum_m2",
                         "endpoint_var_over_joint_var_sum")}}
              for e, by_c in metrics.items()}
    out = [synergy.below_one_claim("synergy_below_one", key, ratios, values)]
    out += [synergy.beyond_mechanics_claim(c, key, ratios) for c in comps]
    return out


def _cost_checks(metrics: dict, names: list[str], exact: dict) -> list[Claim]:
    """The task-optimal controller's lowest cost, exact and Monte Carlo (guarantees)."""
    opt = "task_optimal"
    others = [c for c in names if c != opt]
    out = [
        Claim(
            id="task_optimal_lowest_cost_exact",
            text=(
                "the task-optimal controller has the lowest expected Sim 7 cost (exact, linear "
                "model: moments of each fixed (L, K) under Sim 7's Q and R; a guarantee of "
                "the optimisation)"
            ),
            kind="check",
            holds=bool(all(exact[opt] < exact[c] for c in others)),
            values={"total_cost_exact": {c: exact[c] for c in names},
                    "ratio_to_task_optimal": {c: exact[c] / exact[opt] for c in names},
                    "ordering": sorted(names, key=lambda c: exact[c])},
        )
    ]
    values, holds = {}, True
    for e, by_c in metrics.items():
        diffs = {
            c: {"mean": by_c[c]["total_cost_minus_task_optimal"],
                "sem": by_c[c]["total_cost_minus_task_optimal_sem"]}
            for c in others
        }
        holds = holds and all(by_c[c]["total_cost"] > by_c[opt]["total_cost"] for c in others)
        values[e] = {
            "total_cost": {c: by_c[c]["total_cost"] for c in names},
            "paired_difference_to_task_optimal": diffs,
            "ordering": sorted(names, key=lambda c: by_c[c]["total_cost"]),
        }
    out.append(
        Claim(
            id="task_optimal_lowest_cost_mc",
            text=(
                "the task-optimal controller has the lowest Monte Carlo Sim 7 cost in every "
                "engine (common random numbers; paired differences with standard errors; a "
                "guarantee in expectation)"
            ),
            kind="check",
            holds=bool(holds),
            values=values,
        )
    )
    return out


# --------------------------------------------------------------------------- science
def _notes(config: Config, names, metrics, exact) -> str:
    T = arm.task_steps(config)[0]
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
        ratios = ", ".join(f"{c} {by_c[c]['endpoint_var_over_joint_var_sum']:.3g}" for c in names)
        lines.append(f"{e}: end-effector variance / sum of joint variances at the targets: "
                     f"{ratios}.")
    return "\n".join(lines)


def _paired_differences(metrics: dict, costs: dict, names: Sequence[str]) -> None:
    """Add each controller's paired cost difference to ``task_optimal`` (and its SE)."""
    for e, by_c in metrics.items():
        for c in names:
            d = costs[e][c] - costs[e]["task_optimal"]
            by_c[c]["total_cost_minus_task_optimal"] = float(d.mean())
            by_c[c]["total_cost_minus_task_optimal_sem"] = float(
                d.std(ddof=1) / math.sqrt(d.size)
            )


def science(config: Config, ctx: Context) -> Outcome:
    """Sim 8 (see the module docstring): one piece per controller, one noise seed for all."""
    names = list(config.controllers)
    noise_seed = ctx.seed_for("noise")
    pieces = [Piece(c, _piece_controller, (config, c, noise_seed, ctx.engine)) for c in names]
    out = ctx.run_pieces(pieces)
    metrics = {e: {c: out[c]["metrics"][e] for c in names} for e in ctx.engines}
    costs = {e: {c: out[c]["costs"][e] for c in names} for e in ctx.engines}
    exact = {c: out[c]["exact_cost"] for c in names}
    if "task_optimal" in names:
        _paired_differences(metrics, costs, names)
    for e in ctx.engines:
        for c in names:
            if out[c]["own_cost"] is not None:
                metrics[e][c]["own_task_expected_cost"] = out[c]["own_cost"]
    T, _ = arm.task_steps(config)
    data = {
        "time_ms": 10.0 * np.arange(1, T + 1),
        "target_ms": np.asarray(config.target_ms, dtype=float),
        "controllers": np.array(names),
    }
    for c in names:
        data.update(out[c]["data"])
        for e in ctx.engines:
            data[f"{e}_{c}_cost_trials"] = costs[e][c]
    return Outcome(expected_cost=exact, metrics=metrics, data=data,
                   notes=_notes(config, names, metrics, exact))


SPEC = SimSpec(
    name="sim8",
    weight=3,
    title="Telescopic arm: tracking the optimum's mean trajectory",
    description=(
        "Telescopic arm (M = 2): tracking the Sim 7 optimum's mean trajectory at four levels "
        "costs more than the task-optimal controller"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    paper=tuple(
        PaperRow(
            quantity=f"expected Sim 7 cost, {LABELS[c]} (exact, linear model)",
            paper="lowest" if c == "task_optimal" else "above the task-optimal controller's",
            key=rf"^{c}\.total_cost_exact$",
            source="notes, section 3, Sim 8 (a figure of the main text, no numbers)",
        )
        for c in CONTROLLERS
    ) + tuple(
        PaperRow(
            quantity=f"end-effector variance / sum of joint variances at the targets, {LABELS[c]}",
            paper=("at most 1/2 x the open loop's (prediction)" if c == "task_optimal"
                   else "competitor (not in the notes)"),
            key=rf"^{c}\.endpoint_var_over_joint_var_sum$",
            source="notes, section 3, Sims 7-8; competitor of this package",
        )
        for c in CONTROLLERS
    ),
)
run = SPEC.run
