r"""A believed body and a real body: the controller of one, executed on the other.

Notes, section 6: the nervous system calibrates an internal model and
re-optimises its feedback law for what it *believes* the body is.  The belief is
a :class:`ofc_mj.tasks.TaskProblem` (its problem ``A_b, B_b, H_b``, from the plant's
linear model with any believed force field as affine terms:
:func:`with_field`); the controller ``(L, K)`` is solved on it.  The real body is
another TaskProblem of the same layout (real matrices ``A, B, H`` and noises
``C, C0, D, D0``).  The closed loop is

.. math::

    x_{t+1} &= A x_t + B (u_t + \textstyle\sum_i \varepsilon_i C_i u_t) + C_0 \xi_t,
    \qquad y_t = H x_t + \textstyle\sum_i \varepsilon'_i D_i x_t + D_0 \omega_t, \\
    \hat x_{t+1} &= A_b \hat x_t + B_b u_t + K_t (y_t - H_b \hat x_t) + E_0 \eta_t,
    \qquad u_t = -L_t \hat x_t,

with ``x_1 ~ N(x1, S1)`` of the real problem and ``xhat_1 = x1`` of the belief:
the estimator predicts with the believed ``A_b, B_b`` (and reads with ``H_b``),
the plant moves by the real ones.  With ``z = [x; xhat]`` it is ``z' = F z +
noise``,

.. math::  F_t = \begin{bmatrix} A & -B L \\ K H & A_b - B_b L - K H_b \end{bmatrix},

and :func:`evaluate` propagates its mean and covariance exactly (the noise terms of
:func:`ofc_mj.evaluate.evaluate`, from the real problem; ``E0`` from the belief);
the cost is the real problem's ``Q``, ``R``.  With belief = real body the numbers
are those of :func:`ofc_mj.evaluate.evaluate`, bit for bit (the same operations).

Engines (:func:`run_engines`, common random numbers as
:func:`ofc_mj.sims.common.run_engines`): the linear engine :func:`simulate` runs
the real body's linear model (with the real field's terms) under the believed
estimator; MuJoCo runs the plant itself with the real field written into
``qfrc_applied`` before every step and the believed estimator
(:func:`ofc_mj.physics.run` with ``belief=`` and ``perturbation=``).  A visual
shift (:class:`ofc_mj.fields.VisualShift`) replaces the hand's position readings
in both engines (in the delay buffer, what the sensors deliver).  With belief =
real body and no perturbation both engines give today's results bit for bit
(tested).

Feed-forward adaptation (the desired-trajectory rival of re-optimisation):
:func:`feedforward_gains` adds to a fixed ``L`` the command ``u_ff,t`` (through the
constant-1 entry, so it passes the motor noise like any command) that brings the
mean hand path on the real body back to a given one, by least squares on the
exact mean (it is affine in ``u_ff``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import blas, tasks, validation
from ofc_mj.evaluate import Evaluation, propagate
from ofc_mj.fields import ForceField, Perturbation, VisualShift, field_model
from ofc_mj.noise import (
    Noise,
    RngLike,
    draw_noise,
    resolve_noise,
)
from ofc_mj.problem import Problem
from ofc_mj.simulate import SupportsGains, Trajectories, _closed_loop, check_gains

__all__ = [
    "Gains",
    "evaluate",
    "feedforward_gains",
    "mean_path",
    "run_engines",
    "simulate",
    "with_field",
    "with_model",
]


@dataclasses.dataclass(frozen=True, eq=False)
class Gains:
    """A controller given by its gains: ``L`` (T-1, m, n), ``K`` (T-1, n, p)."""

    L: np.ndarray
    K: np.ndarray


def with_model(tp: tasks.TaskProblem, model) -> tasks.TaskProblem:
    """``tp`` rebuilt on another affine model of its plant (same task, noise, delay, layout)."""
    nx = tp.nx
    out = tasks.build(
        model, tp.plant, tp.task, tp.noise, delay=tp.delay, x1=tp.base.x1[:nx],
        S1=tp.base.S1[:nx, :nx], encoding=tp.encoding,
        sensors=[int(i) for i in tp.sensor_index], release=tp.release,
    )
    if out.state_names != tp.state_names:
        raise ValueError("the rebuilt task has another state layout (use encoding='constant')")
    return out


def with_field(tp: tasks.TaskProblem, field: ForceField | None) -> tasks.TaskProblem:
    """``tp`` with ``field``'s terms in its linear model (:func:`ofc_mj.fields.field_model`)."""
    if field is None or field.is_zero:
        return tp
    return with_model(tp, field_model(tp.model, tp.plant, field))


