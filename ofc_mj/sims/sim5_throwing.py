r"""Sim 5: throwing a ball; release position and velocity covary to hit the target.

Notes, section 3, Sim 5 (with readings R5, R8, R9, R11): a 1 kg 2D point-mass "hand"
with second-order force filters starts from a position drawn around
(1 m, 0.3 m) with a circular 0.04 m standard deviation; it must pass the
release region (0.7 m, 0 m) at 750 ms and throw a ball that, after 500 ms of
constant-velocity flight, must be at the target (2.2 m, 0 m); the hand then
stops (anywhere) at 900 ms.  With ``p``, ``v`` the hand's position and
velocity at the release step ``r`` the ball lands at (reading R11)

.. math::  \ell = p_r + 0.5\,\mathrm{s}\; v_r ,

so the task error is, with ``P = 2`` positional constraints (reading R9),

.. math::  \tfrac14\big(|p_r - p^*_{rel}|^2 + |p_r + 0.5 v_r - p^*_{ball}|^2
           + |w_v v_T|^2 + |w_f f_T|^2\big),

and the effort ``r/T sum_t |u_t|^2`` (``r = 0.002``, ``T = 90``).  The noise,
sensors and delay are the Sims 1-6 setting (:data:`ofc_mj.sims.common.POINT_MASS`).

The claim (main text): the controller does not fix the release point; it lets
``p_r`` vary and corrects the ball's error through the release velocity, so
``p_r`` and ``v_r`` covary and the ball lands more precisely than if they
varied independently (``ball_landing_std_m < ball_landing_std_if_independent_m``).

The competitor (``tracking``): the notes' rival, a controller that plans the
throw and then tracks the plan.  Its strongest form is section 4's optimal
trajectory-tracking controller of this controller's own mean hand path
(:func:`ofc_mj.sims.throw.tracker`, Sim 6's tracking controller: targets on the
mean hand positions at ``tracker_points`` steps equally spaced in time,
``tracker_iterations`` rounds of the target adjustment so that its mean path
matches; the same body, noise, delay, effort and initial state).  It goes where
the optimal controller goes and differs only in *what it corrects*: every
deviation from the path instead of the ball's error, which is what the claims
are about.  Its gains run on this problem with the same noise draws (common
random numbers), and every statistic is computed for it the same way
(``metrics[engine]["tracking"]``).  It tracks positions (the planned trajectory
is a hand path): its mean release point is the optimal one to about a
millimetre, its release velocity is its own (slower), so its mean throw falls
short.  Predictions, each tested for both controllers:

* ``covariation_reduces_ball_error`` (the main text's claim): landing sd below
  the shuffled pairing's.  Threshold 1: the statement itself.  Whether the
  tracker's release position and velocity covary too is what it tells the
  theories apart by (a hand pulled back to the path moves against its
  displacement, which is a covariation of the same sign).
* ``landing_error_below_start_spread``: the RMS landing error (spread and bias,
  about the target) below the start spread ``sqrt(tr S_1) = sqrt(2) 0.04 m``
  (:func:`~ofc_mj.sims.throw.start_spread`).  Threshold argued from the
  mechanics: a start offset at rest persists in the hand unless a force removes
  it and reaches the landing point whole, so a controller that does not correct
  the start error in the task's direction (the open-loop replay of the mean
  controls, for one) cannot land closer than this; the theory predicts that the
  task-relevant error is corrected.

Readings taken here (each is a parameter of :class:`~ofc_mj.sims.throw.ThrowTask`;
the task, the ball and its statistics are :mod:`ofc_mj.sims.throw`, shared with Sim 6):

* Time (reading R5): ``x_1 .. x_T`` with ``x_k`` at ``10 k`` ms, so the movement
  has ``T = 90`` states (900 ms: the stopping step is the last one), the
  release is step ``r = 75`` (750 ms), the effort is ``R = r/90 I``.
* Landing constraint on the hand's state at the release step, ``p_75 + 0.5
  v_75`` (a :func:`ofc_mj.tasks.linear` constraint), not on the ball at a later
  step: the controller's horizon ends at 900 ms as in the notes, so the
  500 ms flight (to 1250 ms) lies beyond it.  The ball of ``throwing_2d`` is
  carried along exactly: ``build(..., release=75)`` keeps it on the hand for
  ``x_1 .. x_75`` (``Plant.attach_ball`` in MuJoCo), then it flies freely.
* Landing point, per engine.  Linear model: ``p_75 + 0.5 v_75`` (the constraint).
  MuJoCo: the ball really flies.  It is free from step 75 (MuJoCo integrates
  it within the closed loop up to 900 ms) and the flight is continued in
  MuJoCo after 900 ms (:func:`~ofc_mj.sims.throw.fly`: a ``mujoco.batch.Batch`` of the final plant
  states stepped with zero control, activations advanced exactly) up to step
  125 = 1250 ms; the landing point is where MuJoCo's ball is then.  With no
  force on the ball, MuJoCo's Euler step keeps ``v`` and adds ``dt v`` to ``p``,
  so this equals ``p + 0.5 v`` to rounding (tested to 1e-9).
* Initial state (reading R8): ``S1`` is ``0.04^2 I`` on the hand's two positions
  only (velocity, force at rest, known); the ball starts on the hand; the delay
  buffer starts at ``H x_1`` and carries its correlation with ``x_1``
  (:mod:`ofc_mj.delay`).  ``xhat_1`` is the mean start (the notes: "sampled
  from"; the controller does not know the sample until it is sensed).
* Feedback: the hand's sensors only (position, velocity, force of the hand;
  the ball's sensors are not fed back, as in the notes).
* Stopping at 900 ms "anywhere": the stopping rows (``w_v v``, ``w_f f``) at
  ``T`` and no positional term there.
* Metrics.  ``ball_landing_std_m = sqrt(tr Cov(l))`` over trials (2x2 sample
  covariance, ``ddof = 1``; per axis ``ball_landing_std_xy_m``);
  ``release_position_std_m = sqrt(tr Cov(p_75))``;
  ``ball_landing_std_if_independent_m``: the same with the release velocities
  paired with the positions of other trials (one permutation of the trials,
  drawn from the run's seed by ``SeedSequence(seed).spawn``, shared by both
  engines), ``l' = p_i + 0.5 v_perm(i)``, recomputed with the formula also for
  MuJoCo; ``ball_landing_std_no_covariation_m = sqrt(tr(Cov p + 0.25 Cov v))``,
  the value the shuffled pairing estimates (without the permutation's
  sampling noise).  Means of the release and landing points in m; the landing
  bias, its shortfall along the throw and the RMS landing error
  (:mod:`ofc_mj.sims.throw`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ofc_mj import blas, validation
from ofc_mj.controller import solve
from ofc_mj.scene import Scene, check_trials, mujoco_states, throw_markers, throw_qpos
from ofc_mj.sims import throw
from ofc_mj.sims.base import ENGINES, Claim
from ofc_mj.sims.common import run_engines
from ofc_mj.sims.competitors import check_same_layout
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec
from ofc_mj.sims.sim5_throwing_plot import plot

# The task and the ball live in ofc_mj.sims.throw (shared with Sim 6); re-exported
# here for the users of the Sim 5 names (ofc_mj.scenes).
from ofc_mj.sims.throw import (
    ThrowTask,
    build,
    fly,
    landing_points,
    load_plant,
    permutation,
    release_states,
    throw_data,
    throw_metrics,
)

__all__ = [
    "CLAIM_KEYS",
    "SPEC",
    "Config",
    "ThrowTask",
    "build",
    "claims",
    "fly",
    "landing_points",
    "load_plant",
    "permutation",
    "plot",
    "release_states",
    "run",
    "science",
    "throw_data",
    "throw_metrics",
]

#: The metrics the covariation claim reports, per engine (and for the competitor).
CLAIM_KEYS = (
    "ball_landing_std_m",
    "ball_landing_std_if_independent_m",
    "ball_landing_std_no_covariation_m",
    "release_position_std_m",
    "release_position_velocity_correlation_xy",
)
#: The metrics the landing-error claim reports, per engine (and for the competitor).
ERROR_KEYS = ("ball_landing_rms_error_m", "ball_landing_std_m", "ball_landing_bias_m")
#: The competitor's name (its metrics: ``metrics[engine][COMPETITOR]``).
COMPETITOR = "tracking"


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 5 configuration.

    Args:
      n_trials: Monte Carlo trials per engine (the notes give none: 1,000).
      task: the :class:`~ofc_mj.sims.throw.ThrowTask`.
      n_plot: hand paths and ball flights kept for the figures.
      tracker_points: the competitor's tracking targets, equally spaced in time
        (Sim 6's 10).
      tracker_iterations: rounds of the competitor's target adjustment (section
        4's construction: 2 bring its mean hand path within about 1 mm of the
        optimal one's points).  The verdicts do not hang on it: between 0 and 10
        rounds the tracker's exact sd ratio real / no covariation stays 0.93-0.94
        and its landing sd 101-113 mm (twice the start spread), while its mean
        throw's shortfall falls from 278 to 61 mm.
    """

    n_trials: int = 1000
    task: ThrowTask = ThrowTask()
    n_plot: int = 40
    tracker_points: int = 10
    tracker_iterations: int = 2

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("n_plot", self.n_plot, low=1)
        validation.instance("task", self.task, ThrowTask, "a ThrowTask")
        validation.integer("tracker_points", self.tracker_points, low=1, high=self.task.T)
        validation.integer("tracker_iterations", self.tracker_iterations, low=0)

    @classmethod
    def quick(cls) -> Config:
        """A size for smoke runs (seconds)."""
        return cls(n_trials=200, n_plot=20)


