r"""Closed-loop execution of an LQG controller in MuJoCo, batched over trials.

For a :class:`ofc_mj.tasks.TaskProblem` (problem state ``x~ = [z; b]``, ``z``
the plant state ``x = [qpos, qvel, act]`` plus the constant/target entries,
``b`` the delay buffer) and gains ``L``, ``K``, every trial runs, for
``t = 1, ..., T-1``::

    u_t        = -L_t xhat_t                         (commanded control)
    ctrl       = u_t + sum_i eps_{i,t} C_i u_t       (control-space noise, ERRATA 4)
    mj_step    x_t -> x_{t+1};  then  x_{t+1} += C0 xi_t   (plant rows of C0)
    s_t        = sensordata[sensor_index]            (after mj_step from x_t: sensors of x_t)
    y_t        = b^1_t (= s_{t-d}; s_t when d = 0) + sum_i eps'_{i,t} D_i x~_t + D0 omega_t
    b_{t+1}    = [b^2_t, ..., b^d_t, s_t]            (the buffer holds actual readings)
    xhat_{t+1} = A_t xhat_t + B_t u_t + K_t (y_t - H_t xhat_t) + E0 eta_t

from ``x~_1 = x1 + S1^{1/2} z`` (:func:`ofc_mj.simulate.initial_states`), with
the buffer filled with the actual sensors of ``x_1`` (ERRATA 8) and
``xhat_1 = x1``.  That is the model of :mod:`ofc_mj.simulate` with the linear
plant replaced by MuJoCo and ``H x`` by the sensors, driven by the same
:class:`ofc_mj.simulate.Noise` draws (common random numbers): for a plant
whose dynamics are affine and whose linear model comes from finite differences,
both engines give the same trajectories to finite-difference accuracy.
The constant and target entries are propagated unchanged (as ``A`` does).
The problem's ``A``, ``B``, ``H`` enter only the estimator (the plant is
MuJoCo's), so a controller with an internal state of its own can be run by
giving it as the estimator of a problem (Sim 10's static sensory law does).

Batching.  All trials advance together in one :class:`mujoco.batch.Batch`
(C threads; results do not depend on the thread count); the estimator is
vectorised over trials.  A Batch runs no Python callbacks, so the activation
callback of the second-order filters (``dyntype="user"`` actuators, installed by
:mod:`ofc_mj.plants`) is uninstalled for the run and restored afterwards.
Without a callback MuJoCo sets ``act_dot = 0`` for those actuators, so the
step leaves their activations unchanged while using them for the force
(checked at the first step); their exact update
``ofc_mj.plants.advance_activations(model, act_t, ctrl_t)`` is then written
into the batch state between steps.  Forces act with ``act_t`` and the new
activations depend only on ``(act_t, ctrl_t)``, so this equals ``mj_step`` with
the callback installed (tested against a single-``MjData`` loop).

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

import contextlib
import dataclasses
import os

import mujoco
import mujoco.batch
import numpy as np
from threadpoolctl import threadpool_limits

from ofc_mj import plants
from ofc_mj.problem import Problem
from ofc_mj.simulate import (
    Noise,
    Trajectories,
    check_gains,
    check_n_trials,
    draw_noise,
    initial_states,
    simulate,
)
from ofc_mj.tasks import TaskProblem

__all__ = ["Comparison", "PhysicsError", "compare", "run"]

#: Default batch threads: one per this many trials (a MuJoCo step of these plants takes
#: about a microsecond, so smaller shares spend more on dispatch than on stepping).
SIMS_PER_THREAD = 64

_WARNING_NAMES = {int(v): k for k, v in mujoco.mjtWarning.__members__.items()}


class PhysicsError(RuntimeError):
    """The MuJoCo closed loop failed.

    Attributes:
      trial: the first trial that failed (0-based).
      trials: every trial that failed at that step.
      step: the step, 1-based: the transition from ``x_step`` to ``x_{step+1}``.
      reason: what happened.
      partial: :class:`ofc_mj.simulate.Trajectories` of all trials up to
        ``x_step`` (``u``, ``y`` up to ``step - 1``), cost over those terms.
    """

    def __init__(self, reason: str, *, trials, step: int, partial: Trajectories):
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


def _resolve_noise(problem: Problem, n_trials, rng, noise) -> Noise:
    if noise is None:
        if n_trials is None:
            raise ValueError("pass either n_trials (with rng) or noise")
        N = check_n_trials(n_trials)
        if rng is None:
            raise ValueError("rng is required with n_trials: pass a numpy Generator or a seed")
        return draw_noise(problem, N, rng)
    if rng is not None:
        raise ValueError("pass either noise, or n_trials with rng, not both")
    if not isinstance(noise, Noise):
        raise ValueError(f"noise must be a Noise, got {type(noise).__name__}")
    if n_trials is not None and check_n_trials(n_trials) != noise.n_trials:
        raise ValueError(
            f"n_trials = {n_trials} disagrees with noise, which has {noise.n_trials} trials"
        )
    noise.validate(problem)
    return noise


def _user_act_index(mjm: mujoco.MjModel) -> np.ndarray:
    """Activation entries of the actuators with dyntype="user"."""
    user = int(mujoco.mjtDyn.mjDYN_USER)
    idx = [
        np.arange(mjm.actuator_actadr[i], mjm.actuator_actadr[i] + mjm.actuator_actnum[i])
        for i in range(mjm.nu)
        if mjm.actuator_dyntype[i] == user and mjm.actuator_actnum[i] > 0
    ]
    return np.concatenate(idx).astype(int) if idx else np.zeros(0, dtype=int)


@contextlib.contextmanager
def no_python_act_dyn():
    """No Python ``mjcb_act_dyn`` inside (a Batch refuses them); everything restored after."""
    with plants.act_dyn_callback_uninstalled():
        foreign = mujoco.get_mjcb_act_dyn()  # a callback of someone else's, if any
        mujoco.set_mjcb_act_dyn(None)
        try:
            yield
        finally:
            mujoco.set_mjcb_act_dyn(foreign)


def _cost(problem: Problem, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``sum_t x_t' Q_t x_t + sum_t u_t' R_t u_t`` per trial, over the steps given."""
    S = x.shape[1]
    cost = np.zeros(x.shape[0])
    for t in np.nonzero(np.any(problem.Q[:S] != 0, axis=(1, 2)))[0]:
        cost += np.sum((x[:, t] @ problem.Q[t]) * x[:, t], axis=1)
    for t in range(S - 1):
        cost += np.sum((u[:, t] @ problem.R[t]) * u[:, t], axis=1)
    return cost