def _check_pair(real: Problem, belief: Problem) -> None:
    validation.instance("real", real, Problem, "an ofc_mj.Problem")
    validation.instance("belief", belief, Problem, "an ofc_mj.Problem")
    want, got = (real.T, real.n, real.m, real.p), (belief.T, belief.n, belief.m, belief.p)
    if want != got:
        raise ValueError(f"belief must have (T, n, m, p) = {want} as the real problem, got {got}")


def evaluate(real: Problem, belief: Problem, L: ArrayLike, K: ArrayLike) -> Evaluation:
    """Exact moments and cost of ``(L, K)`` with the estimator of ``belief`` on ``real``.

    See the module docstring; ``belief = real`` gives :func:`ofc_mj.evaluate.evaluate`.

    Raises:
      TypeError: a problem that is not a Problem.
      ValueError: problems of different sizes, gains of the wrong shape.
      FloatingPointError: the moments overflowed (names the step).
    """
    _check_pair(real, belief)
    T, n, m, p = real.T, real.n, real.m, real.p
    L = validation.array("L", L, shape=(T - 1, m, n))
    K = validation.array("K", K, shape=(T - 1, n, p))
    # small products: BLAS threads only contend (measured 20x slower on a shared machine)
    with blas.one_thread():
        return propagate(real, belief, L, K, who="mismatch.evaluate")


def _transition(A, B, H, Ab, Bb, Hb, L, K) -> np.ndarray:
    """``F_t`` of the module docstring."""
    BL, KH = B @ L, K @ H
    BbL, KHb = Bb @ L, K @ Hb
    return np.block([[A, -BL], [KH, Ab - BbL - KHb]])


def _vision_rows(real_tp: tasks.TaskProblem, pert: Perturbation) -> tuple[np.ndarray, bool]:
    """Where the seen positions go in the linear engine: buffer entries, or readings (d = 0)."""
    if real_tp.delay:
        newest = np.arange(real_tp.problem.n)[real_tp.buffer_layout.newest]
        return newest[pert.position_rows], True
    return pert.position_rows, False


def simulate(
    real: tasks.TaskProblem | Problem,
    solution: SupportsGains,
    *,
    belief: Problem | None = None,
    vision: VisualShift | None = None,
    n_trials: int | None = None,
    rng: RngLike | None = None,
    noise: Noise | None = None,
) -> Trajectories:
    """The linear engine: the real body's model, the believed estimator (module docstring).

    Args:
      real: the real body (its problem's ``A`` holds any real field's terms:
        :func:`with_field`); a TaskProblem is needed for ``vision``.
      solution: the controller (``L``, ``K``), normally solved on ``belief``.
      belief: the estimator's problem (default: the real one).
      vision: a visual shift of the hand's position readings, or None.
      n_trials, rng, noise: as :func:`ofc_mj.simulate.simulate`.

    Returns:
      :class:`ofc_mj.simulate.Trajectories` (cost with the real ``Q``, ``R``); belief =
      real and no vision give :func:`ofc_mj.simulate.simulate`'s, bit for bit.
    """
    tp = real if isinstance(real, tasks.TaskProblem) else None
    problem = tp.problem if tp is not None else real
    belief = problem if belief is None else belief
    _check_pair(problem, belief)
    L, K = check_gains(problem, solution)
    noise = resolve_noise(problem, n_trials=n_trials, rng=rng, noise=noise)
    see = None
    if vision is not None:
        if tp is None:
            raise TypeError("vision needs the real body as a TaskProblem")
        pert = Perturbation(tp, vision=vision)
        rows, in_state = _vision_rows(tp, pert)
        see = _Seen(np.asarray(tp.plant.position_index, int)[:2], rows, in_state, vision)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _closed_loop(problem, L, K, noise, belief=belief, seen=see)
    if not np.all(np.isfinite(out[-1])):
        raise FloatingPointError("mismatch.simulate: a trial's cost overflowed")
    return Trajectories.handed_over(*out)


@dataclasses.dataclass(frozen=True)
class _Seen:
    """What the sensors report of the hand under a visual shift: ``vision.seen`` of the
    hand's position (state entries ``hand``) in the sensor rows ``rows``, which are
    the newest slot of the delay buffer when ``in_state`` (else the readings)."""

    hand: np.ndarray
    rows: np.ndarray
    in_state: bool
    vision: VisualShift

    def reading(self, xt: np.ndarray, clean: np.ndarray) -> None:
        if not self.in_state:
            clean[:, self.rows] = self.vision.seen(xt[:, self.hand])

    def state(self, xt: np.ndarray, x_next: np.ndarray) -> None:
        if self.in_state:
            x_next[:, self.rows] = self.vision.seen(xt[:, self.hand])


