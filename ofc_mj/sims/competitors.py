r"""The competing hypotheses a prediction is tested against.

The notes' rival to optimal feedback control is the desired-trajectory view:
plan a trajectory, then track it, correcting every deviation from it.  Its
strongest form (notes, section 4) is an *optimal trajectory-tracking
controller* that reproduces the optimal controller's own mean path: targets
placed on that path at ``n_points`` steps equally spaced in time, the same body,
noise, delay, effort weight and initial state, and the targets adjusted until
the tracker's mean path matches the desired one.  Whatever the two controllers
do differently then comes from *how they correct*, not from where they go.
A prediction of optimal feedback control that this tracker satisfies too is
no evidence for the theory.

With the constant-1 encoding every task on a plant has the same state layout
(targets enter only ``Q``), so the tracker's gains run unchanged on the
original task (:func:`check_same_layout`): both controllers are executed and
scored on the same problem with the same noise draws.

* :func:`fit_tracking` — section 4's tracker of a mean path, with the
  iterative target adjustment ``target += desired - tracker's mean`` (time
  matched: the tracker's mean at the same step; or ``match="nearest"``: the
  nearest point of the tracker's mean path, the notes' wording for Experiment 1);
* :func:`open_loop` — the optimal mean controls replayed without feedback;
* :func:`rebuild` — a task with other task-error constraints on the same
  plant, noise, delay, effort, sensors and initial state.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import tasks, validation
from ofc_mj.controller import Solution, solve
from ofc_mj.sims.path_stats import nearest_on_path

__all__ = [
    "OpenLoop",
    "Tracking",
    "check_same_layout",
    "fit_tracking",
    "open_loop",
    "rebuild",
    "tracking_gap",
    "tracking_steps",
]


def tracking_steps(T: int, n_points: int) -> np.ndarray:
    """Steps ``round(k T / n_points)``, ``k = 1..n_points`` (1-based), distinct."""
    T = validation.integer("T", T, low=2)
    n_points = validation.integer("n_points", n_points, low=1)
    steps = np.rint(np.arange(1, n_points + 1) * T / n_points).astype(int)
    if np.unique(steps).size != n_points or steps[0] < 1:
        raise ValueError(f"n_points = {n_points} does not give distinct steps in 1..{T}")
    return steps


def check_same_layout(a: tasks.TaskProblem, b: tasks.TaskProblem) -> None:
    """Raise unless two task problems differ only in ``Q`` (so one's ``Q`` scores the other)."""
    if a.state_names != b.state_names:
        raise ValueError("the two task problems have different state layouts")
    pa, pb = a.problem, b.problem
    for name in ("A", "B", "H", "R", "C", "C0", "D", "D0", "E0", "x1", "S1"):
        if not np.array_equal(getattr(pa, name), getattr(pb, name)):
            raise ValueError(f"the two task problems differ in {name}, not only in Q")


def rebuild(
    tp: tasks.TaskProblem,
    constraints: Sequence[tasks.Constraint],
    *,
    stop: tasks.Stop | None = None,
    P: int | None = None,
) -> tasks.TaskProblem:
    """``tp``'s body, noise, delay, effort, sensors and initial state with other constraints.

    The effort term keeps ``tp``'s ``R`` exactly (its ``r`` and effort horizon),
    so that two controllers are compared at the same price of effort.
    """
    validation.instance("tp", tp, tasks.TaskProblem, "a TaskProblem")
    old = tp.task
    task = tasks.Task(
        old.horizon,
        list(constraints),
        r=old.r,
        stop=stop,
        P=P,
        effort_horizon=old.effort_horizon or old.horizon,
    )
    nx = tp.nx
    base = tp.base
    return tasks.build(
        tp.model, tp.plant, task, tp.noise, delay=tp.delay, x1=base.x1[:nx],
        S1=base.S1[:nx, :nx], encoding=tp.encoding, sensors=list(tp.sensor_index),
        release=tp.release,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class Tracking:
    """An optimal trajectory-tracking controller fitted to a desired mean path.

    Attributes:
      task_problem: the final tracking task (same layout as the original).
      solution: its optimal controller (gains ``L``, ``K``).
      steps: (S,) the steps of the tracking targets (1-based).
      desired: (S, k) the desired points: the optimal mean path at ``steps``.
      targets: (S, k) the adjusted targets of the final task.
      mismatch: (iterations + 1,) the largest distance between a desired point
        and the tracker's mean path after each solve (units of the tracked
        coordinates, metres for positions).
    """

    task_problem: tasks.TaskProblem
    solution: Solution
    steps: np.ndarray
    desired: np.ndarray
    targets: np.ndarray
    mismatch: np.ndarray


def fit_tracking(
    tp: tasks.TaskProblem,
    x_mean: ArrayLike,
    *,
    n_points: int,
    iterations: int = 2,
    index: ArrayLike | None = None,
    stop: tasks.Stop | None = None,
    match: str = "time",
    make: Callable[..., tasks.Constraint] | None = None,
) -> Tracking:
    """Section 4's optimal tracker of the mean path ``x_mean`` (T, n) of a controller on ``tp``.

    Args:
      tp: the original task (body, noise, delay, effort and initial state are kept).
      x_mean: (T, n) the mean problem state of the controller to reproduce.
      n_points: targets at ``tracking_steps(T, n_points)``.
      iterations: rounds of target adjustment after the first solve.
      index: plant-state entries tracked (default the plant's positions).
      stop: a stopping term for the tracker (default none: the desired path
        already stops where the original task stops).
      match: ``"time"`` (adjust by the tracker's mean at the same step) or
        ``"nearest"`` (by the nearest point of the tracker's mean path).
      make: the constraint builder ``make(plant, step, target)`` (default
        :func:`ofc_mj.tasks.states` on ``index``).
    """
    validation.choice("match", match, ("time", "nearest"))
    iterations = validation.integer("iterations", iterations, low=0)
    T = tp.problem.T
    x_mean = validation.array("x_mean", x_mean, shape=(T, tp.problem.n))
    plant = tp.plant
    idx = np.asarray(plant.position_index if index is None else index, dtype=int).reshape(-1)
    if make is None:
        def make(plant, step, target):
            return tasks.states(plant, step, idx, target)
    steps = tracking_steps(T, n_points)
    path = x_mean[:, : tp.nx][:, idx]
    desired = path[steps - 1]
    targets = desired.copy()
    mismatch = []
    for it in range(iterations + 1):
        ttp = rebuild(tp, tasks.track(make, plant, steps, targets), stop=stop)
        sol = solve(ttp.problem)
        got = sol.x_mean[:, : tp.nx][:, idx]
        on_path = nearest_on_path(got, desired)
        near = got[steps - 1] if match == "time" else on_path
        mismatch.append(float(np.linalg.norm(desired - on_path, axis=1).max()))
        if it < iterations:
            targets = targets + (desired - near)
    return Tracking(ttp, sol, steps, desired, targets, np.array(mismatch))


@dataclasses.dataclass(frozen=True, eq=False)
class OpenLoop:
    """Open-loop replay gains (``L`` on the constant state, ``K = 0``) of controls ``u``."""

    L: np.ndarray
    K: np.ndarray
    u: np.ndarray


def open_loop(task_problem: tasks.TaskProblem, u: ArrayLike) -> OpenLoop:
    """The open-loop replay of ``u`` (T-1, m) on ``task_problem`` (constant encoding).

    ``u = -L xhat`` with ``L_t[:, c] = -u_t`` on the constant-1 entry ``c`` and
    ``K = 0``: the estimate of the constant stays 1, so the command is ``u_t``.
    """
    pr = task_problem.problem
    c = task_problem.const_index
    if c is None:
        raise ValueError("task_problem must have a constant-1 state (encoding='constant')")
    u = validation.array("u", u, shape=(pr.T - 1, pr.m))
    if np.any(pr.A[:, c] != np.eye(pr.n)[c]) or np.any(pr.B[:, c] != 0):
        raise ValueError("task_problem: the constant state is not kept constant by A and B")
    L = np.zeros((pr.T - 1, pr.m, pr.n))
    L[:, :, c] = -u
    K = np.zeros((pr.T - 1, pr.n, pr.p))
    return OpenLoop(L=L, K=K, u=u)


def tracking_gap(tracking: Tracking, x_mean: ArrayLike, *, index: ArrayLike | None = None) -> float:
    """The largest distance, over all steps, between the tracker's mean and ``x_mean`` (T, n).

    Time matched (the same step), on the plant-state entries ``index`` (default
    the plant's positions: metres).  :attr:`Tracking.mismatch` measures the
    desired points against the nearest point of the tracker's path, which a
    tracker that moves along the same line at another speed also meets; this
    gap also counts a difference in timing.
    """
    tp = tracking.task_problem
    plant = tp.plant
    idx = np.asarray(plant.position_index if index is None else index, dtype=int).reshape(-1)
    x_mean = validation.array("x_mean", x_mean, shape=tracking.solution.x_mean.shape)
    got = tracking.solution.x_mean[:, : tp.nx][:, idx]
    want = x_mean[:, : tp.nx][:, idx]
    return float(np.linalg.norm(got - want, axis=1).max())


@dataclasses.dataclass(frozen=True, eq=False)
class Rivals:
    """The optimal controller and its section-4 tracker, both run on one task.

    Attributes:
      task_problem, solution: the task and its optimal controller.
      optimal: ``{engine: Trajectories}`` of the optimal controller.
      tracking: the fitted :class:`Tracking` competitor.
      competitor: ``{engine: Trajectories}`` of the tracker on the same task, with
        the same noise draws (common random numbers).
      gap_m: the largest time-matched distance between the two mean paths.
    """

    task_problem: tasks.TaskProblem
    solution: Solution
    optimal: dict
    tracking: Tracking
    competitor: dict
    gap_m: float


def optimal_and_tracker(
    tp: tasks.TaskProblem, *, n_points: int, iterations: int, n_trials: int, seed: int,
    engine: str,
) -> Rivals:
    """Solve ``tp``, fit section 4's tracker of its mean path (same stop and layout), and run
    both controllers in the engines of ``engine`` with the same noise draws."""
    from ofc_mj.sims import common

    solution = solve(tp.problem)
    optimal = common.run_engines(tp, solution, n_trials=n_trials, seed=seed, engine=engine)
    fit = fit_tracking(tp, solution.x_mean, n_points=n_points, iterations=iterations,
                       stop=tp.task.stop)
    check_same_layout(tp, fit.task_problem)
    rival = common.run_engines(tp, fit.solution, n_trials=n_trials, seed=seed, engine=engine)
    return Rivals(tp, solution, optimal, fit, rival, tracking_gap(fit, solution.x_mean))
