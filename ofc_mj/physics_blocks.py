r"""The closed loop's time-first block of steps and its copies to the trajectories.

:class:`ofc_mj.physics_loop.ClosedLoop` steps all trials with ``(N, .)`` arrays of
one step, contiguous: they are slices of a *stage* holding ``BLOCK`` steps
time-first, ``(steps, trials, .)``::

    stage.x[b], stage.xhat[b]   x~_{t0+b}, xhat_{t0+b}        (b = 0 .. BLOCK)
    stage.u[b], stage.y[b]      u_{t0+b}, y_{t0+b}             (b = 0 .. BLOCK-1)
    stage.draws[k][b]           the draws of step t0+b (eps, xi, eps_y, omega, eta)

while the caller's arrays are trials-first, ``(trials, steps, .)``: a step's
slice of those is a row every ``T n`` entries, a page apart, which made copying a
step in or out cost more than its arithmetic.  When a block is done, the cost
terms of its steps are formed::

    q_t = sum((x_t Q_t) * x_t, axis=1)       r_t = sum((u_t R_t) * u_t, axis=1)

(numpy on the stacked steps: per step the products and sums of :func:`cost`), the
block is copied out (:func:`ofc_mj.physics_kernels.to_trials_first`, the loop over
the trials outside), its last state and estimate become the first of the next
block, and the next block's draws are copied in (``to_time_first``).  The cost
is ``sum_t q_t`` over the steps with ``Q_t != 0`` followed by ``sum_t r_t``,
added in that order: the numbers of :func:`cost`.

At the end of a block nothing else runs: with two or more batch threads the
copies are split by trials between the loop's thread and one helper thread
(:func:`split_trials`; they are nogil loops), which halves their time.
(Copying in a helper thread while the loop goes on did not pay: between two
batch steps its copies competed with the loop for the memory, during one with
the batch's threads for the cores.)

The stage comes from one buffer (:class:`Scratch`) that the next run may reuse:
fresh memory costs a page fault per page at its first write.
"""

from __future__ import annotations

import dataclasses
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ofc_mj import physics_kernels as kern
from ofc_mj.noise import Noise
from ofc_mj.problem import Problem

__all__ = ["BLOCK", "SCRATCH_BYTES", "Blocks", "Outputs", "Scratch", "Stage", "cost"]

#: Steps held time-first in a stage.
BLOCK = 16
#: Largest work buffer kept between runs (bytes).
SCRATCH_BYTES = 64 * 2**20
#: The draws of a step: fields of :class:`ofc_mj.noise.Noise`.
DRAWS = ("eps", "xi", "eps_y", "omega", "eta")

_spare: list[np.ndarray] = []
_helper: ThreadPoolExecutor | None = None
_helper_lock = threading.Lock()


def _forget_helper() -> None:
    """In a forked child: the parent's helper thread does not exist there."""
    global _helper, _helper_lock
    _helper, _helper_lock = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_helper)


def split_trials(fn: Callable[[int, int], None], n_trials: int, parts: int) -> None:
    """``fn(i0, i1)`` over the trials ``0 .. n_trials - 1``: all of them when ``parts``
    is 1, else the second half in a helper thread (one per process, started on
    first use, and anew in a forked child) while the caller does the first;
    exceptions are raised here."""
    global _helper
    if parts < 2 or n_trials < 2:
        fn(0, n_trials)
        return
    with _helper_lock:
        if _helper is None:
            _helper = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ofc_mj-copy")
    half = n_trials // 2
    other = _helper.submit(fn, half, n_trials)
    try:
        fn(0, half)
    finally:
        other.result()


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


class Stage:
    """One block of steps, time-first (module docstring)."""

    def __init__(self, work: dict[str, np.ndarray]) -> None:
        self.x, self.xhat, self.u, self.y = work["x"], work["xhat"], work["u"], work["y"]
        self.draws = {k: work[k] for k in DRAWS}


