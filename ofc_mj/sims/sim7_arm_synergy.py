r"""Sim 7: the telescopic arm's 4-target task; end-effector variance versus joint variance.

Notes, section 3, Sim 7 and Figure 1.  ``M`` 1 kg point masses slide on a
vertical pole under gravity; the joint "angles" are the actuator lengths
:math:`X_1, \dots, X_M` and the end-effector is at :math:`e = X_1 + \dots + X_M`
(``Plant.endpoint @ x``).  Starting at rest at the actuators' rest lengths,
:math:`P = 0.3 M` m, the end-effector has to pass through targets at 250, 500,
750 and 1000 ms, with no stopping requirement.  For each ``M`` the task-optimal
controller is computed and run; the simulation compares the end-effector
variance :math:`\operatorname{Var}(e_t)` with the sum of the joint variances
:math:`\sum_i \operatorname{Var}(X_{i,t})` at the target times.  Since

.. math::  \operatorname{Var}(e) = \sum_i \operatorname{Var}(X_i)
           + 2 \sum_{i<j} \operatorname{Cov}(X_i, X_j),

the end-effector variance is below the joint-variance sum exactly when the
joints covary negatively (a synergy); for ``M = 1`` the two are equal.

Model (common settings of Sims 7-10, ``common.ARM``): first-order filters
(40 ms), no extra sensory delay, ``sigma_u = 0.5`` multiplicative noise on each
actuator's whole control signal (holding force included, independent per
actuator), ``sigma_s = 0.5`` on the fed-back length, velocity and force of every
actuator (the arm's default sensors), ``r = 0.00002``, ``dt = 10`` ms.  Gravity
enters through the constant-1 state of ``tasks.build(encoding="constant")``.

Readings taken:

* Targets (reading R12): printed ``(P+0.3; P+0.3; P-0.3; P)`` m; the literal
  reading, with the repeated target ``P + 0.3`` at 250 and 500 ms, is the
  default ``Config.target_offsets_m = (0.3, 0.3, -0.3, 0.0)`` (offsets from
  ``P``); another list is a parameter.
* Time (reading R5): step = msec / 10, so the targets are at steps 25, 50, 75,
  100 and the horizon is ``T = 100`` states (``x_1`` the initial state, 99
  controls).  Figures put step ``k`` at ``10 k`` ms.
* Task-error scale (reading R9): ``Q_t = D_t' D_t / (P + 2)`` with ``P = 4``
  positional constraints (the four targets) and no stopping terms, so every
  target has weight ``1/6``; ``R = r / T I`` with ``T = 100``.
* Variances are Monte Carlo sample variances (``ddof = 1``) over trials of the
  plant state (``common.plant_states``), in each engine, with common random
  numbers between the engines.  For the linear engine the exact values (the
  moments of :func:`ofc_mj.evaluate.evaluate`) are reported beside them (keys ending in
  ``_exact``).
* The paper gives no trial count: the default is 1,000 trials per ``M``.

Metrics, per engine and per ``M`` (``metrics[engine]["M=3"]``):
``endpoint_var_at_targets_m2`` (mean over the target times of
:math:`\operatorname{Var}(e_t)`), ``joint_var_sum_m2`` (mean over the same times
of :math:`\sum_i \operatorname{Var}(X_{i,t})`), their ratio
``endpoint_var_over_joint_var_sum``, the per-target values, the mean
end-effector position at the targets, and ``joint_cov_at_targets_m2``: the
(M, M) joint covariance matrix at each target time (a list of 4 matrices).
Each ``M`` is one executor piece (``ctx.run_pieces``), named ``"M=<M>"``, with
its own seed ``ctx.seed_for("M", M)`` (:func:`ofc_mj.executors.piece_seed`).

Competitors and predictions (:mod:`ofc_mj.sims.synergy`, shared with Sim 8).  The
plain synergy (ratio below 1) is met by the arm's mechanics alone: the open loop
(the optimal mean controls replayed without feedback) and the tracker of the
optimal mean forces give exact ratios 0.91 and 0.89 at ``M = 2``, 0.75 and 0.75
at ``M = 4``, against 0.021 and 0.016 for the optimal controller.  So for every
``M`` the same statistic is computed for the competitors of
:data:`ofc_mj.sims.arm.COMPETITORS` (``Config.competitors``): optimal trackers of the
optimal mean path with a target at every step on the end-effector, the joint
lengths or the actuator forces (the notes' rival, "plan a trajectory, then
track it", as Sim 8 builds it: :func:`ofc_mj.sims.arm.build_controller`) and the
open loop.  Every competitor of an ``M`` runs on that ``M``'s task problem with the
optimal controller's seed (common random numbers), in both engines.  The claims:

* ``synergy_M<M>``: ratio below 1; competitor the open loop, which satisfies it
  too: no evidence, reported as such.
* ``synergy_beyond_mechanics_vs_<competitor>``: for every ``M >= 2`` the ratio is at
  most ``synergy.MECHANICS_FACTOR = 1/2`` times the open loop's (the mechanics'),
  for the optimal controller and for the competitor; the threshold is argued
  in :mod:`ofc_mj.sims.synergy` (a tracker of joints or forces corrects every
  coordinate, keeping the mechanics' ratio; 1/2 is beyond Monte Carlo reach of 1).
* ``synergy_falls_with_M``: the log-log slope of the ratio on ``M`` (``M >= 2``) is
  negative; competitor the open loop (the mechanics' ratio falls with ``M`` too).

Per-competitor metrics: ``metrics[engine]["M=3"]["competitors"][name]`` with the
same three keys (and ``_exact`` for the linear engine); data arrays
``<engine>_M<M>_<name>_endpoint_var`` and ``..._joint_var_sum``.  ``M = 1`` has no
competitors (no redundancy: the ratio is 1 for every controller).

The task, its checks and the statistics are shared with Sim 8 (:mod:`ofc_mj.sims.arm`);
``build_task`` is re-exported here.

:func:`ofc_mj.evaluate.evaluate` is the exact mean, covariance and expected cost of any
fixed linear controller ``(L, K)`` on a problem (it need not be optimal for that
problem's ``Q``); Sim 8 uses it to evaluate tracking controllers under this
task's cost.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from ofc_mj import validation
from ofc_mj.evaluate import evaluate
from ofc_mj.executors import Piece
from ofc_mj.scene import Scene, arm_scene, check_trials, mujoco_qpos
from ofc_mj.sims import arm, common, synergy
from ofc_mj.sims.arm import build_task
from ofc_mj.sims.base import Claim
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec
from ofc_mj.sims.sim7_arm_synergy_plot import plot

__all__ = ["SPEC", "Config", "build_task", "claims", "plot", "run", "science"]


def _sizes(name: str, values: Any) -> tuple[int, ...]:
    """A tuple of arm sizes (integers in 1..MAX_M)."""
    validation.instance(name, values, (tuple, list), "a tuple of integers")
    return tuple(arm.check_M(f"{name}[{i}]", M) for i, M in enumerate(values))


def _competitors(values: Any) -> tuple[str, ...]:
    """A tuple of competitor names of ``arm.COMPETITORS``, without repeats."""
    validation.instance("competitors", values, (tuple, list), "a tuple of competitor names")
    names = tuple(validation.choice(f"competitors[{i}]", c, arm.COMPETITORS)
                  for i, c in enumerate(values))
    if len(set(names)) != len(names):
        raise ValueError(f"competitors must be without repeats, got {names}")
    return names


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 7 parameters (paper defaults; see the module docstring for the readings).

    Attributes:
      Ms: the arm sizes (number of point masses), one piece each.
      target_offsets_m: the targets relative to the initial end-effector height
        ``P = 0.3 M`` (reading R12: the literal ``(+0.3, +0.3, -0.3, 0)``).
      target_ms: the target times (msec).
      horizon_ms: the task length (msec); ``T = horizon_ms / 10`` states.
      n_trials: Monte Carlo trials per ``M`` (the paper gives none; >= 2).
      sigma_u, sigma_s, r: noise and effort weight (``common.ARM``).
      corr_Ms: the arm sizes whose joint correlation matrices are drawn.
      competitors: the competing controllers run for every ``M >= 2`` (a subset of
        :data:`ofc_mj.sims.arm.COMPETITORS`; the open loop gives the mechanics' ratio).
    """

    Ms: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    target_offsets_m: tuple[float, ...] = arm.TARGET_OFFSETS_M
    target_ms: tuple[float, ...] = arm.TARGET_MS
    horizon_ms: float = arm.HORIZON_MS
    n_trials: int = 1000
    sigma_u: float = common.ARM.sigma_u
    sigma_s: float = common.ARM.sigma_s
    r: float = common.ARM.r
    corr_Ms: tuple[int, ...] = (2, 6)
    competitors: tuple[str, ...] = arm.COMPETITORS

    def __post_init__(self):
        for name, value in arm.check_task_fields(self).items():
            object.__setattr__(self, name, value)
        Ms = _sizes("Ms", self.Ms)
        if not Ms or len(set(Ms)) != len(Ms):
            raise ValueError(f"Ms must be non-empty without repeats, got {Ms}")
        object.__setattr__(self, "Ms", Ms)
        object.__setattr__(self, "corr_Ms", _sizes("corr_Ms", self.corr_Ms))
        object.__setattr__(self, "competitors", _competitors(self.competitors))

    @classmethod
    def quick(cls) -> Config:
        """Small size for tests and ``--quick`` (about 8 s for both engines).

        Two competitors instead of four (the open loop, whose ratio is the
        mechanics', and the tracker of the joints, the rival this prediction can
        refute), to keep the quick run within a few seconds of the optimal
        controller's alone; Sim 8's quick run has all four at ``M = 2``.
        """
        return cls(n_trials=200, competitors=("track_joints", "open_loop"))


