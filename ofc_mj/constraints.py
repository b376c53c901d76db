r"""Task-error constraints: rows ``scale * (D x_t - target)`` on the plant state at a step.

A :class:`Constraint` at step ``t`` (1-based, ``1 <= t <= T``) contributes the
error rows ``e = scale * (D x_t - target)`` of the task (see :mod:`ofc_mj.tasks`
for how they become ``Q_t``).  The helpers make the usual ones from a plant:
:func:`linear` (any rows on plant-state entries), :func:`states`, :func:`point`
(all positions), :func:`forces` (newtons), :func:`line`, :func:`difference`,
:func:`body_position` and :func:`endpoint` (the arm's end-effector
``X_1 + ... + X_M``), :func:`track` (one constraint per step); :func:`step_at`
converts msec to steps.  All are re-exported by :mod:`ofc_mj.tasks`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import validation

if TYPE_CHECKING:
    from ofc_mj.plants import Plant

__all__ = [
    "Constraint",
    "body_position",
    "difference",
    "endpoint",
    "forces",
    "line",
    "linear",
    "point",
    "states",
    "step_at",
    "track",
]


def read_only(arr: np.ndarray) -> np.ndarray:
    """A read-only contiguous copy (or view) of ``arr``."""
    arr = np.ascontiguousarray(arr)
    arr.flags.writeable = False
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class Constraint:
    """Task error rows ``scale * (D x_step - target)`` on the plant state at one step.

    Args:
      step: the step, 1-based (``1 <= step <= T``; msec / 10, see :func:`step_at`).
      D: (k, nx) rows acting on the plant state.
      target: (k,) target values (physical units).
      scale: factor on the rows (reading R10: a target of half the size is ``scale=2``).
    """

    step: int
    D: np.ndarray
    target: np.ndarray
    scale: float = 1.0

    def __post_init__(self) -> None:
        step = validation.integer("step", self.step, low=1)
        D = validation.array("D", self.D)
        if D.ndim == 1:
            D = D[None]
        if D.ndim != 2 or D.shape[0] == 0:
            raise ValueError(f"D must have shape (k, nx) with k >= 1, got {D.shape}")
        target = validation.array("target", self.target)
        if target.ndim == 0:
            target = target[None]
        if target.shape != (D.shape[0],):
            raise ValueError(
                f"target must have shape ({D.shape[0]},) (one per row of D), got {target.shape}"
            )
        object.__setattr__(self, "step", step)
        object.__setattr__(self, "D", read_only(D))
        object.__setattr__(self, "target", read_only(target))
        object.__setattr__(
            self, "scale", validation.real("scale", self.scale, low=0, low_open=True)
        )

    @property
    def k(self) -> int:
        """Number of error rows."""
        return self.D.shape[0]


# --------------------------------------------------------------------------- helpers
def step_at(ms: float, *, dt: float = 0.01) -> int:
    """The step of a time in msec: ``ms / (1000 dt)`` (reading R5), which must be whole."""
    steps = validation.real("ms", ms) / (1000.0 * validation.real("dt", dt, low=0, low_open=True))
    k = round(steps)
    if not math.isclose(steps, k, rel_tol=0, abs_tol=1e-9) or k < 1:
        raise ValueError(f"ms must be a positive whole number of {1000 * dt:g} ms steps, got {ms}")
    return int(k)


def _nx(plant: Plant) -> int:
    return int(plant.nx)


def linear(
    plant: Plant,
    step: int,
    coeffs: ArrayLike,
    index: ArrayLike,
    target: ArrayLike,
    *,
    scale: float = 1.0,
) -> Constraint:
    """``coeffs @ x[index] = target``: (k, len(index)) coefficients on plant-state entries."""
    nx = _nx(plant)
    index = np.asarray(index, dtype=int).reshape(-1)
    if index.size == 0 or np.any(index < 0) or np.any(index >= nx):
        raise ValueError(f"index must be plant-state entries in 0..{nx - 1}, got {index}")
    coeffs = validation.array("coeffs", coeffs)
    if coeffs.ndim == 1:
        coeffs = coeffs[None]
    if coeffs.ndim != 2 or coeffs.shape[1] != index.size:
        raise ValueError(
            f"coeffs must have shape (k, {index.size}) (one column per index), got {coeffs.shape}"
        )
    D = np.zeros((coeffs.shape[0], nx))
    if np.unique(index).size == index.size:
        D[:, index] += coeffs  # (as np.add.at, which is slow, for distinct entries)
    else:
        np.add.at(D, (slice(None), index), coeffs)  # repeated entries add up
    return Constraint(step, D, target, scale)


def states(
    plant: Plant, step: int, index: ArrayLike, target: ArrayLike, *, scale: float = 1.0
) -> Constraint:
    """``x[index] = target`` on plant-state entries (joint 'angles', forces, ...)."""
    index = np.asarray(index, dtype=int).reshape(-1)
    return linear(plant, step, np.eye(index.size), index, target, scale=scale)


def point(plant: Plant, step: int, target: ArrayLike, *, scale: float = 1.0) -> Constraint:
    """All the plant's positions (``Plant.position_index``) at ``target`` (a point target)."""
    return states(plant, step, plant.position_index, target, scale=scale)


def forces(plant: Plant, step: int, target: ArrayLike, *, scale: float = 1.0) -> Constraint:
    """Every actuator force (newtons) at ``target``: rows ``force_gain_i e_{force_index_i}``.

    (A first-order MuJoCo filter stores ``act = (1 - a) f``; ``Plant.force_gain``
    converts.  Sim 8's force-tracking level.)
    """
    frc = np.asarray(plant.force_index, dtype=int).reshape(-1)
    gain = np.asarray(getattr(plant, "force_gain", np.ones(frc.size)), dtype=float).reshape(-1)
    return linear(plant, step, np.diag(gain), frc, target, scale=scale)