def run_engines(
    body: tasks.TaskProblem,
    solution: SupportsGains,
    *,
    belief: tasks.TaskProblem | None = None,
    field: ForceField | None = None,
    vision: VisualShift | None = None,
    n_trials: int,
    seed: int,
    engine: str = "both",
) -> dict[str, Trajectories]:
    """The controller of ``belief`` on the real body ``body`` + ``field``, in each engine.

    ``body`` is the real plant's task without the field (the field is applied
    as its linear terms in the linear engine and as ``qfrc_applied`` in MuJoCo);
    ``belief`` (default ``body``) the task the estimator predicts with.  The noise
    is drawn as :func:`ofc_mj.sims.common.run_engines` does (same seed, same draws).
    """
    from ofc_mj import physics
    from ofc_mj.sims.base import check_engine

    engines = check_engine(engine)
    believed = (body if belief is None else belief).problem
    real_linear = with_field(body, field)
    noise = draw_noise(body.problem, n_trials, rng=np.random.default_rng(seed))
    pert = Perturbation(body, field=field, vision=vision)
    out: dict[str, Trajectories] = {}
    with blas.one_thread():
        for e in engines:
            if e == "linear":
                out[e] = simulate(real_linear, solution, belief=believed, vision=vision,
                                  noise=noise)
            else:
                out[e] = physics.run(body, solution, noise=noise, belief=believed,
                                     perturbation=pert)
    return out


def mean_path(real: Problem, belief: Problem, solution: SupportsGains) -> np.ndarray:
    """The exact mean state (T, n) of the mismatched loop (the mean part of :func:`evaluate`)."""
    _check_pair(real, belief)
    L, K = check_gains(real, solution)
    with blas.one_thread():
        return _mean_response(real, belief, L, K, inject=False)[:, :, 0]


def _mean_response(real: Problem, belief: Problem, L, K, *, inject: bool = True) -> np.ndarray:
    """Mean ``x`` (T, n, 1 + (T-1) m): the path, and its change per unit ``u_ff,t,j``."""
    T, n, m = real.T, real.n, real.m
    M = 1 + (T - 1) * m if inject else 1
    Z = np.zeros((2 * n, M))
    Z[:n, 0], Z[n:, 0] = real.x1, belief.x1
    out = np.empty((T, n, M))
    out[0] = Z[:n]
    for t in range(T - 1):
        F = _transition(real.A[t], real.B[t], real.H[t], belief.A[t], belief.B[t],
                        belief.H[t], L[t], K[t])
        Z = F @ Z
        if inject:
            cols = slice(1 + t * m, 1 + (t + 1) * m)
            Z[:n, cols] += real.B[t]
            Z[n:, cols] += belief.B[t]
        out[t + 1] = Z[:n]
    return out


def feedforward_gains(
    real: tasks.TaskProblem, belief: tasks.TaskProblem, solution: SupportsGains,
    target: ArrayLike, *, rows: ArrayLike, weights: ArrayLike | None = None,
) -> tuple[Gains, np.ndarray, float]:
    """``L`` plus the feed-forward command that brings the mean of ``rows`` back to ``target``.

    Args:
      real, belief: the real body (with the field's terms) and the estimator's model.
      solution: the fixed gains (``K`` is kept; ``L``'s constant column takes ``u_ff``).
      target: (T, len(rows)) the mean path wanted for those state entries.
      rows: plant-state entries matched; weights: per entry (default 1).

    Returns:
      ``(Gains, u_ff (T-1, m), largest |mean - target| of the result)``; the mean is affine
      in ``u_ff`` (the constant entry of ``xhat`` stays 1), so least squares is exact.
    """
    c = real.const_index
    if c is None:
        raise ValueError("feedforward_gains needs the constant-1 encoding")
    L, K = check_gains(real.problem, solution)
    rows = np.asarray(rows, dtype=int)
    target = validation.array("target", target, shape=(real.problem.T, rows.size))
    w = np.ones(rows.size) if weights is None else validation.array("weights", weights,
                                                                    shape=(rows.size,))
    with blas.one_thread():
        resp = _mean_response(real.problem, belief.problem, L, K)[:, rows]  # (T, r, M)
        J = (resp[:, :, 1:] * w[None, :, None]).reshape(-1, resp.shape[2] - 1)
        b = ((target - resp[:, :, 0]) * w).reshape(-1)
        ff = np.linalg.lstsq(J, b, rcond=None)[0].reshape(real.problem.T - 1, real.problem.m)
    L2 = np.array(L)
    L2[:, :, c] -= ff
    gains = Gains(L=L2, K=np.array(K))
    mean = evaluate(real.problem, belief.problem, L2, K).x_mean[:, rows]
    return gains, ff, float(np.abs(mean - target).max())