# --------------------------------------------------------------------------- statistics
def _metrics(stats: dict, targets: np.ndarray) -> dict:
    ev = float(stats["endpoint_var_targets"].mean())
    jv = float(stats["joint_var_sum_targets"].mean())
    out = {
        "endpoint_var_at_targets_m2": ev,
        "joint_var_sum_m2": jv,
        "endpoint_var_over_joint_var_sum": ev / jv,
        "endpoint_var_per_target_m2": stats["endpoint_var_targets"],
        "joint_var_sum_per_target_m2": stats["joint_var_sum_targets"],
        "endpoint_mean_at_targets_m": stats["endpoint_mean_targets"],
        "target_m": targets,
        "joint_cov_at_targets_m2": stats["joint_cov"],
    }
    common.finite_or_raise("sim7 variances", [ev, jv])
    return out


def _exact_metrics(tp, sol, steps: Sequence[int]) -> dict:
    """The linear model's exact variances at the targets (keys ending in ``_exact``)."""
    ex = arm.exact_statistics(tp, evaluate(tp.problem, sol.L, sol.K), steps)
    ev, jv = float(ex["endpoint_var_targets"].mean()), float(ex["joint_var_sum_targets"].mean())
    return {
        "endpoint_var_at_targets_m2_exact": ev,
        "joint_var_sum_m2_exact": jv,
        "endpoint_var_over_joint_var_sum_exact": ev / jv,
    }