def line(
    plant: Plant,
    step: int,
    normal: ArrayLike,
    offset: float = 0.0,
    *,
    index: ArrayLike | None = None,
    scale: float = 1.0,
) -> Constraint:
    """``normal . p = offset`` for the positions ``p`` (default ``Plant.position_index``).

    Sim 1's line through the origin at -20 deg: ``normal = (tan(-20 deg), -1)``.
    """
    index = plant.position_index if index is None else index
    return linear(plant, step, [normal], index, [offset], scale=scale)


def difference(
    plant: Plant, step: int, i: int, j: int, value: float = 0.0, *, scale: float = 1.0
) -> Constraint:
    """``p_i - p_j = value`` for positions number i, j of ``Plant.position_index`` (Sim 2)."""
    pos = np.asarray(plant.position_index, dtype=int)
    for name, v in (("i", i), ("j", j)):
        if not 0 <= v < pos.size:
            raise ValueError(f"{name} must be a position number in 0..{pos.size - 1}, got {v}")
    if i == j:
        raise ValueError(f"i and j must differ, got i = j = {i}")
    return linear(plant, step, [[1.0, -1.0]], [pos[i], pos[j]], [value], scale=scale)


def body_position(
    plant: Plant,
    step: int,
    target: ArrayLike,
    *,
    body: int | str,
    axes: ArrayLike | None = None,
    scale: float = 1.0,
) -> Constraint:
    """World position of a body's origin at ``target``, along ``axes`` (0/1/2 or 'x'/'y'/'z').

    The position is an affine function of ``qpos`` for chains of slide joints
    (checked: a ValueError otherwise); its coefficients come from ``mj_jac`` of
    ``Plant.model`` at ``Plant.x0``.  ``axes=None`` takes the axes along which
    the body can move.
    """
    import mujoco

    mjm = plant.model
    bid = body if isinstance(body, numbers.Integral) else mujoco.mj_name2id(
        mjm, mujoco.mjtObj.mjOBJ_BODY, str(body)
    )
    if not 0 < bid < mjm.nbody:
        raise ValueError(f"body must name a (non-world) body of the plant's model, got {body!r}")
    nv = mjm.nv
    if mjm.nq != nv:
        raise ValueError(f"body_position needs nq == nv (slide joints), got nq={mjm.nq}, nv={nv}")
    data = mujoco.MjData(mjm)

    def affine(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(mjm, data)
        mujoco.mj_comPos(mjm, data)
        jacp = np.zeros((3, nv))
        mujoco.mj_jacBody(mjm, data, jacp, None, bid)
        return jacp, data.xpos[bid].copy()

    q0 = np.asarray(plant.x0, dtype=float)[:nv]
    J, p0 = affine(q0)
    q1 = q0 + 1.0
    J1, p1 = affine(q1)
    tol = 1e-9 * max(1.0, np.abs(J).max(), np.abs(p0).max())
    if np.abs(J1 - J).max() > tol or np.abs(p1 - (p0 + J @ (q1 - q0))).max() > tol:
        raise ValueError(f"body {body!r}: its position is not affine in qpos (non-slide joints?)")
    if axes is None:
        axes = np.nonzero(np.abs(J).max(axis=1) > 0)[0]
    else:
        axes = np.array(
            [{"x": 0, "y": 1, "z": 2}[a] if isinstance(a, str) else int(a) for a in
             np.atleast_1d(np.asarray(axes, dtype=object))],
            dtype=int,
        )
    target = validation.array("target", target).reshape(-1)
    if target.shape != (axes.size,):
        raise ValueError(
            f"target must have shape ({axes.size},) (one per axis), got {target.shape}"
        )
    offset = p0 - J @ q0
    D = np.zeros((axes.size, _nx(plant)))
    D[:, :nv] = J[axes]
    return Constraint(step, D, target - offset[axes], scale)


def endpoint(
    plant: Plant,
    step: int,
    target: ArrayLike,
    *,
    body: int | str | None = None,
    axes: ArrayLike | None = None,
    scale: float = 1.0,
) -> Constraint:
    """The end-effector at ``target``.

    With ``body=None``, a plant with an ``endpoint`` row (the telescopic arm:
    ``endpoint @ x = X_1 + ... + X_M``, the height of the last point mass,
    Figure 1 of the notes) uses that row; otherwise the last body of the
    model, through :func:`body_position`.
    """
    row = getattr(plant, "endpoint", None)
    if body is None and axes is None and row is not None:
        return linear(plant, step, [np.asarray(row, dtype=float)], np.arange(_nx(plant)),
                      np.atleast_1d(target), scale=scale)
    body = plant.model.nbody - 1 if body is None else body
    return body_position(plant, step, target, body=body, axes=axes, scale=scale)


def track(
    make: Callable[..., Constraint],
    plant: Plant,
    steps: Iterable[int],
    targets: ArrayLike,
    **kwargs: Any,
) -> list[Constraint]:
    """One constraint per step, ``make(plant, step, target, **kwargs)`` (a tracking task).

    ``steps`` (S,) and ``targets`` (S, ...) pair up; e.g. ``track(endpoint, arm,
    range(1, T + 1), path)`` for a target at every step.
    """
    steps = list(steps)
    targets = list(np.asarray(targets, dtype=float))
    if len(steps) != len(targets):
        raise ValueError(
            f"targets must have one entry per step: {len(steps)} steps, {len(targets)} targets"
        )
    return [make(plant, int(s), tgt, **kwargs) for s, tgt in zip(steps, targets, strict=True)]

