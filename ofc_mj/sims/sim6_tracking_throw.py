r"""Sim 6: a trajectory-tracking controller for Sim 5's throw, judged by Sim 5's cost.

Notes, section 3, Sim 6: the average trajectory of Sim 5's task-optimal
controller is turned into a desired trajectory, its average hand positions at
10 points equally spaced in time, which are the spatial targets of a tracking
task (through the constant-1 state: ``Q_t = D_t' D_t / (P + 2)`` with
``D_t = [-I_pos, ..., p^*(t)]``, notes section 2), with no stopping term.  Its
optimal feedback controller is computed with the same solver
(:func:`ofc_mj.solve`).  Both controllers are then run, by Monte Carlo, on Sim
5's problem (same plant, noise, delay, initial-state spread) and scored by Sim
5's full cost

.. math::  J = \sum_{t=1}^{T} x_t' Q^{(5)}_t x_t + \sum_{t=1}^{T-1} u_t' R u_t ,

with Sim 5's ``Q`` and ``R`` on every trajectory.  Theory: the task-optimal
controller minimises the expected ``J`` over the controllers of this
filter/feedback form (the solver's mutually optimal ``K``, ``L``), so the
tracking controller's ``J`` is higher; the difference is what tracking costs
the task.  That is a guarantee of the mathematics, kept as a ``check``
(``optimal_lower_task_cost``), not evidence.

The tracking controller is the competitor: the notes' rival hypothesis (plan
the throw as a desired hand trajectory, then track it) in its optimal form, on
the same body, noise, delay, effort and start, going through the optimal
controller's own mean positions.  What the theory predicts, and the tracker
could equally have met, is how the two throws land; both predictions are
computed alike for both controllers (``competitor_holds``):

* ``landing_sd_below_start_spread``: landing sd < the start spread
  ``sqrt(tr S_1) = sqrt(2) 0.04 m`` (:func:`~ofc_mj.sims.throw.start_spread`).
  Threshold argued from the mechanics: a start offset at rest persists in the
  hand unless a force removes it and reaches the landing point whole, so a
  controller that does not correct the start error in the task's direction
  cannot land with less spread; the theory says the task-relevant error is
  the one corrected.  (The notes' numbers at paper size: about 38 mm for the
  optimal controller, 100 mm for the tracker.)
* ``landing_bias_below_landing_sd``: the distance of the mean landing point
  from the target (``ball_landing_bias_m``; ``ball_landing_short_m`` is its
  component along the throw, positive when short) < the landing sd.  Threshold:
  the natural scale of the same throws, the systematic error below the
  trial-to-trial one.  The theory's mean throw trades accuracy only against
  the effort of the mean movement; the tracker's mean throw follows positions,
  not the release velocity that sets the landing, and falls short.

Readings taken here (parameters of :class:`Config` where a user could want another):

* Task geometry, noise, delay, time grid: Sim 5's (:class:`ofc_mj.sims.throw.ThrowTask`),
  built by :func:`ofc_mj.sims.throw.build` with the tracking constraints and no
  stopping term, so both problems share the state layout, dynamics, noise and
  ``R`` (checked before use: :func:`check_same_layout`) and Sim 5's ``Q``
  applies to the tracking controller's trajectories unchanged.
* "Average trajectory": the exact mean path of Sim 5's controller in the linear
  model, ``Solution.x_mean`` (noise-free mean, no Monte Carlo error).
* "10 points equally spaced in time": steps ``k T / 10``, ``k = 1..10``
  (90, 180, ..., 900 ms; the start is fixed by ``x_1``); ``n_points`` is a parameter.
* Task-error scale ``1 / (P + 2)`` with ``P = 10`` (reading R9; kept without the
  stopping term, as :mod:`ofc_mj.tasks` does); effort ``R = r / T`` as Sim 5.
* Targets are the mean positions themselves (``target_iterations = 0``, the
  literal reading).  The tracking controller's own mean path then misses them
  somewhat (finite weights against effort).  ``target_iterations = k`` applies
  ``k`` rounds of the adjustment of the notes' section 4 (time-matched: each
  target moves by the vector from the tracking mean at that step to the desired
  point), for a mean path closer to Sim 5's.  The tracker is
  :func:`ofc_mj.sims.throw.tracker` (:func:`ofc_mj.sims.competitors.fit_tracking`),
  the same construction Sim 5 tests its predictions against.
* Monte Carlo with common random numbers: both controllers see the very same
  noise draws (initial states, motor and sensory noise), in each engine, so
  the standard error of the cost *difference* is that of the paired
  differences, far below the standard errors of the two costs.  The exact
  expected costs of both controllers under Sim 5's cost (moment propagation,
  :func:`ofc_mj.evaluate.evaluate`) are reported beside them as ``expected_cost``
  and in the engine-independent metrics group ``exact``
  (``expected_cost_optimal``, ``expected_cost_tracking``).
* Metrics (per engine): ``total_cost_*`` (mean ``J``), ``task_error_*`` (mean of
  the ``x'Qx`` part), ``effort_*`` (mean of ``sum_t u_t'R u_t``, the effort term
  of ``J``; ``effort_sum_u2_*`` is ``sum_t |u_t|^2``), ``feedback_effort_*``
  (``sum_t tr(R Cov u_t)``: the effort of corrections, what is left after the
  mean control; ``feedback_effort_share_first_third_*``: the share of it in
  ``u_1 .. u_{T/3}``, the first 300 ms), ``effort_before_release_*`` /
  ``effort_after_release_*`` (``u_t`` with ``t < r`` and ``t >= r``);
  ``ball_landing_std_m_*`` and the other throw metrics as Sim 5 (MuJoCo: the
  ball flies in MuJoCo); positional variance
  ``tr Cov(p_t)`` of the hand per step, its mean over the movement before the
  release (``positional_variance_before_release_m2_*``: variance the task does
  not ask to remove) and at the release.

The figures are :mod:`ofc_mj.sims.sim6_tracking_throw_plot`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ofc_mj import blas, tasks, validation
from ofc_mj.controller import solve
from ofc_mj.evaluate import evaluate
from ofc_mj.problem import Problem
from ofc_mj.scene import (
    TRACK,
    Marker,
    Scene,
    check_trials,
    mujoco_states,
    point3,
    throw_markers,
    throw_qpos,
)
from ofc_mj.sims import throw
from ofc_mj.sims.base import ENGINES, Claim
from ofc_mj.sims.common import finite_or_raise, plant_states, run_engines
from ofc_mj.sims.competitors import check_same_layout, tracking_steps
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec
from ofc_mj.sims.sim6_tracking_throw_plot import CONTROLLERS, plot

__all__ = [
    "CONTROLLERS",
    "SPEC",
    "Config",
    "check_same_layout",
    "claims",
    "plot",
    "run",
    "science",
    "tracking_steps",
]



@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 6 configuration.

    Args:
      n_trials: Monte Carlo trials per controller and engine, common random
        numbers (the notes give none: 1,000).
      n_points: tracking targets, equally spaced in time.
      task: Sim 5's task (:class:`ofc_mj.sims.throw.ThrowTask`).
      target_iterations: rounds of the section-4 target adjustment (0: literal).
      n_plot: paths kept per controller and engine for the figures.
    """

    n_trials: int = 1000
    n_points: int = 10
    task: throw.ThrowTask = throw.ThrowTask()
    target_iterations: int = 0
    n_plot: int = 20

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("n_points", self.n_points, low=1)
        validation.integer("target_iterations", self.target_iterations, low=0)
        validation.integer("n_plot", self.n_plot, low=1)
        validation.instance("task", self.task, throw.ThrowTask, "a ThrowTask")
        if self.n_points > self.task.T:
            raise ValueError(
                f"n_points must be at most T = {self.task.T} (one per step), got {self.n_points}"
            )

    @classmethod
    def quick(cls) -> Config:
        """A size for smoke runs (seconds)."""
        return cls(n_trials=200, n_plot=10)