# --------------------------------------------------------------------------- pieces
def _piece_M(config: Config, M: int, seed: int, engine: str) -> dict:
    """One arm size: solve, run the engines, statistics (module-level: picklable)."""
    _, steps = arm.task_steps(config)
    tp = build_task(config, M)
    sol = arm.solve_converged(tp.problem, f"sim7 M={M}")
    trajs = common.run_engines(tp, sol, n_trials=config.n_trials, seed=seed, engine=engine)
    targets = arm.target_heights(config, tp.plant)
    metrics, data = {}, {}
    for e, traj in trajs.items():
        stats = arm.arm_statistics(tp, common.plant_states(tp, traj), steps)
        metrics[e] = _metrics(stats, targets)
        for key in ("endpoint_mean", "endpoint_var", "joint_var_sum", "joint_cov"):
            data[f"{e}_M{M}_{key}"] = stats[key]
    if "linear" in metrics:
        metrics["linear"].update(_exact_metrics(tp, sol, steps))
    for e in metrics:
        metrics[e]["competitors"] = {}
    for name in config.competitors if M >= 2 else ():
        _run_competitor(config, name, (tp, sol, M, seed, engine), metrics, data)
    return {"cost": float(sol.cost), "iterations": int(sol.iterations),
            "P": arm.initial_height(tp.plant), "metrics": metrics, "data": data}


