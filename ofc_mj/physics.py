r"""Closed-loop execution of an LQG controller in MuJoCo, batched over trials.

For a :class:`ofc_mj.tasks.TaskProblem` (problem state ``x~ = [z; b]``, ``z``
the plant state ``x = [qpos, qvel, act]`` plus the constant/target entries,
``b`` the delay buffer) and gains ``L``, ``K``, every trial runs, for
``t = 1, ..., T-1``::

    u_t        = -L_t xhat_t                         (commanded control)
    ctrl       = u_t + sum_i eps_{i,t} C_i u_t       (control-space noise, reading R4)
    mj_step    x_t -> x_{t+1};  then  x_{t+1} += C0 xi_t   (plant rows of C0)
    s_t        = sensordata[sensor_index]            (after mj_step from x_t: sensors of x_t)
    y_t        = b^1_t (= s_{t-d}; s_t when d = 0) + sum_i eps'_{i,t} D_i x~_t + D0 omega_t
    b_{t+1}    = [b^2_t, ..., b^d_t, s_t]            (the buffer holds actual readings)
    xhat_{t+1} = A_t xhat_t + B_t u_t + K_t (y_t - H_t xhat_t) + E0 eta_t

from ``x~_1 = x1 + S1^{1/2} z`` (:func:`ofc_mj.noise.initial_states`), with
the buffer filled with the actual sensors of ``x_1`` (reading R8) and
``xhat_1 = x1``.  That is the model of :mod:`ofc_mj.simulate` with the linear
plant replaced by MuJoCo and ``H x`` by the sensors, driven by the same
:class:`ofc_mj.noise.Noise` draws (common random numbers): for a plant
whose dynamics are affine and whose linear model comes from finite differences,
both engines give the same trajectories to finite-difference accuracy.
The constant and target entries are propagated unchanged (as ``A`` does).
The problem's ``A``, ``B``, ``H`` enter only the estimator (the plant is
MuJoCo's), so a controller with an internal state of its own can be run by
giving it as the estimator of a problem (Sim 10's static sensory law does).

Nonlinear bodies.  ``run(result)`` of an :class:`ofc_mj.ilqg.IlqgResult` runs the loop
above on its local problem, whose state ``[x; 1; buffer]`` is absolute: the law is
``u_t = ubar_t - L_t (xhat_t - zbar_t)`` around the mean path, the estimator is the
filter on the local affine model of every step (an extended filter) fed MuJoCo's
delayed readings, and MuJoCo clamps the noisy ``ctrl`` to ``ctrlrange``
(:func:`ofc_mj.gap.saturated_fraction` counts how often).

Batching.  All trials advance together in one :class:`mujoco.batch.Batch`
(C threads; results do not depend on the thread count), stepped by
:meth:`ofc_mj.mjstep.BatchStepper.step` (the second-order filters' activations
advanced exactly, as ``mj_step`` with their callback: tested against a
single-``MjData`` loop); the estimator is vectorised over trials
(:mod:`ofc_mj.physics_loop`: one BLAS product per term for all trials, on
single-threaded BLAS, the element loops compiled, on a time-first block of steps
copied to the trajectories when it is done, :mod:`ofc_mj.physics_blocks`).
The noise terms are those of :mod:`ofc_mj.noise`, added term by term in its
order, and the buffer's slots are those of :class:`ofc_mj.delay.BufferLayout`.

Throwing.  With ``TaskProblem.release = r`` the ball's joints are set to the
hand's at ``x_1`` and after every step up to ``x_r`` (what
``Plant.attach_ball`` does, here on the batch arrays), then left to fly, which
matches the time-varying linear model :func:`ofc_mj.tasks.build` makes.

Faults.  Non-finite controls, states or estimates, a MuJoCo warning (a warning
counter that rises: bad qpos/qvel/qacc/ctrl, after which MuJoCo would reset the
simulation) or a MuJoCo error stop the run with :class:`PhysicsError`, naming
the trial and the step; the trajectories up to that step are kept on the
exception (``exc.partial``).
"""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import blas, mjstep, validation
from ofc_mj.actdyn import no_python_act_dyn
from ofc_mj.errors import FieldsError
from ofc_mj.noise import Noise, RngLike, check_n_trials, draw_noise, resolve_noise
from ofc_mj.physics_loop import ClosedLoop
from ofc_mj.problem import Problem
from ofc_mj.simulate import SupportsGains, Trajectories, check_gains, simulate
from ofc_mj.tasks import TaskProblem