# --------------------------------------------------------------------------- metrics
def _split_cost(problem: Problem, traj) -> tuple[np.ndarray, np.ndarray]:
    """Per trial (task error, effort) of the cost of ``problem``, (N,) each."""
    x, u = traj.x, traj.u
    err = np.zeros(x.shape[0])
    for t in np.nonzero(np.any(problem.Q != 0, axis=(1, 2)))[0]:
        err += np.einsum("ni,ij,nj->n", x[:, t], problem.Q[t], x[:, t])
    eff = np.einsum("nti,tij,ntj->n", u, problem.R, u)
    return err, eff


def controller_data(tp5: tasks.TaskProblem, task: throw.ThrowTask, traj, engine: str, *,
                    perm: np.ndarray, n_plot: int) -> tuple[dict, dict]:
    """(metrics, data) of one controller's trajectories on Sim 5's problem."""
    prob = tp5.problem
    m, d = throw.throw_data(tp5, task, traj, engine, perm=perm, n_plot=n_plot)
    err, eff = _split_cost(prob, traj)
    r = task.release_step
    third = task.T // 3  # u_1 .. u_{T/3}: the first 300 ms
    u = np.asarray(traj.u)
    per_step = np.einsum("nti,tij,ntj->nt", u, prob.R, u)  # u_t'R u_t, (N, T-1)
    du = u - u.mean(axis=0)
    feedback = np.einsum("nti,tij,ntj->t", du, prob.R, du) / (u.shape[0] - 1)
    pos = plant_states(tp5, traj)[..., tp5.plant.position_index]
    var = pos.var(axis=0, ddof=1).sum(axis=-1)  # tr Cov(p_t), (T,)
    m.update(
        total_cost=float(traj.cost.mean()),
        total_cost_sem=float(traj.cost.std(ddof=1) / math.sqrt(traj.cost.size)),
        task_error=float(err.mean()),
        effort=float(eff.mean()),
        effort_sum_u2=float(np.sum(u**2, axis=(1, 2)).mean()),
        feedback_effort=float(feedback.sum()),
        effort_before_release=float(per_step[:, : r - 1].sum(axis=1).mean()),
        effort_after_release=float(per_step[:, r - 1 :].sum(axis=1).mean()),
        positional_variance_before_release_m2=float(var[: r - 1].mean()),
        positional_variance_at_release_m2=float(var[r - 1]),
        positional_variance_mean_m2=float(var.mean()),
        feedback_effort_share_first_third=float(feedback[:third].sum() / feedback.sum())
        if feedback.sum() > 0 else 0.0,
    )
    finite_or_raise("sim6 costs", [m["total_cost"], m["effort"], m["task_error"]])
    d.update(var_profile=var, effort_profile=per_step.mean(axis=0), feedback_profile=feedback)
    d.pop("landing_shuffled")
    return m, d


