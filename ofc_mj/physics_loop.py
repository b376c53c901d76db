r"""One closed-loop step of every trial, as :func:`ofc_mj.physics.run` takes it.

Step index ``t`` (0-based) goes from ``(x~_t, xhat_t)`` to ``(x~_{t+1}, xhat_{t+1})``
(the formulas of :mod:`ofc_mj.physics`)::

    u_t        = -(xhat_t L_t')                          P_i = u_t C_i'
    ctrl       = u_t + sum_i eps_i P_i                   (noisy_control)
    mj_step;   ball held;   qpos, qvel, act += xi_t C0'
    s_t        = sensordata[sensor_index]                (perturbation: what is seen)
    y_t        = b^1_t or s_t (+ omega_t D0')            x~_{t+1} of the batch state
                                                         (advance_state)
    y_t       += sum_i eps'_i D_i x~_t                   (numpy's einsum, as before)
    e_t        = y_t - xhat_t H_t'
    xhat_{t+1} = xhat_t A_t';  += u_t B_t';  += e_t K_t' (+= eta_t E0')   (estimate_sum)

over ``(N, .)`` arrays of all trials, contiguous slices of the time-first stage
of :mod:`ofc_mj.physics_blocks`.  Every matrix product is one numpy product
``X M'`` of the whole batch (BLAS, single-threaded by the caller) with the shapes
of the per-term statements it replaces, written into a preallocated array; the
element loops between them are the compiled functions of
:mod:`ofc_mj.physics_kernels`.  The sums are added term by term in the same
order, so the results are the same bits (tests/test_physics_loop.py compares
them with the per-term numpy loop).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, NoReturn

import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import mjstep
from ofc_mj import physics_kernels as kern
from ofc_mj.delay import BufferLayout
from ofc_mj.noise import Noise, initial_states
from ofc_mj.physics_blocks import Blocks, Outputs, Scratch, cost, stage_shapes
from ofc_mj.problem import Problem
from ofc_mj.simulate import Trajectories
from ofc_mj.tasks import TaskProblem

if TYPE_CHECKING:
    from ofc_mj.fields import Perturbation

__all__ = ["ClosedLoop"]


@dataclasses.dataclass(frozen=True)
class _Ball:
    """The ball's joints and the hand's they copy while held (qpos, qvel indices)."""

    ball_q: np.ndarray
    ball_v: np.ndarray
    hand_q: np.ndarray
    hand_v: np.ndarray

    @classmethod
    def of(cls, tp: TaskProblem) -> _Ball:
        nv, plant = tp.plant.model.nv, tp.plant
        ball_q = np.asarray(plant.ball_position_index, dtype=int)
        ball_v = np.asarray(plant.ball_velocity_index, dtype=int) - nv
        return cls(
            ball_q=ball_q,
            ball_v=ball_v,
            hand_q=np.asarray(plant.position_index, dtype=int)[: ball_q.size],
            hand_v=np.asarray(plant.velocity_index, dtype=int)[: ball_v.size] - nv,
        )

    def hold(self, sim: mjstep.BatchStepper) -> None:
        """Put the ball on the hand (positions and velocities) in every trial."""
        sim.qpos[:, self.ball_q] = sim.qpos[:, self.hand_q]
        sim.qvel[:, self.ball_v] = sim.qvel[:, self.hand_v]


def _columns(index: np.ndarray) -> np.ndarray | slice:
    """``index`` as a slice when it is a contiguous range (a view instead of a copy)."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


class _Products:
    """The step's matrix products ``X M'`` (N, .), each written into its own array."""

    def __init__(self, work: dict[str, np.ndarray]) -> None:
        self.Cu, self.D0, self.H = work["Cu"], work["D0"], work["H"]
        self.B, self.K, self.E0 = work["B"], work["K"], work["E0"]
        self.e = work["e"]  # the innovation y_t - H xhat_t


def _product_shapes(N: int, prob: Problem) -> dict[str, tuple[int, ...]]:
    n, m, p = prob.n, prob.m, prob.p
    return {"Cu": (prob.C.shape[0], N, m), "D0": (N, p), "H": (N, p), "B": (N, n),
            "K": (N, n), "E0": (N, n), "e": (N, p)}