# --------------------------------------------------------------------------- science
def science(config: Config, ctx: Context) -> Outcome:
    """Solve Sim 5 and its competitor, run both in the engines asked for (common
    random numbers: the same noise draws for both controllers and engines)."""
    task = config.task
    with blas.one_thread():
        tp = build(task)
        sol = solve(tp.problem)
        trajs = run_engines(tp, sol, n_trials=config.n_trials, seed=ctx.seed, engine=ctx.engine)
        tr = throw.tracker(tp, sol, n_points=config.tracker_points,
                           iterations=config.tracker_iterations)
        check_same_layout(tp, tr.task_problem)
        rival = run_engines(tp, tr.solution, n_trials=config.n_trials, seed=ctx.seed,
                            engine=ctx.engine)
        perm = permutation(ctx.seed, config.n_trials)
        metrics, data = {}, {}
        for e in ctx.engines:
            metrics[e], d = throw_data(tp, task, trajs[e], e, perm=perm, n_plot=config.n_plot)
            data.update({f"{e}_{k}": val for k, val in d.items()})
            metrics[e][COMPETITOR], d = _competitor_data(tp, task, rival[e], e, tr, perm=perm,
                                                         n_plot=config.n_plot)
            data.update({f"{e}_{COMPETITOR}_{k}": val for k, val in d.items()})
    data.update(
        time_ms=1000.0 * task.setting.dt * np.arange(1, task.T + 1),
        start=np.array(task.start),
        start_std=np.array(task.start_std),
        release_target=np.array(task.release_target),
        ball_target=np.array(task.ball_target),
        flight_s=np.array(task.flight_s),
        tracking_steps=tr.steps,
        tracking_desired=tr.desired,
    )
    e0 = ctx.engines[0]
    return Outcome(expected_cost=float(sol.cost), metrics=metrics, data=data,
                   notes=_notes(task, e0, metrics[e0]))


