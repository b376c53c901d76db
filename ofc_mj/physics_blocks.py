r"""The closed loop's time-first blocks of steps and their copies to the trajectories.

:class:`ofc_mj.physics_loop.ClosedLoop` steps all trials with ``(N, .)`` arrays of
one step, contiguous: they are slices of a *stage* holding ``BLOCK`` steps
time-first, ``(steps, trials, .)``::

    stage.x[b], stage.xhat[b]   x~_{t0+b}, xhat_{t0+b}        (b = 0 .. BLOCK)
    stage.u[b], stage.y[b]      u_{t0+b}, y_{t0+b}             (b = 0 .. BLOCK-1)
    stage.draws[k][b]           the draws of step t0+b (eps, xi, eps_y, omega, eta)

while the caller's arrays are trials-first, ``(trials, steps, .)``: a step's
slice of those is a row every ``T n`` entries, a page apart, which made copying a
step in or out cost more than its arithmetic.  Two stages alternate: when a
block is done, the state and estimate that start the next block are copied into
the other stage, the cost terms of the finished one's steps are formed::

    q_t = sum((x_t Q_t) * x_t, axis=1)       r_t = sum((u_t R_t) * u_t, axis=1)

(numpy on the stacked steps: per step the products and sums of :func:`cost`),
and it is copied out (:func:`ofc_mj.physics_kernels.to_trials_first`) while the
draws of the block after the next are copied into it (``to_time_first``).  With
a ``pool`` (one worker thread) those copies run in its thread, without the GIL,
while the loop goes on; the loop waits for them only before it reuses the
stage.  The cost is then ``sum_t q_t`` over the steps with ``Q_t != 0`` followed
by ``sum_t r_t``, added in that order: the numbers of :func:`cost`.

The stages come from one buffer (:class:`Scratch`) that the next run may reuse:
fresh memory costs a page fault per page at its first write.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import Executor, Future

import numpy as np

from ofc_mj import physics_kernels as kern
from ofc_mj.noise import Noise
from ofc_mj.problem import Problem

__all__ = ["BLOCK", "SCRATCH_BYTES", "Blocks", "Outputs", "Scratch", "cost"]

#: Steps held time-first in a stage.
BLOCK = 16
#: Largest work buffer kept between runs (bytes).
SCRATCH_BYTES = 64 * 2**20
#: The draws of a step: fields of :class:`ofc_mj.noise.Noise`.
DRAWS = ("eps", "xi", "eps_y", "omega", "eta")

_spare: list[np.ndarray] = []


def cost(problem: Problem, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``sum_t x_t' Q_t x_t + sum_t u_t' R_t u_t`` per trial, over the steps given."""
    S = x.shape[1]
    total = np.zeros(x.shape[0])
    for t in np.nonzero(np.any(problem.Q[:S] != 0, axis=(1, 2)))[0]:
        total += np.sum((x[:, t] @ problem.Q[t]) * x[:, t], axis=1)
    for t in range(S - 1):
        total += np.sum((u[:, t] @ problem.R[t]) * u[:, t], axis=1)
    return total


class Scratch:
    """Work arrays of the given shapes, carved out of one buffer kept for the next run.

    At most one buffer of at most :data:`SCRATCH_BYTES` is kept per process.
    """

    def __init__(self, shapes: dict[str, tuple[int, ...]]) -> None:
        sizes = {k: int(np.prod(s)) for k, s in shapes.items()}
        total = sum(sizes.values())
        buf = _spare.pop() if _spare else None
        if buf is None or buf.size < total:
            buf = np.empty(total)
        self.buffer, start = buf, 0
        self.arrays: dict[str, np.ndarray] = {}
        for k, shape in shapes.items():
            self.arrays[k] = buf[start : start + sizes[k]].reshape(shape)
            start += sizes[k]

    def release(self) -> None:
        """Keep the buffer for the next run (its arrays must not be used after)."""
        if self.buffer.nbytes <= SCRATCH_BYTES and not _spare:
            _spare.append(self.buffer)


@dataclasses.dataclass(frozen=True)
class Outputs:
    """The trajectories, trials-first: x, xhat (N, T, n), u (N, T-1, m), y (N, T-1, p)."""

    x: np.ndarray
    xhat: np.ndarray
    u: np.ndarray
    y: np.ndarray


class _Stage:
    """One block of steps, time-first (module docstring)."""

    def __init__(self, work: dict[str, np.ndarray], i: int) -> None:
        self.x, self.xhat = work[f"x{i}"], work[f"xhat{i}"]
        self.u, self.y = work[f"u{i}"], work[f"y{i}"]
        self.draws = {k: work[f"{k}{i}"] for k in DRAWS}


def stage_shapes(N: int, prob: Problem, noise: Noise) -> dict[str, tuple[int, ...]]:
    """Shapes of the two stages and of the cost terms, for :class:`Scratch`."""
    B, n, m, p = BLOCK, prob.n, prob.m, prob.p
    shapes: dict[str, tuple[int, ...]] = {"q": (prob.T, N), "r": (prob.T - 1, N)}
    for i in (0, 1):
        shapes |= {f"x{i}": (B + 1, N, n), f"xhat{i}": (B + 1, N, n), f"u{i}": (B, N, m),
                   f"y{i}": (B, N, p)}
        shapes |= {f"{k}{i}": (B, N, getattr(noise, k).shape[2]) for k in DRAWS}
    return shapes