def _engine_metrics(tp5, task, trajs, engine: str, *, perm, n_plot: int, data: dict) -> dict:
    """One engine's metrics of both controllers (keys ``<name>_<controller>``), and
    their paired cost difference; the controllers' arrays go into ``data``."""
    me = {}
    for c in CONTROLLERS:
        mc, dc = controller_data(tp5, task, trajs[c][engine], engine, perm=perm, n_plot=n_plot)
        me.update({f"{k}_{c}": v for k, v in mc.items()})
        data.update({f"{engine}_{c}_{k}": v for k, v in dc.items()})
    diff = trajs["tracking"][engine].cost - trajs["optimal"][engine].cost
    me["total_cost_difference"] = float(diff.mean())
    me["total_cost_difference_sem"] = float(diff.std(ddof=1) / math.sqrt(diff.size))
    dev = data[f"{engine}_tracking_mean_path"] - data[f"{engine}_optimal_mean_path"]
    me["mean_path_max_deviation_m"] = float(np.linalg.norm(dev, axis=1).max())
    return me


# --------------------------------------------------------------------------- science
def science(config: Config, ctx: Context) -> Outcome:
    """Build and solve both controllers, run them with common random numbers, score by Sim 5."""
    task = config.task
    with blas.one_thread():
        tp5 = throw.build(task)
        sol5 = solve(tp5.problem)
        tr = throw.tracker(tp5, sol5, n_points=config.n_points,
                           iterations=config.target_iterations)
        steps, desired, targets = tr.steps, tr.desired, tr.targets
        check_same_layout(tp5, tr.task_problem)
        sol6 = tr.solution
        exact = {"optimal": evaluate(tp5.problem, sol5.L, sol5.K),
                 "tracking": evaluate(tp5.problem, sol6.L, sol6.K)}
        sols = {"optimal": sol5, "tracking": sol6}
        # the same seed and the same problem dimensions: the same noise draws (CRN)
        trajs = {
            c: run_engines(tp5, sols[c], n_trials=config.n_trials, seed=ctx.seed,
                           engine=ctx.engine)
            for c in CONTROLLERS
        }
        perm = throw.permutation(ctx.seed, config.n_trials)
        metrics, data = {}, {}
        for e in ctx.engines:
            metrics[e] = _engine_metrics(tp5, task, trajs, e, perm=perm,
                                         n_plot=config.n_plot, data=data)
    metrics["exact"] = {f"expected_cost_{c}": float(ev.cost) for c, ev in exact.items()}
    for c, ev in exact.items():  # the linear model's exact landing statistics
        metrics["exact"].update(
            {f"{k}_{c}": v for k, v in throw.exact_landing(tp5, task, ev).items()})
    pos = tp5.plant.position_index
    data.update(
        time_ms=1000.0 * task.setting.dt * np.arange(1, task.T + 1),
        target_steps=steps,
        desired=desired,
        targets=targets,
        release_step=np.array(task.release_step),
        start=np.array(task.start),
        release_target=np.array(task.release_target),
        ball_target=np.array(task.ball_target),
        **{f"exact_{c}_var_profile": np.trace(ev.x_cov[:, pos][:, :, pos], axis1=1, axis2=2)
           for c, ev in exact.items()},
    )
    expected_cost = {
        "optimal": float(sol5.cost),
        "tracking": float(exact["tracking"].cost),
        "tracking_own_task": float(sol6.cost),
    }
    e0 = ctx.engines[0]
    notes = _notes(config, steps, e0, metrics[e0], metrics["exact"])
    return Outcome(expected_cost=expected_cost, metrics=metrics, data=data, notes=notes)


