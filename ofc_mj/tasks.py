r"""Tasks: a plant's linear model plus a task description, as an :class:`ofc_mj.Problem`.

Every simulation states its task with the objects of this module and calls
:func:`build`; the conventions are those of section 2 of the supplementary
notes (with the ERRATA readings cited below).

Plant.  ``model`` is the plant's affine model (``ofc_mj.linearize.AffineModel``)
in absolute coordinates, ``x' = A x + B u + c`` and
``sensordata(x, u) = Cy x + Dy u + cy``, with plant state ``x`` of size ``nx``.

Task error.  A :class:`Constraint` at step ``t`` (1-based, ``1 <= t <= T``)
contributes the error rows ``e = scale * (D x_t - target)``; a :class:`Stop`
at step ``t`` contributes ``w_v`` times the plant's velocities and ``w_f``
times its forces (``Plant.velocity_index``, ``Plant.force_index``; for a
second-order filter the force ``f``, not ``g``: ERRATA 7).  With ``E_t`` all
rows at step ``t``::

    Q_t = w E_t' E_t,   w = 1 / (P + 2)     (notes, section 2; ERRATA 9)

where ``P`` is the number of positional constraints, by default the number
of :class:`Constraint` objects (``Task.P`` overrides it; ``Task.error_scale``
gives ``w`` directly).  The stopping rows are scaled by the same ``w`` (the
notes' ``Q_T = D_end' D_end / 4``), and ``w`` stays ``1/(P+2)`` when a task has
no stopping term (then set ``error_scale`` for the other reading).
ERRATA 10 (the smaller target of Sim 4) is ``scale = 2``.

Effort.  ``R = r / T I`` with ``T = Task.horizon``, the number of states
``x_1..x_T`` (there are ``T - 1`` controls): ERRATA 5, and the reading of the
golden data (``r = 0.002``, ``T = 60``, ``R = 3.33e-5``).  ``Task.effort_horizon``
replaces this ``T`` for the other reading (a horizon counted from ``t = 0``).

State encoding.  The problem state is the plant state followed by non-plant
entries that the dynamics keep constant:

* ``encoding="constant"`` (default; the notes' tracking form): ``z = [x; 1]``.
  Targets enter through the constant, ``e = scale [D, -target] z``.  The same
  constant carries the affine terms of the plant, which enter without ``B``::

      z' = [[A, c], [0, 1]] z + [B; 0] u,     y = [Cy_s, cy_s] z

* ``encoding="state"`` (the notes' via-point form): ``z = [x; g_1; ...; g_P]``
  where ``g_j`` holds the target of constraint ``j``, propagated unchanged, and
  ``e = scale (D x - g_j)``; a final constant 1 is appended only if the plant's
  affine terms ``c`` or ``cy`` (of the sensors fed back) are not all zero.
  The targets are known exactly (zero variance, not sensed), as in the notes.

Both encodings describe the same problem: same optimal cost, same mean plant
path (tested).

Noise (:class:`NoiseModel`).  Control-space (ERRATA 4): ``x' = A x + B (u +
sum_i eps_i C_i u)``.  ``motor="circular2d"``: the notes' 2D point mass,
``C_1 = sigma_u I``, ``C_2 = sigma_u [[0, 1], [-1, 0]]`` (ERRATA 2: the matrices,
not the printed f_y formula), so ``sum_i eps_i C_i u`` is circular with
standard deviation ``sigma_u |u|`` per axis.  ``motor="independent"``:
``C_i = sigma_u e_i e_i'``, one per actuator (the telescopic arm: "each
polluted with independent multiplicative noise").  ``motor="auto"`` (default)
is ``circular2d`` for the plants that are the notes' 2D point mass
(``point_mass_2d``, ``throwing_2d``) and ``independent`` otherwise.  Sensory
noise ``D0 = sigma_s diag(s)`` with the notes' scales ``s``: 0.01 m per position,
0.1 m/s per velocity, 1 N per force sensor, read from the MuJoCo sensor types
(for the arm: actuator length, velocity and force).

Sensors.  ``H`` is ``Cy`` restricted to the sensordata entries fed back
(``sensors``; default all), in that order (``TaskProblem.sensor_index``);
the sensors must not depend on ``u`` (``Dy = 0``), since the model has
``y_t = H x_t``.  MuJoCo reads them one step behind (after ``mj_step`` from
``x_t``, ``sensordata`` holds the sensors of ``x_t``), which is the notes'
implicit one-step delay; ``delay = d`` adds ``d`` steps through
:func:`ofc_mj.delay.augment_delay` (augmented state ``[z_t; H z_{t-d}; ...;
H z_{t-1}]``, initial buffer ``H z_1``: ERRATA 8).

Initial state.  ``x1`` (default ``Plant.x0``) and ``S1`` (default 0) are
plant-state sized; the constant and target entries are exact.

Throwing (ERRATA 11).  The landing constraint needs no ball: it is
``p(r) + 0.5 s v(r) = target`` on the hand at the release step ``r``
(:func:`linear`).  To also carry the ball of ``throwing_2d`` correctly,
``build(..., release=r)`` attaches it to the hand for ``x_1..x_r`` (the ball
rows of ``A_t, B_t, c`` copy the hand's for those transitions, so ``A`` becomes
time-varying, and ``x1``, ``S1`` put the ball on the hand); after ``r`` it flies
freely, as in the linear model of the plant.  The ball's sensors are not fed
back by default (the notes' feedback is the hand's).

Constraint helpers: :func:`linear` (any rows on plant-state entries),
:func:`states`, :func:`point` (all positions), :func:`forces` (newtons), :func:`line`,
:func:`difference`, :func:`body_position` and :func:`endpoint` (the arm's
end-effector ``X_1 + ... + X_M``), :func:`track` (one constraint per step),
:func:`step_at` (msec -> step).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ofc_mj.problem import Problem

__all__ = [
    "SENSOR_SCALES",
    "W_F",
    "W_V",
    "Constraint",
    "NoiseModel",
    "Stop",
    "Task",
    "TaskProblem",
    "body_position",
    "build",
    "difference",
    "endpoint",
    "forces",
    "line",
    "linear",
    "point",
    "sensor_kinds",
    "states",
    "step_at",
    "track",
]

#: The notes' stopping weights (section 2): velocity and force.
W_V = 0.1
W_F = 0.01
#: The notes' relative sensory noise per sensor kind (m, m/s, N).
SENSOR_SCALES = {"position": 0.01, "velocity": 0.1, "force": 1.0}
#: Plants that are the notes' 2D point mass (circular motor noise under motor="auto").
CIRCULAR_PLANTS = frozenset({"point_mass_2d", "throwing_2d"})
#: ``max |Dy|`` of the fed-back sensors above this (relative to ``max(1, max |Cy|)``) is an
#: error: finite differences of a sensor that does not depend on ``u`` give exactly 0,
#: and their noise is about 1e-8 relative, far below this.
DY_RTOL = 1e-6
#: Encodings of the targets.
ENCODINGS = ("constant", "state")
MOTOR_NOISES = ("auto", "circular2d", "independent")


def _sensor_kind_table() -> dict[int, str]:
    import mujoco

    s = mujoco.mjtSensor
    table = {}
    for kind, names in {
        "position": ("JOINTPOS", "TENDONPOS", "ACTUATORPOS", "FRAMEPOS", "SUBTREECOM"),
        "velocity": (
            "JOINTVEL", "TENDONVEL", "ACTUATORVEL", "FRAMELINVEL", "VELOCIMETER", "SUBTREELINVEL",
        ),
        "force": ("ACTUATORFRC", "JOINTACTFRC", "TENDONACTFRC", "FORCE"),
    }.items():
        for name in names:
            table[int(getattr(s, f"mjSENS_{name}"))] = kind
    return table


def _read_only(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr)
    arr.flags.writeable = False
    return arr


def _finite(name: str, value, ndim: int | None = None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real numeric array: {exc}") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _int(name: str, value, *, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    return int(value)


def _positive(name: str, value, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be finite and {kind}, got {value}")
    return value


# --------------------------------------------------------------------------- task objects
@dataclasses.dataclass(frozen=True, eq=False)
class Constraint:
    """Task error rows ``scale * (D x_step - target)`` on the plant state at one step.

    Args:
      step: the step, 1-based (``1 <= step <= T``; msec / 10, see :func:`step_at`).
      D: (k, nx) rows acting on the plant state.
      target: (k,) target values (physical units).
      scale: factor on the rows (ERRATA 10: a target of half the size is ``scale=2``).
    """

    step: int
    D: np.ndarray
    target: np.ndarray
    scale: float = 1.0

    def __post_init__(self):
        _int("step", self.step, low=1)
        D = _finite("D", self.D)
        if D.ndim == 1:
            D = D[None]
        if D.ndim != 2 or D.shape[0] == 0:
            raise ValueError(f"D must have shape (k, nx) with k >= 1, got {D.shape}")
        target = _finite("target", self.target)
        if target.ndim == 0:
            target = target[None]
        if target.shape != (D.shape[0],):
            raise ValueError(
                f"target must have shape ({D.shape[0]},) (one per row of D), got {target.shape}"
            )
        object.__setattr__(self, "step", int(self.step))
        object.__setattr__(self, "D", _read_only(D))
        object.__setattr__(self, "target", _read_only(target))
        object.__setattr__(self, "scale", _positive("scale", self.scale))

    @property
    def k(self) -> int:
        """Number of error rows."""
        return self.D.shape[0]


@dataclasses.dataclass(frozen=True)
class Stop:
    """Stopping rows ``w_v v`` and ``w_f f`` at ``step`` (``None``: the last step, T)."""

    step: int | None = None
    w_v: float = W_V
    w_f: float = W_F

    def __post_init__(self):
        if self.step is not None:
            object.__setattr__(self, "step", _int("Stop.step", self.step, low=1))
        object.__setattr__(self, "w_v", _positive("w_v", self.w_v, allow_zero=True))
        object.__setattr__(self, "w_f", _positive("w_f", self.w_f, allow_zero=True))


@dataclasses.dataclass(frozen=True, eq=False)
class Task:
    """A task: horizon, task-error constraints, stopping, effort.

    Args:
      horizon: T, the number of states x_1..x_T (T - 1 controls), T >= 2.
      constraints: the :class:`Constraint` objects (any order, steps may repeat).
      stop: :class:`Stop` (default: at T with the notes' weights) or None.
      r: effort weight, ``R = r / T I`` (notes: 0.002 in Sims 1-6, 0.00002 in 7-10).
      P: number of positional constraints in ``1/(P+2)``; default ``len(constraints)``.
      error_scale: the factor ``w`` of ``Q_t = w E_t'E_t`` itself (overrides ``P``).
      effort_horizon: the T of ``r / T`` (default ``horizon``; ERRATA 5).
    """

    horizon: int
    constraints: Sequence[Constraint] = ()
    _: dataclasses.KW_ONLY
    r: float
    stop: Stop | None = dataclasses.field(default_factory=Stop)
    P: int | None = None
    error_scale: float | None = None
    effort_horizon: int | None = None

    def __post_init__(self):
        T = _int("horizon", self.horizon, low=2)
        constraints = tuple(self.constraints)
        for j, con in enumerate(constraints):
            if not isinstance(con, Constraint):
                raise ValueError(
                    f"constraints[{j}] must be a Constraint, got {type(con).__name__}"
                )
            if con.step > T:
                raise ValueError(
                    f"constraints[{j}].step must be in 1..horizon = 1..{T}, got {con.step}"
                )
        if self.stop is not None:
            if not isinstance(self.stop, Stop):
                raise ValueError(f"stop must be a Stop or None, got {type(self.stop).__name__}")
            if self.stop.step is not None and self.stop.step > T:
                raise ValueError(f"stop.step must be in 1..horizon = 1..{T}, got {self.stop.step}")
        object.__setattr__(self, "horizon", T)
        object.__setattr__(self, "constraints", constraints)
        object.__setattr__(self, "r", _positive("r", self.r))
        if self.P is not None:
            object.__setattr__(self, "P", _int("P", self.P, low=0))
        if self.error_scale is not None:
            object.__setattr__(self, "error_scale", _positive("error_scale", self.error_scale))
        if self.effort_horizon is not None:
            object.__setattr__(
                self, "effort_horizon", _int("effort_horizon", self.effort_horizon, low=1)
            )

    @property
    def stop_step(self) -> int | None:
        """The step of the stopping term (None without one)."""
        if self.stop is None:
            return None
        return self.horizon if self.stop.step is None else self.stop.step

    @property
    def weight(self) -> float:
        """``w`` of ``Q_t = w E_t'E_t``: ``error_scale``, else ``1 / (P + 2)``."""
        if self.error_scale is not None:
            return self.error_scale
        P = len(self.constraints) if self.P is None else self.P
        return 1.0 / (P + 2)


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    """Motor and sensory noise magnitudes (notes: 0.4/0.4 in Sims 1-6, 0.5/0.5 in 7-10).

    Args:
      sigma_u: multiplicative control noise.
      sigma_s: overall sensory noise.
      motor: ``"auto"``, ``"circular2d"`` or ``"independent"`` (module docstring).
      sensor_scales: per fed-back sensor (in ``H``'s order) relative standard
        deviations; default from the MuJoCo sensor types with :data:`SENSOR_SCALES`.
    """

    sigma_u: float
    sigma_s: float
    _: dataclasses.KW_ONLY
    motor: str = "auto"
    sensor_scales: Sequence[float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "sigma_u", _positive("sigma_u", self.sigma_u, allow_zero=True))
        object.__setattr__(self, "sigma_s", _positive("sigma_s", self.sigma_s, allow_zero=True))
        if self.motor not in MOTOR_NOISES:
            raise ValueError(f"motor must be one of {MOTOR_NOISES}, got {self.motor!r}")
        if self.sensor_scales is not None:
            s = _finite("sensor_scales", self.sensor_scales, ndim=1)
            if np.any(s < 0):
                raise ValueError(f"sensor_scales must be non-negative, got {s}")
            object.__setattr__(self, "sensor_scales", tuple(float(v) for v in s))

    def motor_matrices(self, m: int, *, plant_name: str | None = None) -> np.ndarray:
        """The control-space noise matrices C, (c, m, m) (c = 0 when sigma_u = 0)."""
        kind = self.motor
        if kind == "auto":
            kind = "circular2d" if plant_name in CIRCULAR_PLANTS else "independent"
        if self.sigma_u == 0:
            return np.zeros((0, m, m))
        if kind == "circular2d":
            if m != 2:
                raise ValueError(f"motor='circular2d' needs m = 2 controls, the plant has m = {m}")
            return self.sigma_u * np.array([np.eye(2), [[0.0, 1.0], [-1.0, 0.0]]])
        C = np.zeros((m, m, m))
        C[np.arange(m), np.arange(m), np.arange(m)] = self.sigma_u
        return C


# --------------------------------------------------------------------------- helpers
def step_at(ms: float, *, dt: float = 0.01) -> int:
    """The step of a time in msec: ``ms / (1000 dt)`` (ERRATA 5), which must be whole."""
    steps = float(ms) / (1000.0 * dt)
    k = round(steps)
    if not math.isclose(steps, k, rel_tol=0, abs_tol=1e-9) or k < 1:
        raise ValueError(f"ms must be a positive whole number of {1000 * dt:g} ms steps, got {ms}")
    return int(k)


def _nx(plant) -> int:
    return int(plant.nx)


def linear(plant, step: int, coeffs, index, target, *, scale: float = 1.0) -> Constraint:
    """``coeffs @ x[index] = target``: (k, len(index)) coefficients on plant-state entries."""
    nx = _nx(plant)
    index = np.asarray(index, dtype=int).reshape(-1)
    if index.size == 0 or np.any(index < 0) or np.any(index >= nx):
        raise ValueError(f"index must be plant-state entries in 0..{nx - 1}, got {index}")
    coeffs = _finite("coeffs", coeffs)
    if coeffs.ndim == 1:
        coeffs = coeffs[None]
    if coeffs.ndim != 2 or coeffs.shape[1] != index.size:
        raise ValueError(
            f"coeffs must have shape (k, {index.size}) (one column per index), got {coeffs.shape}"
        )
    D = np.zeros((coeffs.shape[0], nx))
    np.add.at(D, (slice(None), index), coeffs)
    return Constraint(step, D, target, scale)


def states(plant, step: int, index, target, *, scale: float = 1.0) -> Constraint:
    """``x[index] = target`` on plant-state entries (joint 'angles', forces, ...)."""
    index = np.asarray(index, dtype=int).reshape(-1)
    return linear(plant, step, np.eye(index.size), index, target, scale=scale)


def point(plant, step: int, target, *, scale: float = 1.0) -> Constraint:
    """All the plant's positions (``Plant.position_index``) at ``target`` (a point target)."""
    return states(plant, step, plant.position_index, target, scale=scale)


def forces(plant, step: int, target, *, scale: float = 1.0) -> Constraint:
    """Every actuator force (newtons) at ``target``: rows ``force_gain_i e_{force_index_i}``.

    (A first-order MuJoCo filter stores ``act = (1 - a) f``; ``Plant.force_gain``
    converts.  Sim 8's force-tracking level.)
    """
    frc = np.asarray(plant.force_index, dtype=int).reshape(-1)
    gain = np.asarray(getattr(plant, "force_gain", np.ones(frc.size)), dtype=float).reshape(-1)
    return linear(plant, step, np.diag(gain), frc, target, scale=scale)


def line(
    plant, step: int, normal, offset: float = 0.0, *, index=None, scale: float = 1.0
) -> Constraint:
    """``normal . p = offset`` for the positions ``p`` (default ``Plant.position_index``).

    Sim 1's line through the origin at -20 deg: ``normal = (tan(-20 deg), -1)``.
    """
    index = plant.position_index if index is None else index
    return linear(plant, step, [normal], index, [offset], scale=scale)


def difference(
    plant, step: int, i: int, j: int, value: float = 0.0, *, scale: float = 1.0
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
    plant, step: int, target, *, body, axes=None, scale: float = 1.0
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

    def affine(qpos):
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
    target = _finite("target", target).reshape(-1)
    if target.shape != (axes.size,):
        raise ValueError(
            f"target must have shape ({axes.size},) (one per axis), got {target.shape}"
        )
    offset = p0 - J @ q0
    D = np.zeros((axes.size, _nx(plant)))
    D[:, :nv] = J[axes]
    return Constraint(step, D, target - offset[axes], scale)


def endpoint(plant, step: int, target, *, body=None, axes=None, scale: float = 1.0) -> Constraint:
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
    make: Callable[..., Constraint], plant, steps, targets, **kwargs: Any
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


def sensor_kinds(mjmodel) -> tuple[str | None, ...]:
    """Kind ("position", "velocity", "force" or None) of every sensordata entry."""
    table = _sensor_kind_table()
    kinds: list[str | None] = [None] * mjmodel.nsensordata
    for i in range(mjmodel.nsensor):
        adr, dim = int(mjmodel.sensor_adr[i]), int(mjmodel.sensor_dim[i])
        kinds[adr : adr + dim] = [table.get(int(mjmodel.sensor_type[i]))] * dim
    return tuple(kinds)


# --------------------------------------------------------------------------- build
@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class TaskProblem:
    """A built task: the final (delay-augmented) problem and how its state is laid out.

    Attributes:
      problem: the :class:`ofc_mj.Problem` to solve and simulate (delay-augmented).
      base: the problem before the delay augmentation (``problem`` when delay = 0).
      plant, model, task, noise: the inputs of :func:`build`.
      encoding: ``"constant"`` or ``"state"``.
      delay: the extra sensory delay d (steps).
      delayed: the :class:`ofc_mj.delay.Delayed` of the augmentation, or None.
      release: the step until which the ball follows the hand (throwing), or None.
      nx: plant-state size; ``plant_slice = slice(0, nx)``.
      target_slice: the target entries (state encoding; empty otherwise).
      const_index: the index of the constant-1 entry, or None.
      buffer_slice: the delay buffer ``[H z_{t-d}; ...; H z_{t-1}]`` (empty if d = 0).
      sensor_index: the sensordata entries fed back, in the order of ``H``'s rows.
      state_names: a name per entry of ``problem``'s state.
    """

    problem: Problem
    base: Problem
    plant: Any
    model: Any
    task: Task
    noise: NoiseModel
    encoding: str
    delay: int
    delayed: Any
    release: int | None
    nx: int
    target_slice: slice
    const_index: int | None
    buffer_slice: slice
    sensor_index: np.ndarray
    state_names: tuple[str, ...]

    def __repr__(self) -> str:
        return (
            f"TaskProblem(plant={getattr(self.plant, 'name', '?')!r}, encoding={self.encoding!r}, "
            f"delay={self.delay}, release={self.release}, sensors={self.p}, {self.problem!r})"
        )

    @property
    def plant_slice(self) -> slice:
        """The plant state ``[qpos, qvel, act]`` within the problem state."""
        return slice(0, self.nx)

    @property
    def p(self) -> int:
        """Number of sensors fed back."""
        return self.sensor_index.size

    def _check_state(self, name: str, x) -> np.ndarray:
        x = np.asarray(x)
        if x.ndim < 1 or x.shape[-1] != self.problem.n:
            raise ValueError(
                f"{name} must have the problem's state size {self.problem.n} last, got {x.shape}"
            )
        return x

    def plant_states(self, x) -> np.ndarray:
        """The plant part of problem states: (..., n) -> (..., nx), e.g. traj.x -> (N, T, nx)."""
        return self._check_state("x", x)[..., : self.nx]

    def buffer_states(self, x) -> np.ndarray:
        """The delay buffer of problem states: (..., n) -> (..., d, p), oldest reading first."""
        x = self._check_state("x", x)
        return x[..., self.buffer_slice].reshape(*x.shape[:-1], self.delay, self.p)


def _ball_index(plant) -> tuple[np.ndarray, np.ndarray]:
    """(ball entries, hand entries they copy) of the plant state; empty without a ball."""
    bp = np.asarray(getattr(plant, "ball_position_index", ()), dtype=int).reshape(-1)
    bv = np.asarray(getattr(plant, "ball_velocity_index", ()), dtype=int).reshape(-1)
    if bp.size == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    hp = np.asarray(plant.position_index, dtype=int)[: bp.size]
    hv = np.asarray(plant.velocity_index, dtype=int)[: bv.size]
    return np.concatenate([bp, bv]), np.concatenate([hp, hv])


def _select_sensors(sensors, names: tuple[str, ...], Cy: np.ndarray, ball: np.ndarray):
    ny = len(names)
    if sensors is None:
        if ball.size == 0:
            return np.arange(ny)
        reads = np.abs(Cy) > 0
        only_ball = reads[:, ball].any(axis=1) & ~np.delete(reads, ball, axis=1).any(axis=1)
        return np.nonzero(~only_ball)[0]
    index = []
    for s in sensors:
        if isinstance(s, str):
            if s not in names:
                raise ValueError(f"sensors: {s!r} is not a sensor of the plant; it has {names}")
            index.append(names.index(s))
        elif isinstance(s, numbers.Integral) and not isinstance(s, bool) and 0 <= s < ny:
            index.append(int(s))
        else:
            raise ValueError(
                f"sensors must be names or sensordata indices in 0..{ny - 1}, got {s!r}"
            )
    index = np.array(index, dtype=int)
    if index.size == 0 or np.unique(index).size != index.size:
        raise ValueError(f"sensors must be a non-empty list without repeats, got {list(sensors)}")
    return index


def build(
    model,
    plant,
    task: Task,
    noise: NoiseModel,
    *,
    delay: int = 0,
    x1=None,
    S1=None,
    encoding: str = "constant",
    sensors: Sequence[str | int] | None = None,
    release: int | None = None,
) -> TaskProblem:
    """Assemble the :class:`ofc_mj.Problem` of a task on a plant (see the module docstring).

    Args:
      model: the plant's AffineModel (A (nx, nx), B (nx, nu), c (nx,), Cy (ny, nx),
        Dy (ny, nu), cy (ny,)).
      plant: the Plant (nx, state_names, position_index, velocity_index, force_index,
        force_gain, sensor_names, x0, name, model; ball indices for throwing).
      task: the :class:`Task`.
      noise: the :class:`NoiseModel`.
      delay: extra sensory delay d >= 0 in steps (Sims 1-6: 4; ERRATA 8).
      x1: mean initial plant state, (nx,); default ``plant.x0``.
      S1: initial plant-state covariance, (nx, nx); default 0.
      encoding: ``"constant"`` (default) or ``"state"``.
      sensors: sensordata entries fed back (names from ``plant.sensor_names`` or
        indices), in the order wanted in ``H``; default all, except sensors that
        read only a ball (throwing: the notes feed back the hand).
      release: for a plant with a ball (``throwing_2d``), the step ``r`` up to
        which the ball is attached to the hand: ``ball_t = hand_t`` for
        ``t <= r`` (the dynamics rows of the ball copy the hand's for those
        steps, and ``x1``, ``S1`` put the ball on the hand), free flight after.
        None (default): the ball flies freely from ``x1`` throughout.

    Returns:
      The :class:`TaskProblem`.

    Raises:
      ValueError: naming the argument, for inconsistent shapes, steps outside
        1..T, constraint widths other than nx, unknown sensors or encodings,
        sensors that depend on u, or a missing sensor scale.
    """
    # ---- validate everything first
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
    delay = _int("delay", delay, low=0)
    if not isinstance(task, Task):
        raise ValueError(f"task must be a Task, got {type(task).__name__}")
    if not isinstance(noise, NoiseModel):
        raise ValueError(f"noise must be a NoiseModel, got {type(noise).__name__}")
    T = task.horizon
    nx = _nx(plant)
    A = _finite("model.A", model.A, ndim=2)
    if A.shape != (nx, nx):
        raise ValueError(f"model.A must have shape ({nx}, {nx}) (plant.nx = {nx}), got {A.shape}")
    B = _finite("model.B", model.B, ndim=2)
    if B.shape[0] != nx or B.shape[1] == 0:
        raise ValueError(f"model.B must have shape ({nx}, nu) with nu >= 1, got {B.shape}")
    m = B.shape[1]
    c = _finite("model.c", model.c, ndim=1)
    if c.shape != (nx,):
        raise ValueError(f"model.c must have shape ({nx},), got {c.shape}")
    Cy = _finite("model.Cy", model.Cy, ndim=2)
    if Cy.shape[1] != nx:
        raise ValueError(f"model.Cy must have shape (ny, {nx}), got {Cy.shape}")
    ny = Cy.shape[0]
    cy = _finite("model.cy", model.cy, ndim=1)
    if cy.shape != (ny,):
        raise ValueError(f"model.cy must have shape ({ny},), got {cy.shape}")
    Dy = _finite("model.Dy", model.Dy, ndim=2)
    if Dy.shape != (ny, m):
        raise ValueError(f"model.Dy must have shape ({ny}, {m}), got {Dy.shape}")
    names = tuple(plant.sensor_names)
    if len(names) != ny:
        raise ValueError(
            f"plant.sensor_names has {len(names)} entries but model.Cy has {ny} sensor rows"
        )
    if len(tuple(plant.state_names)) != nx:
        raise ValueError(f"plant.state_names must have {nx} entries, got {len(plant.state_names)}")
    ball, hand = _ball_index(plant)
    if release is not None:
        if ball.size == 0:
            raise ValueError(f"release: plant {getattr(plant, 'name', '?')!r} has no ball")
        release = _int("release", release, low=1)
        if release > T:
            raise ValueError(f"release must be in 1..horizon = 1..{T}, got {release}")
    sidx = _select_sensors(sensors, names, Cy, ball)
    p = sidx.size
    Cy_s, cy_s, Dy_s = Cy[sidx], cy[sidx], Dy[sidx]
    if Dy_s.size and np.abs(Dy_s).max() > DY_RTOL * max(1.0, np.abs(Cy_s).max()):
        r_, c_ = np.unravel_index(np.argmax(np.abs(Dy_s)), Dy_s.shape)
        raise ValueError(
            f"model.Dy: sensor {names[sidx[r_]]!r} depends on control {c_} "
            f"(Dy = {Dy_s[r_, c_]:.3g}); the model needs y_t = H x_t"
        )
    for j, con in enumerate(task.constraints):
        if con.D.shape[1] != nx:
            raise ValueError(
                f"task.constraints[{j}].D must have shape ({con.k}, {nx}) (plant.nx), "
                f"got {con.D.shape}"
            )
    vel = np.asarray(plant.velocity_index, dtype=int).reshape(-1)
    frc = np.asarray(plant.force_index, dtype=int).reshape(-1)
    gain = np.asarray(getattr(plant, "force_gain", np.ones(frc.size)), dtype=float).reshape(-1)
    if task.stop is not None:
        for name, idx in (("velocity_index", vel), ("force_index", frc)):
            if np.any(idx < 0) or np.any(idx >= nx):
                raise ValueError(f"plant.{name} must index the plant state 0..{nx - 1}: {idx}")
        if gain.shape != frc.shape:
            raise ValueError(
                f"plant.force_gain must have shape {frc.shape} (one per force), got {gain.shape}"
            )
    if noise.sensor_scales is not None:
        scales = np.array(noise.sensor_scales)
        if scales.shape != (p,):
            raise ValueError(
                f"noise.sensor_scales must have shape ({p},) (one per sensor fed back), "
                f"got {scales.shape}"
            )
    else:
        kinds = sensor_kinds(plant.model)
        missing = [names[i] for i in sidx if kinds[i] is None]
        if missing:
            raise ValueError(
                f"noise.sensor_scales: sensors {missing} are not of position, velocity or force "
                f"type; give sensor_scales explicitly"
            )
        scales = np.array([SENSOR_SCALES[kinds[i]] for i in sidx])
    x1p = np.asarray(plant.x0, dtype=float) if x1 is None else _finite("x1", x1)
    if x1p.shape != (nx,):
        raise ValueError(f"x1 must have shape ({nx},) (the plant state), got {x1p.shape}")
    S1p = np.zeros((nx, nx)) if S1 is None else _finite("S1", S1)
    if S1p.shape != (nx, nx):
        raise ValueError(f"S1 must have shape ({nx}, {nx}) (the plant state), got {S1p.shape}")
    C = noise.motor_matrices(m, plant_name=getattr(plant, "name", None))

    # ---- layout
    cons = task.constraints
    if encoding == "state":
        k_total = sum(con.k for con in cons)
        target_slice = slice(nx, nx + k_total)
        need_const = bool(np.any(c != 0) or np.any(cy_s != 0))
        const_index = nx + k_total if need_const else None
    else:
        target_slice = slice(nx, nx)
        const_index = nx
    nz = nx + (target_slice.stop - target_slice.start) + (const_index is not None)

    # ---- dynamics and sensors on z
    Az = np.zeros((T - 1, nz, nz))
    Az[:, :nx, :nx] = A
    Az[:, nx:, nx:] = np.eye(nz - nx)
    Bz = np.zeros((T - 1, nz, m))
    Bz[:, :nx] = B
    Hz = np.zeros((p, nz))
    Hz[:, :nx] = Cy_s
    if const_index is not None:
        Az[:, :nx, const_index] = c
        Hz[:, const_index] = cy_s
    if release is not None:
        # transitions t -> t+1 with t + 1 <= release (0-based k = t - 1 < release - 1)
        # put the ball on the hand: ball rows copy the hand rows (of A, B and c)
        Az[: release - 1, ball] = Az[: release - 1, hand]
        Bz[: release - 1, ball] = Bz[: release - 1, hand]
        G = np.eye(nx)
        G[ball] = G[hand]
        x1p = G @ x1p
        S1p = G @ S1p @ G.T

    # ---- cost
    w = task.weight
    Q = np.zeros((T, nz, nz))
    z1 = np.zeros(nz)
    z1[:nx] = x1p
    if const_index is not None:
        z1[const_index] = 1.0
    offset = nx
    target_names = []
    for j, con in enumerate(cons):
        E = np.zeros((con.k, nz))
        E[:, :nx] = con.D
        if encoding == "state":
            E[:, offset : offset + con.k] = -np.eye(con.k)
            z1[offset : offset + con.k] = con.target
            target_names += [f"target{j}[{i}]" for i in range(con.k)]
            offset += con.k
        else:
            E[:, const_index] = -con.target
        E *= con.scale
        Q[con.step - 1] += w * (E.T @ E)
    if task.stop is not None:
        E = np.zeros((vel.size + frc.size, nz))
        E[np.arange(vel.size), vel] = task.stop.w_v
        E[vel.size + np.arange(frc.size), frc] = task.stop.w_f * gain  # force = gain * act
        Q[task.stop_step - 1] += w * (E.T @ E)
    R = task.r / (task.effort_horizon or T) * np.eye(m)
    D0 = (noise.sigma_s * np.diag(scales)) if noise.sigma_s > 0 else np.zeros((p, 0))
    S1z = np.zeros((nz, nz))
    S1z[:nx, :nx] = S1p
    if release is None:
        Az, Bz = Az[0], Bz[0]  # time-invariant
    base = Problem(Az, Bz, Hz, Q, R, C=C, D0=D0, x1=z1, S1=S1z)

    state_names = tuple(plant.state_names) + tuple(target_names)
    if const_index is not None:
        state_names += ("1",)
    delayed = None
    problem = base
    if delay:
        from ofc_mj.delay import augment_delay

        delayed = augment_delay(base, delay)
        problem = delayed.problem
        state_names += tuple(f"{names[i]}[t-{delay - k}]" for k in range(delay) for i in sidx)
    return TaskProblem(
        problem=problem,
        base=base,
        plant=plant,
        model=model,
        task=task,
        noise=noise,
        encoding=encoding,
        delay=delay,
        delayed=delayed,
        release=release,
        nx=nx,
        target_slice=target_slice,
        const_index=const_index,
        buffer_slice=slice(nz, nz + delay * p),
        sensor_index=_read_only(sidx),
        state_names=state_names,
    )