if TYPE_CHECKING:
    from ofc_mj.fields import Perturbation
    from ofc_mj.ilqg import IlqgResult

__all__ = ["Comparison", "PhysicsError", "compare", "no_python_act_dyn", "run"]

#: Default batch threads: one per this many trials (a MuJoCo step of these plants takes
#: about a microsecond, so smaller shares spend more on dispatch than on stepping).
SIMS_PER_THREAD = 64


class PhysicsError(FieldsError, RuntimeError):
    """The MuJoCo closed loop failed.

    Attributes:
      trial: the first trial that failed (0-based).
      trials: every trial that failed at that step.
      step: the step, 1-based: the transition from ``x_step`` to ``x_{step+1}``.
      reason: what happened.
      partial: :class:`ofc_mj.simulate.Trajectories` of all trials up to
        ``x_step`` (``u``, ``y`` up to ``step - 1``), cost over those terms.
    """

    def __init__(
        self, reason: str, *, trials: ArrayLike, step: int, partial: Trajectories
    ) -> None:
        self.trials = np.asarray(trials, dtype=int)
        self.trial = int(self.trials[0])
        self.step = int(step)
        self.reason = reason
        self.partial = partial
        more = f" ({self.trials.size} trials)" if self.trials.size > 1 else ""
        super().__init__(
            f"MuJoCo closed loop failed in trial {self.trial}{more} at step {self.step} "
            f"(from x_{self.step} to x_{self.step + 1}): {reason}"
        )


# ------------------------------------------------------------------------ validation
def _check_task_problem(task_problem: TaskProblem) -> TaskProblem:
    return validation.instance("task_problem", task_problem, TaskProblem, "a TaskProblem")


def _unpack(
    task_problem: TaskProblem | IlqgResult, solution: SupportsGains | None
) -> tuple[TaskProblem, SupportsGains]:
    """(TaskProblem, controller) of run()'s arguments: an IlqgResult gives both."""
    from ofc_mj.ilqg import IlqgResult

    if isinstance(task_problem, IlqgResult):
        return task_problem.task_problem, (
            task_problem.solution if solution is None else solution)
    tp = _check_task_problem(task_problem)
    if solution is None:
        raise TypeError("solution is required (the controller's gains L and K) unless "
                        "task_problem is an IlqgResult")
    return tp, solution