def stage_shapes(N: int, prob: Problem, noise: Noise) -> dict[str, tuple[int, ...]]:
    """Shapes of the stage and of the cost terms, for :class:`Scratch`."""
    B, n, m, p = BLOCK, prob.n, prob.m, prob.p
    shapes: dict[str, tuple[int, ...]] = {"q": (prob.T, N), "r": (prob.T - 1, N)}
    shapes |= {"x": (B + 1, N, n), "xhat": (B + 1, N, n), "u": (B, N, m), "y": (B, N, p)}
    shapes |= {k: (B, N, getattr(noise, k).shape[2]) for k in DRAWS}
    return shapes


class Blocks:
    """The stage of a run, its copies to and from the trajectories and draws, the cost.

    ``stage`` holds the steps ``t0 .. t0 + BLOCK - 1``; :meth:`after_step` moves on at
    the end of a block (see the module docstring).
    """

    def __init__(self, work: dict[str, np.ndarray], prob: Problem, noise: Noise,
                 out: Outputs, *, used: dict[str, int], threads: int = 1) -> None:
        self.out, self.S, self.threads = out, prob.T - 1, threads
        self.N = noise.n_trials
        self.stage = Stage(work)
        self.t0 = 0
        self.source = {k: getattr(noise, k) for k in DRAWS if used[k]}
        self.Q, self.R = prob.Q, prob.R
        self.q_steps = np.nonzero(np.any(prob.Q != 0, axis=(1, 2)))[0]
        self.q, self.r = work["q"], work["r"]
        self.finished = False  # every step is in the trajectories

    def _load(self, t0: int, i0: int, i1: int) -> None:
        """Trials ``i0 .. i1 - 1``: the draws of the steps ``t0 .. t0 + BLOCK - 1``
        (those before the last)."""
        nb = min(BLOCK, self.S - t0)
        for k, a in self.source.items():
            kern.to_time_first(a[i0:i1, t0 : t0 + nb], self.stage.draws[k][:nb, i0:i1])

    def _store(self, nx: int, nu: int, i0: int, i1: int) -> None:
        """Trials ``i0 .. i1 - 1``: states ``t0 .. t0 + nx - 1``, controls and readings
        ``t0 .. t0 + nu - 1`` out."""
        stage, out, t0 = self.stage, self.out, self.t0
        kern.to_trials_first(stage.x[:nx, i0:i1], out.x[i0:i1, t0 : t0 + nx])
        kern.to_trials_first(stage.xhat[:nx, i0:i1], out.xhat[i0:i1, t0 : t0 + nx])
        kern.to_trials_first(stage.u[:nu, i0:i1], out.u[i0:i1, t0 : t0 + nu])
        kern.to_trials_first(stage.y[:nu, i0:i1], out.y[i0:i1, t0 : t0 + nu])

    def _copy(self, fn: Callable[[int, int], None]) -> None:
        split_trials(fn, self.N, self.threads)

    def _cost_terms(self, nx: int, nu: int) -> None:
        """``q_t`` (the steps with ``Q_t != 0``) and ``r_t`` of the block's steps."""
        stage, t0 = self.stage, self.t0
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
        """The draws of the first block."""
        self._copy(lambda i0, i1: self._load(0, i0, i1))

    def after_step(self, t: int) -> None:
        """After step ``t``: at the end of a block, move on (the last: copy everything)."""
        b = t - self.t0
        if t + 1 == self.S:
            self._cost_terms(b + 2, b + 1)
            self._copy(lambda i0, i1: self._store(b + 2, b + 1, i0, i1))
            self.finished = True
        elif b + 1 == BLOCK:
            self._cost_terms(BLOCK, BLOCK)
            self._copy(self._next_block)
            self.t0 += BLOCK

    def _next_block(self, i0: int, i1: int) -> None:
        """Trials ``i0 .. i1 - 1``: the block out, its last state and estimate the next
        block's first, the next block's draws in."""
        self._store(BLOCK, BLOCK, i0, i1)
        stage = self.stage
        stage.x[0, i0:i1], stage.xhat[0, i0:i1] = stage.x[BLOCK, i0:i1], stage.xhat[BLOCK, i0:i1]
        self._load(self.t0 + BLOCK, i0, i1)

    def store_partial(self, t: int) -> None:
        """States up to ``x_t`` and controls, readings before step ``t`` to the trajectories."""
        if not self.finished:
            done = t - self.t0
            self._store(done + 1, done, 0, self.N)