def _cost_check(metrics: dict, engines: list[str]) -> Claim:
    values = {}
    for e in engines:
        me = metrics[e]
        sem = me["total_cost_difference_sem"]
        values[e] = {
            "total_cost_optimal": me["total_cost_optimal"],
            "total_cost_tracking": me["total_cost_tracking"],
            "difference": me["total_cost_difference"],
            "difference_sem_paired": sem,
            "difference_in_sem": me["total_cost_difference"] / sem if sem > 0 else math.inf,
        }
    values["exact_expected_cost"] = {c: metrics["exact"][f"expected_cost_{c}"]
                                     for c in CONTROLLERS}
    holds = all(metrics[e]["total_cost_optimal"] < metrics[e]["total_cost_tracking"]
                for e in engines)
    return Claim(
        id="optimal_lower_task_cost",
        text="Under Sim 5's full cost (task error + effort) the task-optimal controller "
        "costs less than the controller that tracks its own average trajectory "
        "(Monte Carlo, common random numbers).",
        holds=bool(holds),
        values=values,
        kind="check",
    )


def _landing_prediction(metrics: dict, engines: list[str], *, claim_id: str, text: str,
                        keys: tuple[str, ...], holds, extra: dict) -> Claim:
    """A prediction on the landing statistics ``keys`` of each controller (per engine,
    with the exact values beside them), computed alike for the optimal controller
    and its competitor (``holds(values of one controller in one engine)``)."""
    def values(c):
        out = {e: {k: metrics[e][f"{k}_{c}"] for k in keys} for e in engines}
        exact = {k: metrics["exact"][f"{k}_{c}"] for k in keys
                 if f"{k}_{c}" in metrics.get("exact", {})}
        return {**extra, **out, "exact": exact}

    def verdict(c):
        return all(holds(values(c)[e]) for e in engines)

    return Claim(id=claim_id, text=text, holds=verdict("optimal"), values=values("optimal"),
                 kind="prediction", competitor="tracking",
                 competitor_values=values("tracking"), competitor_holds=verdict("tracking"))


def claims(metrics: dict, *, config: dict, expected_cost: dict) -> list[Claim]:
    """The claims, from the saved metrics and config (plain data): the landing sd and
    the landing bias, predictions tested against the tracking controller; the lower
    Sim 5 cost of the task-optimal controller, a check (a guarantee)."""
    engines = [e for e in ENGINES if e in metrics]
    spread = throw.start_spread(config["task"]["start_std"])
    sd = _landing_prediction(
        metrics, engines, claim_id="landing_sd_below_start_spread",
        text="The ball's landing error is corrected, not passed on: landing sd < the start "
        f"spread sqrt(tr S1) = {spread:.4f} m, which a controller that does not correct the "
        "start error cannot get below.",
        keys=("ball_landing_std_m", "release_position_std_m", "release_velocity_std_m_s"),
        holds=lambda v: v["ball_landing_std_m"] < spread, extra={"threshold_m": spread},
    )
    bias = _landing_prediction(
        metrics, engines, claim_id="landing_bias_below_landing_sd",
        text="The mean throw hits the target within the throws' scatter: landing bias "
        "(distance of the mean landing point from the target) < landing sd.",
        keys=("ball_landing_bias_m", "ball_landing_short_m", "ball_landing_std_m"),
        holds=lambda v: v["ball_landing_bias_m"] < v["ball_landing_std_m"], extra={},
    )
    return [_cost_check(metrics, engines), sd, bias]