def _run(jobs: list[tuple]) -> None:
    for copy, a, out in jobs:
        copy(a, out)


class Blocks:
    """The two stages of a run and the copies between them and the trajectories.

    ``cur`` is the stage of the steps ``t0 .. t0 + BLOCK - 1``; :meth:`after_step`
    moves on at the end of a block (see the module docstring).
    """

    def __init__(self, work: dict[str, np.ndarray], prob: Problem, noise: Noise,
                 out: Outputs, *, used: dict[str, int], pool: Executor | None) -> None:
        self.out, self.pool = out, pool
        self.S = prob.T - 1
        self.stages = [_Stage(work, 0), _Stage(work, 1)]
        self.cur = self.stages[0]
        self.t0 = 0
        self.source = {k: getattr(noise, k) for k in DRAWS if used[k]}
        self.Q, self.R = prob.Q, prob.R
        self.q_steps = np.nonzero(np.any(prob.Q != 0, axis=(1, 2)))[0]
        self.q, self.r = work["q"], work["r"]
        self.pending: Future | None = None
        self.finished = False  # every step is in the trajectories

    def _copies(self, done: _Stage | None, t0: int, nx: int, nu: int,
                coming: _Stage | None, t1: int) -> list[tuple]:
        """Steps ``t0 ..`` of ``done`` to the trajectories (``nx`` states, ``nu`` controls
        and readings), then the draws of steps ``t1 ..`` into ``coming`` (None: none)."""
        out, jobs = self.out, []
        if done is not None:
            jobs += [(kern.to_trials_first, done.x[:nx], out.x[:, t0 : t0 + nx]),
                     (kern.to_trials_first, done.xhat[:nx], out.xhat[:, t0 : t0 + nx]),
                     (kern.to_trials_first, done.u[:nu], out.u[:, t0 : t0 + nu]),
                     (kern.to_trials_first, done.y[:nu], out.y[:, t0 : t0 + nu])]
        if coming is not None:
            nb = min(BLOCK, self.S - t1)
            jobs += [(kern.to_time_first, a[:, t1 : t1 + nb], coming.draws[k][:nb])
                     for k, a in self.source.items()]
        return jobs

    def _copy(self, jobs: list[tuple], later: bool) -> None:
        """Run the copies here, or (``later``, with a pool) in the pool's thread."""
        if later and self.pool is not None:
            self.pending = self.pool.submit(_run, jobs)
        else:
            _run(jobs)

    def wait(self) -> None:
        """Until the submitted copies are done (their errors raised here)."""
        pending, self.pending = self.pending, None
        if pending is not None:
            pending.result()

    def _cost_terms(self, stage: _Stage, t0: int, nx: int, nu: int) -> None:
        """``q_t`` (the steps with ``Q_t != 0``) and ``r_t`` of the stage's steps."""
        q = self.q_steps[(self.q_steps >= t0) & (self.q_steps < t0 + nx)]
        if q.size:
            xs = stage.x[q - t0]
            self.q[q] = np.sum(np.matmul(xs, self.Q[q]) * xs, axis=-1)
        us = stage.u[:nu]
        np.sum(np.matmul(us, self.R[t0 : t0 + nu]) * us, axis=-1, out=self.r[t0 : t0 + nu])

    def cost(self) -> np.ndarray:
        """``sum_t q_t`` then ``sum_t r_t`` per trial, added term by term (every step stored)."""
        total = np.zeros(self.q.shape[1])
        for t in self.q_steps:
            total += self.q[t]
        for t in range(self.S):
            total += self.r[t]
        return total

    # -------------------------------------------------------------- the loop's calls
    def begin(self) -> None:
        """The draws of the first block, and of the second (in the pool's thread)."""
        self._copy(self._copies(None, 0, 0, 0, self.cur, 0), later=False)
        if BLOCK < self.S:
            self._copy(self._copies(None, 0, 0, 0, self.stages[1], BLOCK), later=True)

    def after_step(self, t: int) -> None:
        """After step ``t``: at the end of a block, move on (the last: copy everything)."""
        b = t - self.t0
        if t + 1 == self.S:
            self.wait()
            self._cost_terms(self.cur, self.t0, b + 2, b + 1)
            self._copy(self._copies(self.cur, self.t0, b + 2, b + 1, None, 0), later=False)
            self.finished = True
        elif b + 1 == BLOCK:
            self.wait()
            done, nxt = self.cur, self.stages[1] if self.cur is self.stages[0] else self.stages[0]
            nxt.x[0], nxt.xhat[0] = done.x[BLOCK], done.xhat[BLOCK]
            t0, self.t0, self.cur = self.t0, self.t0 + BLOCK, nxt
            self._cost_terms(done, t0, BLOCK, BLOCK)
            t1 = self.t0 + BLOCK  # the draws of the block after the next, into done
            jobs = self._copies(done, t0, BLOCK, BLOCK, done if t1 < self.S else None, t1)
            self._copy(jobs, later=True)

    def store_partial(self, t: int) -> None:
        """States up to ``x_t`` and controls, readings before step ``t`` to the trajectories."""
        self.wait()
        if not self.finished:
            done = t - self.t0
            self._copy(self._copies(self.cur, self.t0, done + 1, done, None, 0), later=False)