def _run_competitor(config: Config, name: str, job: tuple, metrics: dict, data: dict) -> None:
    """One competitor of one ``M``: built from the optimum, run with the optimum's seed."""
    tp, sol, M, seed, engine = job
    _, steps = arm.task_steps(config)
    ctrl, _ = arm.build_controller(name, tp, sol, r=config.r)
    trajs = common.run_engines(tp, ctrl, n_trials=config.n_trials, seed=seed, engine=engine)
    for e, traj in trajs.items():
        stats = arm.arm_statistics(tp, common.plant_states(tp, traj), steps)
        m = synergy.synergy_metrics(stats)
        common.finite_or_raise(f"sim7 {name} variances", list(m.values()))
        if e == "linear":
            ex = arm.exact_statistics(tp, evaluate(tp.problem, ctrl.L, ctrl.K), steps)
            m.update(synergy.exact_synergy_metrics(ex))
        metrics[e]["competitors"][name] = m
        for key in ("endpoint_var", "joint_var_sum"):
            data[f"{e}_M{M}_{name}_{key}"] = stats[key]


# --------------------------------------------------------------------------- claims
def _synergy_values(mm: dict) -> dict:
    cov = np.asarray(mm["joint_cov_at_targets_m2"])
    off = float(np.mean(cov.sum(axis=(1, 2)) - np.trace(cov, axis1=1, axis2=2)))
    return {
        "endpoint_var_at_targets_m2": mm["endpoint_var_at_targets_m2"],
        "joint_var_sum_m2": mm["joint_var_sum_m2"],
        "endpoint_var_over_joint_var_sum": mm["endpoint_var_over_joint_var_sum"],
        "offdiag_cov_sum_m2": off,
    }


def _ratios(metrics: dict, Ms: Sequence[int]) -> dict:
    """``{engine: {"M=<M>": {controller: ratio}}}`` (the optimal and its competitors)."""
    out = {}
    for e, by_M in metrics.items():
        out[e] = {}
        for M in Ms:
            mm = by_M[f"M={M}"]
            rho = {synergy.OPTIMAL: mm["endpoint_var_over_joint_var_sum"]}
            rho.update({c: v["endpoint_var_over_joint_var_sum"]
                        for c, v in mm.get("competitors", {}).items()})
            out[e][f"M={M}"] = rho
    return out


def claims(metrics: dict, *, config: dict, expected_cost: dict) -> list[Claim]:
    """The synergy predictions against the competitors, from the saved metrics (plain data).

    Per ``M >= 2`` the ratio below 1 (against the open loop); for every competitor the
    ratio beyond the mechanics over all ``M >= 2``; the ratio's trend with ``M``.
    """
    multi = [M for M in config["Ms"] if M >= 2]
    ratios = _ratios(metrics, multi)
    out = []
    for M in multi:
        key = f"M={M}"
        one = {e: {key: by_M[key]} for e, by_M in ratios.items()}
        values = {e: _synergy_values(by_M[key]) for e, by_M in metrics.items()}
        out.append(synergy.below_one_claim(f"synergy_M{M}", f"M={M}", one, values))
    where = f"for every M in {multi}" if multi else "M >= 2"
    for c in config.get("competitors", ()):
        out.append(synergy.beyond_mechanics_claim(c, where, ratios))
    out.append(synergy.trend_claim(multi, ratios))
    return out


# --------------------------------------------------------------------------- science
def _notes(Ms: Sequence[int], metrics: dict, config: Config) -> str:
    lines = [
        "Readings: targets P + (" + ", ".join(f"{o:+g}" for o in config.target_offsets_m)
        + f") m at {', '.join(f'{t:g}' for t in config.target_ms)} ms (reading R12, literal), "
        f"P = 0.3 M; T = {arm.task_steps(config)[0]} steps (step = ms/10); no stopping; "
        "Q = D'D/(P+2) with P = "
        f"{len(config.target_ms)} targets; R = r/T; variances are sample variances over "
        f"{config.n_trials} trials at the target times, averaged over the targets.",
        "The paper shows this only as a figure of the main text (not available here); no "
        "numbers to compare.",
    ]
    for e, by_M in metrics.items():
        ev = [by_M[f"M={M}"]["endpoint_var_at_targets_m2"] for M in Ms]
        jv = [by_M[f"M={M}"]["joint_var_sum_m2"] for M in Ms]
        rows = ", ".join(
            f"M={M}: {a:.3g}/{b:.3g} ({a / b:.3f})" for M, a, b in zip(Ms, ev, jv, strict=True)
        )
        lines.append(f"{e}: endpoint var / joint var sum (m^2) [ratio]: {rows}.")
        multi = [(M, a, b) for M, a, b in zip(Ms, ev, jv, strict=True) if M >= 2]
        if len(multi) >= 2:
            (M0, a0, b0), (M1, a1, b1) = multi[0], multi[-1]
            lines.append(
                f"{e}: from M={M0} to M={M1} the joint variance sum changes by a factor "
                f"{b1 / b0:.2f} and the end-effector variance by {a1 / a0:.2f}; the ratio goes "
                f"from {a0 / b0:.3f} to {a1 / b1:.3f}."
            )
        for c in config.competitors:
            rows = ", ".join(
                f"M={M}: {by_M[f'M={M}']['competitors'][c]['endpoint_var_over_joint_var_sum']:.3f}"
                for M in Ms if M >= 2
            )
            lines.append(f"{e}: ratio of the competitor {c}: {rows}.")
    return "\n".join(lines)