def _check_nthread(nthread: int | None, n_trials: int) -> int:
    if nthread is None:
        return max(1, min(n_trials // SIMS_PER_THREAD, os.cpu_count() or 1))
    return validation.integer("nthread", nthread, low=1)


def _check_plant_fits(tp: TaskProblem) -> None:
    """The MuJoCo model, sensors, buffer and ``C0`` must be those of the problem."""
    prob, mjm, nx = tp.problem, tp.plant.model, tp.nx
    nv, na = mjm.nv, mjm.na
    if mjm.nq != nv or 2 * nv + na != nx:
        raise ValueError(
            f"task_problem.plant.model must have nq = nv and 2 nv + na = nx = {nx} "
            f"(state [qpos, qvel, act]), got nq={mjm.nq}, nv={nv}, na={na}"
        )
    if mjm.nu != prob.m:
        raise ValueError(f"the plant's model has nu = {mjm.nu} controls, the problem m = {prob.m}")
    sidx = np.asarray(tp.sensor_index, dtype=int)
    if sidx.size != prob.p or np.any(sidx >= mjm.nsensordata):
        raise ValueError(
            f"task_problem.sensor_index {sidx} does not fit the problem (p = {prob.p}) "
            f"and the model (nsensordata = {mjm.nsensordata})"
        )
    if prob.C0.size and np.any(prob.C0[nx:] != 0):
        raise ValueError(
            "problem.C0 must act on the plant state only (rows 0..nx-1): "
            "the constant, target and buffer entries are not perturbed in MuJoCo"
        )
    buf = tp.buffer_layout
    if (buf.d, buf.p, buf.slice.stop) != (tp.delay, prob.p, prob.n):
        raise ValueError(
            f"task_problem.buffer_layout {buf} must hold d = {tp.delay} slots of "
            f"p = {prob.p} readings at the end of the state (n = {prob.n})"
        )


def _check_belief(problem: Problem, belief: Problem) -> Problem:
    """The believed problem must have the real one's sizes (same state layout)."""
    validation.instance("belief", belief, Problem, "an ofc_mj.Problem")
    got, want = (belief.T, belief.n, belief.m, belief.p), (problem.T, problem.n, problem.m,
                                                          problem.p)
    if got != want:
        raise ValueError(f"belief must have (T, n, m, p) = {want} as the problem, got {got}")
    return belief


def run(
    task_problem: TaskProblem | IlqgResult,
    solution: SupportsGains | None = None,
    *,
    n_trials: int | None = None,
    rng: RngLike | None = None,
    noise: Noise | None = None,
    nthread: int | None = None,
    belief: Problem | None = None,
    perturbation: Perturbation | None = None,
) -> Trajectories:
    """Execute the controller in MuJoCo for every trial (see the module docstring).

    Args:
      task_problem: the :class:`ofc_mj.tasks.TaskProblem` (its ``problem`` is
        what the gains were computed for), or an :class:`ofc_mj.ilqg.IlqgResult`
        (its local problem; see :func:`ofc_mj.ilqg.ilqg`).
      solution: the controller: ``L`` (T-1, m, n), ``K`` (T-1, n, p) (a Solution);
        default, for an IlqgResult only, its own ``solution``.
      n_trials, rng: draw ``n_trials`` trials with :func:`ofc_mj.noise.draw_noise` ...
      noise: ... or use these draws (as :func:`ofc_mj.simulate.simulate`; the same
        ``noise`` gives common random numbers with the linear simulator).
      nthread: threads of the batch (default: one per ``SIMS_PER_THREAD`` trials,
        at most the number of CPUs).
      belief: the problem whose ``A``, ``B``, ``H``, ``E0``, ``x1`` the estimator
        predicts with (the believed body, :mod:`ofc_mj.mismatch`); default
        ``task_problem.problem`` (same state layout required).
      perturbation: a :class:`ofc_mj.fields.Perturbation` (force field written into
        ``qfrc_applied`` before every step, visual shift of the readings), or None.

    Returns:
      :class:`ofc_mj.simulate.Trajectories` of the full problem state in physical
      units; ``u`` is the commanded control, ``y`` the noisy readings.  The same
      noise gives bit-identical results, for any ``nthread``.

    Raises:
      TypeError: a non-TaskProblem, a solution without gains, ``noise`` not a
        Noise, ``n_trials`` or ``nthread`` not an integer.
      ValueError: gains or noise of the wrong shapes, ``n_trials``/``nthread``
        below 1, both or neither way of giving the noise, a model that is not
        the plant of the problem, or process noise ``C0`` on entries other than
        the plant's.
      PhysicsError: the closed loop failed (trial, step and partial results on it).
    """
    tp, solution = _unpack(task_problem, solution)
    L, K = check_gains(tp.problem, solution)
    noise = resolve_noise(tp.problem, n_trials=n_trials, rng=rng, noise=noise)
    nthread = _check_nthread(nthread, noise.n_trials)
    _check_plant_fits(tp)
    belief = tp.problem if belief is None else _check_belief(tp.problem, belief)
    loop = ClosedLoop(tp, L, K, noise, belief=belief, perturbation=perturbation,
                      threads=nthread)
    # BLAS threads on these (N, n) x (n, n) products only contend with the
    # batch's stepping threads: one BLAS thread runs the loop 4x faster here.
    with (
        mjstep.open_batch(tp.plant.model, noise.n_trials, nthread) as sim,
        blas.one_thread(),
        np.errstate(over="ignore", invalid="ignore"),
    ):
        try:
            loop.start(sim)
            for t in range(tp.problem.T - 1):
                loop.step(sim, t)
        finally:
            loop.release()
    return loop.result()


# ------------------------------------------------------------------------------ compare
@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Comparison:
    """Linear simulator vs MuJoCo under common random numbers.

    Attributes:
      max_abs_state_deviation: ``max |x_phys - x_lin|`` over trials, steps, states.
      max_rel_state_deviation: ``max |x_phys - x_lin|_i / scale_i``, with
        ``scale_i`` the largest ``|x_i|`` of state component ``i`` in either run
        (all trials and steps); components that are 0 throughout count as 0.
      where: (trial, step (1-based), state name) of the largest relative deviation.
      where_abs: the same for the largest absolute deviation.
      scale: (n,) the ``scale_i``.
      max_rel_control_deviation: the same measure for the commanded controls.
      n_trials, horizon: the size of the comparison.
      linear, physics: the two runs (Trajectories).
    """

    max_abs_state_deviation: float
    max_rel_state_deviation: float
    where: tuple[int, int, str]
    where_abs: tuple[int, int, str]
    scale: np.ndarray
    max_rel_control_deviation: float
    n_trials: int
    horizon: int
    linear: Trajectories
    physics: Trajectories

    def __repr__(self) -> str:
        return (
            f"Comparison(n_trials={self.n_trials}, horizon={self.horizon}, "
            f"max_abs_state_deviation={self.max_abs_state_deviation:.3g}, "
            f"max_rel_state_deviation={self.max_rel_state_deviation:.3g} at {self.where})"
        )


@dataclasses.dataclass(frozen=True)
class _Gains:
    L: np.ndarray
    K: np.ndarray


def _relative(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(|a - b|, |a - b| / scale, scale)``, ``scale`` the largest ``|a|``, ``|b|`` per entry."""
    dev = np.abs(a - b)
    scale = np.maximum(np.abs(a).max(axis=(0, 1)), np.abs(b).max(axis=(0, 1)))
    rel = np.divide(dev, scale, out=np.zeros_like(dev), where=scale > 0)
    return dev, rel, scale


def compare(
    task_problem: TaskProblem,
    solution: SupportsGains,
    *,
    n_trials: int,
    rng: RngLike,
    horizon: int | None = None,
    nthread: int | None = None,
) -> Comparison:
    """Run :func:`ofc_mj.simulate.simulate` and :func:`run` on the same noise draws.

    Args:
      task_problem, solution: as for :func:`run`.
      n_trials: trials (>= 1).
      rng: Generator or seed for :func:`ofc_mj.simulate.draw_noise`.
      horizon: compare only the first ``horizon`` states (2..T; default T): the
        problem and gains are truncated, the noise is drawn for that horizon.
      nthread: as for :func:`run`.

    Returns:
      :class:`Comparison`.
    """
    prob = _check_task_problem(task_problem).problem
    L, K = check_gains(prob, solution)
    N = check_n_trials(n_trials)
    if rng is None:
        raise ValueError("rng is required: pass a numpy Generator or an integer seed")
    T = prob.T
    h = T if horizon is None else validation.integer("horizon", horizon, low=2, high=T)
    tp = task_problem
    gains = _Gains(L=L, K=K)
    if h < T:
        prob = dataclasses.replace(
            prob, A=prob.A[: h - 1], B=prob.B[: h - 1], H=prob.H[: h - 1], R=prob.R[: h - 1],
            Q=prob.Q[:h],
        )
        tp = dataclasses.replace(tp, problem=prob)
        gains = _Gains(L=L[: h - 1], K=K[: h - 1])
    noise = draw_noise(prob, N, rng)
    lin = simulate(prob, gains, noise=noise)
    phy = run(tp, gains, noise=noise, nthread=nthread)
    dev, rel, scale = _relative(phy.x, lin.x)
    names = task_problem.state_names

    def where(a: np.ndarray) -> tuple[int, int, str]:
        i, t, j = np.unravel_index(int(np.argmax(a)), a.shape)
        return int(i), int(t) + 1, names[j]

    _, urel, _ = _relative(phy.u, lin.u)
    return Comparison(
        max_abs_state_deviation=float(dev.max()),
        max_rel_state_deviation=float(rel.max()),
        where=where(rel),
        where_abs=where(dev),
        scale=scale,
        max_rel_control_deviation=float(urel.max()),
        n_trials=N,
        horizon=h,
        linear=lin,
        physics=phy,
    )