def _competitor_data(tp, task: ThrowTask, traj, engine: str, tr, *, perm,
                     n_plot: int) -> tuple[dict, dict]:
    """The competitor's throw metrics (as the optimal controller's) and its landing points."""
    m, d = throw_data(tp, task, traj, engine, perm=perm, n_plot=n_plot)
    m["mean_path_mismatch_m"] = float(tr.mismatch[-1])
    return m, {k: d[k] for k in ("landing", "landing_shuffled", "mean_path")}


def _covariation_claim(metrics: dict, engines: list[str]) -> Claim:
    def holds(of):
        return all(of(e)["ball_landing_std_m"] < of(e)["ball_landing_std_if_independent_m"]
                   for e in engines)

    def optimal(e):
        return metrics[e]

    def rival(e):
        return metrics[e][COMPETITOR]

    return Claim(
        id="covariation_reduces_ball_error",
        text="The covariation of release position and velocity reduces the ball's error: "
        "landing std < landing std with release positions and velocities paired across "
        "trials (their covariation destroyed).",
        holds=holds(optimal),
        values={e: {k: metrics[e][k] for k in CLAIM_KEYS} for e in engines},
        kind="prediction",
        competitor=COMPETITOR,
        competitor_values={e: {k: rival(e)[k] for k in CLAIM_KEYS} for e in engines},
        competitor_holds=holds(rival),
    )


def _error_claim(metrics: dict, engines: list[str], threshold: float) -> Claim:
    def values(of):
        return {e: {k: of(e)[k] for k in ERROR_KEYS} for e in engines}

    def holds(of):
        return all(of(e)["ball_landing_rms_error_m"] < threshold for e in engines)

    def optimal(e):
        return metrics[e]

    def rival(e):
        return metrics[e][COMPETITOR]

    return Claim(
        id="landing_error_below_start_spread",
        text="The task-relevant error is corrected: the ball's RMS landing error (spread and "
        f"bias about the target) < the start spread sqrt(tr S1) = {threshold:.4f} m, which a "
        "controller that does not correct the start error cannot get below.",
        holds=holds(optimal),
        values={"threshold_m": threshold, **values(optimal)},
        kind="prediction",
        competitor=COMPETITOR,
        competitor_values={"threshold_m": threshold, **values(rival)},
        competitor_holds=holds(rival),
    )