def science(config: Config, ctx: Context) -> Outcome:
    """Sim 7 (see the module docstring): one piece per ``M``, seeded ``ctx.seed_for("M", M)``."""
    Ms = list(config.Ms)
    pieces = [
        Piece(f"M={M}", _piece_M, (config, M, ctx.seed_for("M", M), ctx.engine)) for M in Ms
    ]
    out = ctx.run_pieces(pieces)
    metrics = {e: {f"M={M}": out[f"M={M}"]["metrics"][e] for M in Ms} for e in ctx.engines}
    T, _ = arm.task_steps(config)
    data = {
        "Ms": np.array(Ms),
        "time_ms": 10.0 * np.arange(1, T + 1),
        "target_ms": np.asarray(config.target_ms, dtype=float),
        "target_offsets_m": np.asarray(config.target_offsets_m, dtype=float),
        "P_m": np.array([out[f"M={M}"]["P"] for M in Ms]),
    }
    for M in Ms:
        data.update(out[f"M={M}"]["data"])
    return Outcome(
        expected_cost={f"M={M}": out[f"M={M}"]["cost"] for M in Ms},
        metrics=metrics,
        data=data,
        notes=_notes(Ms, metrics, config),
    )


def scene(config, *, seed, n_trials: int) -> Scene:
    """The largest arm of ``config.Ms``, one arm per trial side by side, the target heights."""
    n_trials = check_trials(n_trials)
    M = max(config.Ms)
    tp = arm.build_task(config, M)
    qpos = mujoco_qpos(tp, n_trials=n_trials, seed=seed)
    P = 0.3 * M
    lines = [(P + off, f"{ms:g} ms") for off, ms in
             zip(config.target_offsets_m, config.target_ms, strict=True)]
    return arm_scene(tp, qpos, lines,
                     f"Sim 7: telescopic arm, M = {M}, end-effector targets, {n_trials} trials")


def _paper_rows() -> tuple[PaperRow, ...]:
    """The ratio per M: the optimal controller's, then the open loop's (the mechanics')."""
    rows = []
    for M in Config().Ms:
        if M < 2:
            continue
        rows.append(PaperRow(
            quantity=f"end-effector variance / sum of joint variances at the targets, M = {M}",
            paper="below 1 (a synergy; a figure of the main text, no numbers); prediction "
                  "here: at most 1/2 x the open loop's",
            key=rf"^M={M}\.endpoint_var_over_joint_var_sum$",
            source="notes, section 3, Sim 7",
        ))
        rows.append(PaperRow(
            quantity=f"the same, open loop (the mechanics: mean controls, no feedback), M = {M}",
            paper="competitor (not in the notes)",
            key=rf"^M={M}\.competitors\.open_loop\.endpoint_var_over_joint_var_sum$",
            source="notes, section 3, Sim 7; competitor of this package",
        ))
    return tuple(rows)


SPEC = SimSpec(
    name="sim7",
    weight=7,
    title="Telescopic arm: end-effector versus joint variance",
    description=(
        "Telescopic arm (M = 1..6), 4 targets: end-effector / joint-sum variance ratio of the "
        "optimal controller against open loop and trackers of its mean path (synergy)"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
    paper=_paper_rows(),
)
run = SPEC.run