def _notes(config: Config, steps, e0: str, m0: dict, exact: dict) -> str:
    var_o = m0["positional_variance_before_release_m2_optimal"]
    var_t = m0["positional_variance_before_release_m2_tracking"]
    return (
        f"Readings: targets = Sim 5's exact mean hand positions at steps {steps.tolist()} "
        f"(P = {config.n_points}, w = 1/{config.n_points + 2}), no stopping term, "
        f"{config.target_iterations} target-adjustment rounds; both controllers scored by "
        f"Sim 5's Q and R on the same noise draws ({config.n_trials} trials). {e0}: Sim 5 cost "
        f"optimal {m0['total_cost_optimal']:.5f} vs tracking {m0['total_cost_tracking']:.5f} "
        f"(difference {m0['total_cost_difference']:.5f} +- {m0['total_cost_difference_sem']:.5f}"
        f" paired SE; exact {exact['expected_cost_optimal']:.5f} vs "
        f"{exact['expected_cost_tracking']:.5f}); "
        f"landing std {100 * m0['ball_landing_std_m_optimal']:.2f} vs "
        f"{100 * m0['ball_landing_std_m_tracking']:.2f} cm, landing bias "
        f"{100 * m0['ball_landing_bias_m_optimal']:.2f} vs "
        f"{100 * m0['ball_landing_bias_m_tracking']:.2f} cm (short along the throw "
        f"{100 * m0['ball_landing_short_m_optimal']:.2f} vs "
        f"{100 * m0['ball_landing_short_m_tracking']:.2f} cm); effort (sum u'Ru) "
        f"{m0['effort_optimal']:.5f} vs {m0['effort_tracking']:.5f}, of it feedback "
        f"{m0['feedback_effort_optimal']:.5f} vs {m0['feedback_effort_tracking']:.5f} "
        f"({100 * m0['feedback_effort_share_first_third_optimal']:.0f}% vs "
        f"{100 * m0['feedback_effort_share_first_third_tracking']:.0f}% in the first third); "
        f"mean positional variance before release {1e4 * var_o:.2f} vs {1e4 * var_t:.2f} cm^2."
    )


def scene(config, *, seed, n_trials: int) -> Scene:
    """The trajectory-tracking controller (Sim 5's mean hand path as targets) throwing."""
    n_trials = check_trials(n_trials)
    task = config.task
    tp5 = throw.build(task)
    tr = throw.tracker(tp5, solve(tp5.problem), n_points=config.n_points,
                       iterations=config.target_iterations)
    tp = tr.task_problem
    xp = mujoco_states(tp, n_trials=n_trials, seed=seed)
    markers = throw_markers(task) + [
        Marker("sphere", point3(p), 0.008, TRACK, label="desired path" if j == 0 else "")
        for j, p in enumerate(tr.desired)
    ]
    return Scene(plant=tp.plant, qpos=throw_qpos(tp, task, xp), markers=tuple(markers),
                 title=f"Sim 6: tracking Sim 5's mean path, {n_trials} trials")


SPEC = SimSpec(
    name="sim6",
    title="Tracking Sim 5's mean throw vs the task-optimal controller",
    description="tracking Sim 5's mean throw (10 points) vs the task-optimal controller, "
    "Sim 5 cost",
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
    paper=tuple(
        PaperRow(
            quantity=f"Sim 5 cost (task error + effort), {c} controller (Monte Carlo)",
            paper="lower than the tracking controller's" if c == "optimal"
            else "above the task-optimal controller's",
            key=rf"^total_cost_{c}$",
            source="notes, section 3, Sim 6 (no numbers)",
        )
        for c in CONTROLLERS
    ),
)
run = SPEC.run