def run(
    task_problem: TaskProblem,
    solution,
    *,
    n_trials: int | None = None,
    rng=None,
    noise: Noise | None = None,
    nthread: int | None = None,
) -> Trajectories:
    """Execute the controller in MuJoCo for every trial (see the module docstring).

    Args:
      task_problem: the :class:`ofc_mj.tasks.TaskProblem` (its ``problem`` is
        what the gains were computed for).
      solution: the controller: ``L`` (T-1, m, n), ``K`` (T-1, n, p) (a Solution).
      n_trials, rng: draw ``n_trials`` trials with :func:`ofc_mj.simulate.draw_noise` ...
      noise: ... or use these draws (as :func:`ofc_mj.simulate.simulate`; the same
        ``noise`` gives common random numbers with the linear simulator).
      nthread: threads of the batch (default: one per ``SIMS_PER_THREAD`` trials,
        at most the number of CPUs).

    Returns:
      :class:`ofc_mj.simulate.Trajectories` of the full problem state in physical
      units; ``u`` is the commanded control, ``y`` the noisy readings.  The same
      noise gives bit-identical results, for any ``nthread``.

    Raises:
      ValueError: a non-TaskProblem, gains or noise of the wrong shapes, bad
        ``n_trials``/``nthread``, both or neither way of giving the noise, a
        model that is not the plant of the problem, or process noise ``C0`` on
        entries other than the plant's.
      PhysicsError: the closed loop failed (trial, step and partial results on it).
    """
    # ------------------------------------------------------------------ validation
    if not isinstance(task_problem, TaskProblem):
        raise ValueError(f"task_problem must be a TaskProblem, got {type(task_problem).__name__}")
    tp = task_problem
    prob = tp.problem
    L, K = check_gains(prob, solution)
    noise = _resolve_noise(prob, n_trials, rng, noise)
    N = noise.n_trials
    if nthread is None:
        nthread = max(1, min(N // SIMS_PER_THREAD, os.cpu_count() or 1))
    elif isinstance(nthread, bool) or not isinstance(nthread, int | np.integer) or nthread < 1:
        raise ValueError(f"nthread must be a positive integer or None, got {nthread!r}")
    mjm = tp.plant.model
    nv, na, nx = mjm.nv, mjm.na, tp.nx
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
    C0 = prob.C0
    if C0.size and np.any(C0[nx:] != 0):
        raise ValueError(
            "problem.C0 must act on the plant state only (rows 0..nx-1): "
            "the constant, target and buffer entries are not perturbed in MuJoCo"
        )
    T, n, m, p, d = prob.T, prob.n, prob.m, prob.p, tp.delay
    buf = np.arange(tp.buffer_slice.start, tp.buffer_slice.stop)
    if buf.size != d * p:
        raise ValueError(f"task_problem.buffer_slice must hold d p = {d * p} entries")
    nz = n - d * p
    user = _user_act_index(mjm)
    advance = plants.advance_activations if user.size else None
    release = tp.release
    if release is not None:
        ball_q = np.asarray(tp.plant.ball_position_index, dtype=int)
        ball_v = np.asarray(tp.plant.ball_velocity_index, dtype=int) - nv
        hand_q = np.asarray(tp.plant.position_index, dtype=int)[: ball_q.size]
        hand_v = np.asarray(tp.plant.velocity_index, dtype=int)[: ball_v.size] - nv

    A, B, H = prob.A, prob.B, prob.H
    C, D, D0, E0 = prob.C, prob.D, prob.D0, prob.E0

    # ------------------------------------------------------------------ outputs
    x = np.empty((N, T, n))
    xhat = np.empty((N, T, n))
    u = np.empty((N, T - 1, m))
    y = np.empty((N, T - 1, p))

    def fault(reason: str, trials, t: int):
        """Raise for step index t (0-based): valid states x[:, :t+1], controls u[:, :t]."""
        xs, us = x[:, : t + 1], u[:, :t]
        with np.errstate(all="ignore"):
            cost = _cost(prob, xs, us)
        partial = Trajectories(
            x=xs.copy(), xhat=xhat[:, : t + 1].copy(), u=us.copy(), y=y[:, :t].copy(), cost=cost
        )
        raise PhysicsError(reason, trials=trials, step=t + 1, partial=partial)

    # BLAS threads on these (N, n) x (n, n) products only contend with the
    # batch's stepping threads: one BLAS thread runs the loop 4x faster here.
    with (
        no_python_act_dyn(),
        threadpool_limits(limits=1, user_api="blas"),
        np.errstate(over="ignore", invalid="ignore"),
    ):
        batch = mujoco.batch.Batch(mjm, N, nthread)
        qpos, qvel, act = batch.bind("qpos"), batch.bind("qvel"), batch.bind("act")
        ctrl = batch.bind("ctrl")
        sens = batch.bind("sensordata")
        warn = batch.warning[:, :, 1]  # (N, mjNWARNING) counters, live
        status = batch.status

        x[:, 0] = initial_states(prob, noise)
        xhat[:, 0] = prob.x1
        qpos[:] = x[:, 0, :nv]
        qvel[:] = x[:, 0, nv : 2 * nv]
        act[:] = x[:, 0, 2 * nv : nx]
        if release is not None:  # the ball starts in the hand
            qpos[:, ball_q] = qpos[:, hand_q]
            qvel[:, ball_v] = qvel[:, hand_v]
            x[:, 0, ball_q] = qpos[:, ball_q]
            x[:, 0, nv + ball_v] = qvel[:, ball_v]
        try:
            batch.forward()
        except mujoco.batch.SimulationError as exc:
            fault(f"MuJoCo error in mj_forward at x_1: {exc}", exc.ids, 0)
        if warn.any():
            fault("MuJoCo warning in mj_forward at x_1", np.nonzero(warn.any(axis=1))[0], 0)
        if d:
            x[:, 0, buf] = np.tile(sens[:, sidx], (1, d))  # every slot: sensors of x_1

        ut = np.empty((N, m))
        ct = np.empty((N, m))
        xt_next = np.empty((N, n))
        h_next = np.empty((N, n))
        innov = np.empty((N, p))
        for t in range(T - 1):
            xt, ht = x[:, t], xhat[:, t]
            np.matmul(ht, L[t].T, out=ut)
            np.negative(ut, out=ut)
            ct[:] = ut
            for i in range(C.shape[0]):  # sum_i eps_i C_i u
                ct += noise.eps[:, t, i, None] * (ut @ C[i].T)
            bad = ~np.all(np.isfinite(ct), axis=1)
            if bad.any():
                fault("non-finite control", np.nonzero(bad)[0], t)
            ctrl[:] = ct
            if advance is not None:
                act_t = act.copy()
            try:
                batch.step()
            except mujoco.batch.SimulationError as exc:
                fault(f"MuJoCo error: {exc}", exc.ids, t)
            if warn.any() or status.any():
                trials = np.nonzero(warn.any(axis=1) | (status != 0))[0]
                kinds = sorted({_WARNING_NAMES.get(int(k), str(k))
                                for k in np.nonzero(warn[trials[0]])[0]})
                fault(f"MuJoCo warning {', '.join(kinds)}", trials, t)
            if advance is not None:
                if t == 0 and not np.array_equal(act[:, user], act_t[:, user]):
                    raise RuntimeError(
                        "dyntype='user' activations changed in a Batch step without a callback;"
                        " this MuJoCo does not leave them unchanged (act_dot = 0)"
                    )
                act[:, user] = np.asarray(advance(mjm, act_t, ct))[:, user]
            if release is not None and t + 2 <= release:  # x_{t+2} still holds the ball
                qpos[:, ball_q] = qpos[:, hand_q]
                qvel[:, ball_v] = qvel[:, hand_v]
            if C0.shape[1]:
                dx = noise.xi[:, t] @ C0[:nx].T
                qpos += dx[:, :nv]
                qvel += dx[:, nv : 2 * nv]
                act += dx[:, 2 * nv :]
            s_t = sens[:, sidx]  # sensors of x_t

            # y_t from the (delayed) actual readings
            if d:
                np.copyto(innov, xt[:, buf[:p]])
            else:
                np.copyto(innov, s_t)
            if D0.shape[1]:
                innov += noise.omega[:, t] @ D0.T
            if D.shape[0]:
                innov += np.einsum("nc,cij,nj->ni", noise.eps_y[:, t], D, xt)
            y[:, t] = innov
            u[:, t] = ut

            # x~_{t+1}
            xt_next[:, :nv] = qpos
            xt_next[:, nv : 2 * nv] = qvel
            xt_next[:, 2 * nv : nx] = act
            xt_next[:, nx:nz] = xt[:, nx:nz]
            if d:
                xt_next[:, buf[: (d - 1) * p]] = xt[:, buf[p:]]
                xt_next[:, buf[(d - 1) * p :]] = s_t

            # xhat_{t+1}
            innov -= ht @ H[t].T
            np.matmul(ht, A[t].T, out=h_next)
            h_next += ut @ B[t].T
            h_next += innov @ K[t].T
            if E0.shape[1]:
                h_next += noise.eta[:, t] @ E0.T
            for what, arr in (("state", xt_next), ("estimate", h_next)):
                bad = ~np.all(np.isfinite(arr), axis=1)
                if bad.any():
                    fault(f"non-finite {what} x_{t + 2}", np.nonzero(bad)[0], t)
            x[:, t + 1] = xt_next
            xhat[:, t + 1] = h_next

    with np.errstate(over="ignore", invalid="ignore"):
        cost = _cost(prob, x, u)
    if not np.all(np.isfinite(cost)):
        bad = np.nonzero(~np.isfinite(cost))[0]
        fault("the cost overflowed", bad, T - 1)
    for arr in (x, xhat, u, y, cost):
        arr.flags.writeable = False
    return Trajectories(x=x, xhat=xhat, u=u, y=y, cost=cost)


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


def _relative(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dev = np.abs(a - b)
    scale = np.maximum(np.abs(a).max(axis=(0, 1)), np.abs(b).max(axis=(0, 1)))
    rel = np.divide(dev, scale, out=np.zeros_like(dev), where=scale > 0)
    return dev, rel, scale


def compare(
    task_problem: TaskProblem,
    solution,
    *,
    n_trials: int,
    rng,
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
    if not isinstance(task_problem, TaskProblem):
        raise ValueError(f"task_problem must be a TaskProblem, got {type(task_problem).__name__}")
    prob = task_problem.problem
    L, K = check_gains(prob, solution)
    N = check_n_trials(n_trials)
    if rng is None:
        raise ValueError("rng is required: pass a numpy Generator or an integer seed")
    T = prob.T
    if horizon is not None:
        h = check_n_trials(horizon)
        if not 2 <= h <= T:
            raise ValueError(f"horizon must be in 2..T = 2..{T}, got {horizon}")
    else:
        h = T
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

    def where(a):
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