class ClosedLoop:
    """The outputs of a run, filled block by block, and the faults that stop it."""

    def __init__(self, tp: TaskProblem, L: np.ndarray, K: np.ndarray, noise: Noise, *,
                 belief: Problem, perturbation: Perturbation | None = None,
                 threads: int = 1) -> None:
        prob = tp.problem
        self.belief, self.perturbation = belief, perturbation
        N, T, n, m, p = noise.n_trials, prob.T, prob.n, prob.m, prob.p
        self.tp, self.problem, self.L, self.K, self.noise = tp, prob, L, K, noise
        self.nv, self.nx = tp.plant.model.nv, tp.nx
        self.sidx = _columns(np.asarray(tp.sensor_index, dtype=int))
        self.buffer: BufferLayout = tp.buffer_layout
        self.ball = _Ball.of(tp) if tp.release is not None else None
        self.x = np.empty((N, T, n))
        self.xhat = np.empty((N, T, n))
        self.u = np.empty((N, T - 1, m))
        self.y = np.empty((N, T - 1, p))
        self.scratch = Scratch(_product_shapes(N, prob) | stage_shapes(N, prob, noise))
        work = self.scratch.arrays
        self.P = _Products(work)
        used = {"eps": prob.C.shape[0], "xi": prob.C0.shape[1], "eps_y": prob.D.shape[0],
                "omega": prob.D0.shape[1], "eta": belief.E0.shape[1]}
        self.blocks = Blocks(work, prob, noise, Outputs(self.x, self.xhat, self.u, self.y),
                             used=used, threads=threads)

    def fault(self, reason: str, trials: ArrayLike, t: int) -> NoReturn:
        """Raise :class:`ofc_mj.physics.PhysicsError` for step index t (0-based): valid
        states x[:, :t+1], controls u[:, :t]."""
        from ofc_mj.physics import PhysicsError

        if self.blocks is not None:  # (None after release: every step was stored)
            self.blocks.store_partial(t)
        xs, us = self.x[:, : t + 1], self.u[:, :t]
        with np.errstate(all="ignore"):
            total = cost(self.problem, xs, us)
        partial = Trajectories(
            x=xs.copy(), xhat=self.xhat[:, : t + 1].copy(), u=us.copy(),
            y=self.y[:, :t].copy(), cost=total,
        )
        raise PhysicsError(reason, trials=trials, step=t + 1, partial=partial)

    def _fault_rows(self, reason: str, arr: np.ndarray, t: int) -> NoReturn:
        self.fault(reason, np.nonzero(~np.all(np.isfinite(arr), axis=1))[0], t)

    def start(self, sim: mjstep.BatchStepper) -> None:
        """``x~_1`` in the batch: plant state, ball in the hand, buffer of the sensors of x_1."""
        nv, nx, x1 = self.nv, self.nx, self.blocks.stage.x[0]
        self.blocks.begin()
        x1[:] = initial_states(self.problem, self.noise)
        self.blocks.stage.xhat[0] = self.belief.x1
        sim.set_state(x1[:, :nv], x1[:, nv : 2 * nv], x1[:, 2 * nv : nx])
        if self.ball is not None:  # the ball starts in the hand
            self.ball.hold(sim)
            x1[:, self.ball.ball_q] = sim.qpos[:, self.ball.ball_q]
            x1[:, nv + self.ball.ball_v] = sim.qvel[:, self.ball.ball_v]
        try:
            sim.forward()
        except mjstep.StepError as exc:
            self.fault(f"{exc.reason} at x_1", exc.trials, 0)
        if self.buffer.d:  # every slot: sensors of x_1
            x1[:, self.buffer.slice] = np.tile(sim.sensordata[:, self.sidx], (1, self.buffer.d))

    def _plant_step(self, sim: mjstep.BatchStepper, t: int, b: int) -> None:
        """``u_t``, the noisy ``ctrl``, one MuJoCo step, the held ball, ``C0 xi_t``."""
        blk, C, Cu = self.blocks.stage, self.problem.C, self.P.Cu
        ut = blk.u[b]
        np.matmul(blk.xhat[b], self.L[t].T, out=ut)
        np.negative(ut, out=ut)
        for i in range(C.shape[0]):
            np.matmul(ut, C[i].T, out=Cu[i])
        if not kern.noisy_control(ut, blk.draws["eps"][b], Cu, sim.ctrl):
            self._fault_rows("non-finite control", sim.ctrl, t)
        if self.perturbation is not None:  # the field's force of x_t (ofc_mj.fields)
            self.perturbation.apply_force(sim)
        try:
            sim.step()
        except mjstep.StepError as exc:
            self.fault(exc.reason, exc.trials, t)
        if self.ball is not None and t + 2 <= self.tp.release:  # x_{t+2} still holds the ball
            self.ball.hold(sim)
        C0, nv, nx = self.problem.C0, self.nv, self.nx
        if C0.shape[1]:
            dx = blk.draws["xi"][b] @ C0[:nx].T
            sim.qpos += dx[:, :nv]
            sim.qvel += dx[:, nv : 2 * nv]
            sim.act += dx[:, 2 * nv :]

    def _next_state(self, sim: mjstep.BatchStepper, b: int) -> bool:
        """``x~_{t+1}`` and ``y_t``; True when ``x~_{t+1}`` is finite."""
        prob, blk, buf, P = self.problem, self.blocks.stage, self.buffer, self.P
        s_t = sim.sensordata[:, self.sidx]  # sensors of x_t
        if self.perturbation is not None:  # what the sensors deliver (ofc_mj.fields)
            s_t = self.perturbation.see(s_t)
        xt, yt = blk.x[b], blk.y[b]
        add = prob.D0.shape[1] > 0
        if add:
            np.matmul(blk.draws["omega"][b], prob.D0.T, out=P.D0)
        ok = kern.advance_state(sim.qpos, sim.qvel, sim.act, s_t, xt, P.D0, blk.x[b + 1], yt,
                                buf.n, buf.d, add)
        if prob.D.shape[0]:
            yt += np.einsum("nc,cij,nj->ni", blk.draws["eps_y"][b], prob.D, xt)
        return ok

    def _estimate(self, t: int, b: int) -> bool:
        """``xhat_{t+1}`` (``y[b]`` holds ``y_t``); True when it is finite."""
        prob, blk, P = self.belief, self.blocks.stage, self.P
        e = P.e
        ht, h_next = blk.xhat[b], blk.xhat[b + 1]
        np.matmul(ht, prob.H[t].T, out=P.H)
        np.subtract(blk.y[b], P.H, out=e)
        np.matmul(ht, prob.A[t].T, out=h_next)
        np.matmul(blk.u[b], prob.B[t].T, out=P.B)
        np.matmul(e, self.K[t].T, out=P.K)
        add = prob.E0.shape[1] > 0
        if add:
            np.matmul(blk.draws["eta"][b], prob.E0.T, out=P.E0)
        return kern.estimate_sum(h_next, P.B, P.K, P.E0, add)

    def step(self, sim: mjstep.BatchStepper, t: int) -> None:
        """Step index ``t`` (0-based): from ``(x~_t, xhat_t)`` to ``(x~_{t+1}, xhat_{t+1})``."""
        blk = self.blocks.stage
        b = t - self.blocks.t0
        self._plant_step(sim, t, b)
        state_ok = self._next_state(sim, b)
        estimate_ok = self._estimate(t, b)
        if not state_ok:
            self._fault_rows(f"non-finite state x_{t + 2}", blk.x[b + 1], t)
        if not estimate_ok:
            self._fault_rows(f"non-finite estimate x_{t + 2}", blk.xhat[b + 1], t)
        self.blocks.after_step(t)

    def release(self) -> None:
        """Give the work arrays back (:class:`ofc_mj.physics_blocks.Scratch`); only
        :meth:`result` may follow."""
        self.total = self.blocks.cost() if self.blocks.finished else None
        self.scratch.release()
        self.blocks = self.P = None

    def result(self) -> Trajectories:
        """The trajectories with their costs (a fault if a cost overflowed)."""
        total = self.total
        if not np.all(np.isfinite(total)):
            bad = np.nonzero(~np.isfinite(total))[0]
            self.fault("the cost overflowed", bad, self.problem.T - 1)
        return Trajectories.handed_over(self.x, self.xhat, self.u, self.y, total)