def claims(metrics: dict, *, config: dict, expected_cost: float) -> list[Claim]:
    """The predictions, from the saved metrics and config (plain data), each also
    computed for the competitor (``metrics[engine]["tracking"]``)."""
    engines = [e for e in ENGINES if e in metrics]
    threshold = throw.start_spread(config["task"]["start_std"])
    return [_covariation_claim(metrics, engines), _error_claim(metrics, engines, threshold)]


def _notes(task: ThrowTask, e0: str, m0: dict) -> str:
    t = m0[COMPETITOR]
    return (
        f"Readings: T = {task.T} states (x_k at 10k ms), release step {task.release_step}, "
        f"landing p + {task.flight_s:g} v on the hand at release (P = 2, w = 1/4), stopping "
        f"at {task.stop_ms:g} ms anywhere, S1 = {task.start_std:g}^2 I on the hand "
        "positions; MuJoCo's ball flies freely after release and its flight is continued "
        f"in MuJoCo to {task.release_ms + task.flight_ms:g} ms. "
        f"{e0}: landing std {m0['ball_landing_std_m'] * 100:.2f} cm vs "
        f"{m0['ball_landing_std_if_independent_m'] * 100:.2f} cm shuffled "
        f"({m0['ball_landing_std_no_covariation_m'] * 100:.2f} cm without covariation); "
        f"release std {m0['release_position_std_m'] * 100:.2f} cm; mean landing "
        f"({m0['ball_landing_mean_m'][0]:.3f}, {m0['ball_landing_mean_m'][1]:.3f}) m, "
        f"mean release ({m0['release_mean_m'][0]:.3f}, {m0['release_mean_m'][1]:.3f}) m. "
        "The notes give no numbers; the main text's claim is the covariation. "
        f"Competitor (section 4's tracker of the mean hand path, mismatch "
        f"{m0[COMPETITOR]['mean_path_mismatch_m'] * 1000:.1f} mm): landing std "
        f"{t['ball_landing_std_m'] * 100:.2f} cm vs "
        f"{t['ball_landing_std_if_independent_m'] * 100:.2f} cm shuffled; RMS landing error "
        f"{m0['ball_landing_rms_error_m'] * 100:.2f} cm "
        f"(optimal) vs {t['ball_landing_rms_error_m'] * 100:.2f} cm (tracking; bias "
        f"{t['ball_landing_bias_m'] * 100:.2f} cm), start spread "
        f"{throw.start_spread(task.start_std) * 100:.2f} cm."
    )


#: What the notes and the main text say of the claim's numbers (no numbers given).
_PAPER = (
    ("ball_landing_std_m", "ball landing sd, the trials' own release pairing (m)",
     "below the shuffled pairing's"),
    ("ball_landing_std_if_independent_m",
     "ball landing sd, release positions and velocities paired across trials (m)",
     "above the real pairing's"),
    ("release_position_std_m", "release position sd (m)",
     "not zero: the release point is not fixed"),
    ("release_position_velocity_correlation_xy", "release position-velocity correlation, x, y",
     "they covary, correcting the ball's error"),
)


def scene(config, *, seed, n_trials: int) -> Scene:
    """Hand and ball: release region, landing target; the ball flies on after the hand stops."""
    n_trials = check_trials(n_trials)
    task = config.task
    tp = build(task)
    xp = mujoco_states(tp, n_trials=n_trials, seed=seed)
    return Scene(plant=tp.plant, qpos=throw_qpos(tp, task, xp),
                 markers=tuple(throw_markers(task)),
                 title=f"Sim 5: throwing, {n_trials} trials")


SPEC = SimSpec(
    name="sim5",
    weight=3,
    title="Throwing: release position and velocity covary",
    description="throwing: release at 750 ms, ball at (2.2, 0) m after 500 ms; "
    "release covariation",
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
    paper=tuple(
        PaperRow(quantity=quantity, paper=paper, key=rf"^{key}$",
                 source="notes, section 3, Sim 5 (the main text's claim, no numbers)")
        for key, quantity, paper in _PAPER
    ),
)
run = SPEC.run
